"""Write a complete synthetic session: the files a real lab produces, and the exact answers.

Trials (overground): ``static`` (standing on plate 2), functional trials ``func_hip``,
``func_knee``, ``func_ankle``, ``func_shoulder``, ``func_elbow`` (each joint through its range,
left then right), ``calibration`` (standing on three floor markers per foot, films), walks
``walk01``… (plates and films), ``perturbation`` (a 44.5 N forward pull at shoulder height for
0.5 s just after a toe off) and ``slip`` (the left heel slides forward on a low-friction
patch). With ``treadmill=True`` the walks are on a split-belt treadmill with one plate per belt.

Beside the session, ``truth/``: ``truth.json`` (subject, segment parameters, joint centres in
both adjacent segment frames, marker definitions, plate layout, film truth), one
``<trial>.npz`` per trial (poses, velocities, COM, angular momentum, foot and plate wrenches,
events) and ``truth_metrics.csv`` in the schema of the pipeline's ``metrics.csv``. The truth
comes from the generator's exact states, never from reading the files back.
"""
from __future__ import annotations

import csv
import io
import json
import os
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from ..io.c3d import write_c3d
from ..io.tekscan import write_asf
from ..trial import Analogs, Events, ForcePlate, Markers, PressureFrames, Subject, Trial
from . import jets as J
from .film import REGIONS, film_frames, film_layout
from .markers import marker_set
from .walker import (JOINTS, SEGMENTS, Pull, SlipSpec, Walk, WalkerParams, evaluate,
                     generate_walk, geometry, inertia, joint_rotation, pose_kinematics, dynamics,
                     standing_height, s5, clip01, leg_joint_loads, angular)

__all__ = ["LabConfig", "write_session", "wrench_channels"]

G = 9.81


@dataclass(frozen=True)
class LabConfig:
    """The lab's knobs: rates, noise, gaps, plates."""
    point_rate: float = 100.0
    analog_rate: float = 1000.0
    film_rate: float = 100.0
    marker_noise: float = 0.0005          # m, SD per coordinate
    gap_markers: int = 2                  # markers per walking trial given a gap
    gap_length: float = 0.12              # s
    dropped_frames: int = 0               # whole frames lost per walking trial
    plate_noise: float = 0.5              # N (moments: ×30 N·mm)
    #: soft-tissue artefact (m per rad; 0: none): each thigh and shank cluster marker moves on
    #: its segment by this much per radian of its two joints' flexion away from their trial means,
    #: along two directions of its own (drawn once per trial). At 0.02 a thigh marker moves ~16 mm
    #: over a walk's hip flexion and ~20 mm over its knee flexion (thigh STA in walking: 1–3 cm).
    #: A pair (left, right) gives each side its own (one thigh's clusters on softer tissue)
    soft_tissue: float | tuple[float, float] = 0.0
    n_walks: int = 3
    walk_strides: int = 4
    film_gain: float = 0.85               # film's summed force / true vertical force
    film_lag: float = 0.137               # s: the film starts this long after the capture

    def __post_init__(self):
        """Check the knobs before anything is generated: a lab that cannot be written (an analog
        rate that is not a whole multiple of the point rate: C3D stores whole analog samples per
        frame) fails here, naming the knob, not at the first file written."""
        def bad(name, why):
            raise ValueError(f"LabConfig.{name} = {getattr(self, name)!r}: {why}")
        for name in ("point_rate", "analog_rate", "film_rate", "film_gain"):
            if not getattr(self, name) > 0:
                bad(name, "must be positive")
        ratio = self.analog_rate / self.point_rate
        if ratio < 1 or abs(ratio - round(ratio)) > 1e-9:
            bad("analog_rate", f"must be a whole multiple of point_rate ({self.point_rate:g} Hz): "
                               "a C3D frame holds a whole number of analog samples")
        for name in ("marker_noise", "gap_length", "plate_noise", "film_lag"):
            if not getattr(self, name) >= 0:
                bad(name, "must not be negative")
        for name in ("gap_markers", "dropped_frames"):
            if int(getattr(self, name)) != getattr(self, name) or getattr(self, name) < 0:
                bad(name, "must be a whole number, 0 or more")
        for name in ("n_walks", "walk_strides"):
            if int(getattr(self, name)) != getattr(self, name) or getattr(self, name) < 1:
                bad(name, "must be a whole number, 1 or more")
        st = self.soft_tissue if isinstance(self.soft_tissue, tuple) else (self.soft_tissue,)
        if len(st) not in (1, 2) or not all(v >= 0 for v in st):
            bad("soft_tissue", "must be one value or a (left, right) pair, none negative")


# ------------------------------------------------------------------------------ plates

def wrench_channels(plate_type: int, force: np.ndarray, moment_centre: np.ndarray, *,
                    corners: np.ndarray, origin: np.ndarray, cal_matrix: np.ndarray | None = None,
                    moment_unit_m: float = 1e-3) -> np.ndarray:
    """Channels (n, 6) of a type 2 or 4 plate for a wrench on the body (lab frame): force (N)
    and moment about the surface centre (N·m)."""
    from ..forceplates import plate_axes
    r = plate_axes(corners)
    f_p = force @ r
    m_s = moment_centre @ r
    m_o = m_s - np.cross(f_p, origin)
    w = np.column_stack([f_p, m_o / moment_unit_m])
    if plate_type == 2:
        return w
    return w @ np.linalg.inv(cal_matrix).T


def _plate_layout(p: WalkerParams, treadmill: bool, geo) -> list[dict]:
    if treadmill:
        return [{"centre": (0.1, 0.15, 0.0), "size": (1.6, 0.28), "type": 2},
                {"centre": (0.1, -0.15, 0.0), "size": (1.6, 0.28), "type": 4}]
    sl = p.stride_length
    foot_mid = geo.heel[0] + 0.5 * (geo.mtp[0] + 0.06 - geo.heel[0]) - geo.heel[0]
    # footprints at the layout's stride: left heels at k·sl, right heels at (k + ½)·sl; plates under
    # strides 1 and 2 (each walk starts so that its own stride lands on them: write_session)
    xs = [1 * sl + foot_mid, 1.5 * sl + foot_mid, 2 * sl + foot_mid]
    return [{"centre": (x, 0.0, 0.0), "size": (0.508, 0.464), "type": t} for x, t in zip(xs, (2, 4, 2))]


def _corners(pl: dict) -> np.ndarray:
    cx, cy, _ = pl["centre"]
    hx, hy = pl["size"][0] / 2, pl["size"][1] / 2
    # C3D order: quadrants +x+y, −x+y, −x−y, +x−y of the plate frame, whose z points down:
    # with x̂ = c1 − c2 = +x lab, ẑ = x̂ × (c1 − c4) must be −z lab, so c4 is at +y ... c1 at −y
    return np.array([[cx + hx, cy - hy, 0], [cx - hx, cy - hy, 0], [cx - hx, cy + hy, 0], [cx + hx, cy + hy, 0]])


def _inside(pt: np.ndarray, pl: dict) -> np.ndarray:
    cx, cy, _ = pl["centre"]
    return (np.abs(pt[:, 0] - cx) <= pl["size"][0] / 2) & (np.abs(pt[:, 1] - cy) <= pl["size"][1] / 2)


def _plates_from_feet(times_a, foot_force, foot_cop, foot_tz, layout, rng, lab: LabConfig,
                      baseline: bool = True):
    """Per plate: the summed wrench of the feet whose COP lies on it; then raw channels with
    offsets (removed by the ZERO baseline, frames 1–5, when ``baseline``) and noise. A
    treadmill's plates are loaded from the first frame: they carry no offset and no ZERO."""
    n = len(times_a)
    cal = np.eye(6) + rng.normal(0, 0.01, (6, 6))
    cal[:3] *= 1.5
    cal[3:] *= 700.0
    origin = np.array([0.0008, -0.0012, -0.041])
    values, labels, units_, plates, truth = [], [], [], [], []
    for i, pl in enumerate(layout):
        c = _corners(pl)
        centre = c.mean(axis=0)
        F = np.zeros((n, 3))
        M = np.zeros((n, 3))
        for side in ("left", "right"):
            cop = foot_cop[side]
            on = ~np.isnan(cop[:, 0]) & _inside(np.nan_to_num(cop), pl)
            f = np.where(on[:, None], foot_force[side], 0.0)
            F += f
            M += np.where(on[:, None], np.cross(np.nan_to_num(cop) - centre, f), 0.0)
            M[:, 2] += np.where(on, foot_tz[side], 0.0)
        ptype = pl["type"]
        ch = wrench_channels(ptype, F, M, corners=c, origin=origin, cal_matrix=cal if ptype == 4 else None)
        scale_w = np.array([1, 1, 1, 30, 30, 10], float)
        offset = rng.normal(0, 3.0, 6) * scale_w if baseline else np.zeros(6)
        disturb = offset + rng.normal(0, lab.plate_noise, ch.shape) * scale_w
        ch = ch + (disturb if ptype == 2 else disturb @ np.linalg.inv(cal).T)
        values.append(ch)
        labels += [f"{a}{i + 1}" for a in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")]
        units_ += (["N"] * 3 + ["Nmm"] * 3) if ptype == 2 else ["V"] * 6
        plates.append(ForcePlate(corners=c, force=np.zeros((n, 3)), moment=np.zeros((n, 3)), cop=np.zeros((n, 3)),
                                 rate=lab.analog_rate, plate_type=ptype, index=i, channels=tuple(range(6 * i, 6 * i + 6)),
                                 origin=origin, cal_matrix=cal if ptype == 4 else None,
                                 zero=(1, 5) if baseline else (0, 0)))
        # truth: COP and free moment from the total wrench, as a plate defines them
        with np.errstate(invalid="ignore", divide="ignore"):
            cop = np.column_stack([centre[0] - M[:, 1] / F[:, 2], centre[1] + M[:, 0] / F[:, 2], np.zeros(n)])
        loaded = F[:, 2] > 0
        cop[~loaded] = np.nan
        tz = M[:, 2] - ((np.nan_to_num(cop) - centre)[:, 0] * F[:, 1] - (np.nan_to_num(cop) - centre)[:, 1] * F[:, 0])
        truth.append({"force": F, "cop": cop, "free_moment": np.where(loaded, tz, 0.0)})
    return np.hstack(values), labels, units_, plates, truth


# ------------------------------------------------------------------------------ markers

#: the joints (proximal, distal segment) whose flexion moves a thigh or shank cluster marker
#: under :attr:`LabConfig.soft_tissue`
_SOFT_TISSUE_JOINTS = {"thigh": (("pelvis", "thigh"), ("thigh", "shank")),
                       "shank": (("thigh", "shank"), ("shank", "foot"))}


def _on_soft_tissue(label: str) -> bool:
    """A thigh or shank cluster marker (LTH1, RSK3, …): on skin, not on a bony landmark; the
    markers that get gaps and soft-tissue artefact."""
    return label[1:3] in ("TH", "SK")


def _soft_tissue(kin, mset, labels, rng, amplitude) -> np.ndarray:
    """Soft-tissue displacement (n, m, 3) m, lab frame, of the thigh and shank cluster markers
    (:attr:`LabConfig.soft_tissue`): per marker, ``amplitude`` (m/rad; or (left, right)) × the
    deviation of each of its segment's two joints' flexion (rad) from its mean, along a unit
    direction of its own (in the segment frame, drawn from ``rng``: the same directions whatever
    the amplitudes)."""
    per_side = dict(zip(("l", "r"), np.broadcast_to(np.asarray(amplitude, float), (2,))))
    n = kin.R["pelvis"].shape[0]
    out = np.zeros((n, len(labels), 3))
    flexion = {}                           # (prox, dist) → deviation from its mean (n,), rad

    def deviation(prox, dist):             # rotation of dist relative to prox about their y axes
        if (prox, dist) not in flexion:
            rel = np.einsum("nji,njk->nik", kin.R[prox].v, kin.R[dist].v)
            phi = np.arctan2(rel[:, 0, 2], rel[:, 2, 2])
            flexion[prox, dist] = phi - phi.mean()
        return flexion[prox, dist]
    for j, label in enumerate(labels):
        seg = mset[label][0]
        base, sg = seg.rsplit("_", 1) if seg.endswith(("_l", "_r")) else (seg, "")
        if base not in _SOFT_TISSUE_JOINTS or not _on_soft_tissue(label):
            continue
        name = lambda s: s if s == "pelvis" else f"{s}_{sg}"  # noqa: E731
        local = np.zeros((n, 3))
        for prox, dist in _SOFT_TISSUE_JOINTS[base]:
            u = rng.normal(size=3)
            local += per_side[sg] * np.outer(deviation(name(prox), name(dist)), u / np.linalg.norm(u))
        out[:, j] = np.einsum("nij,nj->ni", kin.R[seg].v, local)
    return out


def _markers(kin, mset, rng, lab: LabConfig, *, gaps: bool):
    """Marker positions: ``clean`` (n, m, 3) m, where the segments carry them; the file's
    ``noisy`` ones, with soft tissue (if the lab has it), noise, and gaps as NaN; the gap mask;
    and the soft-tissue displacement (None without)."""
    labels = tuple(mset)
    n = kin.R["pelvis"].shape[0]
    clean = np.empty((n, len(labels), 3))
    for j, lab_ in enumerate(labels):
        seg, local = mset[lab_]
        clean[:, j] = kin.origin[seg].v + np.einsum("nij,j->ni", kin.R[seg].v, local)
    soft = _soft_tissue(kin, mset, labels, rng, lab.soft_tissue) if np.any(lab.soft_tissue) else None
    noisy = clean + (0.0 if soft is None else soft) + rng.normal(0, lab.marker_noise, clean.shape)
    gap_mask = np.zeros(clean.shape[:2], bool)
    if gaps and lab.gap_markers:
        # gaps in cluster markers only (one per chosen marker), so every segment keeps ≥ 3
        cands = [j for j, s in enumerate(labels) if _on_soft_tissue(s)]
        for j in rng.choice(cands, size=min(lab.gap_markers, len(cands)), replace=False):
            length = int(round(lab.gap_length * lab.point_rate))
            start = int(rng.integers(n // 4, max(n // 4 + 1, n - length - n // 4)))
            gap_mask[start:start + length, j] = True
        if lab.dropped_frames:
            gap_mask[rng.choice(np.arange(5, n - 5), lab.dropped_frames, replace=False)] = True
    noisy[gap_mask] = np.nan
    return labels, clean, noisy, gap_mask, soft


# ------------------------------------------------------------------------------ trials

def _walk_truth_arrays(w: Walk) -> dict:
    k = w.kin
    out = {"time": w.t, "R": np.stack([k.R[s].v for s in SEGMENTS], 1),
           "origin": np.stack([k.origin[s].v for s in SEGMENTS], 1),
           "origin_vel": np.stack([k.origin[s].d for s in SEGMENTS], 1),
           "seg_com": np.stack([w.dyn.seg_com[s].v for s in SEGMENTS], 1),
           "seg_com_vel": np.stack([w.dyn.seg_com[s].d for s in SEGMENTS], 1),
           "seg_com_acc": np.stack([w.dyn.seg_com[s].dd for s in SEGMENTS], 1),
           "omega": np.stack([w.dyn.omega[s] for s in SEGMENTS], 1),
           "alpha": np.stack([w.dyn.alpha[s] for s in SEGMENTS], 1),
           "com": w.dyn.com.v, "com_vel": w.dyn.com.d, "com_acc": w.dyn.com.dd,
           "H": w.dyn.H, "dH": w.dyn.dH, "H_seg": np.stack([w.dyn.H_seg[s] for s in SEGMENTS], 1),
           "grf": w.dyn.F, "ext_force": w.ext_force, "weight_shift_left": w.weight_shift,
           "cop_correction": w.cop_correction}
    for key, (F, M) in leg_joint_loads(w).items():      # on the distal subtree, about the joint
        out[f"joint_force_{key}"] = F
        out[f"joint_moment_{key}"] = M
    for side in ("left", "right"):
        out[f"foot_force_{side}"] = w.foot_force[side]
        out[f"foot_cop_{side}"] = w.foot_cop[side]
        out[f"foot_free_moment_{side}"] = w.foot_free_moment[side]
    return out


def _pose(times, p, geo, rel_fn, pelvis_z, *, at=(0.0, 0.0)):
    """A body posed by joint rotations ``rel_fn(t)``, its pelvis upright at ``at`` (x, y) and
    height ``pelvis_z``: its kinematics at ``times``."""
    t = J.time_jet(times)
    n = len(times)
    origin = J.const(np.tile([at[0], at[1], pelvis_z], (n, 1)))
    R = J.const(np.broadcast_to(np.eye(3), (n, 3, 3)).copy())
    return pose_kinematics(t, p, geo, pelvis_origin=origin, pelvis_R=R, rel=rel_fn(t))


def _posed(times, p, geo, params, mass, rel_fn, pelvis_z, *, at=(0.0, 0.0)):
    """:func:`_pose` and its dynamics (no external force)."""
    kin = _pose(times, p, geo, rel_fn, pelvis_z, at=at)
    return kin, dynamics(kin, params, mass, np.zeros((len(times), 3)), None)


def _functional_rel(joint: str, duration: float):
    """Joint rotations of a functional trial: left side first half, right second half."""
    z = lambda t: J.const(np.zeros(t.shape))  # noqa: E731

    def rel(t: J.Jet) -> dict:
        half = duration / 2
        out = {}
        for side, sg, t0 in (("left", "_l", 0.0), ("right", "_r", half)):
            u = clip01((t - t0 - 0.3) * (1.0 / (half - 0.6)))      # 0 → 1 over the movement
            ramp = s5(clip01(u * 8.0)) * (1.0 - s5(clip01((u - 0.875) * 8.0)))  # ease in/out
            ph = u * (2 * np.pi * 3)                                 # three cycles
            if joint == "hip":        # star arc: flexion/extension, abduction, circumduction
                flex = ramp * (np.deg2rad(25) * J.sin(ph))
                abd = ramp * (np.deg2rad(20) * J.sin(ph * 0.5) * J.sin(ph * 0.5))
                rot_ = ramp * (np.deg2rad(10) * J.cos(ph))
                out["hip" + sg] = joint_rotation(flex, abd, rot_, side=side)
            elif joint == "knee":
                out["knee" + sg] = joint_rotation(-(ramp * (np.deg2rad(40) * (1 - J.cos(ph)))), z(t), z(t), side=side)
            elif joint == "ankle":
                out["ankle" + sg] = joint_rotation(ramp * (np.deg2rad(20) * J.sin(ph)),
                                                   ramp * (np.deg2rad(8) * J.cos(ph)), z(t), side=side, hanging=False)
            elif joint == "shoulder":
                out["shoulder" + sg] = joint_rotation(ramp * (np.deg2rad(45) * (1 - J.cos(ph))),
                                                      ramp * (np.deg2rad(30) * (1 - J.cos(ph * 0.5))),
                                                      ramp * (np.deg2rad(15) * J.sin(ph)), side=side)
            elif joint == "elbow":
                out["elbow" + sg] = joint_rotation(-(ramp * (np.deg2rad(55) * (1 - J.cos(ph)))), z(t), z(t), side=side)
        return out
    return rel


def _events_of(w: Walk) -> Events:
    times, kinds, sides = [], [], []
    for side, ev in w.events.items():
        for k in ("foot_strike", "foot_off"):
            for tt in ev[k]:
                times.append(tt)
                kinds.append(k)
                sides.append(side)
    return Events(np.array(times), tuple(kinds), tuple(sides))


def _film(w_film: Walk, side: str, geo, lab: LabConfig, layout) -> PressureFrames:
    sg = "_l" if side == "left" else "_r"
    R = w_film.kin.R["foot" + sg].v
    A = w_film.kin.origin["foot" + sg].v
    cop = w_film.foot_cop[side]
    local = np.einsum("nji,nj->ni", R, np.nan_to_num(cop) - A)[:, :2]
    local[np.isnan(cop[:, 0])] = np.nan
    # foot frame → film frame handled by the layout's sensel positions (xy in the foot frame)
    fz = np.nan_to_num(w_film.foot_force[side][:, 2])
    vals = film_frames(fz, local, layout, gain=lab.film_gain)
    return PressureFrames(vals, pitch=layout.pitch, rate=lab.film_rate, side=side, mask=layout.mask)


def _balance_truth(w: Walk, we: Walk, strike_t: np.ndarray, mass: float, trial: str, at_strike: dict,
                   stride_by_side: dict, ground_velocity: float = 0.0) -> list[dict]:
    """Exact foot-placement limits and margins of stability, defined as the balance stage
    defines them (METHODS §8, Hof et al. 2005) but from the walker's exact COM, H, foot loads,
    COPs, markers and events: per leading foot strike, the sagittal limit over the double
    support with the exact weight shift G = Fz_lead / (Fz_lead + Fz_trail), as % of stride from
    the trailing foot's own placement, and the frontal limit over the first half of the
    following swing, as % of step width; per foot strike the AP (heel) and ML (MT5) margins,
    with the leg length the stage uses when none is given (the hip centres' 95th-percentile
    height). ``we`` is the walker evaluated at ``strike_t``, ``at_strike`` the HEE and MT5
    markers there (label → (len(strike_t), 3) m); numbering as the stage's. On a treadmill
    (``ground_velocity``: the belt's, m/s along x) the COM's velocity, and positions at
    different times, are taken in the belt's frame, as the stage takes them; the sagittal limit
    is reported in the lab at the other foot's toe off."""
    from ..balance import extrapolated_com, placement_limit_frontal, placement_limit_sagittal
    t = w.t
    com, com_acc, H = w.dyn.com.v, w.dyn.com.dd, w.dyn.H
    force = {s: np.nan_to_num(w.foot_force[s]) for s in ("left", "right")}
    total = force["left"] + force["right"]
    other = {"left": "right", "right": "left"}
    hips = np.concatenate([w.kin.origin[s].v[:, 2] for s in ("thigh_l", "thigh_r")])
    leg = float(np.percentile(hips, 95))

    vg = float(ground_velocity)
    com_g = com - vg * t[:, None] * np.array([1.0, 0.0, 0.0])     # the COM in the belt's frame

    def cop(side, when):
        p = np.array([np.interp(when, t, w.foot_cop[side][:, k]) for k in range(3)])
        p[0] -= vg * when
        return p

    rows = []
    for side in ("left", "right"):
        S = side[0].upper()
        fs, fo = w.events[side]["foot_strike"], w.events[side]["foot_off"]
        cfs, cfo = w.events[other[side]]["foot_strike"], w.events[other[side]]["foot_off"]
        for c, t0 in enumerate(fs, start=1):
            if not (t[0] <= t0 <= t[-1]):
                continue
            if t[0] + 0.05 <= t0 <= t[-1] - 0.05:
                i = int(np.flatnonzero(np.isclose(strike_t, t0))[0])
                xi = extrapolated_com(we.dyn.com.v[i:i + 1], we.dyn.com.d[i:i + 1] - [vg, 0.0, 0.0],
                                      leg_length=leg)[0]
                lat = at_strike[f"{S}MT5"][i, 1]
                rows += [dict(trial=trial, side=side, cycle=c, metric="mos_ap", unit="m",
                              value=float(at_strike[f"{S}HEE"][i, 0] - xi[0])),
                         dict(trial=trial, side=side, cycle=c, metric="mos_ml", unit="m",
                              value=float(lat - xi[1] if side == "left" else xi[1] - lat))]
            c_off = cfo[(cfo > t0) & (cfo <= t[-1])]
            if not c_off.size:
                continue
            c_off = float(c_off[0])
            trail = other[side]
            F1, F2 = cop(trail, t0), cop(side, c_off)
            if not (np.isfinite(F1).all() and np.isfinite(F2).all()):
                continue
            with np.errstate(invalid="ignore", divide="ignore"):
                Gt = np.clip(np.nan_to_num(force[side][:, 2] / (force[side][:, 2] + force[trail][:, 2])), 0, 1)
            lim = placement_limit_sagittal(t, mass=mass, com=com_g, com_acc=com_acc, H=H, force=total,
                                           cop_trailing_hs=F1, weight_shift=Gt, strike=t0, toe_off=c_off)
            rows += [dict(trial=trial, side=side, cycle=c, metric="placement_limit_sagittal", unit="m",
                          value=float(lim + vg * c_off)),
                     dict(trial=trial, side=side, cycle=c, metric="placement_margin_sagittal", unit="m",
                          value=float(F2[0] - lim))]
            prev_off = fo[fo < t0]
            stride = stride_by_side.get(side)
            if prev_off.size and stride:
                ref = cop(trail, prev_off[-1])
                if np.isfinite(ref[0]):
                    rows += [dict(trial=trial, side=side, cycle=c, metric="placement_limit_sagittal_pct_stride",
                                  unit="%", value=float(100 * (lim - ref[0]) / stride)),
                             dict(trial=trial, side=side, cycle=c, metric="placement_sagittal_pct_stride",
                                  unit="%", value=float(100 * (F2[0] - ref[0]) / stride))]
            t_next = cfs[cfs > c_off]
            if t_next.size and t_next[0] <= t[-1]:
                ms = 0.5 * (c_off + t_next[0])
                limy = placement_limit_frontal(t, mass=mass, com=com, com_acc=com_acc, H=H, force=force[side],
                                               toe_off=c_off, mid_swing=ms)
                width = F2[1] - F1[1]
                rows += [dict(trial=trial, side=side, cycle=c, metric="placement_limit_frontal", unit="m", value=limy),
                         dict(trial=trial, side=side, cycle=c, metric="placement_limit_frontal_pct_step_width",
                              unit="%", value=float(100 * (limy - F1[1]) / width))]
    return rows


def _walk_exact(folder: Path, name: str, pw: WalkerParams, lab: LabConfig, layout: list[dict], strides: int,
                slip, pull, films: bool, x_start: float = 0.0) -> dict:
    """Everything of a walking trial that needs no random numbers: the walk at the capture
    rate, the loads of the feet on the plates (``layout``) at the analog rate, its films
    (written to ``folder``), its heel positions at each foot strike and its truth metrics (run
    in a worker process; the noise is added afterwards, in order). The first left heel strike
    is at ``x_start`` (m)."""
    from threadpoolctl import threadpool_limits
    with threadpool_limits(limits=1):
        return _walk_exact_1(folder, name, pw, lab, layout, strides, slip, pull, films, x_start)


def _plate_stances(w: Walk, layout: list[dict], ratio: int, n_analog: int, *, margin: float = 0.1) -> np.ndarray:
    """Which analog samples (n_analog,) bool lie in a stance of a foot that may touch a plate:
    each run of loaded marker frames whose COP comes within ``margin`` (m) of a plate, from the
    unloaded frame before it to the one after (which bracket its strike and off). A COP on a
    plate between two marker frames but ``margin`` away at both would move faster than
    ``margin`` per frame interval (10 m/s at 100 Hz): the feet never do."""
    keep = np.zeros(n_analog, bool)
    n = len(w.t)
    for side in ("left", "right"):
        loaded = ~np.isnan(w.foot_cop[side][:, 0])
        cop = np.nan_to_num(w.foot_cop[side])
        near = np.zeros(n, bool)
        for pl in layout:
            near |= loaded & _inside(cop, dict(pl, size=(pl["size"][0] + 2 * margin, pl["size"][1] + 2 * margin)))
        edges = np.flatnonzero(np.diff(np.concatenate([[0], loaded.astype(np.int8), [0]])))
        for a, b in zip(edges[::2], edges[1::2]):            # loaded frames a … b − 1
            if near[a:b].any():
                keep[max(a - 1, 0) * ratio:min(b * ratio + 1, n_analog)] = True
    return keep


def _walk_exact_1(folder, name, pw, lab, layout, strides, slip, pull, films, x_start) -> dict:
    geo = geometry(pw)
    segp = inertia(pw, geo)
    mass = sum(sp.mass for sp in segp.values())
    ratio = int(round(lab.analog_rate / lab.point_rate))
    dur = strides * pw.stride_time
    w = generate_walk(pw, duration=dur, rate=lab.point_rate, slip=slip, pull=pull, x_start=x_start)
    c = w.pelvis_coeffs
    grid = (pw, geo, segp, mass, c["t0"], c["period"], c["x"], c["y"], c["z"])
    # the feet's loads at the analog rate, where a plate may see them: the walker evaluated in
    # the stances near a plate only (zero load elsewhere, which no plate measures)
    ta = np.arange(len(w.t) * ratio) / lab.analog_rate
    sel = _plate_stances(w, layout, ratio, len(ta))
    wa = evaluate(*grid, ta[sel], slip, pull, x_start)
    loads = {"foot_force": {}, "foot_cop": {}, "foot_free_moment": {}}
    for key, fill in (("foot_force", 0.0), ("foot_cop", np.nan), ("foot_free_moment", 0.0)):
        for side, part in getattr(wa, key).items():
            a = np.full((len(ta),) + part.shape[1:], fill)
            a[sel] = part
            loads[key][side] = a
    out = {"walk": w, "analog_time": ta, **loads, "films": None, "film_arrays": {}}
    if films:
        n_f = int(np.floor((dur - lab.film_lag) * lab.film_rate))
        tf = lab.film_lag + np.arange(n_f) / lab.film_rate
        wf = evaluate(*grid, tf, slip, pull, x_start)
        out["films"] = {}
        for side in ("left", "right"):
            fname = f"{name}_{side[0].upper()}.asf"
            write_asf(_film(wf, side, geo, lab, film_layout(geo, side)), folder / fname,
                      comment=f"synthetic {side} film of {name}")
            out["films"][side] = fname
        out["film_arrays"]["film_time"] = tf
        for side in ("left", "right"):
            out["film_arrays"][f"film_fz_{side}"] = np.nan_to_num(wf.foot_force[side][:, 2])
            out["film_arrays"][f"film_cop_{side}"] = wf.foot_cop[side]
    # heel and MT5 markers at every foot strike, in one evaluation of the walker at those times
    strike_t = np.concatenate([w.events[sd]["foot_strike"] for sd in ("left", "right")])
    we = evaluate(*grid, strike_t, slip, pull, x_start)
    mset = marker_set(geo, pw.height)
    at_strike = {}
    for label in ("LHEE", "RHEE", "LMT5", "RMT5"):
        seg, local = mset[label]
        at_strike[label] = we.kin.origin[seg].v + np.einsum("nij,j->ni", we.kin.R[seg].v, local)
    index = {float(t): i for i, t in enumerate(strike_t)}
    vg = -pw.speed if pw.treadmill else 0.0        # the belt carries the stance foot backwards
    spatio = _spatiotemporal(w, name, lambda side, t: at_strike[f"{side[0].upper()}HEE"][index[float(t)]],
                             ground_velocity=vg)
    strides = {}
    for r in spatio:
        if r["metric"] == "stride_length":
            strides.setdefault(r["side"], []).append(r["value"])
    strides = {sd: float(np.mean(v)) for sd, v in strides.items()}
    out["metrics"] = (spatio + _rcof_truth(w, mass, name)
                      + _balance_truth(w, we, strike_t, mass, name, at_strike, strides, ground_velocity=vg))
    return out


def _pool(jobs: int | None):
    """A process pool of ``jobs`` workers (default: the machine's cores, at most 4), or None
    where only one would run or processes cannot be forked."""
    import multiprocessing as mp
    n = min(4, os.cpu_count() or 1) if jobs is None else int(jobs)
    if n <= 1 or "fork" not in mp.get_all_start_methods():
        return None
    from concurrent.futures import ProcessPoolExecutor
    return ProcessPoolExecutor(max_workers=n, mp_context=mp.get_context("fork"))


def _spatiotemporal(w: Walk, trial: str, heel_at, ground_velocity: float = 0.0) -> list[dict]:
    """Exact spatiotemporal values per side and cycle (a cycle runs from one foot strike to the
    next of the same side, numbered from 1 within the trial), defined as gaitlab measures them:
    lengths and widths between the heel markers at the exact strike times (``heel_at(side, t)``
    evaluates the walker there), on a treadmill (``ground_velocity``: the belt's, m/s along x)
    in the belt's frame."""
    rows = []
    ev = w.events

    def heel(side, t):                             # in the ground's (the belt's) frame
        h = np.array(heel_at(side, t), float)
        h[0] -= ground_velocity * t
        return h

    for side, other in (("left", "right"), ("right", "left")):
        strikes = ev[side]["foot_strike"]
        for k, (t0, t1) in enumerate(zip(strikes[:-1], strikes[1:]), start=1):
            c_on = ev[other]["foot_strike"][(ev[other]["foot_strike"] > t0) & (ev[other]["foot_strike"] < t1)]
            offs = ev[side]["foot_off"][(ev[side]["foot_off"] > t0) & (ev[side]["foot_off"] < t1)]
            c_off = ev[other]["foot_off"][(ev[other]["foot_off"] > t0) & (ev[other]["foot_off"] < t1)]
            if t1 > w.t[-1] or not (c_on.size and offs.size and c_off.size):
                continue
            h1, hc = heel(side, t1), heel(other, c_on[0])
            h0 = heel(side, t0)
            vals = {"walking_speed": (abs(h1[0] - h0[0]) / (t1 - t0), "m/s"), "cadence": (120.0 / (t1 - t0), "steps/min"),
                    "stride_length": (abs(h1[0] - h0[0]), "m"), "step_length": (abs(h1[0] - hc[0]), "m"),
                    "step_width": (abs(h1[1] - hc[1]), "m"), "stance_percent": (100 * (offs[0] - t0) / (t1 - t0), "%"),
                    "double_support_percent": (100 * ((c_off[0] - t0) + (offs[0] - c_on[0])) / (t1 - t0), "%"),
                    "opposite_foot_off_percent": (100 * (c_off[0] - t0) / (t1 - t0), "%"),
                    "opposite_foot_strike_percent": (100 * (c_on[0] - t0) / (t1 - t0), "%")}
            rows += [dict(trial=trial, side=side, cycle=k, metric=m, value=v, unit=u) for m, (v, u) in vals.items()]
    return rows


def _rcof_truth(w: Walk, mass: float, trial: str, *, threshold_bw: float = 0.1) -> list[dict]:
    """Exact loading and push-off RCOF peaks of every stance, defined as gaitlab measures them
    (:func:`gaitlab.balance.rcof_peaks` of the foot's exact ground reaction at the marker
    times, RCOF where Fz ≥ ``threshold_bw`` of body weight), numbered by the stance's foot
    strike within the trial as the balance stage numbers them."""
    from ..balance import rcof, rcof_peaks
    rows = []
    for side in ("left", "right"):
        r = rcof(np.nan_to_num(w.foot_force[side]), threshold=threshold_bw * mass * G)
        fs, fo = w.events[side]["foot_strike"], w.events[side]["foot_off"]
        for c, t0 in enumerate(fs, start=1):
            off = fo[fo > t0]
            if not off.size or t0 < w.t[0] or off[0] > w.t[-1]:
                continue
            lp, pp = rcof_peaks(r, w.t, t0, off[0])
            rows += [dict(trial=trial, side=side, cycle=c, metric="peak_rcof_loading", value=lp, unit="1"),
                     dict(trial=trial, side=side, cycle=c, metric="peak_rcof_pushoff", value=pp, unit="1")]
    return rows


def write_session(folder: str | os.PathLike, *, seed: int = 0, treadmill: bool = False,
                  params: WalkerParams | None = None, lab: LabConfig | None = None,
                  subject_id: str = "SYN01", session_id: str | None = None,
                  special_trials: bool = True, jobs: int | None = None) -> Path:
    """Write a synthetic session into ``folder`` and its truth into ``folder/truth``.

    Deterministic: the same arguments give byte-identical files, with any number of ``jobs``
    (worker processes for the walking trials' exact states; default: the machine's cores, at
    most 4; 1: none). The workers draw no random numbers: the noise is added here, trial by
    trial, in one stream; and linear algebra runs on one thread per process, so that its
    rounding does not depend on the machine's core count.
    """
    from concurrent.futures import ThreadPoolExecutor

    from threadpoolctl import threadpool_limits
    with threadpool_limits(limits=1):
        pool = _pool(jobs)
        # files are written by a thread while the next trial is computed (C3D encoding and
        # zlib release the interpreter; what is written does not depend on the order)
        writer = ThreadPoolExecutor(max_workers=1)
        try:
            return _write_session(folder, seed=seed, treadmill=treadmill, params=params, lab=lab,
                                  subject_id=subject_id, session_id=session_id,
                                  special_trials=special_trials, pool=pool, writer=writer)
        finally:
            writer.shutdown()
            if pool is not None:
                pool.shutdown(cancel_futures=True)


def _write_session(folder, *, seed, treadmill, params, lab, subject_id, session_id, special_trials,
                   pool, writer) -> Path:
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    tdir = folder / "truth"
    tdir.mkdir(exist_ok=True)
    rng = np.random.default_rng(seed)
    p = params or WalkerParams(treadmill=treadmill)
    if treadmill and not p.treadmill:
        p = replace(p, treadmill=True)
    lab = lab or LabConfig()
    geo = geometry(p)
    segp = inertia(p, geo)
    mass = sum(sp.mass for sp in segp.values())
    mset = marker_set(geo, p.height)
    layout = _plate_layout(p, treadmill, geo)
    subject = Subject(id=subject_id, mass=round(mass, 6), height=p.height, sex=p.sex)
    metrics: list[dict] = []
    trials_toml: list[tuple[str, str, str, dict]] = []
    written = []
    z_stand = standing_height(geo)
    films_truth = {}

    def write_trial(name, kind, kin, times, analog, plates, events, truth_arrays, films=None, gaps=False,
                    fixed=None):
        labels, clean, noisy, gap_mask, soft = _markers(kin, mset, rng, lab, gaps=gaps)
        if fixed:                      # markers fixed in the lab (the floor markers), with noise
            pts = np.array(list(fixed.values()))
            labels = labels + tuple(fixed)
            clean = np.concatenate([clean, np.broadcast_to(pts, (len(times),) + pts.shape)], axis=1)
            noisy = np.concatenate([noisy, pts + rng.normal(0, lab.marker_noise, (len(times),) + pts.shape)], axis=1)
            gap_mask = np.concatenate([gap_mask, np.zeros((len(times), len(pts)), bool)], axis=1)
        trial = Trial(markers=Markers(labels, noisy, lab.point_rate, 1), analogs=analog,
                      force_plates=tuple(plates), events=events, subject=subject, name=name, kind=kind)
        written.append(writer.submit(write_c3d, trial, folder / f"{name}.c3d"))
        pressure = {}
        for side, film in (films or {}).items():
            if isinstance(film, str):          # written already, by the walk's worker
                pressure[side] = film
                continue
            fname = f"{name}_{side[0].upper()}.asf"
            if pool is not None:               # formatting text is slow: let a worker do it
                written.append(pool.submit(write_asf, film, folder / fname, comment=f"synthetic {side} film of {name}"))
            else:
                write_asf(film, folder / fname, comment=f"synthetic {side} film of {name}")
            pressure[side] = fname
        truth_arrays = dict(truth_arrays)
        truth_arrays["markers_clean"] = clean
        truth_arrays["marker_labels"] = np.array(labels)
        truth_arrays["marker_gaps"] = gap_mask
        if soft is not None:
            truth_arrays["marker_soft_tissue"] = soft if not fixed else np.concatenate(
                [soft, np.zeros((len(times), len(fixed), 3))], axis=1)
        # uncompressed: the truth's float64 arrays deflate by only ~30 %, and deflating them was
        # 2.3 s of CPU in the default session (45 MB of truth instead of 20)
        written.append(writer.submit(np.savez, tdir / f"{name}.npz", **truth_arrays))
        trials_toml.append((name, f"{name}.c3d", kind, pressure))
        dur = len(times) / lab.point_rate
        metrics.append(dict(trial=name, side="", cycle="", metric="trial_duration", value=dur, unit="s"))
        seen = ~gap_mask.all(axis=0)
        metrics.append(dict(trial=name, side="", cycle="", metric="marker_gap_fraction",
                            value=float(gap_mask[:, seen].mean()), unit="1"))
        return trial

    def plate_metrics(name, ptruth):
        for i, tr in enumerate(ptruth):
            metrics.append(dict(trial=name, side="", cycle="", metric=f"peak_vertical_force_plate{i + 1}",
                                value=float(tr["force"][:, 2].max(initial=0.0)), unit="N"))

    def plates_arrays(ptruth):
        out = {}
        for i, tr in enumerate(ptruth):
            out[f"plate{i + 1}_force"] = tr["force"]
            out[f"plate{i + 1}_cop"] = tr["cop"]
            out[f"plate{i + 1}_free_moment"] = tr["free_moment"]
        return out

    ratio = int(round(lab.analog_rate / lab.point_rate))

    # the walking trials: several walks at slightly different speeds (cadence kept), as a subject
    # varies, and the special trials; their exact states are computed in worker processes
    # (longest first) while the standing trials are written. Each overground walk starts where
    # its own stride puts its heels on the plates as the layout's stride does at the middle
    # plate (as a lab moves a subject's start line until they strike the plates cleanly): from
    # one start the steps of a walk 0.05 m/s faster land 5 cm further per stride, 10 cm by the
    # third plate
    speeds = [p.speed + 0.05 * (k - (lab.n_walks - 1) / 2) for k in range(lab.n_walks)]
    specs = []
    for k, v in enumerate(speeds):
        pw = replace(p, speed=v)
        x0 = 0.0 if treadmill else 1.5 * (p.stride_length - pw.stride_length)
        specs.append(dict(name=f"walk{k + 1:02d}", kind="walk", strides=lab.walk_strides, pw=pw,
                          slip=None, pull=None, films=True, gaps=True, x_start=x0))
    slip = pull = None
    if special_trials and not treadmill:
        T = p.stride_time
        t_off = 2 * T + 0.5 * T + p.stance_fraction * T - T   # a right toe off in stride 2
        pull = Pull(force=(44.5, 0.0, 0.0), start=t_off + 0.03, duration=0.5,
                    point=(0.0, 0.0, geo.lengths["trunk"] - 0.03 * p.height))
        slip = SlipSpec(side="left", stride=3, distance=0.25, onset=0.03, duration=0.25)
        specs += [dict(name="perturbation", kind="perturbation", strides=8, pw=p, slip=None, pull=pull,
                       films=False, gaps=False, x_start=0.0),
                  dict(name="slip", kind="slip", strides=6, pw=p, slip=slip, pull=None, films=False, gaps=False,
                       x_start=0.0)]
    pending = {}
    order = sorted(specs, key=lambda sp: -sp["strides"])

    def exact_args(spec):              # _walk_exact's arguments for one trial
        return (folder, spec["name"], spec["pw"], lab, layout, spec["strides"], spec["slip"], spec["pull"],
                spec["films"], spec["x_start"])
    if pool is not None:
        # all but the shortest go to the workers; the shortest is computed here once the
        # standing trials are written, so that no core idles while the last trial is computed
        for spec in order[:-1]:
            pending[spec["name"]] = pool.submit(_walk_exact, *exact_args(spec))

    # ---- static: standing still on plate 2 (both feet), 3 s
    def standing(name, kind, duration, films_fn=None):
        n = int(round(duration * lab.point_rate))
        times = np.arange(n) / lab.point_rate
        ta = np.arange(n * ratio) / lab.analog_rate
        centre = np.array(layout[min(1, len(layout) - 1)]["centre"])
        x_off = centre[0] - (geo.heel[0] + geo.mtp[0]) / 2 + 0.045 * p.height
        kin, dyn = _posed(times, p, geo, segp, mass, lambda t: {}, z_stand,
                          at=(x_off, centre[1] if not treadmill else 0.0))
        # each foot carries half the weight, COP under its ankle (the net COP under the COM);
        # the body is still, so each analog sample holds its marker frame's values
        com = np.repeat(dyn.com.v, ratio, axis=0)
        foot_force, foot_cop, foot_tz = {}, {}, {}
        for side, sg in (("left", "_l"), ("right", "_r")):
            foot_force[side] = np.repeat(dyn.F, ratio, axis=0) / 2
            c = np.repeat(kin.origin["foot" + sg].v, ratio, axis=0)
            c[:, 0] = com[:, 0]
            c[:, 2] = 0.0
            foot_cop[side] = c
            foot_tz[side] = np.zeros(len(ta))
        # the subject stands on the plate from the first frame: the lab zeroed it before
        vals, labs, uns, plates, ptruth = _plates_from_feet(ta, foot_force, foot_cop, foot_tz, layout, rng, lab,
                                                             baseline=False)
        analog = Analogs(tuple(labs), vals, tuple(uns), lab.analog_rate)
        arrays = {"time": times, "R": np.stack([kin.R[s].v for s in SEGMENTS], 1),
                  "origin": np.stack([kin.origin[s].v for s in SEGMENTS], 1), "com": dyn.com.v,
                  "H": dyn.H, "grf": dyn.F, **plates_arrays(ptruth)}
        films = films_fn(kin, dyn) if films_fn else None
        # the three floor markers under each foot (digitised before the subject stood on them)
        fixed = {f"FLOOR_{side[0].upper()}{k + 1}": pt for side, pts in floor_markers.items()
                 for k, pt in enumerate(pts)} if films_fn else None
        write_trial(name, kind, kin, times, analog, plates, Events(), arrays, films=films, fixed=fixed)
        plate_metrics(name, ptruth)

    standing("static", "static", 3.0)

    # ---- functional trials (no plate loaded: the subject holds a frame)
    for joint in ("hip", "knee", "ankle", "shoulder", "elbow"):
        dur = 10.0
        n = int(round(dur * lab.point_rate))
        times = np.arange(n) / lab.point_rate
        # the subject holds a frame: no loads to compute, only the poses and their ω
        kin = _pose(times, p, geo, _functional_rel(joint, dur), z_stand + 0.05)
        arrays = {"time": times, "R": np.stack([kin.R[s].v for s in SEGMENTS], 1),
                  "origin": np.stack([kin.origin[s].v for s in SEGMENTS], 1),
                  "omega": np.stack([angular(kin.R[s])[0] for s in SEGMENTS], 1)}
        write_trial(f"func_{joint}", "functional", kin, times, None, [], Events(), arrays)

    # ---- calibration: standing on three floor markers under each foot
    floor_markers = {}

    def cal_films(kin, dyn):
        films = {}
        n_f = int(round(3.0 * lab.film_rate))
        for side, sg in (("left", "_l"), ("right", "_r")):
            lay = film_layout(geo, side)
            pts_foot = np.array([[geo.heel[0] + 0.03, 0.0], [geo.mtp[0] - 0.01, 0.025], [geo.mtp[0] - 0.01, -0.025]])
            R0 = kin.R["foot" + sg].v[0]
            A0 = kin.origin["foot" + sg].v[0]
            lab_pts = A0 + np.column_stack([pts_foot, np.full(3, -geo.ankle_height)]) @ R0.T
            lab_pts[:, 2] = 0.0
            floor_markers[side] = lab_pts
            base = film_frames(np.full(n_f, dyn.F[0, 2] / 2), np.tile([[0.06, 0.0]], (n_f, 1)), lay, gain=lab.film_gain)
            spikes = np.zeros(lay.mask.shape)
            for q in pts_foot:
                d2 = ((lay.xy - q) ** 2).sum(-1)
                spikes += np.exp(-0.5 * d2 / 0.004 ** 2)
            spikes *= lay.mask
            peak = 8.0 * base.max()
            vals = 0.15 * base + (peak * spikes / spikes.max())[None].astype(np.float32)
            films[side] = PressureFrames(vals.astype(np.float32), pitch=lay.pitch, rate=lab.film_rate,
                                         side=side, mask=lay.mask)
            films_truth[f"calibration_{side}"] = {"floor_markers_lab": lab_pts.tolist(),
                                                  "floor_markers_foot": pts_foot.tolist()}
        return films

    standing("calibration", "calibration", 3.0, films_fn=cal_films)

    # ---- walks: exact states in worker processes (and here), noise here in a fixed order
    def exact(spec):
        return _walk_exact(*exact_args(spec))

    done = {order[-1]["name"]: exact(order[-1])} if pool is not None else {}

    def walk_trial(spec):
        name = spec["name"]
        fut = pending.get(name)
        pre = fut.result() if fut is not None else done.pop(name) if name in done else exact(spec)
        w = pre["walk"]
        vals, labs, uns, plates, ptruth = _plates_from_feet(pre["analog_time"], pre["foot_force"], pre["foot_cop"],
                                                             pre["foot_free_moment"], layout, rng, lab,
                                                             baseline=not treadmill)
        analog = Analogs(tuple(labs), vals, tuple(uns), lab.analog_rate)
        arrays = _walk_truth_arrays(w)
        arrays["analog_time"] = pre["analog_time"]           # the plates' truth is at these times
        arrays.update(plates_arrays(ptruth))
        for side in ("left", "right"):
            for k in ("foot_strike", "foot_off"):
                arrays[f"event_{side}_{k}"] = w.events[side][k]
        if pre["films"] is not None:
            films_truth[name] = {"lag_s": lab.film_lag, "gain": lab.film_gain}
            arrays.update(pre["film_arrays"])
        write_trial(name, spec["kind"], w.kin, w.t, analog, plates, _events_of(w), arrays, films=pre["films"],
                    gaps=spec["gaps"])
        plate_metrics(name, ptruth)
        metrics.extend(pre["metrics"])
        return w

    # in the order the exact states come back (longest first), so that the last trial to be
    # noised and written is the last one computed; session.toml and the truth's metrics are put
    # back in the trials' own order below
    for spec in order:
        walk_trial(spec)
    walks = [sp["name"] for sp in specs]
    rank = {name: i for i, name in enumerate([tr[0] for tr in trials_toml if tr[0] not in walks] + walks)}
    trials_toml.sort(key=lambda tr: rank[tr[0]])
    for f in written:
        f.result()                         # a failed write raises here
    if slip is not None:
        metrics.append(dict(trial="slip", side="left", cycle="", metric="slip_distance", value=slip.distance, unit="m"))
        metrics.append(dict(trial="slip", side="left", cycle="", metric="peak_slip_velocity",
                            value=1.875 * slip.distance / slip.duration, unit="m/s"))
        films_truth["perturbation"] = {"pull": asdict(pull)}
        films_truth["slip"] = {"slip": asdict(slip), "onset_time_s": 3 * p.stride_time + slip.onset}

    # ---- session.toml and truth
    lines = ['# synthetic session written by gaitlab.synth (truth in truth/)', '[subject]',
             f'id = "{subject_id}"', f"mass_kg = {subject.mass!r}", f"height_m = {p.height!r}",
             f'sex = "{p.sex}"', "", "[session]", f'id = "{session_id or ("treadmill" if treadmill else "overground")}"',
             'body_model = "cluster13"', 'vertical = "+Z"', 'forward = "+X"', ""]
    for name, file, kind, pressure in trials_toml:
        lines += ["[[trials]]", f'name = "{name}"', f'file = "{file}"', f'kind = "{kind}"']
        if pressure:
            lines.append("pressure = { " + ", ".join(f'{k} = "{v}"' for k, v in pressure.items()) + " }")
        lines.append("")
    (folder / "session.toml").write_text("\n".join(lines))
    for seg in SEGMENTS:
        base = seg.rsplit("_", 1)[0] if seg.endswith(("_l", "_r")) else seg
        side = {"_l": "left", "_r": "right"}.get(seg[-2:], "")
        # joint centre to joint centre, as the kinematics measure it (the forearm: elbow to
        # wrist; its inertial segment includes the hand)
        length = 0.146 * p.height if base == "forearm" else geo.lengths[base]
        metrics.append(dict(trial="", side=side, cycle="", metric=f"segment_length_{base}",
                            value=float(length), unit="m"))
    metrics.sort(key=lambda r: rank.get(r["trial"], len(rank)))       # stable: trial by trial
    _write_metrics(tdir / "truth_metrics.csv", metrics, subject_id, session_id or ("treadmill" if treadmill else "overground"))
    truth = {
        "subject": {"id": subject_id, "mass_kg": mass, "height_m": p.height, "sex": p.sex},
        "walker": asdict(p), "lab": asdict(lab), "segments": list(SEGMENTS),
        "segment_parameters": {s: {"mass": sp.mass, "com": sp.com.tolist(), "inertia": sp.inertia.tolist(),
                                   "length": sp.length} for s, sp in segp.items()},
        "joint_centres": _joint_centres(geo),
        "markers": {k: {"segment": s, "local": v.tolist()} for k, (s, v) in mset.items()},
        "plates": [{"corners": _corners(pl).tolist(), "type": pl["type"]} for pl in layout],
        "films": films_truth,
        "film_layout": {side: {"film_to_foot": film_layout(geo, side).film_to_foot.tolist(),
                               "regions": {r: list(film_layout(geo, side).centres[r]) for r in REGIONS}}
                        for side in ("left", "right")},
        "frames": "lab: +x walking, +y left, +z up; segment frames: x anterior, y left, z proximal "
                  "(foot, toes: x along the foot); origins at the proximal joint centre",
    }
    (tdir / "truth.json").write_text(json.dumps(truth, indent=1, sort_keys=True))
    return folder


def _joint_centres(geo) -> dict:
    """Each joint centre in its proximal and distal segment frames (m)."""
    L = geo.lengths
    prox = {"lumbar": geo.lumbar, "neck": geo.neck, "hip_l": geo.hjc["left"], "hip_r": geo.hjc["right"],
            "knee_l": [0, 0, -L["thigh"]], "knee_r": [0, 0, -L["thigh"]],
            "ankle_l": [0, 0, -L["shank"]], "ankle_r": [0, 0, -L["shank"]],
            "mtp_l": geo.mtp, "mtp_r": geo.mtp, "shoulder_l": geo.shoulder["left"],
            "shoulder_r": geo.shoulder["right"], "elbow_l": [0, 0, -L["upper_arm"]],
            "elbow_r": [0, 0, -L["upper_arm"]]}
    return {j: {"proximal": JOINTS[j][0], "distal": JOINTS[j][1], "in_proximal": list(map(float, prox[j])),
                "in_distal": [0.0, 0.0, 0.0]} for j in JOINTS}


def _write_metrics(path: Path, rows: list[dict], subject: str, session: str) -> None:
    cols = ["subject", "session", "trial", "side", "cycle", "metric", "value", "unit"]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({"subject": subject, "session": session, **{k: r.get(k, "") for k in cols[2:]},
                    "value": repr(float(r["value"]))})
    path.write_text(buf.getvalue())
