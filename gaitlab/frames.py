"""Rigid transforms tagged with the frames they map between.

A :class:`Transform` ``T`` named ``"lab_from_capture"`` maps coordinates expressed in the
capture frame into the lab frame: ``p_lab = T.apply(p_capture)``. Composition checks the
frame names, so ``lab_from_plate = lab_from_capture @ capture_from_plate`` works and
``capture_from_plate @ lab_from_capture`` raises.

The lab frame is right-handed with +x the walking direction, +y to the left and +z up.
Transforms may be constant (matrix shape (4, 4)) or vary over time (shape (n, 4, 4), time
first).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Transform", "axis_vector", "axis_name"]

_AXES = {"x": 0, "y": 1, "z": 2}


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a, dtype=float, copy=True)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Transform:
    """Homogeneous rigid transform from frame ``source`` into frame ``target``.

    Attributes
    ----------
    matrix : ndarray, shape (4, 4) or (n, 4, 4)
        Rotation in ``[:3, :3]``, translation (m) in ``[:3, 3]``; read-only.
    target, source : str
        Frame names: the transform maps ``source`` coordinates into ``target`` coordinates.
    """

    matrix: np.ndarray
    target: str
    source: str

    def __post_init__(self):
        m = _readonly(self.matrix)
        if m.shape[-2:] != (4, 4) or m.ndim not in (2, 3):
            raise ValueError(f"transform matrix must have shape (4, 4) or (n, 4, 4), got {m.shape}")
        object.__setattr__(self, "matrix", m)

    @classmethod
    def from_rotation(cls, rotation, translation=None, *, target: str, source: str) -> "Transform":
        """Build from a rotation (3, 3) or (n, 3, 3) and a translation (3,) or (n, 3) in m."""
        r = np.asarray(rotation, dtype=float)
        t = np.zeros(r.shape[:-1]) if translation is None else np.asarray(translation, dtype=float)
        m = np.zeros(r.shape[:-2] + (4, 4))
        m[..., :3, :3] = r
        m[..., :3, 3] = t
        m[..., 3, 3] = 1.0
        return cls(m, target=target, source=source)

    @classmethod
    def identity(cls, *, target: str, source: str) -> "Transform":
        return cls(np.eye(4), target=target, source=source)

    @property
    def name(self) -> str:
        return f"{self.target}_from_{self.source}"

    @property
    def rotation(self) -> np.ndarray:
        """Rotation part, shape (3, 3) or (n, 3, 3)."""
        return self.matrix[..., :3, :3]

    @property
    def translation(self) -> np.ndarray:
        """Translation part in m, shape (3,) or (n, 3)."""
        return self.matrix[..., :3, 3]

    def inverse(self) -> "Transform":
        r = np.swapaxes(self.rotation, -1, -2)
        t = -np.einsum("...ij,...j->...i", r, self.translation)
        return Transform.from_rotation(r, t, target=self.source, source=self.target)

    def __matmul__(self, other: "Transform") -> "Transform":
        if not isinstance(other, Transform):
            return NotImplemented
        if other.target != self.source:
            raise ValueError(f"cannot compose {self.name} with {other.name}: "
                             f"{other.target!r} is not {self.source!r}")
        return Transform(self.matrix @ other.matrix, target=self.target, source=other.source)

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Map points (..., 3) from ``source`` into ``target``.

        A constant transform applies to any shape (..., 3); a time-varying one (n, 4, 4)
        applies to points of shape (n, 3) or (n, k, 3). NaN stays NaN.
        """
        p = np.asarray(points, dtype=float)
        r, t = self.rotation, self.translation
        if r.ndim == 2:
            with np.errstate(invalid="ignore"):
                return p @ r.T + t
        if p.ndim == 2:
            return np.einsum("nij,nj->ni", r, p) + t
        return np.einsum("nij,nkj->nki", r, p) + t[:, None, :]

    def rotate(self, vectors: np.ndarray) -> np.ndarray:
        """Rotate free vectors (forces, moments) (..., 3) without translating them."""
        v = np.asarray(vectors, dtype=float)
        r = self.rotation
        if r.ndim == 2:
            with np.errstate(invalid="ignore"):
                return v @ r.T
        if v.ndim == 2:
            return np.einsum("nij,nj->ni", r, v)
        return np.einsum("nij,nkj->nki", r, v)


def axis_vector(name: str) -> np.ndarray:
    """Unit vector of a signed axis name: ``"+Z"`` → (0, 0, 1), ``"-x"`` → (-1, 0, 0)."""
    s = name.strip().lower()
    sign = -1.0 if s.startswith("-") else 1.0
    s = s.lstrip("+-")
    if s not in _AXES:
        raise ValueError(f"axis must be one of +x, -x, +y, -y, +z, -z; got {name!r}")
    v = np.zeros(3)
    v[_AXES[s]] = sign
    return v


def axis_name(vector: np.ndarray) -> str:
    """Signed name of the coordinate axis nearest to ``vector`` (``"+Z"``, ``"-X"``...)."""
    v = np.asarray(vector, dtype=float)
    i = int(np.argmax(np.abs(v)))
    return ("+" if v[i] >= 0 else "-") + "XYZ"[i]
