"""The walker's legs: people's mean flexion, minimally corrected into one consistent gait.

People's mean hip, knee and ankle flexion over the stride (:data:`PEOPLE_FLEXION`, Schwartz et
al. 2008, free speed) put on the walker's segments almost walk: the foot lies flat in
mid-stance within ~3° and the pelvis moves on at ±3.5 % of its speed over a planted ankle. But
mean curves smear each person's events, so in double support the two legs disagree about the
pelvis height by 1–4 cm, and at the events the chain's velocities do not fit a planted foot
(at heel strike the leg's reach is still growing). :func:`people_gait` solves for the nearest
consistent gait, by least squares over one stride (:class:`PeopleGait`):

- unknowns: Fourier corrections (:data:`HARMONICS`) of one leg's thigh angle (from the vertical,
  in the leg's plane, distal end forward positive), knee flexion and foot pitch (toes up), and
  the hip midpoint's sagittal path (forward beyond the walking speed, and height; even
  harmonics only: the other leg does the same half a stride later, mirrored);
- the stance foot planted: its heel point on the footprint from heel strike to
  :data:`HEEL_OFF` of the cycle, its MTP joint on the floor from :data:`FOOT_FLAT` to toe off
  (heel rocker, foot flat, forefoot rocker; the heel lands moving, as people's does, and
  settles within a few per cent of the cycle);
- the centre of pressure of the whole body's sagittal dynamics (these legs, and the pelvis,
  trunk, head and arms as :func:`~gaitlab.synth.walker.upper_rotations` moves them) on the
  feet's nominal heel-to-toe path (:func:`~gaitlab.synth.walker.nominal_cop_local`), shared by
  the weight shift of :func:`~gaitlab.synth.walker._weight_shift`;
- the angles near people's, the corrections smooth and their high harmonics small
  (:data:`W_HI`), the pelvis's accelerations small, the swing foot at least 1 cm above the floor
  and the knee at least 3° flexed;
- the vertical ground reaction not rising just before each heel strike (:data:`W_FZ`): people's
  push-off force peaks in terminal stance with a flat top, before the other foot strikes.

The walker (:mod:`gaitlab.synth.walker`) takes its feet and its pelvis height from the
solution; its own solves then place the pelvis horizontally and laterally so that the COP is
exactly on the nominal path, and its inverse kinematics hang the legs from the hips to the feet.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from . import jets as J

__all__ = ["PEOPLE_FLEXION", "PeopleGait", "people_gait"]

#: People's mean hip, knee and ankle flexion over the stride (deg; heel strike at phase 0): the
#: mean of each Schwartz et al. (2008) free-speed band (``data/norms``, Plug-in Gait angles:
#: hip flexion of the thigh against the pelvis, knee flexion, ankle dorsiflexion), as its mean
#: and the (cos, sin) coefficients of harmonics 1–8 (within 0.6° of the band means), re-derived
#: from the file by ``tests/test_synth.py::test_people_flexion_is_the_measured_one``.
PEOPLE_FLEXION = {
    "hip": (18.45, {1: (20.87, -3.19), 2: (-3.14, -1.54), 3: (-0.10, 1.62), 4: (-0.10, -0.09),
                    5: (-0.27, 0.27), 6: (-0.01, 0.10), 7: (-0.05, 0.01), 8: (0.01, 0.03)}),
    "knee": (22.87, {1: (-1.91, -18.75), 2: (-13.63, 7.00), 3: (-0.70, 4.31), 4: (-0.87, 0.63),
                     5: (-0.54, 0.73), 6: (0.07, 0.20), 7: (-0.04, 0.03), 8: (0.05, 0.04)}),
    "ankle": (0.75, {1: (-2.05, 7.09), 2: (0.82, -7.22), 3: (-4.60, 0.86), 4: (2.20, 0.24),
                     5: (-0.52, -1.38), 6: (0.26, 0.55), 7: (0.53, -0.49), 8: (-0.08, -0.04)}),
}
#: Plug-in Gait's pelvis tilt exceeds the walker's by this (deg): Schwartz et al.'s mean tilt is
#: 11.6°, the walker's 10° (:data:`~gaitlab.synth.walker.UPPER_BODY`); people's thigh angle in
#: the lab is their hip flexion less their tilt
PIG_TILT_OFFSET_DEG = 1.6
#: harmonics of the leg corrections, and (even ones only) of the pelvis path
HARMONICS, PELVIS_HARMONICS = 20, 8
#: samples of the stride the solve uses
N_GRID = 240
#: the heel lies on its footprint until this phase of the cycle, the MTP joint from FOOT_FLAT
#: to toe off (people's foot is flat within ~3° from 10 to 35 % of the cycle)
FOOT_FLAT, HEEL_OFF = 0.12, 0.34
#: the toes follow the foot until this phase, then lie flat until toe off, then come back in
#: line with the foot by the next heel strike
TOES_FLAT = 0.12
#: weights of the least squares: planted contact points (per m), angles near people's and
#: their smoothness (per rad; smoothness on the second derivative per (2π)² of a cycle), the
#: pelvis's acceleration (per m/s²) and the COP on its path (per m). Smoothness 50: at 5 the
#: corrections rang at the 16th–20th harmonics and the hip moment swung ±1.5 N·m/kg across each
#: heel strike (hip band 0.53 against 0.86; at 100 the feet slide 7–8 mm). COP 3000: at 300 the
#: gait's COP ran 2–28 mm ahead of its path, and the walker's own COP solve, which puts it on
#: the path exactly, moved the pelvis 21 mm back from the gait's (knee band 0.78 against 0.90)
W_PLANTED, W_ANGLE, W_SMOOTH, W_PELVIS_ACC, W_COP = 1e4, np.rad2deg(1.0), 50.0, 3.0, 3000.0
#: the swing foot's least clearance (m) and the least knee flexion (deg) the solve allows (near
#: extension a leg's reach changes by L₁L₂ θ²/2ℓ: 0.3 mm between 3° and straight)
CLEARANCE, KNEE_MIN_DEG = 0.01, 3.0
#: lateral sway of the pelvis origin (m, amplitude; most to the left at this phase of the left's
#: cycle) under which the feet's paths are computed: what the walker's own lateral COP solve
#: gives (23.4–23.6 mm at 0.37–0.39 from 1.15 to 1.45 m/s, within 1 mm RMS), so that its hips
#: stand where the feet were computed for (a 10 mm difference changes a leg's reach by ~0.5 mm)
SWAY, SWAY_PHASE = 0.0235, 0.385
#: the total vertical ground reaction may not rise over the last FZ_LATE of each step before a
#: heel strike (W_FZ per N of rise between grid samples): people's push-off force peaks in
#: terminal stance, before the other foot strikes, and has a flat top (the Qualisys subject's
#: above 90 % of its peak for 65–70 ms); without it the walker's peaks at the strike, where the
#: weight shift cuts it into a corner
#: (30 per N over the last 6 % of the cycle: the push-off ankle moment's peak loses 1.6 % and
#: gains 0.5 % under a 6 Hz low-pass of the truth, against 6.4 and 4.3 % without)
W_FZ, FZ_LATE = 30.0, 0.06
#: each correction's harmonic k penalised by W_HI (k / HI_K0)^HI_P per rad: without it harmonics
#: 11–20, at most 0.03°, still gave the planted foot and shank 0.25–0.37 m/s² RMS of
#: acceleration above 10 Hz in mid-stance, and the hip moment a ~14 Hz ringing (with it: 0.05;
#: the planted residual unchanged)
W_HI, HI_K0, HI_P = 1e5, 8.0, 6
G = 9.81


def _ks(K: int, even: bool) -> list[int]:
    return [k for k in range(1, K + 1) if not even or k % 2 == 0]


def _basis(u: np.ndarray, K: int, *, even: bool = False, order: int = 0) -> np.ndarray:
    """Columns 1, cos 2πku, sin 2πku (k = 1..K, even k only if ``even``), or their ``order``-th
    derivative with respect to u (n, 2·#k + 1)."""
    cols = [np.ones_like(u) if order == 0 else np.zeros_like(u)]
    for k in _ks(K, even):
        w = 2 * np.pi * k
        c, s = np.cos(w * u), np.sin(w * u)
        cols += {0: [c, s], 1: [-w * s, w * c], 2: [-w * w * c, -w * w * s]}[order]
    return np.column_stack(cols)


def _periodic_derivatives(y: np.ndarray, period: float):
    """First and second time derivatives of periodic samples (trigonometric interpolation)."""
    n = len(y)
    c = np.fft.rfft(y)
    w = 2 * np.pi * np.arange(len(c)) / period
    if n % 2 == 0:
        c[-1] = 0
    return np.fft.irfft(c * 1j * w, n=n), np.fft.irfft(-c * w * w, n=n)


def _s7(u):
    """Septic smoothstep 35u⁴ − 84u⁵ + 70u⁶ − 20u⁷ (C3 at 0 and 1); floats or Jets."""
    u2 = u * u
    return u2 * u2 * (35.0 + u * (-84.0 + u * (70.0 - 20.0 * u)))


def _people(u: np.ndarray, joint: str) -> np.ndarray:
    """People's mean flexion (rad) of ``joint`` at phases ``u``."""
    mean, harm = PEOPLE_FLEXION[joint]
    out = np.full_like(u, mean)
    for k, (a, b) in harm.items():
        out = out + a * np.cos(2 * np.pi * k * u) + b * np.sin(2 * np.pi * k * u)
    return np.deg2rad(out)


@dataclass(frozen=True)
class PeopleGait:
    """The solved gait of a walker (one stride, the left heel striking at phase 0 at x = 0, the
    walker's moving frame: x advances at the walking speed).

    ``angles``: (n, 3) thigh angle, knee flexion, foot pitch (rad) of the left leg on the
    grid ``u`` (n,) of phases; ``mid``: (n, 2) the hip midpoint's forward position beyond v·t
    and its height (m). ``residual_mm``: the largest distance of a planted point from its
    footprint after the heel has settled (5 % of the cycle on); ``nfev``: the solve's function
    evaluations.
    """
    p: object
    u: np.ndarray
    angles: np.ndarray
    mid: np.ndarray
    residual_mm: float
    nfev: int

    # ------------------------------------------------------------------ evaluation
    def _angles(self, times: np.ndarray) -> J.Jet:
        """(n, 5) Jet: thigh angle, knee flexion, foot pitch (rad), the hip midpoint's forward
        position beyond v·t and its height (m), at ``times`` (s; exact: trigonometric
        interpolation of the band-limited grid)."""
        from .walker import _trig_eval
        return _trig_eval(np.column_stack([self.angles, self.mid]), self.p.stride_time, np.asarray(times, float), 0.0)

    def pelvis_origin(self, times: np.ndarray, rotations: dict) -> J.Jet:
        """The pelvis origin (Jet (n, 3), moving frame) the feet's paths are computed under:
        the solved hip midpoint, the prescribed :data:`SWAY`."""
        from .walker import geometry
        p = self.p
        geo = geometry(p)
        T = p.stride_time
        times = np.asarray(times, float)
        S = self._angles(times)
        v = p.speed
        n = len(times)
        R_p = rotations["pelvis"]
        mid_local = J.matmul(R_p, J.const(np.broadcast_to(_mid_local(geo), (n, 3))))
        t = J.time_jet(times)
        sway = J.cos((t - SWAY_PHASE * T) * (2 * np.pi / T)) * SWAY
        x = S[:, 3] + J.Jet(v * times, np.full(n, v), np.zeros(n)) - mid_local[:, 0]
        return J.stack([x, sway, S[:, 4] - mid_local[:, 2]], -1)

    def foot(self, times: np.ndarray):
        """The left ankle (Jet (n, 3)) and the left foot's and toes' rotations (Jets (n, 3, 3))
        in the moving frame, the left heel striking at time 0 at x = 0 (the right foot is the
        left's half a stride later, mirrored: :func:`~gaitlab.synth.walker.foot_path`)."""
        from .walker import apply, clip01, geometry, rot, upper_rotations
        p = self.p
        geo = geometry(p)
        T = p.stride_time
        times = np.asarray(times, float)
        n = len(times)
        rots = upper_rotations(J.time_jet(times), p)
        origin = self.pelvis_origin(times, rots)
        S = self._angles(times)
        th, kn, e = S[:, 0], S[:, 1], S[:, 2]
        hip = apply(rots["pelvis"], origin, geo.hjc["left"])
        L1, L2 = geo.lengths["thigh"], geo.lengths["shank"]
        lane = J.const(np.full(n, _ankle_lane(p, geo)))
        dy = lane - hip[:, 1]
        px = J.sin(th) * L1 + J.sin(th - kn) * L2
        pz = J.cos(th) * L1 + J.cos(th - kn) * L2
        ankle = J.stack([hip[:, 0] + px, lane, hip[:, 2] - J.sqrt(pz * pz - dy * dy)], -1)
        Rz = rot("z", J.const(np.full(n, np.deg2rad(p.toe_out_deg))))
        R = J.matmul(Rz, rot("y", -e))
        u = J.Jet(np.mod(times, T) / T, np.full(n, 1.0 / T), np.zeros(n))
        m = (1.0 - _s7(clip01(u * (1.0 / TOES_FLAT)))) + _s7(
            clip01((u - p.stance_fraction) * (1.0 / (1.0 - p.stance_fraction))))
        return ankle, R, J.matmul(Rz, rot("y", -(e * m)))


def _mirror(R: J.Jet) -> J.Jet:
    """M R M with M = diag(1, −1, 1): a rotation seen in the mirror y → −y."""
    s = np.array([1.0, -1.0, 1.0])
    f = s[:, None] * s[None, :]
    return J.Jet(R.v * f, R.d * f, R.dd * f)


def _mid_local(geo) -> np.ndarray:
    return 0.5 * (geo.hjc["left"] + geo.hjc["right"])


def _ankle_lane(p, geo) -> float:
    """Lateral position (m) of the left ankle over its heel footprint's lane (step width between
    heel centres, the toe-out yaw)."""
    return 0.5 * p.step_width - np.sin(np.deg2rad(p.toe_out_deg)) * geo.heel[0]


# ---------------------------------------------------------------------------------- the solve

class _Problem:
    """The least-squares problem of :func:`people_gait` on a grid of :data:`N_GRID` phases."""

    def __init__(self, p):
        from types import SimpleNamespace

        from . import walker as W
        self.p = p
        geo = self.geo = W.geometry(p)
        self.seg = W.inertia(p, geo)
        self.mass = sum(sp.mass for sp in self.seg.values())
        n, T = N_GRID, p.stride_time
        self.n, self.T = n, T
        u = self.u = np.arange(n) / n
        K, Kp = HARMONICS, PELVIS_HARMONICS
        self.B = [_basis(u, K, order=o) / T ** o for o in range(3)]
        self.Bp = [_basis(u, Kp, even=True, order=o) / T ** o for o in range(3)]
        self.B2n = _basis(u, K, order=2) / (2 * np.pi) ** 2
        kk = np.repeat(np.arange(1, K + 1), 2)
        self.hi_w = np.concatenate([[0.0], (kk / HI_K0) ** HI_P])
        t = J.time_jet(u * T)
        tilt = W._upper_angle(t, 2 * np.pi / T, *W.UPPER_BODY["pelvis"]["pitch"]).v
        hip, knee, ankle = (_people(u, j) for j in ("hip", "knee", "ankle"))
        thigh = hip - tilt - np.deg2rad(PIG_TILT_OFFSET_DEG)
        ref = {"thigh": thigh, "knee": knee, "pitch": ankle + thigh - knee}
        self.ref = {k: (v, *_periodic_derivatives(v, T)) for k, v in ref.items()}
        # the pelvis and upper body as the walker moves them, with the hip midpoint at the origin
        rots = W.upper_rotations(t, p)
        R_p = rots["pelvis"]
        origin = -J.matmul(R_p, J.const(np.broadcast_to(_mid_local(geo), (n, 3))))
        O = W._upper_origins(rots, origin, geo)
        self.up = []                                  # (mass, COM (n, 3), its acceleration)
        self.up_Hdot_y = np.zeros(n)                  # Σ (I α + ω × I ω)_y over those segments
        for s, Rs in rots.items():
            sp = self.seg[s]
            c = W.apply(Rs, O[s], sp.com)
            self.up.append((sp.mass, c.v, c.dd))
            I = Rs.v @ sp.inertia @ np.swapaxes(Rs.v, 1, 2)
            w, a = W.angular(Rs)
            self.up_Hdot_y += (np.einsum("nij,nj->ni", I, a) + np.cross(w, np.einsum("nij,nj->ni", I, w)))[:, 1]
        off = J.matmul(R_p, J.const(np.broadcast_to(0.5 * (geo.hjc["left"] - geo.hjc["right"]), (n, 3))))
        self.off = [np.stack([a[:, 0], a[:, 2]], -1) for a in (off.v, off.d, off.dd)]   # left hip − midpoint
        self.stance = u <= p.stance_fraction
        self.heel_on = u <= HEEL_OFF
        self.mtp_on = (u >= FOOT_FLAT) & self.stance
        tm = J.Jet(u, np.full(n, 1.0), np.zeros(n))
        m = (1.0 - _s7(W.clip01(tm * (1.0 / TOES_FLAT)))) + _s7(
            W.clip01((tm - p.stance_fraction) * (1.0 / (1.0 - p.stance_fraction))))
        self.toes_m = (m.v, m.d / T, m.dd / T ** 2)
        # the COP target: the feet's nominal paths shared by the weight shift
        feet, target = {}, {}
        for side, t0s, x0 in (("left", 0.0, 0.0), ("right", 0.5 * T, 0.5 * p.stride_length)):
            k, tau, st, s = W._stance_timing(u * T, p, t0s)
            feet[side] = SimpleNamespace(in_stance=st, stance_s=np.where(st, s, np.nan))
            x_rel, _ = W.nominal_cop_local(s, side, geo)
            target[side] = x0 + k * p.stride_length + np.cos(np.deg2rad(p.toe_out_deg)) * (x_rel - geo.heel[0])
        wl = W._weight_shift(p, feet)
        self.cop_target = np.where(feet["left"].in_stance, target["left"], 0.0) * wl + np.where(
            feet["right"].in_stance, target["right"], 0.0) * (1 - wl)
        # the late single-support samples before each heel strike (the other foot's push-off)
        late = ((u > 0.5 - FZ_LATE) & (u <= 0.5)) | (u > 1.0 - FZ_LATE)
        self.fz_late = np.flatnonzero(late)
        self.m_k = 2 * K + 1
        self.m_p = 2 * len(_ks(Kp, True)) + 1
        self.n_par = 3 * self.m_k + 2 * self.m_p

    # every method below takes one vector of unknowns (n_par,) or a batch (P, n_par): time is
    # the last axis of a series (…, n) and the one before the last of a planar vector (…, n, 2)
    def unpack(self, x):
        m, mp = self.m_k, self.m_p
        return (x[..., :m], x[..., m:2 * m], x[..., 2 * m:3 * m], x[..., 3 * m:3 * m + mp],
                x[..., 3 * m + mp:3 * m + 2 * mp])

    def angles(self, x):
        out = {}
        for name, a in zip(("thigh", "knee", "pitch"), self.unpack(x)[:3]):
            r = self.ref[name]
            out[name] = tuple(r[o] + a @ self.B[o].T for o in range(3))
        return out

    def mid(self, x):
        b_x, b_z = self.unpack(x)[3:]
        v = self.p.speed
        mx = (b_x @ self.Bp[0].T + v * self.u * self.T, b_x @ self.Bp[1].T + v, b_x @ self.Bp[2].T)
        return mx, tuple(b_z @ self.Bp[o].T for o in range(3))

    def leg(self, x, shift: int = 0):
        """Planar kinematics (value, velocity, acceleration) of the left leg, or of the right
        (``shift`` = n/2 samples: the left's half a stride earlier)."""
        ang = self.angles(x)
        mx, mz = self.mid(x)

        def roll(a, axis=-1):
            return np.roll(a, shift, axis=axis) if shift else a
        th, kn, e = ([roll(a) for a in ang[k]] for k in ("thigh", "knee", "pitch"))
        off = [roll(a, -2) for a in self.off]
        hip = [np.stack([mx[o], mz[o]], -1) + off[o] for o in range(3)]
        sh = [th[o] - kn[o] for o in range(3)]

        def add(a, b):
            return [a[o] + b[o] for o in range(3)]

        def arm(L, ang_):
            """(L sin θ, −L cos θ) of a segment at θ from the vertical, and its derivatives."""
            a, ad, add_ = ang_
            s, c = np.sin(a), np.cos(a)
            return [np.stack([L * s, -L * c], -1), np.stack([L * c * ad, L * s * ad], -1),
                    np.stack([L * (c * add_ - s * ad * ad), L * (s * add_ + c * ad * ad)], -1)]

        def local(base, e_, q):
            """base + the foot-frame point (qx, qz) pitched toes-up by e (toe-out neglected)."""
            a, ad, add_ = e_
            s, c = np.sin(a), np.cos(a)
            px, pz = q[0] * c - q[2] * s, q[0] * s + q[2] * c
            return [base[0] + np.stack([px, pz], -1), base[1] + np.stack([-pz * ad, px * ad], -1),
                    base[2] + np.stack([-pz * add_ - px * ad * ad, px * add_ - pz * ad * ad], -1)]
        geo, sp = self.geo, self.seg
        knee = add(hip, arm(geo.lengths["thigh"], th))
        ankle = add(knee, arm(geo.lengths["shank"], sh))
        mtp = local(ankle, e, geo.mtp)
        tm = [roll(a) for a in self.toes_m]
        et = [e[0] * tm[0], e[1] * tm[0] + e[0] * tm[1], e[2] * tm[0] + 2 * e[1] * tm[1] + e[0] * tm[2]]
        com = {"thigh": add(hip, arm(-sp["thigh_l"].com[2], th)), "shank": add(knee, arm(-sp["shank_l"].com[2], sh)),
               "foot": local(ankle, e, sp["foot_l"].com), "toes": local(mtp, et, sp["toes_l"].com)}
        # the y angular acceleration: R_y(φ) with φ = −θ (thigh, shank), −e (foot, toes)
        alpha = {"thigh": -th[2], "shank": -sh[2], "foot": -e[2], "toes": -et[2]}
        return dict(knee_flexion=kn[0], heel=local(ankle, e, geo.heel)[0], mtp=mtp[0], com=com, alpha=alpha)

    def cop_fz(self, x, legs):
        """The sagittal COP (…, n) of the whole body's dynamics (zero moment about it, floor
        z = 0) and the total vertical ground reaction (…, n), N."""
        mx, mz = self.mid(x)
        num, den = -self.up_Hdot_y, 0.0
        for m, c, a in self.up:
            X, Z, AX, AZ = c[:, 0] + mx[0], c[:, 2] + mz[0], a[:, 0] + mx[2], a[:, 2] + mz[2]
            num = num + m * (X * (AZ + G) - Z * AX)
            den = den + m * (AZ + G)
        for L in legs:
            for s, (cv, _, ca) in L["com"].items():
                sp = self.seg[s + "_l"]
                num = num + sp.mass * (cv[..., 0] * (ca[..., 1] + G) - cv[..., 1] * ca[..., 0]) \
                    - sp.inertia[1, 1] * L["alpha"][s]
                den = den + sp.mass * (ca[..., 1] + G)
        return num / den, den

    def flat_mtp(self):
        geo = self.geo
        return np.cos(np.deg2rad(self.p.toe_out_deg)) * (geo.mtp[0] - geo.heel[0]), geo.mtp[2] - geo.heel[2]

    def residuals(self, x) -> np.ndarray:
        L, R = self.leg(x), self.leg(x, self.n // 2)
        hx, hz = L["heel"][..., 0], L["heel"][..., 1]
        mx, mz = L["mtp"][..., 0], L["mtp"][..., 1]
        fx, fz = self.flat_mtp()
        h, m, sw = self.heel_on, self.mtp_on, ~self.stance
        r = [W_PLANTED * hx[..., h], W_PLANTED * hz[..., h], W_PLANTED * (mx[..., m] - fx),
             W_PLANTED * (mz[..., m] - fz)]
        a_t, a_k, a_e, b_x, b_z = self.unpack(x)
        for a in (a_t, a_k, a_e):
            r += [W_ANGLE * (a @ self.B[0].T), W_SMOOTH * (a @ self.B2n.T)]
            if W_HI:
                r.append(W_HI * a * self.hi_w)
        r += [W_PELVIS_ACC * (b_x @ self.Bp[2].T), W_PELVIS_ACC * (b_z @ self.Bp[2].T)]
        r += [W_PLANTED * np.minimum(0.0, hz[..., sw] - CLEARANCE),
              W_PLANTED * np.minimum(0.0, mz[..., sw] - fz - CLEARANCE)]
        r += [0.1 * W_PLANTED * np.minimum(0.0, L["knee_flexion"] - np.deg2rad(KNEE_MIN_DEG))]
        cop, fz = self.cop_fz(x, (L, R))
        r.append(W_COP * (cop - self.cop_target))
        if W_FZ:
            rise = fz[..., self.fz_late] - fz[..., self.fz_late - 1]
            r.append(W_FZ * np.maximum(0.0, rise))
        return np.concatenate(r, axis=-1)

    def jacobian(self, x) -> np.ndarray:
        """Forward-difference Jacobian (n_res, n_par), all the unknowns' perturbations evaluated
        in one batch (one pass through the vectorised residuals instead of n_par)."""
        h = 1.4901161193847656e-08 * np.maximum(1.0, np.abs(x))
        r0 = self.residuals(x)
        return ((self.residuals(x[None, :] + np.diag(h)) - r0) / h[:, None]).T

    def initial(self) -> np.ndarray:
        """No corrections; the hip midpoint over the mean heel footprint at people's height."""
        x0 = np.zeros(self.n_par)
        L = self.leg(x0)
        i = 3 * self.m_k
        x0[i] = -np.mean(L["heel"][self.heel_on, 0])
        x0[i + self.m_p] = -np.mean(L["heel"][self.heel_on, 1])
        return x0


@lru_cache(maxsize=32)
def people_gait(p) -> PeopleGait:
    """The solved gait of walker ``p`` (a :class:`~gaitlab.synth.walker.WalkerParams`; overground:
    a treadmill walk is the same gait seen from the belt). Deterministic; cached per ``p``."""
    from dataclasses import replace

    from scipy.optimize import least_squares
    if p.treadmill:
        return people_gait(replace(p, treadmill=False))
    from threadpoolctl import threadpool_limits
    # one BLAS thread: the same sums in the same order in any process, so the same solution to
    # the last bit (the session's files are byte-identical from run to run)
    with threadpool_limits(limits=1):
        pr = _Problem(p)
        res = least_squares(pr.residuals, pr.initial(), jac=pr.jacobian, method="trf", x_scale="jac")
        x = res.x
        ang = pr.angles(x)
    mx, mz = pr.mid(x)
    L = pr.leg(x)
    fx, fz = pr.flat_mtp()
    settled = pr.u >= 0.05
    err = np.concatenate([np.hypot(L["heel"][:, 0], L["heel"][:, 1])[pr.heel_on & settled],
                          np.hypot(L["mtp"][:, 0] - fx, L["mtp"][:, 1] - fz)[pr.mtp_on]])
    return PeopleGait(p=p, u=pr.u, angles=np.column_stack([ang[k][0] for k in ("thigh", "knee", "pitch")]),
                      mid=np.column_stack([mx[0] - p.speed * pr.u * pr.T, mz[0]]),
                      residual_mm=float(1e3 * err.max()), nfev=int(res.nfev))
