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

from dataclasses import dataclass, field

import numpy as np

__all__ = ["DE_LEVA", "SegmentParameters", "segment_parameters", "TOE_MASS_FRACTION", "inertial_model",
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


# ------------------------------------------------------------------ body models

@dataclass(frozen=True)
class ModelPoses:
    """Anatomical segment frames and joint centres computed by a body model.

    Attributes
    ----------
    rotation : dict segment → ndarray (n, 3, 3), lab_from_segment (columns: x anterior, y left,
        z proximal; foot: x along the foot)
    origin : dict segment → ndarray (n, 3), m, lab frame
    joint_centres : dict joint → ndarray (n, 3), m, lab frame
    methods : dict joint → str (which method produced each centre)
    """
    rotation: dict
    origin: dict
    joint_centres: dict
    methods: dict


#: Plug-in Gait lower-body marker set (Davis et al. 1991)
PIG_LOWER = ("LASI", "RASI", "LTHI", "RTHI", "LKNE", "RKNE", "LTIB", "RTIB", "LANK", "RANK",
             "LHEE", "RHEE", "LTOE", "RTOE")


def pig_lower_body(markers, *, leg_length: dict | float | None = None, knee_width: float = 0.105,
                   ankle_width: float = 0.075, marker_radius: float = 0.007) -> ModelPoses:
    """The Plug-in Gait lower-body model: pelvis, thighs, shanks, feet from markers, per frame.

    Hip centres by the Davis regression (:func:`gaitlab.joints.davis_hjc`), knee and ankle
    centres by the chord function with half the knee/ankle width plus the marker radius. Frames:
    thigh z from the knee to the hip centre, y from the knee centre towards the left (the KNE
    marker laterally on the left leg, medially on the right), x = y × z; shank likewise with the
    ankle centre and ANK; foot x from the ankle centre to TOE, y as the shank's, orthogonalised.

    Widths and leg length are subject measurements; without them defaults are used (knee
    105 mm, ankle 75 mm; leg length estimated as the 95th percentile of the ASIS–ANK distance
    plus 40 mm to the floor), which shifts angle offsets, not their shapes.

    Parameters
    ----------
    markers : Markers (lab frame, m); needs :data:`PIG_LOWER` and SACR or LPSI/RPSI.
    """
    from .joints import _unit, chord, davis_hjc, pelvis_frame

    def m(name):
        return markers[name]

    if "SACR" in markers:
        sacr = m("SACR")
    elif "LPSI" in markers and "RPSI" in markers:
        sacr = 0.5 * (m("LPSI") + m("RPSI"))
    else:
        raise KeyError("the Plug-in Gait pelvis needs SACR or LPSI and RPSI")
    missing = [x for x in PIG_LOWER if x not in markers]
    if missing:
        raise KeyError(f"the Plug-in Gait lower body needs markers {missing}")
    lasi, rasi = m("LASI"), m("RASI")
    if leg_length is None:
        with np.errstate(invalid="ignore"):
            est = {s: float(np.nanpercentile(np.linalg.norm(m(f"{S}ASI") - m(f"{S}ANK"), axis=1), 95)) + 0.04
                   for s, S in (("left", "L"), ("right", "R"))}
        leg_length = est
    if not isinstance(leg_length, dict):
        leg_length = {"left": float(leg_length), "right": float(leg_length)}
    hjc = {s: davis_hjc(lasi, rasi, sacr, leg_length=leg_length[s], marker_radius=marker_radius)[s]
           for s in ("left", "right")}
    o_p, R_p = pelvis_frame(lasi, rasi, sacr)
    rot, org = {"pelvis": R_p}, {"pelvis": o_p}
    jc = {}
    methods = {}
    for side, S, sg in (("left", "L", "_l"), ("right", "R", "_r")):
        lat = 1.0 if side == "left" else -1.0
        kjc = chord(hjc[side], m(f"{S}THI"), m(f"{S}KNE"), knee_width / 2 + marker_radius)
        ajc = chord(kjc, m(f"{S}TIB"), m(f"{S}ANK"), ankle_width / 2 + marker_radius)
        jc[f"hip{sg}"], jc[f"knee{sg}"], jc[f"ankle{sg}"] = hjc[side], kjc, ajc
        methods.update({f"hip{sg}": "davis_regression", f"knee{sg}": "chord", f"ankle{sg}": "chord"})
        for seg, prox, dist, lateral in (("thigh", hjc[side], kjc, m(f"{S}KNE")),
                                         ("shank", kjc, ajc, m(f"{S}ANK"))):
            rot[seg + sg], org[seg + sg] = _frame(prox, dist, lat * (lateral - dist)), prox
        x = _unit(m(f"{S}TOE") - ajc)
        y0 = rot["shank" + sg][:, :, 1]
        y = _unit(y0 - np.einsum("ni,ni->n", y0, x)[:, None] * x)
        z = np.cross(x, y)
        rot["foot" + sg], org["foot" + sg] = np.stack([x, y, z], axis=2), ajc
    return ModelPoses(rot, org, jc, methods)


def _centre(poses, prox: str, dist: str, joint: str, calibration, fallback, methods, residual,
            fallback_method: str, max_offset: float | None = None):
    """A joint centre's trajectory (n, 3): the session's functional centre (fixed in the distal
    cluster frame of the static), else SCoRE over this trial when well conditioned and, if
    ``max_offset`` (m) is given, no farther than that from ``fallback()`` (median over the
    frames), else ``fallback()``; records the method and the SCoRE residual."""
    from .joints import score
    a, b = poses.segments.index(prox), poses.segments.index(dist)
    fun = calibration.centres.get(joint) if calibration is not None else None
    if fun is not None and calibration.references is not None:
        methods[joint], residual[joint] = "score_functional", calibration.residual[joint]
        return np.einsum("nij,j->ni", poses.rotation[:, b], fun[1]) + poses.origin[:, b]
    c = score(poses.rotation[:, a], poses.origin[:, a], poses.rotation[:, b], poses.origin[:, b])
    if c.conditioning < SCORE_MIN_CONDITIONING:
        methods[joint] = fallback_method
        return fallback()
    if max_offset is None:
        methods[joint], residual[joint] = "score", c.residual
        return c.trajectory
    reg = fallback()
    off = float(np.nanmedian(np.linalg.norm(c.trajectory - reg, axis=1)))
    if off > max_offset:
        methods[joint] = f"{fallback_method} (SCoRE {off * 1e3:.0f} mm off)"   # read back by score_rejected
        return reg
    methods[joint], residual[joint] = "score", c.residual
    return c.trajectory


def score_rejected(method: str) -> tuple[str, int] | None:
    """For a centre's method string as :func:`_centre` records a rejected SCoRE (``"harrington
    (SCoRE 56 mm off)"``): the method used and how far (mm) SCoRE was from it; else None."""
    import re
    m = re.fullmatch(r"(\w+) \(SCoRE (\d+) mm off\)", method)
    return (m.group(1), int(m.group(2))) if m else None


def _frame(proximal: np.ndarray, distal: np.ndarray, y_direction: np.ndarray) -> np.ndarray:
    """Segment rotation (n, 3, 3): z from the distal to the proximal centre, y along
    ``y_direction`` made orthogonal to z, x = y × z."""
    from .joints import _unit
    z = _unit(proximal - distal)
    y = _unit(y_direction - np.einsum("ni,ni->n", y_direction, z)[:, None] * z)
    return np.stack([np.cross(y, z), y, z], axis=2)


#: the markers by which a trial is read with the cluster model (``cluster13``)
CLUSTER13_SIGNATURE = ("LTH1", "LTH2", "LTH3", "LSK1", "LSK2", "LSK3", "LKNM", "LANM")
#: segments of the synthetic lab's cluster model that the lower-body stages use
CLUSTER_LOWER = {
    "pelvis": ("LASI", "RASI", "LPSI", "RPSI", "SACR"),
    "thigh_l": ("LTH1", "LTH2", "LTH3", "LTH4", "LTHI", "LKNE", "LKNM"),
    "thigh_r": ("RTH1", "RTH2", "RTH3", "RTH4", "RTHI", "RKNE", "RKNM"),
    "shank_l": ("LSK1", "LSK2", "LSK3", "LSK4", "LTIB", "LANK", "LANM"),
    "shank_r": ("RSK1", "RSK2", "RSK3", "RSK4", "RTIB", "RANK", "RANM"),
    "foot_l": ("LHEE", "LTOE", "LMT1", "LMT5", "LFT1", "LFT2", "LFT3"),
    "foot_r": ("RHEE", "RTOE", "RMT1", "RMT5", "RFT1", "RFT2", "RFT3"),
    "trunk": ("C7", "T10", "CLAV", "STRN", "RBAK", "LSHO", "RSHO"),
    "upper_arm_l": ("LUA1", "LUA2", "LUA3", "LELB", "LELM"),
    "upper_arm_r": ("RUA1", "RUA2", "RUA3", "RELB", "RELM"),
    "forearm_l": ("LFA1", "LFA2", "LFA3", "LWRA", "LWRB", "LFIN"),
    "forearm_r": ("RFA1", "RFA2", "RFA3", "RWRA", "RWRB", "RFIN"),
    "head": ("LFHD", "RFHD", "LBHD", "RBHD"),
}
#: The IOR full-body marker set (ISB landmark names, as Qualisys' gait models label them:
#: L_IAS, CV7, L_FLE, ...), read as the cluster model's landmarks: cluster13 name → IOR
#: marker, or the two IOR markers whose midpoint stands in for it ({S} = L or R). The PSIS
#: midpoint is the sacrum; the first and fifth metatarsal heads' midpoint the toe marker
#: (Plug-in Gait's TOE lies between them, on the second); the second and fifth metacarpal
#: heads' midpoint the hand's end.
IOR_LANDMARKS = {
    "LASI": "L_IAS", "RASI": "R_IAS", "LPSI": "L_IPS", "RPSI": "R_IPS", "SACR": ("L_IPS", "R_IPS"),
    "C7": "CV7", "T10": "TV8", "CLAV": "SNJ", "STRN": "SXS",
    "{S}KNE": "{S}_FLE", "{S}KNM": "{S}_FME", "{S}ANK": "{S}_FAL", "{S}ANM": "{S}_TAM",
    "{S}HEE": "{S}_FCC", "{S}MT1": "{S}_FM1", "{S}MT5": "{S}_FM5", "{S}TOE": ("{S}_FM1", "{S}_FM5"),
    "{S}SHO": "{S}_SAJ", "{S}ELB": "{S}_HLE", "{S}ELM": "{S}_HME", "{S}WRA": "{S}_RSP", "{S}WRB": "{S}_UHE",
    "{S}FIN": ("{S}_HM2", "{S}_HM5"), "{S}FHD": "{S}_HDF", "{S}BHD": "{S}_HDB",
}
#: the IOR set's technical clusters (rigid within 1–5 mm over the Qualisys walk): the
#: landmarks under their cluster13 names plus the wands and bony points that only track
IOR_CLUSTERS = {
    "pelvis": ("LASI", "RASI", "LPSI", "RPSI"),
    "thigh_l": ("L_FTC", "L_WAND1", "LKNE", "LKNM"), "thigh_r": ("R_FTC", "R_WAND1", "RKNE", "RKNM"),
    "shank_l": ("L_FAX", "L_TTC", "L_WAND2", "LANK", "LANM"), "shank_r": ("R_FAX", "R_TTC", "R_WAND2", "RANK", "RANM"),
    "foot_l": ("LHEE", "LMT1", "LMT5", "LTOE"), "foot_r": ("RHEE", "RMT1", "RMT5", "RTOE"),
    "trunk": ("C7", "T10", "CLAV", "STRN", "R_SCAP"),
    "upper_arm_l": ("L_WAND3", "LELB", "LELM"), "upper_arm_r": ("R_WAND3", "RELB", "RELM"),
    "forearm_l": ("L_WAND4", "LWRA", "LWRB"), "forearm_r": ("R_WAND4", "RWRA", "RWRB"),
    "head": ("LFHD", "RFHD", "LBHD", "RBHD"),
}


def _ior_sources() -> dict:
    out = {}
    for name, src in IOR_LANDMARKS.items():
        for S in (("L", "R") if "{S}" in name else ("",)):
            key = name.replace("{S}", S)
            out[key] = tuple(x.replace("{S}", S) for x in src) if isinstance(src, tuple) else src.replace("{S}", S)
    return out


#: IOR_LANDMARKS with the sides filled in: cluster13 name → IOR marker or pair
_IOR_SOURCES = _ior_sources()
#: every IOR marker the model needs: the landmarks' sources and the clusters' own markers
#: (the IOR names; cluster13 names have no underscore)
_IOR_NEEDED = frozenset(m for src in _IOR_SOURCES.values() for m in (src if isinstance(src, tuple) else (src,))) \
    | frozenset(m for labels in IOR_CLUSTERS.values() for m in labels if "_" in m)


def is_ior(markers) -> bool:
    """Whether ``markers`` carry the whole IOR full-body set (every marker of
    :data:`IOR_LANDMARKS` and :data:`IOR_CLUSTERS`)."""
    return all(m in markers for m in _IOR_NEEDED)


def rigid_clusters(markers) -> dict:
    """The rigid marker clusters (segment → labels of ``markers``) of the body model these
    markers carry: the cluster model's (:data:`CLUSTER_LOWER`) for the synthetic lab's set, the
    IOR set's own (:data:`IOR_CLUSTERS`, landmarks under their IOR names; a landmark built as a
    midpoint is left out), none for other sets (Plug-in Gait's markers are not rigid clusters)."""
    if all(m in markers for m in CLUSTER13_SIGNATURE):
        return {s: labels for s, labels in CLUSTER_LOWER.items() if all(m in markers for m in labels)}
    if is_ior(markers):
        out = {}
        for s, labels in IOR_CLUSTERS.items():
            raw = [m if "_" in m else _IOR_SOURCES.get(m) for m in labels]
            out[s] = tuple(m for m in raw if isinstance(m, str) and m in markers)
        return out
    return {}


def ior_landmarks(markers):
    """``markers`` with the cluster model's landmark names added for an IOR full-body set
    (:data:`IOR_LANDMARKS`; the IOR markers themselves are kept), so that the cluster model
    (:func:`cluster_lower_body`, :func:`inertial_model`) runs on it. A new Markers; the input
    unchanged. Markers without the IOR set, or that already have the names, come back as they are."""
    from .trial import Markers
    if not is_ior(markers):
        return markers
    add = {k: v for k, v in _IOR_SOURCES.items() if k not in markers}
    if not add:
        return markers
    cols = [0.5 * (markers[v[0]] + markers[v[1]]) if isinstance(v, tuple) else markers[v] for v in add.values()]
    pos = np.concatenate([markers.positions, np.stack(cols, axis=1)], axis=1)
    return Markers(markers.labels + tuple(add), pos, markers.rate, markers.first_frame)


#: shoulder centre below the acromion marker when SCoRE is ill-conditioned (m, along the
#: trunk's z axis; Plug-in Gait uses the marker radius plus an offset of this order)
SHOULDER_BELOW_ACROMION = 0.035


#: SCoRE is used where the smallest/largest singular value ratio of its system reaches this
#: (walking ≈ 0.03, a functional hip trial ≈ 0.07, standing still ≈ 1e-16)
SCORE_MIN_CONDITIONING = 0.005
#: a hip centre by SCoRE over the trial itself (no functional calibration) farther than this (m,
#: median over the frames) from the Harrington et al. (2007) regression is not used; the
#: regression is. Walking moves the hip mostly in flexion, which leaves the centre poorly fixed
#: along the flexion axis, and there soft-tissue artefact moves it: on c3d.org's Qualisys walk
#: SCoRE (conditioning 0.046, residual 5 mm) put the hip centres 56–59 mm from the regression's,
#: 45–48 mm of it lateral: ±0.132–0.135 m from the pelvis's midline, outside its ASIS markers
#: (±0.120 m). The regression's own errors are 1–2 cm (Harrington et al. 2007; Davis-type
#: regressions up to ~3 cm), so a SCoRE centre 3 cm from it is a failed functional fit. The
#: synthetic walker's (no soft tissue; walk01–03 of the seed-1 session, 0.5 mm marker noise) are
#: 4.5–5.1 mm from it and keep SCoRE
HJC_SCORE_MAX_OFFSET = 0.03


def cluster_shape(markers, labels) -> np.ndarray:
    """Rigid cluster geometry (k, 3) m from a moving trial: the first frame that sees every
    marker, refined once as the median of all frames mapped back through their fitted poses
    (a median, so that a marker that jumps or swaps in a few frames does not bend the shape)."""
    from .tracking import fit_poses
    pos = markers.select(labels).positions
    full = np.flatnonzero(~np.isnan(pos).any(axis=(1, 2)))
    if not full.size:
        raise ValueError(f"no frame sees all of {list(labels)}")
    ref = pos[full[0]] - pos[full[0]].mean(axis=0)
    fit = fit_poses(pos, ref)
    back = np.einsum("nji,nkj->nki", fit.rotation, pos - fit.translation[:, None, :])
    ref = np.nanmedian(back, axis=0)
    return ref - ref.mean(axis=0)


def cluster_lower_body(markers, poses=None, calibration: "SessionCalibration | None" = None) -> tuple[ModelPoses, dict]:
    """The synthetic lab's lower body: hip centres by SCoRE between the tracked pelvis and
    thigh clusters over the trial, knee and ankle centres at the epicondyle and malleolus
    midpoints, anatomical frames from those centres and landmarks (as :func:`pig_lower_body`).
    Landmarks are taken from the rigid-body fit of their segment, so gaps are bridged. The foot
    frame: x from HEE to TOE, y along MT1→MT5 (the Plug-in Gait foot, by contrast, borrows the
    shank's y axis and so cannot show ankle inversion).

    Returns
    -------
    ModelPoses, and the SCoRE residual (m) of each hip.
    """
    from .joints import _unit, harrington_hjc, pelvis_frame
    from .tracking import track
    if poses is None:
        refs = {s: dict(zip(labels, cluster_shape(markers, labels)))
                for s, labels in CLUSTER_LOWER.items() if all(m in markers for m in labels)}
        poses = track(markers, refs)
    mk = poses.filled
    o_p, R_p = pelvis_frame(mk["LASI"], mk["RASI"], mk["SACR"])
    R_p, o_p = cluster_carried(poses, "pelvis", R_p, o_p, landmarks=("LASI", "RASI", "SACR"))
    rot, org, jc, methods, residual = {"pelvis": R_p}, {"pelvis": o_p}, {}, {}, {}
    for side, S, sg in (("left", "L", "_l"), ("right", "R", "_r")):
        lat = 1.0 if side == "left" else -1.0
        it = poses.segments.index("thigh" + sg)

        def regression(side=side, S=S):   # too little hip motion (a static trial)
            with np.errstate(invalid="ignore"):
                ll = float(np.nanpercentile(np.linalg.norm(mk[f"{S}ASI"] - mk[f"{S}ANK"], axis=1), 95)) + 0.04
            return harrington_hjc(mk["LASI"], mk["RASI"], mk["LPSI"], mk["RPSI"], leg_length=ll)[side]

        hjc = _centre(poses, "pelvis", "thigh" + sg, "hip" + sg, calibration, regression, methods,
                      residual, "harrington", max_offset=HJC_SCORE_MAX_OFFSET)
        kjc = 0.5 * (mk[f"{S}KNE"] + mk[f"{S}KNM"])
        ajc = 0.5 * (mk[f"{S}ANK"] + mk[f"{S}ANM"])
        jc.update({"hip" + sg: hjc, "knee" + sg: kjc, "ankle" + sg: ajc})
        methods.update({"knee" + sg: "epicondyle_midpoint", "ankle" + sg: "malleolus_midpoint"})
        knee_axis = calibration.axes.get("knee" + sg) if calibration is not None else None
        for seg, prox, dist, latm, medm in (("thigh", hjc, kjc, f"{S}KNE", f"{S}KNM"),
                                           ("shank", kjc, ajc, f"{S}ANK", f"{S}ANM")):
            y = lat * (mk[latm] - mk[medm])
            if seg == "thigh" and knee_axis is not None and calibration.references is not None:
                # the session's functional (SARA) knee axis, in the thigh cluster frame, with
                # the sense of the epicondyle axis
                a_lab = np.einsum("nij,j->ni", poses.rotation[:, it], knee_axis[1])
                y = a_lab * np.sign(np.nanmean(np.einsum("ni,ni->n", a_lab, y)))
                methods["knee_axis" + sg] = "sara_functional"
            else:
                y = cluster_direction(poses, seg + sg, y, landmarks=(latm, medm))
            rot[seg + sg], org[seg + sg] = _frame(prox, dist, y), prox
        # foot: x from the heel to the toe marker, y along the metatarsal heads (MT1→MT5
        # laterally on the left), so ankle inversion is measured, not assumed zero
        x = _unit(mk[f"{S}TOE"] - mk[f"{S}HEE"])
        y0 = lat * (mk[f"{S}MT5"] - mk[f"{S}MT1"])
        y = _unit(y0 - np.einsum("ni,ni->n", y0, x)[:, None] * x)
        R_f, _ = cluster_carried(poses, "foot" + sg, np.stack([x, y, np.cross(x, y)], axis=2), None,
                                 landmarks=(f"{S}HEE", f"{S}TOE", f"{S}MT1", f"{S}MT5"))
        rot["foot" + sg], org["foot" + sg] = R_f, ajc
    if "trunk" in poses.segments:
        _cluster_upper_body(mk, poses, rot, org, jc, methods, residual, calibration)
    return ModelPoses(rot, org, jc, methods), residual


def _carrying_cluster(poses, segment: str, landmarks) -> tuple[int, np.ndarray] | None:
    """Index of ``segment`` in tracked ``poses`` if its cluster holds every one of ``landmarks``,
    and the frames (n,) bool in which the tracking dropped none of them as an outlier (only
    those frames say where the landmarks sit in the cluster)."""
    refs = getattr(poses, "references", {}).get(segment, {})
    if segment not in getattr(poses, "segments", ()) or not set(landmarks) <= set(refs):
        return None
    i = poses.segments.index(segment)
    dropped = getattr(poses, "dropped", {}).get(segment)
    if dropped is None or not dropped.size:
        return i, np.ones(poses.rotation.shape[0], bool)
    order = list(refs)
    return i, ~dropped[:, [order.index(m) for m in landmarks]].any(axis=1)


def cluster_carried(poses, segment: str, rotation: np.ndarray, origin: np.ndarray | None, *,
                    landmarks) -> tuple[np.ndarray, np.ndarray | None]:
    """An anatomical frame carried by its segment's tracked cluster (the calibrated anatomical
    system of Cappozzo et al. 1995, Clin Biomech 10:171), where every landmark that builds the
    frame belongs to that cluster.

    The frame's pose in the cluster's frame is averaged (the mean rotation projected back onto
    SO(3); the mean origin) and then composed with the cluster's pose in every frame. The
    average is over the frames where both are seen and the tracking kept all the frame's
    landmarks: a marker it dropped as an outlier, a swap or a jump, says nothing of where the
    landmark sits (measured: a 30 mm jump of CLAV for 0.2 s leaves the carried trunk frame
    exact, noise-free; averaged in, it would have tilted it by 3.3 mrad everywhere). For a rigid cluster this is the frame the landmarks give, with
    the noise of a least-squares fit to all the cluster's markers instead of that of the few
    landmarks that span each axis. A frame built from markers outside the cluster (the IOR
    trunk's acromions, which move with the shoulder girdle) is another definition, not a less
    noisy one: it is returned as given.

    Parameters
    ----------
    poses : SegmentPoses (:func:`gaitlab.tracking.track`)
    segment : str
    rotation : ndarray (n, 3, 3), lab_from_anatomical, from the landmarks in each frame
    origin : ndarray (n, 3), m, lab frame, or None (the rotation alone: an origin from another
        segment's markers, such as the foot's ankle centre, is left to the caller)
    landmarks : the labels of the markers that build ``rotation`` and ``origin``

    Returns
    -------
    rotation (n, 3, 3), origin (n, 3): new arrays (NaN where the cluster is not tracked), or the
    inputs where the frame is not carried.
    """
    found = _carrying_cluster(poses, segment, landmarks)
    if found is None:
        return rotation, origin
    i, ok = found
    Rc, Oc = poses.rotation[:, i], poses.origin[:, i]
    ok = ok & np.isfinite(Rc).all(axis=(1, 2)) & np.isfinite(rotation).all(axis=(1, 2)) & np.isfinite(Oc).all(axis=1)
    if origin is not None:
        ok &= np.isfinite(origin).all(axis=1)
    if not ok.any():
        return rotation, origin
    U, _, Vt = np.linalg.svd(np.einsum("nji,njk->ik", Rc[ok], rotation[ok]))
    C = U @ np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))]) @ Vt   # cluster_from_anatomical
    return Rc @ C, (None if origin is None else carried_point(Rc, Oc, origin, frames=ok))


def cluster_direction(poses, segment: str, vector: np.ndarray, *, landmarks) -> np.ndarray:
    """A direction between landmarks (n, 3), carried by their segment's tracked cluster where
    both are in it (as :func:`cluster_carried`, for one axis): its mean in the cluster's frame,
    carried back to the lab in every frame; otherwise ``vector`` as given. For a segment frame
    whose long axis runs from joint centre to joint centre (thigh, shank, arms): that axis keeps
    its landmarks' precision and the rotation about it gets the cluster's."""
    found = _carrying_cluster(poses, segment, landmarks)
    if found is None:
        return vector
    i, ok = found
    Rc = poses.rotation[:, i]
    ok = ok & np.isfinite(Rc).all(axis=(1, 2)) & np.isfinite(vector).all(axis=1)
    # a direction is a point of the frame seen from its origin
    return carried_point(Rc, np.zeros_like(vector), vector, frames=ok) if ok.any() else vector


def carried_point(rotation: np.ndarray, base: np.ndarray, point: np.ndarray, *, frames=None) -> np.ndarray:
    """A point (n, 3) fixed in a frame: the mean over ``frames`` (default: all where both are
    finite) of ``point``'s place in the frame (``rotation`` (n, 3, 3) lab_from_frame, ``base``
    (n, 3) its origin), carried back to the lab in every frame. m, lab frame; a new array."""
    local = np.einsum("nji,nj->ni", rotation, point - base)
    ok = np.isfinite(local).all(axis=1) if frames is None else frames
    if not ok.any():
        return np.full_like(base, np.nan)
    return base + rotation @ local[ok].mean(axis=0)


def _cluster_upper_body(mk, poses, rot, org, jc, methods, residual, calibration=None) -> None:
    """Trunk (z from mid(T10, STRN) to mid(C7, CLAV), y along RSHO→LSHO; carried by the trunk
    cluster where those markers are all in it, :func:`cluster_carried`), head (x from the back
    to the front head markers, y to the left; origin the neck point mid(C7, CLAV) as the head
    carries it, :func:`carried_point`), shoulders by SCoRE (or below the acromion marker), elbows
    and wrists at the epicondyle and styloid midpoints."""
    from .joints import _unit
    top, bottom = 0.5 * (mk["C7"] + mk["CLAV"]), 0.5 * (mk["T10"] + mk["STRN"])
    z = _unit(top - bottom)
    y = mk["LSHO"] - mk["RSHO"]
    y = _unit(y - np.einsum("ni,ni->n", y, z)[:, None] * z)
    R_t, O_t = cluster_carried(poses, "trunk", np.stack([np.cross(y, z), y, z], axis=2), bottom,
                               landmarks=("C7", "CLAV", "T10", "STRN", "LSHO", "RSHO"))
    rot["trunk"], org["trunk"] = R_t, O_t
    if "head" in poses.segments:       # x from the back to the front head markers, y to the left
        x = 0.5 * (mk["LFHD"] + mk["RFHD"] - mk["LBHD"] - mk["RBHD"])
        yh = 0.5 * (mk["LFHD"] + mk["LBHD"] - mk["RFHD"] - mk["RBHD"])
        x = _unit(x)
        yh = _unit(yh - np.einsum("ni,ni->n", yh, x)[:, None] * x)
        R_h = np.stack([x, yh, np.cross(x, yh)], axis=2)
        # origin: the neck point mid(C7, CLAV) as the head carries it (its mean place in the head
        # frame about the head markers' centroid), so that the head's COM, that centroid, has the
        # centroid's noise and not the neck point's plus the frame's times their 0.1–0.2 m
        centroid = 0.25 * (mk["LFHD"] + mk["RFHD"] + mk["LBHD"] + mk["RBHD"])
        rot["head"], org["head"] = R_h, carried_point(R_h, centroid, top)
    for side, S, sg in (("left", "L", "_l"), ("right", "R", "_r")):
        if "upper_arm" + sg not in poses.segments or "forearm" + sg not in poses.segments:
            continue
        lat = 1.0 if side == "left" else -1.0
        sjc = _centre(poses, "trunk", "upper_arm" + sg, "shoulder" + sg, calibration,
                      lambda S=S: mk[f"{S}SHO"] - SHOULDER_BELOW_ACROMION * R_t[:, :, 2],
                      methods, residual, "acromion_offset")
        ejc = 0.5 * (mk[f"{S}ELB"] + mk[f"{S}ELM"])
        wjc = 0.5 * (mk[f"{S}WRA"] + mk[f"{S}WRB"])
        jc.update({"shoulder" + sg: sjc, "elbow" + sg: ejc, "wrist" + sg: wjc})
        methods.update({"elbow" + sg: "epicondyle_midpoint", "wrist" + sg: "styloid_midpoint"})
        for seg, prox, dist, latm, medm in (("upper_arm", sjc, ejc, f"{S}ELB", f"{S}ELM"),
                                           ("forearm", ejc, wjc, f"{S}WRA", f"{S}WRB")):
            y = cluster_direction(poses, seg + sg, lat * (mk[latm] - mk[medm]), landmarks=(latm, medm))
            rot[seg + sg], org[seg + sg] = _frame(prox, dist, y), prox


# ------------------------------------------------------------------ session calibration

@dataclass(frozen=True)
class SessionCalibration:
    """What a session's static and functional trials tell every other trial.

    Attributes
    ----------
    references : dict segment → {marker: (3,) m}
        Cluster geometry from the static trial (None when the session has none).
    centres : dict joint → (segment, (3,) m)
        Functional joint centres, fixed in the distal segment's cluster frame.
    residual : dict joint → m (SCoRE residual in the trial it came from)
    source : dict joint → trial name
    notes : tuple of str
    """
    references: dict | None = None
    centres: dict = field(default_factory=dict)
    residual: dict = field(default_factory=dict)
    source: dict = field(default_factory=dict)
    notes: tuple = ()
    axes: dict = field(default_factory=dict)     # joint → (proximal segment, unit axis (3,))
    film_to_foot: dict = field(default_factory=dict)  # side → gaitlab.pressure.FilmToFoot

    def info(self) -> dict:
        return {"references_from_static": self.references is not None,
                "centres": {j: {"segment": s, "local_m": [round(float(v), 6) for v in c],
                                "residual_m": self.residual.get(j), "trial": self.source.get(j)}
                            for j, (s, c) in self.centres.items()},
                "axes": {j: {"segment": s, "axis": [round(float(v), 6) for v in a], "trial": self.source.get(j)}
                         for j, (s, a) in self.axes.items()},
                "film_to_foot": {side: {"transform": np.round(f.transform, 6).tolist(), "residual_m": f.residual,
                                        "angle_deg": f.angle_deg} for side, f in self.film_to_foot.items()},
                "notes": list(self.notes)}


_FUNCTIONAL_PAIRS = {"hip_l": ("pelvis", "thigh_l"), "hip_r": ("pelvis", "thigh_r"),
                     "shoulder_l": ("trunk", "upper_arm_l"), "shoulder_r": ("trunk", "upper_arm_r")}
_HINGE_PAIRS = {"knee_l": ("thigh_l", "shank_l"), "knee_r": ("thigh_r", "shank_r"),
                "elbow_l": ("upper_arm_l", "forearm_l"), "elbow_r": ("upper_arm_r", "forearm_r")}
#: SARA is used where the ratio of the two smallest singular values is below this (a clean hinge:
#: the axis direction is well defined; ~1 means no dominant axis)
SARA_MAX_CONDITIONING = 0.2


def calibrate(static=None, functional: dict | None = None) -> SessionCalibration:
    """Session calibration for the cluster model.

    Parameters
    ----------
    static : Markers, optional
        The static trial: its mean marker positions give each cluster's geometry.
    functional : dict trial name → Markers, optional
        Functional trials: hip and shoulder centres by SCoRE, from the trial where each is best
        conditioned, kept in the distal segment's cluster frame.
    """
    from .joints import sara, score
    from .tracking import reference_from_static, track
    notes = []
    axes: dict = {}
    refs = None
    if static is not None:
        refs = {}
        for s, labels in CLUSTER_LOWER.items():
            if all(m in static for m in labels):
                try:
                    refs[s] = dict(zip(labels, reference_from_static(static, list(labels))))
                except ValueError as exc:
                    notes.append(f"static: {exc}")
    centres, residual, source, best = {}, {}, {}, {}
    for name, mk in (functional or {}).items():
        use = refs or {s: dict(zip(labels, cluster_shape(mk, labels)))
                       for s, labels in CLUSTER_LOWER.items() if all(m in mk for m in labels)}
        poses = track(mk, {s: r for s, r in use.items() if all(m in mk for m in r)})
        for joint, (prox, dist) in _FUNCTIONAL_PAIRS.items():
            if prox not in poses.segments or dist not in poses.segments:
                continue
            a, b = poses.segments.index(prox), poses.segments.index(dist)
            try:
                c = score(poses.rotation[:, a], poses.origin[:, a], poses.rotation[:, b], poses.origin[:, b])
            except ValueError:
                continue
            if c.conditioning >= SCORE_MIN_CONDITIONING and c.conditioning > best.get(joint, 0.0):
                best[joint] = c.conditioning
                centres[joint] = (dist, c.in_distal)
                residual[joint], source[joint] = c.residual, name
        for joint, (prox, dist) in _HINGE_PAIRS.items():
            if prox not in poses.segments or dist not in poses.segments:
                continue
            a, b = poses.segments.index(prox), poses.segments.index(dist)
            try:
                ax = sara(poses.rotation[:, a], poses.origin[:, a], poses.rotation[:, b], poses.origin[:, b])
            except ValueError:
                continue
            if ax.conditioning <= SARA_MAX_CONDITIONING and ax.conditioning < best.get(joint, np.inf):
                best[joint] = ax.conditioning
                axes[joint] = (prox, ax.in_proximal)
                source[joint] = name
    if functional and not centres:
        notes.append("no functional trial moved a hip or shoulder enough for SCoRE")
    return SessionCalibration(refs, centres, residual, source, tuple(notes), axes)



def scaled_segment_parameters(lengths: dict, *, body_mass: float, sex: str = "female") -> dict:
    """de Leva parameters for measured segments: segment → :class:`SegmentParameters`.

    Parameters
    ----------
    lengths : dict segment → length (m), e.g. ``{"thigh_l": 0.43, "shank_l": 0.43}``
        (joint centre to joint centre, as the kinematics measure them).
    body_mass : float, kg
    sex : {"female", "male"}; other values use the female table and say so in the caller.

    The COM lies along the segment's z axis below its proximal joint (legs, arms), or along x
    for the foot; inertia about the COM in the segment frame (diagonal, de Leva's radii).
    """
    sx = sex if sex in DE_LEVA else "female"
    out = {}
    for seg, L in lengths.items():
        if seg not in SEGMENTS_15 or not np.isfinite(L) or L <= 0:
            continue
        base = seg[:-2] if seg.endswith(("_l", "_r")) else seg
        direction = +1 if base in ("trunk", "head", "pelvis") else -1
        out[seg] = segment_parameters(seg, body_mass=body_mass, length=float(L), sex=sx, direction=direction)
    return out


# ------------------------------------------------------------------ inertia of a model's segments

def _local(R: np.ndarray, origin: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Median position (3,) of a lab-frame point trajectory (n, 3) in a segment frame."""
    with np.errstate(invalid="ignore"):
        return np.nanmedian(np.einsum("nji,nj->ni", R, point - origin), axis=0)


def _median_distance(a: np.ndarray, b: np.ndarray) -> float:
    with np.errstate(invalid="ignore"):
        d = np.linalg.norm(a - b, axis=1)
    return float(np.nanmedian(d)) if np.isfinite(d).any() else float("nan")


def inertial_model(poses: ModelPoses, markers, *, body_mass: float, sex: str = "female") -> tuple[dict, dict]:
    """de Leva inertial parameters for the segments a body model tracked.

    Parameters
    ----------
    poses : ModelPoses (segment frames and joint centres, lab frame)
    markers : Markers, m (for the foot's heel and toe, the pelvis and head landmarks)
    body_mass : float, kg
    sex : "female" or "male" (other values: the female table)

    Returns
    -------
    params : dict segment → SegmentParameters (COM and inertia in the segment frame, the COM
        from the segment origin)
    notes : dict segment → how its COM was placed (the approximations, stated)

    Thighs, shanks, upper arms and forearms (with the hand): de Leva's mass, COM and radii
    scaled by the joint-centre-to-joint-centre length (the forearm with its hand: elbow to the
    FIN marker where there is one). The foot (one rigid segment with its
    toes, full de Leva foot mass): COM at de Leva's fraction of the heel→toe marker line,
    radii of that length. Pelvis (de Leva's lower trunk): COM at the centroid of the hip
    centres and the ASIS and PSIS (or SACR) midpoints, radii of 0.7 × the ASIS distance — an
    approximation; the trunk (upper + middle trunk): the upper trunk from the C7/CLAV to the
    T10/STRN midpoint, the middle trunk as long again below it, COMs at de Leva's fractions; the head: COM at its four markers' centroid, radii
    of 1.3 × that centroid's distance from C7/CLAV. The pelvis, trunk and head approximations
    enter only the top-down estimate at the hips, whose residual reports them.
    """
    sx = sex if sex in DE_LEVA else "female"
    R, O, J = poses.rotation, poses.origin, poses.joint_centres
    params, notes = {}, {}
    distal_joint = {"thigh": "knee", "shank": "ankle", "upper_arm": "elbow", "forearm": "wrist"}
    for seg in R:
        base = seg[:-2] if seg.endswith(("_l", "_r")) else seg
        sg = seg[-2:]
        S = {"_l": "L", "_r": "R"}.get(sg, "")
        if base == "forearm" and f"{S}FIN" in markers:
            # forearm and hand as one segment, from the elbow to the hand's end (the FIN marker)
            fin = markers[f"{S}FIN"]
            L = _median_distance(O[seg], fin)
            if np.isfinite(L) and L > 0:
                sp = segment_parameters(seg, body_mass=body_mass, length=L, sex=sx, direction=-1)
                frac = -sp.com[2] / L
                params[seg] = SegmentParameters(sp.mass, _local(R[seg], O[seg], O[seg] + frac * (fin - O[seg])),
                                                sp.inertia, L)
                notes[seg] = "de Leva forearm + hand, elbow to the FIN marker"
        elif base in distal_joint and distal_joint[base] + sg in J:
            L = _median_distance(O[seg], J[distal_joint[base] + sg])
            if np.isfinite(L) and L > 0:
                params[seg] = segment_parameters(seg, body_mass=body_mass, length=L, sex=sx, direction=-1)
                notes[seg] = "de Leva, joint-centre length"
        elif base == "foot" and f"{S}TOE" in markers:
            toe = markers[f"{S}TOE"]
            heel = markers[f"{S}HEE"] if f"{S}HEE" in markers else None
            mass_pct, com_pct, r_sag, r_tr, r_lon = _row(sx, "foot")
            m = body_mass * mass_pct / 100.0
            if heel is not None and np.isfinite(heel).all(axis=1).mean() > 0.5:
                L = _median_distance(heel, toe)
                com = _local(R[seg], O[seg], heel + com_pct / 100.0 * (toe - heel))
                notes[seg] = "de Leva whole foot (toes included), COM on the heel-toe marker line"
            else:               # Plug-in Gait dynamic trials often lack the heel marker
                ankle = O[seg]
                L = 1.3 * _median_distance(ankle, toe)
                com = _local(R[seg], O[seg], 0.5 * (ankle + toe))
                notes[seg] = ("de Leva whole foot; no heel marker: COM midway between the ankle centre "
                              "and the toe marker, length 1.3 x their distance (approximate)")
            if not np.isfinite(com).all() or not np.isfinite(L):
                continue
            r = np.array([r_lon, r_sag, r_tr]) / 100.0 * L
            params[seg] = SegmentParameters(m, com, np.diag(m * r ** 2), L)
        elif base == "pelvis" and "hip_l" in J and "hip_r" in J and "LASI" in markers and "RASI" in markers:
            back = (0.5 * (markers["LPSI"] + markers["RPSI"]) if "LPSI" in markers and "RPSI" in markers
                    else markers["SACR"] if "SACR" in markers else None)
            if back is None:
                continue
            front = 0.5 * (markers["LASI"] + markers["RASI"])
            c = 0.25 * (J["hip_l"] + J["hip_r"] + front + back)
            L = 0.7 * _median_distance(markers["LASI"], markers["RASI"])
            sp = segment_parameters("pelvis", body_mass=body_mass, length=L, sex=sx, direction=1)
            params[seg] = SegmentParameters(sp.mass, _local(R[seg], O[seg], c), sp.inertia, L)
            notes[seg] = "de Leva lower trunk; COM at the centroid of hips, ASIS and PSIS midpoints (approximate)"
        elif base == "trunk" and all(m in markers for m in ("C7", "CLAV", "T10", "STRN")):
            # de Leva's upper trunk runs from the suprasternale (CLAV level) to the xiphoid
            # (STRN level), his middle trunk from there to the omphalion; without a navel
            # marker the middle trunk is taken as long as the upper one, continuing the axis
            top = 0.5 * (markers["C7"] + markers["CLAV"])
            mid = 0.5 * (markers["T10"] + markers["STRN"])
            L_u = _median_distance(top, mid)
            t = DE_LEVA[sx]
            (m_u, c_u), (m_m, c_m) = t["upper_trunk"][:2], t["middle_trunk"][:2]
            c = (m_u * (top + c_u / 100 * (mid - top)) + m_m * (mid + c_m / 100 * (mid - top))) / (m_u + m_m)
            sp = segment_parameters("trunk", body_mass=body_mass, length=2 * L_u, sex=sx, direction=1)
            params[seg] = SegmentParameters(sp.mass, _local(R[seg], O[seg], c), sp.inertia, 2 * L_u)
            notes[seg] = ("de Leva upper + middle trunk: upper from C7/CLAV to T10/STRN, middle as long "
                          "again below (approximate)")
        elif base == "head" and all(m in markers for m in ("LFHD", "RFHD", "LBHD", "RBHD")):
            c = 0.25 * (markers["LFHD"] + markers["RFHD"] + markers["LBHD"] + markers["RBHD"])
            L = 1.3 * _median_distance(c, O[seg])
            sp = segment_parameters("head", body_mass=body_mass, length=L, sex=sx, direction=1)
            params[seg] = SegmentParameters(sp.mass, _local(R[seg], O[seg], c), sp.inertia, L)
            notes[seg] = "de Leva head; COM at the head markers' centroid (approximate)"
    return params, notes
