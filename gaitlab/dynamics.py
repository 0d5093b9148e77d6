"""Inverse dynamics: 3D Newton–Euler along a chain of segments (METHODS.md §5; Winter 2009;
Dumas et al. 2004), vectorised over time.

For a segment with centre of mass C, distal point D and proximal point P, the wrench its
proximal neighbour applies to it (force F_P, moment M_P about P) follows from the wrench on its
distal end (F_D applied at D, moment M_D) and its motion:

    F_P = m a_C − m g − F_D
    M_P = I α + ω × I ω − M_D − (D − C) × F_D − (P − C) × F_P,   I = R I_local Rᵀ

The next segment up takes (−F_P, −M_P) at its distal point. Everything is in the lab frame
(N, N·m, m), g = (0, 0, −9.81) m/s². Moments here are the wrench ON the segment; the internal
joint moment of the clinical convention (extensor, plantarflexor positive) is the moment the
distal segment's proximal joint receives, expressed in the joint frame by the kinetics stage.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["SegmentState", "newton_euler_step", "newton_euler_chain", "combine", "GRAVITY", "BODY_TREE",
           "TreeLoads", "tree_loads", "joint_power", "jcs_moment", "MOMENT_SIGNS", "segment_states",
           "STRENGTH_LIMITS", "stance_mask", "JointLoads", "leg_loads", "joint_loads"]

GRAVITY = np.array([0.0, 0.0, -9.81])


@dataclass(frozen=True)
class SegmentState:
    """One segment's kinematics and inertia over time.

    Attributes
    ----------
    mass : float, kg
    inertia_local : ndarray (3, 3), kg·m², about the COM, segment frame
    rotation : ndarray (n, 3, 3), lab_from_segment
    com : ndarray (n, 3), m;  com_acc : ndarray (n, 3), m/s²
    omega, alpha : ndarray (n, 3), rad/s, rad/s², lab frame
    proximal : ndarray (n, 3), m, the proximal joint centre
    com_vel : ndarray (n, 3), m/s, optional
    """
    mass: float
    inertia_local: np.ndarray
    rotation: np.ndarray
    com: np.ndarray
    com_acc: np.ndarray
    omega: np.ndarray
    alpha: np.ndarray
    proximal: np.ndarray
    com_vel: np.ndarray | None = None      # (n, 3) m/s, where known (balance needs it)


def newton_euler_step(seg: SegmentState, force_distal: np.ndarray, moment_distal: np.ndarray,
                      point_distal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Proximal wrench (F_P, M_P about P), both (n, 3), of one segment."""
    R = seg.rotation
    I = R @ seg.inertia_local @ np.swapaxes(R, 1, 2)
    Iw = np.einsum("nij,nj->ni", I, seg.omega)
    F_P = seg.mass * (seg.com_acc - GRAVITY) - force_distal
    with np.errstate(invalid="ignore"):
        M_P = (np.einsum("nij,nj->ni", I, seg.alpha) + np.cross(seg.omega, Iw) - moment_distal
               - np.cross(np.nan_to_num(point_distal) - seg.com, force_distal)
               - np.cross(seg.proximal - seg.com, F_P))
    return F_P, M_P


def newton_euler_chain(chain: list[SegmentState], *, force: np.ndarray | None = None,
                       moment: np.ndarray | None = None, point: np.ndarray | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
    """Proximal wrenches of a chain ordered distal → proximal.

    Parameters
    ----------
    chain : list of SegmentState, distal first (e.g. foot, shank, thigh)
    force, moment, point : ndarray (n, 3), optional
        External wrench on the first segment: force (N) applied at ``point`` (m; e.g. the COP)
        with ``moment`` (N·m; e.g. the free moment). None: a free end (a swinging limb, the head).

    Returns
    -------
    list of (F_P, M_P) per segment, the wrench its proximal neighbour applies to it (lab frame,
    moment about its proximal joint centre).
    """
    n = chain[0].com.shape[0]
    F = np.zeros((n, 3)) if force is None else np.nan_to_num(force)
    M = np.zeros((n, 3)) if moment is None else np.nan_to_num(moment)
    D = chain[0].com if point is None else np.where(np.isnan(point), chain[0].com, point)
    out = []
    for seg in chain:
        F_P, M_P = newton_euler_step(seg, F, M, D)
        out.append((F_P, M_P))
        F, M, D = -F_P, -M_P, seg.proximal
    return out


def combine(wrenches, point: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sum of wrenches (force, moment, point of application), each (n, 3), as one force and one
    moment about ``point`` (n, 3)."""
    F = sum(np.nan_to_num(f) for f, _, _ in wrenches)
    M = sum(np.nan_to_num(m) + np.cross(np.nan_to_num(p) - point, np.nan_to_num(f)) for f, m, p in wrenches)
    return F, M


# ------------------------------------------------------------------ a tree of segments

#: parent of each segment of the full body (the pelvis is the root)
BODY_TREE = {"thigh_l": "pelvis", "thigh_r": "pelvis", "shank_l": "thigh_l", "shank_r": "thigh_r",
             "foot_l": "shank_l", "foot_r": "shank_r", "toes_l": "foot_l", "toes_r": "foot_r",
             "trunk": "pelvis", "head": "trunk", "upper_arm_l": "trunk", "upper_arm_r": "trunk",
             "forearm_l": "upper_arm_l", "forearm_r": "upper_arm_r"}


@dataclass(frozen=True)
class TreeLoads:
    """Joint reactions of a tree of segments (:func:`tree_loads`).

    Attributes
    ----------
    proximal : dict segment → (F (n, 3) N, M (n, 3) N·m): the wrench the parent applies to the
        segment, lab frame, moment about the segment's proximal joint centre
    root_residual : (F (n, 3), M (n, 3)) or None: what the root (pelvis) still needs beyond the
        loads of its children — required (m a − m g, I α + ω × I ω) minus supplied, moment
        about the root's COM. Zero for exact data; with both legs bottom-up and the trunk
        top-down it is the top-down/bottom-up residual at the hips.
    """
    proximal: dict
    root_residual: tuple | None


def tree_loads(states: dict, *, parent: dict | None = None, external: dict | None = None,
               root: str = "pelvis") -> TreeLoads:
    """Newton–Euler over a tree, from its leaves to the root (:func:`newton_euler_step` on each
    segment, children's reactions taken at their proximal joints).

    Parameters
    ----------
    states : dict segment → SegmentState (those present define the tree)
    parent : dict segment → parent segment (default :data:`BODY_TREE`)
    external : dict segment → list of (F (n, 3) N, M (n, 3) N·m, point (n, 3) m), e.g. the
        ground reaction at the COP with the free moment on each foot. Non-finite entries count
        as zero (an unloaded foot's NaN COP).
    root : the segment left to balance (its residual is returned if it is in ``states``)
    """
    parent = BODY_TREE if parent is None else parent
    external = external or {}
    present = [s for s in states if s != root and parent.get(s) in states]

    def depth(s):
        d = 0
        while s in parent and s != root:
            s, d = parent[s], d + 1
        return d

    out = {}
    for s in sorted(present, key=depth, reverse=True):            # leaves first
        seg = states[s]
        loads = list(external.get(s, []))
        loads += [(-out[c][0], -out[c][1], states[c].proximal) for c in present
                  if parent.get(c) == s and c in out]
        if loads:
            F_D, M_D = combine(loads, seg.com)
        else:
            F_D = M_D = np.zeros_like(seg.com)
        out[s] = newton_euler_step(seg, F_D, M_D, seg.com)
    residual = None
    if root in states:
        seg = states[root]
        loads = list(external.get(root, [])) + [(-out[c][0], -out[c][1], states[c].proximal)
                                               for c in present if parent.get(c) == root]
        F_s, M_s = combine(loads, seg.com)
        I = seg.rotation @ seg.inertia_local @ np.swapaxes(seg.rotation, 1, 2)
        F_need = seg.mass * (seg.com_acc - GRAVITY)
        M_need = np.einsum("nij,nj->ni", I, seg.alpha) + np.cross(seg.omega, np.einsum("nij,nj->ni", I, seg.omega))
        residual = (F_need - F_s, M_need - M_s)
    return TreeLoads(out, residual)


def joint_power(moment: np.ndarray, omega_distal: np.ndarray, omega_proximal: np.ndarray) -> np.ndarray:
    """Joint power (n,) W: M · (ω_distal − ω_proximal), with M the moment (n, 3) N·m the proximal
    segment applies to the distal one (lab frame). Positive = generated (concentric)."""
    return np.einsum("ni,ni->n", moment, omega_distal - omega_proximal)


#: signs that turn the JCS components (flexion axis e1, floating e2, long axis e3) of the moment
#: on the distal segment into clinical internal moments: sagittal extensor (hip, knee) /
#: plantarflexor (ankle) positive; frontal abductor positive (hip, knee: the stance-phase
#: internal abduction moments that resist the external adduction moments), evertor positive at
#: the ankle; transverse internal rotator positive
MOMENT_SIGNS = {"hip": {"left": (1, 1, -1), "right": (1, -1, 1)},
                "knee": {"left": (-1, 1, -1), "right": (-1, -1, 1)},
                "ankle": {"left": (1, 1, -1), "right": (1, -1, 1)}}


def jcs_moment(moment: np.ndarray, R_proximal: np.ndarray, R_distal: np.ndarray, *, joint: str,
               side: str) -> np.ndarray:
    """Clinical components (n, 3) [sagittal, frontal, transverse] of a joint moment.

    ``moment`` (n, 3), N·m, lab frame, is the moment the proximal segment applies to the distal
    one. It is projected orthogonally (dot products) onto the joint coordinate system's axes
    (Grood & Suntay 1983): e1 = the proximal segment's y (flexion) axis, e3 = the distal
    segment's z (long) axis, e2 = e1 × e3 normalised (the floating axis, anterior). Of the two projections Desroches
    et al. (2010) compare, this is the orthogonal one; it is what Plug-in Gait reports in its
    distal segment frame up to the small non-orthogonality of the JCS. Signs:
    :data:`MOMENT_SIGNS`.
    """
    e1 = R_proximal[:, :, 1]
    e3 = R_distal[:, :, 2]
    e2 = np.cross(e1, e3)
    e2 /= np.linalg.norm(e2, axis=1, keepdims=True)
    comp = np.stack([np.einsum("ni,ni->n", moment, e) for e in (e1, e2, e3)], axis=1)
    return comp * np.asarray(MOMENT_SIGNS[joint][side], float)


# ------------------------------------------------------------------ from a body model's poses

def _vee(A: np.ndarray) -> np.ndarray:
    """Axial vector (n, 3) of the skew part of (n, 3, 3) matrices."""
    return 0.5 * np.stack([A[:, 2, 1] - A[:, 1, 2], A[:, 0, 2] - A[:, 2, 0], A[:, 1, 0] - A[:, 0, 1]], axis=1)


def segment_states(poses, params: dict, *, rate: float) -> dict:
    """SegmentStates of a body model's segments: COM, its acceleration, ω and α (lab frame).

    Parameters
    ----------
    poses : ModelPoses (rotation (n, 3, 3) lab_from_segment, origin (n, 3) m per segment)
    params : dict segment → SegmentParameters (:func:`gaitlab.body.inertial_model`)
    rate : float, Hz, the frame rate of the poses

    Derivatives come from quintic splines through the (filtered) poses
    (:func:`gaitlab.signal.derivative`): ω̂ = Ṙ Rᵀ and α̂ = R̈ Rᵀ − ω̂² (skew parts). The proximal
    point of each segment is its origin (its proximal joint centre).
    """
    from .signal import derivative
    segs = list(params)
    if not segs:
        return {}
    R = np.stack([poses.rotation[s] for s in segs], axis=1)                  # (n, S, 3, 3)
    O = np.stack([poses.origin[s] for s in segs], axis=1)                    # (n, S, 3)
    com = O + np.einsum("nsij,sj->nsi", R, np.stack([params[s].com for s in segs]))
    n, S = R.shape[:2]
    both = np.concatenate([R.reshape(n, S * 9), com.reshape(n, S * 3)], axis=1)
    d1, d2 = derivative(both, rate=rate, order=(1, 2))          # one spline fit for everything
    Rd, Rdd = d1[:, :S * 9].reshape(n, S, 3, 3), d2[:, :S * 9].reshape(n, S, 3, 3)
    acc = d2[:, S * 9:].reshape(n, S, 3)
    vel = d1[:, S * 9:].reshape(n, S, 3)
    Rt = np.swapaxes(R, -1, -2)
    W = Rd @ Rt
    A = Rdd @ Rt - W @ W
    out = {}
    for k, seg in enumerate(segs):
        sp = params[seg]
        out[seg] = SegmentState(sp.mass, sp.inertia, R[:, k], com[:, k], acc[:, k],
                                _vee(W[:, k]), _vee(A[:, k]), O[:, k], vel[:, k])
    return out


#: strength limits (seed 001, Table 1; METHODS.md §5), N·m/kg, per joint and direction
STRENGTH_LIMITS = {("hip", "extensor"): 4.1, ("hip", "flexor"): 3.3, ("knee", "extensor"): 3.8,
                   ("knee", "flexor"): 1.9, ("ankle", "plantarflexor"): 2.3, ("ankle", "dorsiflexor"): 0.8}
PLANES = ("sagittal", "frontal", "transverse")
LEG_JOINTS = (("hip", "pelvis", "thigh"), ("knee", "thigh", "shank"), ("ankle", "shank", "foot"))


def stance_mask(events, side: str, time: np.ndarray) -> np.ndarray:
    """Frames (n,) in stance of ``side``: after a foot strike and before the next foot off (the
    frames before the first event take the state that event ends). All False without events."""
    fs, fo = events.of("foot_strike", side), events.of("foot_off", side)
    t = np.concatenate([fs, fo])
    if not t.size:
        return np.zeros(len(time), bool)
    is_strike = np.concatenate([np.ones(fs.size, bool), np.zeros(fo.size, bool)])
    order = np.argsort(t, kind="stable")
    t, is_strike = t[order], is_strike[order]
    i = np.searchsorted(t, time, side="right") - 1
    before = i < 0
    state = np.where(before, ~is_strike[0], is_strike[np.clip(i, 0, None)])
    return state


@dataclass(frozen=True)
class JointLoads:
    """Result of the ``joint_loads`` stage.

    Attributes
    ----------
    time : ndarray (n,), s
    moments : dict (joint, side) → ndarray (n, 3), N·m/kg, internal, clinical signs
        [sagittal, frontal, transverse] (:func:`jcs_moment`)
    powers : dict (joint, side) → ndarray (n,), W/kg, positive generated
    forces : dict (joint, side) → ndarray (n, 3), N/kg, lab frame, on the distal segment
    valid : dict side → ndarray (n,) bool: frames whose leg loads are known (the foot in
        swing, or standing on an unflagged plate contact)
    residual : dict side → ndarray (n, 3), N·m/kg, top-down minus bottom-up hip moment (lab
        frame, about that hip), or None where the model has no upper body
    body_mass : float, kg; mass_estimated : bool
    cycles_measured : list of (side, cycle, strike, off, next strike) whose stance was on a plate
    mass_source : str, how the body mass was estimated ("" when given)
    """
    time: np.ndarray
    moments: dict
    powers: dict
    forces: dict
    valid: dict
    residual: dict | None
    body_mass: float
    mass_estimated: bool
    cycles_measured: list
    notes: dict
    states: dict = field(default_factory=dict)     # segment → SegmentState (for balance)
    ground: dict = field(default_factory=dict)     # side → (F, free moment, COP) used
    mass_source: str = ""

    def _curve(self, y: np.ndarray, t0: float, t1: float) -> np.ndarray:
        tt = t0 + (t1 - t0) * np.linspace(0, 1, 101)
        return np.interp(tt, self.time, y, left=np.nan, right=np.nan)

    def cycles(self) -> list[dict]:
        rows, pct = [], np.linspace(0, 100, 101)
        for side, c, t0, _off, t1 in self.cycles_measured:
            curves = {}
            for (j, s), m in self.moments.items():
                if s == side:
                    for k, plane in enumerate(PLANES):
                        curves[(f"{j}_moment_{plane}", "N·m/kg")] = self._curve(m[:, k], t0, t1)
            for (j, s), p in self.powers.items():
                if s == side:
                    curves[(f"{j}_power", "W/kg")] = self._curve(p, t0, t1)
            for (var, unit), y in curves.items():
                if np.isfinite(y).all():
                    rows += [dict(side=side, cycle=c, variable=var, unit=unit, percent=float(p), value=float(v))
                             for p, v in zip(pct, y)]
        return rows

    def metrics(self) -> list[dict]:
        if not np.isfinite(self.body_mass):
            return []
        rows = [dict(metric="body_mass", value=self.body_mass, unit="kg"),
                dict(metric="body_mass_estimated", value=float(self.mass_estimated), unit="1")]
        for side, c, t0, off, _t1 in self.cycles_measured:
            st = (self.time >= t0) & (self.time <= off)
            if not st.any():
                continue
            peak = {}
            for j in ("hip", "knee", "ankle"):
                if (j, side) in self.moments:
                    sag = self.moments[(j, side)][st, 0]
                    pos, neg = ("plantarflexor", "dorsiflexor") if j == "ankle" else ("extensor", "flexor")
                    peak[(j, pos)] = float(np.nanmax(sag))
                    peak[(j, neg)] = float(np.nanmax(-sag))
            for (j, d), v in peak.items():
                rows.append(dict(side=side, cycle=c, metric=f"peak_{j}_{d}_moment", value=v, unit="N·m/kg"))
                rows.append(dict(side=side, cycle=c, metric=f"strength_fraction_{j}_{d}",
                                 value=max(v, 0.0) / STRENGTH_LIMITS[(j, d)], unit="1"))
            if ("ankle", side) in self.powers:
                rows.append(dict(side=side, cycle=c, metric="peak_ankle_power",
                                 value=float(np.nanmax(self.powers[("ankle", side)][st])), unit="W/kg"))
        if self.residual is not None:
            both = self.valid["left"] & self.valid["right"]
            for side, r in self.residual.items():
                if both.any():
                    v = float(np.sqrt(np.nanmean(np.sum(r[both] ** 2, axis=1))))
                    rows.append(dict(side=side, metric="hip_moment_residual_rms", value=v, unit="N·m/kg"))
        return rows

    def timeseries(self) -> dict:
        if not self.moments:
            return {}
        cols = {"time_s": self.time}
        for (j, side), m in self.moments.items():
            for k, plane in enumerate(PLANES):
                cols[f"{side}_{j}_moment_{plane}_Nm_per_kg"] = np.where(self.valid[side], m[:, k], np.nan)
        for (j, side), p in self.powers.items():
            cols[f"{side}_{j}_power_W_per_kg"] = np.where(self.valid[side], p, np.nan)
        return {"joint_loads": cols}

    def info(self) -> dict:
        return {"body_mass_kg": self.body_mass, "body_mass_estimated": self.mass_estimated,
                **({"body_mass_source": self.mass_source} if self.mass_source else {}),
                "projection": "orthogonal projection onto the JCS axes (e1 proximal y, e2 = e1 x e3, "
                              "e3 distal z); moments internal, on the distal segment",
                "segments": self.notes,
                "cycles_with_kinetics": [dict(side=s, cycle=c) for s, c, *_ in self.cycles_measured],
                "top_down": "pelvis balance with both legs bottom-up and trunk, head and arms top-down"
                            if self.residual is not None else "not available: the model has no upper body"}


def leg_loads(states: dict, ground: dict) -> TreeLoads:
    """Tree Newton–Euler of a body model's segments with each foot's ground reaction.

    ``ground``: side → (F (n, 3) N, free moment (n, 3) N·m, COP (n, 3) m), lab frame."""
    external = {}
    for side, sg in (("left", "_l"), ("right", "_r")):
        if side in ground and "foot" + sg in states:
            external["foot" + sg] = [ground[side]]
    return tree_loads(states, external=external)


def joint_loads(trial, filtered_markers, joint_centres, wrenches, gait_events, *,
                cutoff_hz: float | None = None) -> JointLoads:
    """Stage: 3D inverse dynamics (METHODS.md §5) of the legs from the plates up, and of the
    trunk, head and arms down to the pelvis where the model has them.

    Markers and plate wrenches are low-passed alike (Kristianslund et al. 2012: forces filtered
    less than the markers put artefacts into the moments). ``cutoff_hz`` None (default): the
    kinematics' markers and the ``wrenches`` stage's forces, both at the markers' cut-off (6 Hz
    in the default pipeline). A number: the raw markers and the plates low-passed at it and
    the body model rebuilt from those markers (:meth:`gaitlab.joints.JointCentres.refit`).
    What the choice costs, measured: on the synthetic walker with the lab's default noise
    (24 seeds), 6 Hz leaves the hip's peak moments 2.6–4.2 % low and the knee's 1.6–3.2 % high,
    10 Hz keeps them within −3.0…+2.1 % and −1.1…+3.7 %; on Vicon's gait-raw (50 Hz) 6 Hz
    agrees best with Plug-in Gait (hip power r 0.93–0.96; 15 Hz: 0.80–0.83).

    Body mass from the subject, else estimated from the plates over the steps (foot strike to
    foot strike) that stood wholly on them (:meth:`gaitlab.forceplates.FootWrenches.measured_steps`;
    said so in ``mass_source``). Moments per kg, internal, in the JCS (:func:`jcs_moment`);
    powers per kg; curves and peak metrics only for cycles whose stance stood on one unflagged
    plate contact.
    """
    from .body import inertial_model
    from .forceplates import estimate_body_mass, foot_wrenches
    mk = filtered_markers.markers
    P = joint_centres.poses
    if cutoff_hz is not None and cutoff_hz != filtered_markers.cutoff_hz:
        from .signal import filtered_markers as refiltered
        # the kinematics' own marker stage at this cut-off (IOR landmark names included)
        mk = refiltered(trial, cutoff_hz=cutoff_hz, max_gap_s=filtered_markers.max_gap_s,
                        fill_clusters=filtered_markers.cluster_filled is not None).markers
        P = joint_centres.refit(mk)
    if cutoff_hz is not None and cutoff_hz != wrenches.cutoff_hz:
        wrenches = foot_wrenches(trial.force_plates, mk, cutoff_hz=cutoff_hz, contacts=wrenches.contacts)
    mass, estimated = trial.subject.mass, bool(trial.subject.mass_estimated)
    events = gait_events.events
    mass_note = ""
    if mass is None:
        steps = wrenches.measured_steps(events)
        mass = estimate_body_mass(trial.force_plates, steps=steps) if steps else None
        estimated = True
        if mass is None:
            if not any(not c.flagged for c in wrenches.contacts):    # nothing to compute kinetics of
                return JointLoads(mk.time, {}, {}, {}, {}, None, float("nan"), True, [],
                                  {"": "no body mass and no usable plate contact: no kinetics"})
            raise ValueError("no body mass: the session gives none (subject.mass_kg or --mass) and no "
                             "step from one foot strike to the next stood wholly on the plates to "
                             "estimate it from")
        mass_note = (f"estimated from the plates: {mass:.1f} kg, the mean vertical force over "
                     f"{len(steps)} step(s) that stood wholly on them ({sum(b - a for a, b in steps):.2f} s)")
    params, notes = inertial_model(P, mk, body_mass=mass, sex=trial.subject.sex or "female")
    states = segment_states(P, params, rate=mk.rate)
    ground = {s: (wrenches.force[s], wrenches.free_moment[s], wrenches.cop[s]) for s in ("left", "right")}
    loads = leg_loads(states, ground)
    time = mk.time
    moments, powers, forces, valid = {}, {}, {}, {}
    for side, sg in (("left", "_l"), ("right", "_r")):
        has_events = len(events.of("foot_strike", side)) + len(events.of("foot_off", side)) > 0
        # a foot's load is known on a plate, or in swing; without events, only on a plate
        valid[side] = wrenches.measured[side] | (~stance_mask(events, side, time) if has_events else False)
        for joint, prox, dist in LEG_JOINTS:
            p, d = (prox if prox == "pelvis" else prox + sg), dist + sg
            if d not in loads.proximal or p not in states:
                continue
            F, M = loads.proximal[d]
            moments[(joint, side)] = jcs_moment(M, P.rotation[p], P.rotation[d], joint=joint, side=side) / mass
            powers[(joint, side)] = joint_power(M, states[d].omega, states[p].omega) / mass
            forces[(joint, side)] = F / mass
    residual = None
    upper = all(s in states for s in ("trunk", "pelvis", "thigh_l", "thigh_r"))
    if upper and loads.root_residual is not None:
        F_r, M_r = loads.root_residual
        c = states["pelvis"].com
        residual = {side: (M_r + np.cross(c - states["thigh" + sg].proximal, F_r)) / mass
                    for side, sg in (("left", "_l"), ("right", "_r"))}
    measured = []
    for side in ("left", "right"):
        fs, fo = events.of("foot_strike", side), events.of("foot_off", side)
        for c, (t0, t1) in enumerate(zip(fs[:-1], fs[1:]), start=1):
            off = fo[(fo > t0) & (fo < t1)]
            if off.size and time[0] <= t0 and t1 <= time[-1] and wrenches.stance_measured(side, t0, off[0]):
                measured.append((side, c, float(t0), float(off[0]), float(t1)))
    return JointLoads(time, moments, powers, forces, valid, residual, float(mass), estimated, measured, notes,
                      states, ground, mass_note)
