"""The one table of unit conversions.

Everything inside gaitlab is SI (m, s, kg, N, N·m, rad, Pa). Readers call :func:`to_si` once,
on the way in; results tables convert out with :func:`from_si`. Nowhere else does a bare 1000
appear.
"""
from __future__ import annotations

import math

# unit string (normalised: lower case, no spaces, '·' and '*' dropped) -> (quantity, factor to SI)
_TABLE: dict[str, tuple[str, float]] = {
    # length
    "m": ("length", 1.0), "cm": ("length", 1e-2), "mm": ("length", 1e-3),
    "in": ("length", 0.0254), "inch": ("length", 0.0254), "ft": ("length", 0.3048),
    # force
    "n": ("force", 1.0), "nt": ("force", 1.0), "kn": ("force", 1e3), "lbf": ("force", 4.4482216152605),
    "kgf": ("force", 9.80665),
    # moment
    "nm": ("moment", 1.0), "n.m": ("moment", 1.0), "nmm": ("moment", 1e-3), "n.mm": ("moment", 1e-3),
    "ntmm": ("moment", 1e-3), "ntm": ("moment", 1.0),
    "knm": ("moment", 1e3),
    # pressure
    "pa": ("pressure", 1.0), "kpa": ("pressure", 1e3), "mpa": ("pressure", 1e6),
    "psi": ("pressure", 6894.757293168), "n/cm2": ("pressure", 1e4), "mmhg": ("pressure", 133.322387415),
    # angle
    "rad": ("angle", 1.0), "deg": ("angle", math.pi / 180.0), "degrees": ("angle", math.pi / 180.0),
    # mass
    "kg": ("mass", 1.0), "g": ("mass", 1e-3), "lb": ("mass", 0.45359237),
    # time, frequency
    "s": ("time", 1.0), "ms": ("time", 1e-3), "hz": ("frequency", 1.0),
    # area
    "m2": ("area", 1.0), "mm2": ("area", 1e-6), "cm2": ("area", 1e-4),
    # velocity, power
    "m/s": ("velocity", 1.0), "mm/s": ("velocity", 1e-3), "w": ("power", 1.0),
    # electrical (no conversion; kept so that analog channels in volts are recognised)
    "v": ("voltage", 1.0), "mv": ("voltage", 1e-3),
}

#: The SI unit written for each quantity.
SI_UNIT = {"length": "m", "force": "N", "moment": "N·m", "pressure": "Pa", "angle": "rad",
           "mass": "kg", "time": "s", "frequency": "Hz", "area": "m²", "velocity": "m/s",
           "power": "W", "voltage": "V"}


def _norm(unit: str) -> str:
    return unit.strip().lower().replace(" ", "").replace("·", ".").replace("*", ".").replace("²", "2")


def known(unit: str) -> bool:
    """Whether ``unit`` is in the table."""
    return _norm(unit) in _TABLE


def quantity(unit: str) -> str:
    """The physical quantity of ``unit`` (``"length"``, ``"force"``, ...); KeyError if unknown."""
    try:
        return _TABLE[_norm(unit)][0]
    except KeyError:
        raise KeyError(f"unknown unit {unit!r}") from None


def factor(unit: str, expect: str | None = None) -> float:
    """Multiplier that converts a value in ``unit`` to SI.

    Parameters
    ----------
    unit : str
        Unit as written in a file (``"mm"``, ``"Nmm"``, ``"KPa"``, ...), case-insensitive.
    expect : str, optional
        The quantity the caller expects; a unit of another quantity raises ``ValueError``.
    """
    key = _norm(unit)
    if key not in _TABLE:
        raise KeyError(f"unknown unit {unit!r}")
    q, f = _TABLE[key]
    if expect is not None and q != expect:
        raise ValueError(f"unit {unit!r} is a {q}, expected a {expect}")
    return f


def to_si(value, unit: str, expect: str | None = None):
    """``value`` (scalar or array) in ``unit`` converted to SI."""
    return value * factor(unit, expect)


def from_si(value, unit: str, expect: str | None = None):
    """``value`` (scalar or array) in SI converted to ``unit`` (for results tables and reports)."""
    return value / factor(unit, expect)


def si_unit(unit: str) -> str:
    """The SI unit of the quantity of ``unit`` (``"Nmm"`` → ``"N·m"``)."""
    return SI_UNIT[quantity(unit)]
