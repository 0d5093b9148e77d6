"""Force plates: wrenches, COP and free moment from analog channels (METHODS.md §1).

Pure numpy, vectorised over samples: channel values in, wrenches out. The C3D reader supplies
the channels and the FORCE_PLATFORM parameters in SI; nothing here reads files. (Plate-to-foot
assignment joins this module with the kinetics stages.)

Conventions
-----------
Plate frame (from the four CORNERS, in the C3D order): x̂ = c1 − c2, ẑ = x̂ × (c1 − c4),
ŷ = ẑ × x̂, normalised; ẑ points into the floor. The surface centre is the mean of the corners.
ORIGIN is the vector from the transducer origin to the surface centre, in the plate frame
(z < 0: the transducer lies below the surface). The channel values of types 1–4 are the wrench acting on the body,
expressed in the plate frame.
"""
from __future__ import annotations

import numpy as np

__all__ = ["plate_axes", "channels_to_wrench", "surface_wrench", "SUPPORTED_TYPES",
           "N_CHANNELS"]

SUPPORTED_TYPES = (1, 2, 3, 4)
#: Channels each plate type reads.
N_CHANNELS = {1: 6, 2: 6, 3: 8, 4: 6}


def plate_axes(corners: np.ndarray) -> np.ndarray:
    """Rotation whose columns are the plate's x̂, ŷ, ẑ in the corners' frame.

    Parameters
    ----------
    corners : ndarray, shape (4, 3)
        Corners in the C3D order, any length unit.

    Returns
    -------
    ndarray, shape (3, 3)
        ``R`` with ``v_frame = R @ v_plate``.
    """
    c = np.asarray(corners, float)
    x = c[0] - c[1]
    x = x / np.linalg.norm(x)
    z = np.cross(x, c[0] - c[3])
    z = z / np.linalg.norm(z)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


def channels_to_wrench(plate_type: int, ch: np.ndarray, *, origin: np.ndarray,
                       cal_matrix: np.ndarray | None = None, force_factor: float = 1.0,
                       moment_factor: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Force and moment about the surface centre, in the plate frame, for types 1 to 4.

    Parameters
    ----------
    plate_type : {1, 2, 3, 4}
    ch : ndarray, shape (n, 6) or (n, 8)
        Channel values. Type 1: Fx Fy Fz (N) COPx COPy (m, plate frame, from the surface
        centre) Tz (N·m). Type 2: Fx Fy Fz (N) Mx My Mz (N·m). Type 3: fx12 fx34 fy14 fy23
        fz1 fz2 fz3 fz4 (N). Type 4: the six signals the calibration matrix takes, in the
        file's units.
    origin : ndarray, shape (3,), m
        Transducer origin → surface centre, plate frame (z < 0). Type 3: (a, b, az0).
    cal_matrix : ndarray, shape (6, 6), optional
        Type 4 only: ``[F; M] = cal_matrix @ ch``.
    force_factor, moment_factor : float
        Type 4 only: multipliers that convert the force rows of ``cal_matrix @ ch`` to N and
        its moment rows to N·m (the matrix works in the file's units).

    Returns
    -------
    force, moment : ndarray, shape (n, 3)
        N and N·m, plate frame, moment about the surface centre.
    """
    ch = np.asarray(ch, float)
    o = np.asarray(origin, float)
    if plate_type == 1:
        f = ch[:, 0:3]
        cop = np.column_stack([ch[:, 3], ch[:, 4], np.zeros(len(ch))])
        with np.errstate(invalid="ignore"):
            m_s = np.cross(cop, f)
        m_s[:, 2] += ch[:, 5]
        return f, m_s
    if plate_type == 2:
        f, m_o = ch[:, 0:3], ch[:, 3:6]
    elif plate_type == 4:
        out = ch @ np.asarray(cal_matrix, float).T
        f, m_o = out[:, 0:3] * force_factor, out[:, 3:6] * moment_factor
    elif plate_type == 3:
        fx12, fx34, fy14, fy23, fz1, fz2, fz3, fz4 = ch.T
        a, b, az0 = o
        f = np.column_stack([fx12 + fx34, fy14 + fy23, fz1 + fz2 + fz3 + fz4])
        m_o = np.column_stack([b * (fz1 + fz2 - fz3 - fz4),
                               a * (-fz1 + fz2 + fz3 - fz4),
                               b * (fx34 - fx12) + a * (fy14 - fy23)])
        o = np.array([0.0, 0.0, az0])
    else:
        raise ValueError(f"channels_to_wrench handles types 1 to 4, not {plate_type}")
    # M_s = M_o + F × ORIGIN (moment transported from the transducer to the surface centre)
    with np.errstate(invalid="ignore"):
        return f, m_o + np.cross(f, o)


def surface_wrench(force: np.ndarray, moment_centre: np.ndarray, *, threshold: float,
                   up_sign: float = -1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """COP and free moment from a wrench about the surface centre (plate frame).

    Parameters
    ----------
    force, moment_centre : ndarray, shape (n, 3)
        N and N·m, plate frame.
    threshold : float
        Vertical force (N, on the body, upward) below which the COP is undefined.
    up_sign : float
        Sign of the upward vertical along plate ẑ (−1: ẑ points into the floor).

    Returns
    -------
    cop : ndarray, shape (n, 3), m, plate frame relative to the surface centre (z = 0)
        NaN where unloaded.
    free_moment : ndarray, shape (n, 3), N·m, plate frame
        ``M_s − COP × F``; zero where unloaded.
    loaded : ndarray, shape (n,), bool
    """
    f = np.asarray(force, float)
    m = np.asarray(moment_centre, float)
    fz = f[:, 2]
    loaded = (up_sign * fz) >= threshold
    with np.errstate(divide="ignore", invalid="ignore"):
        cop = np.column_stack([-m[:, 1] / fz, m[:, 0] / fz, np.zeros_like(fz)])
    with np.errstate(invalid="ignore"):
        free = m - np.cross(cop, f)
    cop[~loaded] = np.nan
    free[~loaded] = 0.0
    return cop, free, loaded


def estimate_body_mass(plates, *, strikes=None, g: float = 9.81, min_fraction: float = 0.95) -> float | None:
    """Body mass (kg) from the mean total vertical force, where the plates carry the whole body.

    Parameters
    ----------
    plates : sequence of ForcePlate (same rate and start)
    strikes : array of foot-strike times of one side (s), optional
        With them, the mean is taken over the whole strides between the first and the last (a
        treadmill, or a walkway where every step lands on a plate); without, over the whole
        record (a static trial).
    min_fraction : float
        The estimate is refused (None) unless the summed vertical force exceeds 20 N in at least
        this fraction of the window: feet off the plates would bias it low.
    """
    if not plates:
        return None
    fz = sum(np.nan_to_num(p.force[:, 2]) for p in plates)
    t = plates[0].time
    sel = np.ones_like(fz, bool)
    if strikes is not None and len(strikes) >= 2:
        sel = (t >= strikes[0]) & (t < strikes[-1])
    if sel.sum() < 2 or (fz[sel] > 20.0).mean() < min_fraction:
        return None
    return float(fz[sel].mean() / g)
