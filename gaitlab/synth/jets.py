"""Second-order Taylor jets: a value with its first and second time derivatives.

The synthetic walker is built from smooth functions of time; carrying (f, ḟ, f̈) through
every operation with the product and chain rules gives velocities and accelerations exact to
machine precision, with no finite differences anywhere. Arrays are time-first.
"""
from __future__ import annotations

import numpy as np

__all__ = ["Jet", "const", "time_jet", "sin", "cos", "sqrt", "arccos", "dot", "cross", "norm",
           "normalize", "matmul", "stack", "transpose", "fourier"]


class Jet:
    """``v`` (value), ``d`` (first derivative), ``dd`` (second derivative), same shape."""

    __slots__ = ("v", "d", "dd")
    __array_priority__ = 1000

    def __init__(self, v, d=None, dd=None):
        self.v = np.asarray(v, float)
        self.d = np.zeros_like(self.v) if d is None else np.asarray(d, float)
        self.dd = np.zeros_like(self.v) if dd is None else np.asarray(dd, float)

    @property
    def shape(self):
        return self.v.shape

    def __getitem__(self, k):
        return Jet(self.v[k], self.d[k], self.dd[k])

    def __neg__(self):
        return Jet(-self.v, -self.d, -self.dd)

    def __add__(self, o):
        o = _j(o)
        return Jet(self.v + o.v, self.d + o.d, self.dd + o.dd)

    __radd__ = __add__

    def __sub__(self, o):
        return self + (-_j(o))

    def __rsub__(self, o):
        return _j(o) - self

    def __mul__(self, o):
        o = _j(o)
        return Jet(self.v * o.v, self.d * o.v + self.v * o.d,
                   self.dd * o.v + 2 * self.d * o.d + self.v * o.dd)

    __rmul__ = __mul__

    def __truediv__(self, o):
        return self * reciprocal(_j(o))

    def __rtruediv__(self, o):
        return _j(o) * reciprocal(self)

    def expand(self, axis):
        return Jet(np.expand_dims(self.v, axis), np.expand_dims(self.d, axis), np.expand_dims(self.dd, axis))


def _j(x) -> Jet:
    return x if isinstance(x, Jet) else Jet(x)


def const(x) -> Jet:
    return Jet(x)


def time_jet(t) -> Jet:
    t = np.asarray(t, float)
    return Jet(t, np.ones_like(t), np.zeros_like(t))


def _chain(f, f1, f2, x: Jet) -> Jet:
    """g(x) with g' = f1(x.v), g'' = f2(x.v): (g, g' ẋ, g'' ẋ² + g' ẍ)."""
    g1 = f1(x.v)
    return Jet(f(x.v), g1 * x.d, f2(x.v) * x.d ** 2 + g1 * x.dd)


def sin(x):
    return _chain(np.sin, np.cos, lambda v: -np.sin(v), _j(x))


def cos(x):
    return _chain(np.cos, lambda v: -np.sin(v), lambda v: -np.cos(v), _j(x))


def sqrt(x):
    return _chain(np.sqrt, lambda v: 0.5 / np.sqrt(v), lambda v: -0.25 * v ** -1.5, _j(x))


def reciprocal(x):
    return _chain(lambda v: 1.0 / v, lambda v: -1.0 / v ** 2, lambda v: 2.0 / v ** 3, _j(x))


def arccos(x):
    return _chain(np.arccos, lambda v: -1.0 / np.sqrt(1 - v ** 2),
                  lambda v: -v / (1 - v ** 2) ** 1.5, _j(x))


def dot(a: Jet, b: Jet) -> Jet:
    """Dot product over the last axis."""
    return Jet((a.v * b.v).sum(-1), (a.d * b.v + a.v * b.d).sum(-1),
               (a.dd * b.v + 2 * a.d * b.d + a.v * b.dd).sum(-1))


def cross(a: Jet, b: Jet) -> Jet:
    a, b = _j(a), _j(b)
    return Jet(np.cross(a.v, b.v), np.cross(a.d, b.v) + np.cross(a.v, b.d),
               np.cross(a.dd, b.v) + 2 * np.cross(a.d, b.d) + np.cross(a.v, b.dd))


def norm(a: Jet) -> Jet:
    return sqrt(dot(a, a))


def normalize(a: Jet) -> Jet:
    return a * reciprocal(norm(a)).expand(-1)


def matmul(a: Jet, b: Jet) -> Jet:
    """``a @ b`` for stacks of matrices (..., 3, 3) @ (..., 3, 3) or (..., 3)."""
    a, b = _j(a), _j(b)
    mm = np.matmul if b.v.ndim == a.v.ndim else (lambda x, y: np.einsum("...ij,...j->...i", x, y))
    return Jet(mm(a.v, b.v), mm(a.d, b.v) + mm(a.v, b.d),
               mm(a.dd, b.v) + 2 * mm(a.d, b.d) + mm(a.v, b.dd))


def stack(items, axis=-1) -> Jet:
    items = [_j(x) for x in items]
    shape = np.broadcast_shapes(*[x.shape for x in items])
    b = lambda a: np.broadcast_to(a, shape)  # noqa: E731
    return Jet(np.stack([b(x.v) for x in items], axis), np.stack([b(x.d) for x in items], axis),
               np.stack([b(x.dd) for x in items], axis))


def transpose(a: Jet) -> Jet:
    return Jet(np.swapaxes(a.v, -1, -2), np.swapaxes(a.d, -1, -2), np.swapaxes(a.dd, -1, -2))


def fourier(t: Jet, omega: float, coeffs) -> Jet:
    """Σ_k a_k cos(kωt) + b_k sin(kωt) + c_0, from ``coeffs`` = [c0, (a1, b1), (a2, b2), ...]."""
    out = _j(np.full(t.shape, float(coeffs[0])))
    for k, (a, b) in enumerate(coeffs[1:], start=1):
        out = out + a * cos(k * omega * t) + b * sin(k * omega * t)
    return out
