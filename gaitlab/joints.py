"""Joint centres and axes from segment poses (METHODS.md §3).

- :func:`score`: SCoRE (Ehrig et al. 2006). Find the point fixed in the proximal segment and
  the point fixed in the distal segment whose trajectories coincide: least squares on
  [R_p  −R_d] [c_p; c_d] = t_d − t_p stacked over frames. The centre is the mean of the two
  transformed points; the RMS of their difference is the residual (seed 003 reports 3.2 mm).
- :func:`sara`: SARA (Ehrig et al. 2007) for hinge axes. The axis is the right singular vector
  of the smallest singular value of the stacked [R_p −R_d], i.e. the direction, in both
  segment frames, along which the SCoRE solution is free.

Poses are ``lab_from_segment`` rotations (n, 3, 3) and translations (n, 3) in m; the results
are in each segment's own frame. Frames with a NaN pose are skipped.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["JointCentre", "score", "JointAxis", "sara", "davis_hjc", "harrington_hjc", "chord",
           "cardan_yxz", "joint_angles_of", "ANGLE_SIGNS", "joint_centres", "joint_angles",
           "JointCentres", "JointAngles"]


@dataclass(frozen=True)
class JointCentre:
    """A functional joint centre.

    Attributes
    ----------
    in_proximal, in_distal : ndarray (3,), m, in each segment's frame
    trajectory : ndarray (n, 3), m, lab frame (mean of the two transformed points)
    residual : float, m
        RMS distance between the two transformed points over the frames used.
    method : str
    frames_used : int
    """
    in_proximal: np.ndarray
    in_distal: np.ndarray
    trajectory: np.ndarray
    residual: float
    method: str = "score"
    frames_used: int = 0
    conditioning: float = 1.0     # smallest / largest singular value: ~0 = too little motion


def _valid(*arrays) -> np.ndarray:
    ok = np.ones(len(arrays[0]), bool)
    for a in arrays:
        ok &= np.isfinite(a.reshape(len(a), -1)).all(axis=1)
    return ok


def score(R_p: np.ndarray, t_p: np.ndarray, R_d: np.ndarray, t_d: np.ndarray, *,
          min_frames: int = 10) -> JointCentre:
    """SCoRE joint centre of two segments over a trial with enough range of motion."""
    ok = _valid(R_p, t_p, R_d, t_d)
    if ok.sum() < min_frames:
        raise ValueError(f"SCoRE needs at least {min_frames} frames with both segments tracked, got {ok.sum()}")
    A = np.concatenate([R_p[ok], -R_d[ok]], axis=2).reshape(-1, 6)       # (3n, 6)
    b = (t_d[ok] - t_p[ok]).reshape(-1)
    x, *_ = np.linalg.lstsq(A, b, rcond=None)
    c_p, c_d = x[:3], x[3:]
    P = np.einsum("nij,j->ni", R_p, c_p) + t_p
    D = np.einsum("nij,j->ni", R_d, c_d) + t_d
    diff = np.linalg.norm(P - D, axis=1)
    sv = np.linalg.svd(A, compute_uv=False)
    return JointCentre(c_p, c_d, 0.5 * (P + D), float(np.sqrt(np.nanmean(diff[ok] ** 2))), "score",
                       int(ok.sum()), float(sv[-1] / sv[0]))


@dataclass(frozen=True)
class JointAxis:
    """A functional hinge axis: unit direction in each segment frame, a point on it (the
    SCoRE-type least-squares point), and the ratio of the two smallest singular values (small
    = well-defined hinge)."""
    in_proximal: np.ndarray
    in_distal: np.ndarray
    point_proximal: np.ndarray
    point_distal: np.ndarray
    conditioning: float
    frames_used: int = 0


def sara(R_p: np.ndarray, t_p: np.ndarray, R_d: np.ndarray, t_d: np.ndarray, *,
         min_frames: int = 10) -> JointAxis:
    """SARA hinge axis of two segments."""
    ok = _valid(R_p, t_p, R_d, t_d)
    if ok.sum() < min_frames:
        raise ValueError(f"SARA needs at least {min_frames} frames with both segments tracked, got {ok.sum()}")
    A = np.concatenate([R_p[ok], -R_d[ok]], axis=2).reshape(-1, 6)
    b = (t_d[ok] - t_p[ok]).reshape(-1)
    _, S, Vt = np.linalg.svd(A, full_matrices=False)
    v = Vt[-1]
    a_p, a_d = v[:3] / np.linalg.norm(v[:3]), v[3:] / np.linalg.norm(v[3:])
    # same sense: the two directions coincide in the lab frame
    lab_p = np.einsum("nij,j->ni", R_p[ok], a_p)
    lab_d = np.einsum("nij,j->ni", R_d[ok], a_d)
    if np.mean(np.einsum("ni,ni->n", lab_p, lab_d)) < 0:
        a_d = -a_d
    x, *_ = np.linalg.lstsq(A, b, rcond=None)          # minimum-norm point on the axis
    return JointAxis(a_p, a_d, x[:3], x[3:], float(S[-1] / S[-2]), int(ok.sum()))


# ------------------------------------------------------------------ regression and geometry

def davis_hjc(lasi: np.ndarray, rasi: np.ndarray, sacr: np.ndarray, *, leg_length: float,
              marker_radius: float = 0.007) -> dict:
    """Hip joint centres by the Davis et al. (1991) regression used by Plug-in Gait.

    Parameters
    ----------
    lasi, rasi, sacr : ndarray (n, 3), m, lab frame (SACR: the sacrum or mid-PSIS marker)
    leg_length : float, m (ASIS to medial malleolus)
    marker_radius : float, m

    Returns
    -------
    dict side → ndarray (n, 3), m, lab frame
    """
    L = leg_length * 1e3                                  # the regression is in mm
    C = 0.115 * L - 15.3
    theta, beta = 0.5, 0.314
    asis_troch = 0.1288 * L - 48.56
    mm = marker_radius * 1e3
    origin, R = pelvis_frame(lasi, rasi, sacr)
    aa = 0.5 * np.linalg.norm(lasi - rasi, axis=1) * 1e3
    out = {}
    for side, sign in (("left", 1.0), ("right", -1.0)):
        x = (-asis_troch - mm) * np.cos(beta) + C * np.cos(theta) * np.sin(beta)
        y = sign * (aa - C * np.sin(theta))
        z = (-asis_troch - mm) * np.sin(beta) - C * np.cos(theta) * np.cos(beta)
        local = np.column_stack([np.full_like(y, x), y, np.full_like(y, z)]) * 1e-3
        out[side] = origin + np.einsum("nij,nj->ni", R, local)
    return out


def harrington_hjc(lasi: np.ndarray, rasi: np.ndarray, lpsi: np.ndarray, rpsi: np.ndarray, *,
                   leg_length: float) -> dict:
    """Hip joint centres by Harrington et al. (2007): from pelvis width (PW, inter-ASIS) and
    depth (PD, mid-ASIS to mid-PSIS) and leg length (LL), in the pelvis frame (mm):
    x = −0.24 PD − 9.9, y = ±(0.33 PW + 7.3), z = −0.30 PW − 10.9 (x anterior, y left, z up)."""
    sacr = 0.5 * (lpsi + rpsi)
    origin, R = pelvis_frame(lasi, rasi, sacr)
    PW = np.linalg.norm(lasi - rasi, axis=1) * 1e3
    PD = np.linalg.norm(0.5 * (lasi + rasi) - sacr, axis=1) * 1e3
    out = {}
    for side, sign in (("left", 1.0), ("right", -1.0)):
        local = np.column_stack([-0.24 * PD - 9.9, sign * (0.33 * PW + 7.3), -0.30 * PW - 10.9]) * 1e-3
        out[side] = origin + np.einsum("nij,nj->ni", R, local)
    return out


def pelvis_frame(lasi, rasi, sacr):
    """Pelvis frame (origin mid-ASIS; y to the left along RASI→LASI; x anterior from the sacrum,
    orthogonal to y; z up): origin (n, 3), rotation (n, 3, 3) with the axes as columns."""
    origin = 0.5 * (lasi + rasi)
    y = _unit(lasi - rasi)
    x = origin - sacr
    x = _unit(x - np.einsum("ni,ni->n", x, y)[:, None] * y)
    z = np.cross(x, y)
    return origin, np.stack([x, y, z], axis=2)


def _unit(v):
    with np.errstate(invalid="ignore", divide="ignore"):
        return v / np.linalg.norm(v, axis=-1, keepdims=True)


def chord(proximal: np.ndarray, wand: np.ndarray, lateral: np.ndarray, offset: float) -> np.ndarray:
    """Plug-in Gait's chord function: the joint centre J lies at ``offset`` from the ``lateral``
    marker, in the plane of (proximal centre, wand, lateral marker), such that the angle
    proximal–J–lateral is 90°.

    Parameters
    ----------
    proximal : ndarray (n, 3), the proximal joint centre (hip for the knee, knee for the ankle)
    wand : ndarray (n, 3), the thigh or tibia wand marker
    lateral : ndarray (n, 3), the knee or ankle marker
    offset : float, m (half the joint width plus the marker radius)
    """
    p, w, l = proximal, wand, lateral
    d = p - l
    dist = np.linalg.norm(d, axis=1)
    # plane normal and in-plane direction perpendicular to lateral→proximal
    n = _unit(np.cross(w - l, d))
    u = _unit(d)
    v = np.cross(n, u)                 # in the plane, perpendicular to u
    # J = l + offset (cos φ u + sin φ v), with (p − J)·(J − l) = 0 ⇒ cos φ = offset / dist
    cphi = np.clip(offset / dist, -1, 1)
    sphi = np.sqrt(1 - cphi ** 2)
    j1 = l + offset * (cphi[:, None] * u + sphi[:, None] * v)
    j2 = l + offset * (cphi[:, None] * u - sphi[:, None] * v)
    # the centre lies on the side away from the wand (medial, towards the body)
    pick = np.einsum("ni,ni->n", j1 - l, w - l) < np.einsum("ni,ni->n", j2 - l, w - l)
    return np.where(pick[:, None], j1, j2)


# ------------------------------------------------------------------ angles

#: clinical sign of (flexion, adduction, internal rotation) from the yxz Cardan angles of the
#: distal segment relative to the proximal one, per joint and side. In gaitlab's segment frames
#: (x anterior, y left, z proximal): hip flexion moves the knee forward, a negative rotation
#: about y; knee flexion moves the ankle back, positive; ankle dorsiflexion lifts the toes,
#: negative; left adduction and internal rotation are negative rotations about x and z,
#: right ones positive (mirror).
ANGLE_SIGNS = {
    "hip": {"left": (-1, -1, -1), "right": (-1, 1, 1)},
    "knee": {"left": (1, -1, -1), "right": (1, 1, 1)},
    "ankle": {"left": (-1, -1, -1), "right": (-1, 1, 1)},
    "pelvis": {"left": (1, 1, 1), "right": (1, 1, 1)},
    "trunk": {"left": (1, 1, 1), "right": (1, 1, 1)},
    "shoulder": {"left": (-1, -1, -1), "right": (-1, 1, 1)},
    "elbow": {"left": (1, -1, -1), "right": (1, 1, 1)},
}


def cardan_yxz(R: np.ndarray) -> np.ndarray:
    """Angles (n, 3) rad of R = R_y(a) R_x(b) R_z(c) (flexion first, as the JCS orders it)."""
    b = np.arcsin(np.clip(-R[..., 1, 2], -1, 1))
    a = np.arctan2(R[..., 0, 2], R[..., 2, 2])
    c = np.arctan2(R[..., 1, 0], R[..., 1, 1])
    return np.stack([a, b, c], axis=-1)


def joint_angles_of(R_proximal: np.ndarray, R_distal: np.ndarray, *, joint: str, side: str) -> np.ndarray:
    """Clinical joint angles (n, 3) rad: flexion (ankle: dorsiflexion), adduction and internal
    rotation, positive, from segment rotations (lab_from_segment, (n, 3, 3)).

    The rotation of the distal segment relative to the proximal one is decomposed as a yxz
    Cardan sequence: flexion about the proximal y (mediolateral) axis, ab/adduction about the
    floating x axis, rotation about the distal z (long) axis: the joint coordinate system of
    Grood & Suntay (1983) for orthogonal segment frames.
    """
    rel = np.einsum("nji,njk->nik", R_proximal, R_distal)
    return cardan_yxz(rel) * np.asarray(ANGLE_SIGNS[joint][side], float)


# ------------------------------------------------------------------ stages

@dataclass(frozen=True)
class JointCentres:
    """Result of the ``joint_centres`` stage: anatomical segment frames and joint centres.

    ``poses`` is a :class:`gaitlab.body.ModelPoses`; ``residual`` holds the SCoRE residual (m)
    of each functional centre; ``model`` names the body model used."""
    model: str
    poses: object
    residual: dict
    tracking: object = None          # the SegmentPoses the model was built on (cluster models)
    calibration: object = None
    options: dict = field(default_factory=dict)

    def refit(self, markers):
        """The same body model (same clusters, calibration, centres' methods and options)
        rebuilt from other markers — e.g. filtered at the kinetics' cut-off. Returns
        :class:`gaitlab.body.ModelPoses`."""
        from .body import cluster_lower_body, pig_lower_body
        if self.model == "pig_lower":
            return pig_lower_body(markers, **self.options)
        return cluster_lower_body(markers, self.tracking.refit(markers), self.calibration)[0]

    def info(self) -> dict:
        return {"model": self.model, "methods": dict(self.poses.methods)}

    def stage_problems(self) -> list:
        """Findings for the trial's record (:class:`gaitlab.errors.Problem`): each hip centre for
        which SCoRE over the trial was rejected (:data:`gaitlab.body.HJC_SCORE_MAX_OFFSET`)."""
        from .body import HJC_SCORE_MAX_OFFSET, score_rejected
        from .errors import Problem
        out = []
        for joint, method in self.poses.methods.items():
            rejected = score_rejected(method)
            if rejected:
                used, mm = rejected
                out.append(Problem("hip_centre_score_rejected", "warning",
                                   f"{joint}: SCoRE over this trial lies {mm} mm from the {used} "
                                   f"regression, more than the {HJC_SCORE_MAX_OFFSET * 1e3:.0f} mm allowed (walking "
                                   "fixes a hip poorly along its flexion axis), so the regression is used; a "
                                   "functional hip trial in the session would give a functional centre"))
        return out

    def segment_lengths(self) -> dict:
        """segment → median length (m) between its joint centres (thigh, shank, upper arm, forearm)."""
        P, out = self.poses, {}
        for seg, (a, b) in {"thigh": ("hip", "knee"), "shank": ("knee", "ankle"),
                            "upper_arm": ("shoulder", "elbow"), "forearm": ("elbow", "wrist")}.items():
            for sg in ("_l", "_r"):
                ja, jb = P.joint_centres.get(a + sg), P.joint_centres.get(b + sg)
                if ja is not None and jb is not None:
                    d = np.linalg.norm(ja - jb, axis=1)
                    if np.isfinite(d).any():
                        out[seg + sg] = float(np.nanmedian(d))
        return out

    def segment_parameters(self, *, body_mass: float, sex: str = "female") -> dict:
        """de Leva inertial parameters scaled to the measured segment lengths and ``body_mass``."""
        from .body import scaled_segment_parameters
        return scaled_segment_parameters(self.segment_lengths(), body_mass=body_mass, sex=sex)

    def metrics(self) -> list[dict]:
        rows = []
        for seg, L in self.segment_lengths().items():
            side = {"_l": "left", "_r": "right"}[seg[-2:]]
            rows.append(dict(metric=f"segment_length_{seg[:-2]}", side=side, value=L, unit="m"))
        for j, r in self.residual.items():
            rows.append(dict(metric=f"jc_residual_{j[:-2]}", side={"_l": "left", "_r": "right"}.get(j[-2:], ""),
                             value=float(r), unit="m"))
        return rows


def _pick_model(markers, model: str) -> str:
    from .body import CLUSTER13_SIGNATURE, PIG_LOWER, is_ior
    if model != "auto":
        return model
    if all(m in markers for m in CLUSTER13_SIGNATURE):
        return "cluster13"
    if is_ior(markers):
        return "ior"
    if all(m in markers for m in PIG_LOWER):
        return "pig_lower"
    from .body import _IOR_NEEDED
    sets = {"the Plug-in Gait lower-body set": PIG_LOWER,
            "the cluster13 set of the synthetic lab": CLUSTER13_SIGNATURE,
            "the IOR full-body set": tuple(sorted(_IOR_NEEDED))}
    name, missing = min(((n, [m for m in labels if m not in markers]) for n, labels in sets.items()),
                        key=lambda x: len(x[1]) / len(sets[x[0]]))
    raise ValueError("no body model fits these markers: expected the cluster13 marker set of the "
                     "synthetic lab, the IOR full-body set (L_IAS, CV7, L_FLE, ...) or the Plug-in Gait "
                     "lower-body set (LASI RASI SACR THI KNE TIB ANK HEE TOE); nearest is "
                     f"{name}, which lacks {', '.join(missing[:8])}" + (" ..." if len(missing) > 8 else ""))


def joint_centres(trial, filtered_markers, segment_poses, calibration=None, *, model: str = "auto",
                  knee_width_m: float = 0.105, ankle_width_m: float = 0.075) -> JointCentres:
    """Stage: joint centres and anatomical segment frames for the trial's body model.

    ``pig_lower``: Davis hip regression and chord knee/ankle centres (:func:`gaitlab.body.pig_lower_body`).
    ``cluster13``: hips (and shoulders) from the session's functional trials (``calibration``)
    when it has them, else by SCoRE over this trial when its motion allows, else by regression;
    knees and ankles at the epicondyle/malleolus midpoints; frames from the landmarks.
    ``ior``: the IOR full-body set read as the cluster model (:data:`gaitlab.body.IOR_LANDMARKS`;
    the ``filtered_markers`` stage adds the landmark names), the same centres and frames.
    """
    from .body import pig_lower_body, cluster_lower_body
    mk = filtered_markers.markers
    name = _pick_model(mk, model)
    legs = dict(trial.subject.leg_length) or None
    if name == "pig_lower":
        opts = dict(leg_length=legs, knee_width=knee_width_m, ankle_width=ankle_width_m)
        return JointCentres(name, pig_lower_body(mk, **opts), {}, options=opts)
    poses, residual = cluster_lower_body(mk, segment_poses, calibration)
    return JointCentres(name, poses, residual, segment_poses, calibration)


@dataclass(frozen=True)
class JointAngles:
    """Result of the ``joint_angles`` stage: clinical angles per joint, side and plane (rad),
    per frame, and their time-normalised cycles between consecutive foot strikes."""
    time: np.ndarray
    angles: dict               # (joint, side) -> (n, 3) rad
    events: object

    def timeseries(self) -> dict:
        cols = {"time_s": self.time}
        for (j, side), a in self.angles.items():
            for k, plane in enumerate(("sagittal", "frontal", "transverse")):
                cols[f"{side}_{j}_angle_{plane}_deg"] = np.degrees(a[:, k])
        return {"joint_angles": cols}

    def cycles(self) -> list[dict]:
        rows = []
        if self.events is None or not len(self.events):
            return rows
        pct = np.linspace(0, 100, 101)
        for (j, side), a in self.angles.items():
            strikes = self.events.of("foot_strike", side)
            for c, (t0, t1) in enumerate(zip(strikes[:-1], strikes[1:]), start=1):
                if t0 < self.time[0] or t1 > self.time[-1]:
                    continue
                tt = t0 + (t1 - t0) * pct / 100
                for k, plane in enumerate(("sagittal", "frontal", "transverse")):
                    y = np.interp(tt, self.time, np.degrees(a[:, k]), left=np.nan, right=np.nan)
                    if np.isnan(y).any():
                        continue
                    rows += [dict(side=side, cycle=c, variable=f"{j}_angle_{plane}", unit="deg",
                                  percent=float(p), value=float(v)) for p, v in zip(pct, y)]
        return rows


#: segment angles relative to the lab (progression) frame, clinical signs per side:
#: pelvis tilt (anterior +), obliquity (that side up +), rotation (that side forward +);
#: trunk likewise; foot progression: the yaw of the foot, internal (toe in) + (sagittal and
#: frontal entries of the foot-in-lab decomposition are also written)
SEGMENT_SIGNS = {"pelvis": {"left": (1, 1, -1), "right": (1, -1, 1)},
                 "trunk": {"left": (1, 1, -1), "right": (1, -1, 1)},
                 "foot_progression": {"left": (-1, 1, -1), "right": (-1, -1, 1)}}


def segment_angles_of(R: np.ndarray, *, segment: str, side: str) -> np.ndarray:
    """Angles (n, 3) rad of a segment in the lab frame (yxz Cardan), with clinical signs."""
    return cardan_yxz(R) * np.asarray(SEGMENT_SIGNS[segment][side], float)


def joint_angles(trial, joint_centres, gait_events=None) -> JointAngles:
    """Stage: clinical angles from the anatomical frames of ``joint_centres``: hip, knee,
    ankle, shoulder, elbow (relative, :func:`joint_angles_of`) and pelvis, trunk and foot
    progression (in the lab frame, :func:`segment_angles_of`), where the model provides them.
    Cycles run between the foot strikes of ``gait_events`` (else the trial's C3D events)."""
    P = joint_centres.poses
    out = {}
    pairs = (("hip", "pelvis", "thigh"), ("knee", "thigh", "shank"), ("ankle", "shank", "foot"),
             ("shoulder", "trunk", "upper_arm"), ("elbow", "upper_arm", "forearm"))
    for joint, prox, dist in pairs:
        for sg, side in (("_l", "left"), ("_r", "right")):
            pk = prox if prox in ("pelvis", "trunk") else prox + sg
            if pk in P.rotation and dist + sg in P.rotation:
                out[(joint, side)] = joint_angles_of(P.rotation[pk], P.rotation[dist + sg], joint=joint, side=side)
    for sg, side in (("_l", "left"), ("_r", "right")):
        for seg, key in (("pelvis", "pelvis"), ("trunk", "trunk"), ("foot" + sg, "foot_progression")):
            if seg in P.rotation:
                out[(key, side)] = segment_angles_of(P.rotation[seg], segment=key, side=side)
    events = gait_events.events if gait_events is not None else trial.events
    return JointAngles(trial.markers.time, out, events)
