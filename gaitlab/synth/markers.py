"""The synthetic lab's marker set: anatomical landmarks with Plug-in Gait names, plus rigid
technical clusters (at least three markers on every segment).

Every marker is fixed in one segment frame (x anterior, y left, z proximal; foot and toes: x
along the foot). Positions scale with the walker's height.
"""
from __future__ import annotations

import numpy as np

from .walker import Geometry

__all__ = ["marker_set", "CLUSTERS"]

#: technical cluster markers per segment base name (the tracking stage's defaults)
CLUSTERS = {"thigh": 4, "shank": 4, "foot": 3, "toes": 3, "upper_arm": 3, "forearm": 3}


def marker_set(geo: Geometry, height: float) -> dict[str, tuple[str, np.ndarray]]:
    """Label → (segment, position in the segment frame, m)."""
    s = height / 1.75
    L = geo.lengths
    m: dict[str, tuple[str, np.ndarray]] = {}
    a = lambda *xyz: np.array(xyz, float)  # noqa: E731
    # pelvis (origin mid-ASIS)
    m["LASI"] = ("pelvis", a(0, 0.125 * s, 0))
    m["RASI"] = ("pelvis", a(0, -0.125 * s, 0))
    m["LPSI"] = ("pelvis", a(-0.155 * s, 0.045 * s, 0.03 * s))
    m["RPSI"] = ("pelvis", a(-0.155 * s, -0.045 * s, 0.03 * s))
    m["SACR"] = ("pelvis", a(-0.165 * s, 0, 0))          # at ASIS height: pelvis frame = segment frame
    # trunk (origin L5/S1)
    t = L["trunk"]
    m["C7"] = ("trunk", a(-0.075 * s, 0, t + 0.01 * s))
    m["T10"] = ("trunk", a(-0.11 * s, 0, 0.45 * t))
    m["CLAV"] = ("trunk", a(0.10 * s, 0, t - 0.03 * s))
    # mid(C7, CLAV) straight above mid(T10, STRN): the pair of midpoints is the trunk's z axis
    m["STRN"] = ("trunk", a(0.135 * s, 0, 0.55 * t))
    m["RBAK"] = ("trunk", a(-0.10 * s, -0.08 * s, 0.70 * t))
    # acromion markers 35 mm above the shoulder centres (the body model's fallback offset)
    sh = geo.shoulder
    m["LSHO"] = ("trunk", sh["left"] + a(0, 0, 0.035 * s))
    m["RSHO"] = ("trunk", sh["right"] + a(0, 0, 0.035 * s))
    # head (origin C7/T1)
    m["LFHD"] = ("head", a(0.10 * s, 0.06 * s, 0.17 * s))
    m["RFHD"] = ("head", a(0.10 * s, -0.06 * s, 0.17 * s))
    m["LBHD"] = ("head", a(-0.07 * s, 0.06 * s, 0.16 * s))
    m["RBHD"] = ("head", a(-0.07 * s, -0.06 * s, 0.16 * s))
    for side, S, sg in (("left", "L", "_l"), ("right", "R", "_r")):
        lat = 1.0 if side == "left" else -1.0     # +y is lateral on the left, medial on the right
        L1, L2 = L["thigh"], L["shank"]
        m[f"{S}THI"] = (f"thigh{sg}", a(0.01 * s, lat * 0.075 * s, -0.62 * L1))
        m[f"{S}KNE"] = (f"thigh{sg}", a(0, lat * 0.049 * s, -L1))     # epicondyles: their midpoint
        m[f"{S}KNM"] = (f"thigh{sg}", a(0, -lat * 0.049 * s, -L1))    # is the knee centre
        for k, (dx, dz) in enumerate(((0.035, 0.04), (-0.035, 0.04), (-0.035, -0.04), (0.035, -0.04))):
            m[f"{S}TH{k + 1}"] = (f"thigh{sg}", a(dx * s, lat * 0.085 * s, -0.45 * L1 + dz * s))
        m[f"{S}TIB"] = (f"shank{sg}", a(0.01 * s, lat * 0.055 * s, -0.62 * L2))
        # malleoli on the ankle's flexion axis (real ones are offset a few mm antero-posteriorly;
        # here the midpoint is the ankle centre and the pair gives the shank's y axis exactly)
        m[f"{S}ANK"] = (f"shank{sg}", a(0.0, lat * 0.0365 * s, -L2))
        m[f"{S}ANM"] = (f"shank{sg}", a(0.0, -lat * 0.0365 * s, -L2))
        for k, (dx, dz) in enumerate(((0.03, 0.035), (-0.03, 0.035), (-0.03, -0.035), (0.03, -0.035))):
            m[f"{S}SK{k + 1}"] = (f"shank{sg}", a(0.03 * s + dx * s, lat * 0.05 * s, -0.40 * L2 + dz * s))
        h, mt = geo.heel, geo.mtp
        m[f"{S}HEE"] = ("foot" + sg, a(h[0] - 0.012 * s, 0, h[2] + 0.035 * s))
        m[f"{S}TOE"] = ("foot" + sg, a(mt[0], 0.0, h[2] + 0.035 * s))   # HEE→TOE along foot x
        # metatarsal heads symmetric about the foot's long axis: MT1→MT5 is the foot's y axis
        m[f"{S}MT1"] = ("foot" + sg, a(mt[0] - 0.02 * s, -lat * 0.037 * s, mt[2] + 0.016 * s))
        m[f"{S}MT5"] = ("foot" + sg, a(mt[0] - 0.02 * s, lat * 0.037 * s, mt[2] + 0.016 * s))
        m[f"{S}FT1"] = ("foot" + sg, a(0.05 * s, 0.0, 0.015 * s))
        m[f"{S}FT2"] = ("foot" + sg, a(0.09 * s, lat * 0.025 * s, -0.005 * s))
        m[f"{S}FT3"] = ("foot" + sg, a(0.09 * s, -lat * 0.02 * s, 0.0))
        tt = geo.toe_tip
        m[f"{S}HLX"] = ("toes" + sg, a(tt[0] + 0.005 * s, -lat * 0.022 * s, 0.012 * s))
        m[f"{S}TO2"] = ("toes" + sg, a(0.6 * tt[0], 0.002 * lat * s, 0.016 * s))
        m[f"{S}TO3"] = ("toes" + sg, a(0.5 * tt[0], lat * 0.02 * s, 0.012 * s))
        ua, fa = L["upper_arm"], L["forearm"]
        m[f"{S}ELB"] = ("upper_arm" + sg, a(0.0, lat * 0.0325 * s, -ua))   # epicondyles: their
        m[f"{S}ELM"] = ("upper_arm" + sg, a(0.0, -lat * 0.0325 * s, -ua))  # midpoint is the elbow
        for k, (dx, dz) in enumerate(((0.0, 0.03), (0.025, -0.02), (-0.025, -0.02))):
            m[f"{S}UA{k + 1}"] = ("upper_arm" + sg, a(dx * s, lat * 0.05 * s, -0.5 * ua + dz * s))
        wrist = 0.146 * height
        m[f"{S}WRA"] = ("forearm" + sg, a(0.0, lat * 0.0265 * s, -wrist))   # styloids: the wrist
        m[f"{S}WRB"] = ("forearm" + sg, a(0.0, -lat * 0.0265 * s, -wrist))  # axis and centre
        m[f"{S}FIN"] = ("forearm" + sg, a(0.02 * s, lat * 0.005 * s, -fa + 0.02 * s))
        for k, (dx, dz) in enumerate(((0.0, 0.03), (0.02, -0.02), (-0.02, -0.02))):
            m[f"{S}FA{k + 1}"] = ("forearm" + sg, a(dx * s, lat * 0.035 * s, -0.45 * wrist + dz * s))
    return m
