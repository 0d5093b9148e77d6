"""Body segment inertial parameters (de Leva 1996) and body-model definitions.

de Leva, P. (1996). Adjustments to Zatsiorsky–Seluyanov's segment inertia parameters.
J Biomech 29(9):1223–1230, Table 4: mass as % of body mass, centre of mass as % of the segment
length from its proximal end, radii of gyration as % of segment length about the sagittal,
transverse and longitudinal axes.

Segment frames (gaitlab convention: ISB axes mapped into the lab frame): x anterior, y to the
subject's left, z along the segment's long axis pointing proximally/superiorly; at upright
standing every segment frame is parallel to the lab frame. Sagittal radius → axis y (the
flexion axis), transverse → x, longitudinal → z.

Toes: de Leva has one foot segment. The 15-segment walker (the 13 segments of seed 003 plus the
two toes its chapter 3 foot model separates) gives the toes :data:`TOE_MASS_FRACTION` of the
foot's mass; this split is an assumption, stated wherever it is used.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["DE_LEVA", "SegmentParameters", "segment_parameters", "TOE_MASS_FRACTION",
           "SEGMENTS_15"]

#: (mass %, COM % from proximal, r_sagittal %, r_transverse %, r_longitudinal %) per sex.
DE_LEVA = {
    "male": {
        "head": (6.94, 50.02, 30.3, 31.5, 26.1),        # vertex → cervicale, COM from vertex
        "trunk": (43.46, 51.38, 32.8, 30.6, 16.9),      # whole trunk (UPT+MPT+LPT)
        "upper_trunk": (15.96, 50.66, 50.5, 32.0, 46.5),
        "middle_trunk": (16.33, 45.02, 48.2, 38.3, 46.8),
        "lower_trunk": (11.17, 61.15, 61.5, 55.1, 58.7),
        "upper_arm": (2.71, 57.72, 28.5, 26.9, 15.8),
        "forearm": (1.62, 45.74, 27.6, 26.5, 12.1),
        "hand": (0.61, 79.00, 62.8, 51.3, 40.1),
        "thigh": (14.16, 40.95, 32.9, 32.9, 14.9),
        "shank": (4.33, 44.59, 25.5, 24.9, 10.3),
        "foot": (1.37, 44.15, 25.7, 24.5, 12.4),
    },
    "female": {
        "head": (6.68, 58.94, 33.0, 35.9, 31.8),
        "trunk": (42.57, 49.64, 30.7, 29.2, 14.7),
        "upper_trunk": (15.45, 50.50, 46.6, 31.4, 44.9),
        "middle_trunk": (14.65, 45.12, 43.3, 35.4, 41.5),
        "lower_trunk": (12.47, 49.20, 43.3, 40.2, 44.4),
        "upper_arm": (2.55, 57.54, 27.8, 26.0, 14.8),
        "forearm": (1.38, 45.59, 26.1, 25.7, 9.4),
        "hand": (0.56, 74.74, 53.1, 45.4, 33.5),
        "thigh": (14.78, 36.12, 36.9, 36.4, 16.2),
        "shank": (4.81, 44.16, 27.1, 26.7, 9.3),
        "foot": (1.29, 40.14, 29.9, 27.9, 13.9),
    },
}

TOE_MASS_FRACTION = 0.15

#: The walker's segments: name → (de Leva row, side).
SEGMENTS_15 = {
    "pelvis": ("lower_trunk", ""), "trunk": ("upper_trunk+middle_trunk", ""), "head": ("head", ""),
    "thigh_l": ("thigh", "left"), "thigh_r": ("thigh", "right"),
    "shank_l": ("shank", "left"), "shank_r": ("shank", "right"),
    "foot_l": ("foot", "left"), "foot_r": ("foot", "right"),
    "toes_l": ("foot", "left"), "toes_r": ("foot", "right"),
    "upper_arm_l": ("upper_arm", "left"), "upper_arm_r": ("upper_arm", "right"),
    "forearm_l": ("forearm+hand", "left"), "forearm_r": ("forearm+hand", "right"),
}


@dataclass(frozen=True)
class SegmentParameters:
    """Inertial parameters of one segment.

    Attributes
    ----------
    mass : float, kg
    com : ndarray (3,), m, segment frame (from the segment origin, its proximal joint)
    inertia : ndarray (3, 3), kg·m², about the COM, segment frame
    length : float, m
    """
    mass: float
    com: np.ndarray
    inertia: np.ndarray
    length: float


def _row(sex: str, name: str) -> tuple[float, float, float, float, float]:
    t = DE_LEVA[sex]
    if "+" not in name:
        return t[name]
    parts = [t[p] for p in name.split("+")]
    # combined mass; COM and radii combined approximately by mass weighting (used for the
    # upper+middle trunk and forearm+hand of the walker; documented as an approximation)
    m = sum(p[0] for p in parts)
    return (m,) + tuple(sum(p[0] * p[k] for p in parts) / m for k in range(1, 5))


def segment_parameters(name: str, *, body_mass: float, length: float, sex: str = "female",
                       direction: int = -1) -> SegmentParameters:
    """Parameters of one walker segment from de Leva, scaled to mass and segment length.

    Parameters
    ----------
    name : str
        A key of :data:`SEGMENTS_15`.
    body_mass : float, kg
    length : float, m
        Segment length (joint centre to joint centre, or to the segment end).
    sex : {"female", "male"}
    direction : {-1, +1}
        Sign of the segment's z axis from its origin towards its COM: −1 for segments that hang
        from their proximal joint (legs, arms: the COM is below the origin), +1 for segments
        that rise from it (trunk, head), and the foot and toes use x (see the walker).
    """
    row_name, _ = SEGMENTS_15[name]
    mass_pct, com_pct, r_sag, r_tr, r_lon = _row(sex, row_name)
    mass = body_mass * mass_pct / 100.0
    if name.startswith("foot"):
        mass *= 1.0 - TOE_MASS_FRACTION
    elif name.startswith("toes"):
        mass *= TOE_MASS_FRACTION
    com = np.zeros(3)
    if name.startswith(("foot", "toes")):
        com[0] = length * com_pct / 100.0            # along the foot, from the heel / MTP
    else:
        com[2] = direction * length * com_pct / 100.0
    r = np.array([r_tr, r_sag, r_lon]) / 100.0 * length   # about x, y, z
    if name.startswith(("foot", "toes")):
        r = np.array([r_lon, r_sag, r_tr]) / 100.0 * length  # the foot's long axis is x
    return SegmentParameters(mass=mass, com=com, inertia=np.diag(mass * r ** 2), length=length)
