"""Prototype 2: people's mean leg flexion, minimally and smoothly corrected so that (1) the stance
foot is planted (heel rocker, flat, forefoot rocker about the MTP joint), (2) the sagittal
centre of pressure, from the whole body's planar dynamics, follows the walker's nominal COP
path, (3) the pelvis moves smoothly. Unknowns: Fourier corrections of one leg's thigh angle
(world, in the leg's plane), knee flexion and foot pitch; the hip midpoint's sagittal path
(even harmonics: the other leg is the same half a stride later)."""
import json
import os
import sys
from dataclasses import replace

import numpy as np
from scipy.optimize import least_squares

sys.path[:0] = [os.path.join(os.path.dirname(__file__), "..", "..")]
from gaitlab.synth import jets as J  # noqa: E402
from gaitlab.synth import walker as W  # noqa: E402

DATA = os.environ["GAITLAB_SHARED_DATA"]
NORMS = json.load(open(f"{DATA}/norms/Schwartz2008.json"))["Schwartz2008"]
MEDIAL = [0.0]
LAT_COP = None
MEDIAL_SHAPE = (4.0, 3.0)
PIG_TILT_OFFSET = 1.6          # deg: Schwartz 2008's mean pelvis tilt 11.6° − the walker's 10°
G = 9.81


def people_angles(band="Free", n=8):
    out = {}
    for j, name in (("hip", "HipAngles"), ("knee", "KneeAngles"), ("ankle", "AnkleAngles")):
        b = np.asarray(NORMS[band][name]["X"], float)
        ph, y = b[:-1, 0] / 100, np.deg2rad((b[:-1, 1] + b[:-1, 2]) / 2)
        out[j], *_ = np.linalg.lstsq(basis(ph, n), y, rcond=None)
    return out


def _ks(K, even):
    return [k for k in range(1, K + 1) if not even or k % 2 == 0]


def basis(u, K, even=False, order=0):
    """Columns 1, cos 2πku, sin 2πku (k = 1..K, even k only if ``even``) or their ``order``-th
    derivative with respect to u."""
    u = np.asarray(u, float)
    cols = [np.ones_like(u) if order == 0 else np.zeros_like(u)]
    for k in _ks(K, even):
        w = 2 * np.pi * k
        c, s = np.cos(w * u), np.sin(w * u)
        cols += {0: [c, s], 1: [-w * s, w * c], 2: [-w * w * c, -w * w * s]}[order]
    return np.column_stack(cols)


def periodic_derivs(y, T):
    """First and second time derivatives of periodic samples (trig interpolation)."""
    n = len(y)
    c = np.fft.rfft(y)
    w = 2 * np.pi * np.arange(len(c)) / T
    if n % 2 == 0:
        c[-1] = 0
    return np.fft.irfft(c * 1j * w, n=n), np.fft.irfft(-c * w * w, n=n)


def s7(u):
    u2 = u * u
    return u2 * u2 * (35.0 + u * (-84.0 + u * (70.0 - 20.0 * u)))


class Gait:
    def __init__(self, p: W.WalkerParams, *, K=20, Kp=8, n=240, mtp_frac=None, flat=(0.12, 0.34),
                 w_planted=1e4, w_angle=np.rad2deg(1.0), w_smooth=5.0, w_acc=3.0, w_cop=100.0,
                 sway=0.02, sway_phase=0.3, band="Free", toes_flat=0.12, slide=0.0, w_land=0.0, land=0.12, cop_mtp_at=None):
        self.p = p
        geo = W.geometry(p)
        if mtp_frac is not None:
            m = geo.mtp.copy()
            m[0] = mtp_frac * geo.lengths["foot"]
            geo = replace(geo, mtp=m)
        self.geo = geo
        self.seg = W.inertia(p, geo)
        self.mass = sum(sp.mass for sp in self.seg.values())
        self.K, self.Kp, self.n = K, Kp, n
        self.flat = flat
        self.slide = slide
        self.w_land, self.land = w_land, land
        self.w = dict(planted=w_planted, angle=w_angle, smooth=w_smooth, acc=w_acc, cop=w_cop)
        self.sway, self.sway_phase = sway, sway_phase
        T = self.T = p.stride_time
        u = self.u = np.arange(n) / n
        self.B = [basis(u, K, order=o) / T ** o for o in range(3)]            # in time
        self.Bp = [basis(u, Kp, even=True, order=o) / T ** o for o in range(3)]
        self.B2n = basis(u, K, order=2) / (2 * np.pi) ** 2                    # for smoothness
        pa = people_angles(band)
        Bpe = basis(u, 8)
        t = J.time_jet(u * T)
        tilt = W._upper_angle(t, 2 * np.pi / T, *W.UPPER_BODY["pelvis"]["pitch"]).v
        hip, knee, ankle = (Bpe @ pa[j] for j in ("hip", "knee", "ankle"))
        ref = {"thigh": hip - tilt - np.deg2rad(PIG_TILT_OFFSET), "knee": knee}
        ref["pitch"] = ankle + ref["thigh"] - knee
        self.ref = {k: (v, *periodic_derivs(v, T)) for k, v in ref.items()}
        # the pelvis and the upper body, as the walker moves them, relative to the hip midpoint
        rots = W.upper_rotations(t, p)
        R_p = rots["pelvis"]
        mid_local = 0.5 * (geo.hjc["left"] + geo.hjc["right"])
        origin = J.const(np.zeros((n, 3))) - J.matmul(R_p, W.vec(np.broadcast_to(mid_local, (n, 3))))
        kin = W.body_kinematics(t, p, geo, origin[..., :2], W._feet(t, p, geo, x_start=0.0, t0=0.0, slip=None),
                                origin[..., 2], strict=False, rotations=rots)
        self.upper = [s for s in W.SEGMENTS if s.split("_")[0] in ("pelvis", "trunk", "head", "upper", "forearm")]
        self.up_com, self.up_acc, self.up_m = [], [], []
        self.up_Hdot_y = np.zeros(n)             # Σ (I α + ω × I ω)_y of the upper segments
        for s in self.upper:
            sp = self.seg[s]
            c = W.apply(kin.R[s], kin.origin[s], sp.com)
            self.up_com.append(c.v)
            self.up_acc.append(c.dd)
            self.up_m.append(sp.mass)
            Rv = kin.R[s].v
            I = Rv @ sp.inertia @ np.swapaxes(Rv, 1, 2)
            w, a = W.angular(kin.R[s])
            self.up_Hdot_y += (np.einsum("nij,nj->ni", I, a) + np.cross(w, np.einsum("nij,nj->ni", I, w)))[:, 1]
        self.mid_local = mid_local
        half = 0.5 * (geo.hjc["left"] - geo.hjc["right"])
        off = J.matmul(R_p, W.vec(np.broadcast_to(half, (n, 3))))
        self.off = off                                   # left hip − midpoint (Jet)
        self.R_p = R_p
        yaw = self.yaw = np.deg2rad(p.toe_out_deg)
        y_mid = sway * np.cos(2 * np.pi * (u - sway_phase)) + J.matmul(R_p, W.vec(np.broadcast_to(mid_local, (n, 3)))).v[:, 1]
        self.y_mid = y_mid
        ankle_y = 0.5 * p.step_width - np.sin(yaw) * geo.heel[0]
        self.dy = ankle_y - (y_mid + off.v[:, 1])
        self.stance = u <= p.stance_fraction
        f1, f2 = flat
        self.heel_on = u <= f2
        self.mtp_on = (u >= f1) & self.stance
        # toes: in line with the foot at heel strike, flat from `toes_flat` to toe off, back in line by heel strike
        uj = J.Jet(u, np.full(n, 1.0), np.zeros(n))
        m = (1.0 - s7(W.clip01(uj * (1.0 / toes_flat)))) + s7(W.clip01((uj - p.stance_fraction) * (1.0 / (1 - p.stance_fraction))))
        self.toes_m = (m.v, m.d / T, m.dd / T ** 2)
        # nominal COP (x) and the weight shift, from the walker's feet
        feet = W._feet(t, p, geo, x_start=0.0, t0=0.0, slip=None)
        wl = W._weight_shift(p, feet)
        nom = np.nan_to_num(feet["left"].nominal_cop[:, 0]) * wl + np.nan_to_num(feet["right"].nominal_cop[:, 0]) * (1 - wl)
        self.cop_target = nom
        if cop_mtp_at is not None:
            tg = {}
            for side, fp in feet.items():
                sv = fp.stance_s
                a = cop_mtp_at
                prog1 = 1 - (1 - np.clip(sv / a, 0, 1)) ** 2
                prog2 = np.clip((sv - a) / (1 - a), 0, 1)
                x_rel = geo.heel[0] + 0.02 + (geo.mtp[0] - geo.heel[0] - 0.02) * prog1 + 0.045 * prog2
                P_heel = np.where(np.isnan(sv), np.nan, (0.0 if side == "left" else 0.5 * p.stride_length) + np.floor((u * T - (0 if side == 'left' else 0.5 * T)) / T) * p.stride_length)
                tg[side] = P_heel + np.cos(np.deg2rad(p.toe_out_deg)) * (x_rel - geo.heel[0])
            self.cop_target = np.nan_to_num(tg["left"]) * wl + np.nan_to_num(tg["right"]) * (1 - wl)
        self.m_k = 2 * K + 1
        self.m_p = 2 * len(_ks(Kp, True)) + 1
        self.n_par = 3 * self.m_k + 2 * self.m_p

    def unpack(self, x):
        m, mp = self.m_k, self.m_p
        return x[:m], x[m:2 * m], x[2 * m:3 * m], x[3 * m:3 * m + mp], x[3 * m + mp:3 * m + 2 * mp]

    def angles(self, x):
        a_t, a_k, a_e = self.unpack(x)[:3]
        out = {}
        for name, a in (("thigh", a_t), ("knee", a_k), ("pitch", a_e)):
            r = self.ref[name]
            out[name] = tuple(r[o] + self.B[o] @ a for o in range(3))
        return out

    def mid(self, x):
        b_x, b_z = self.unpack(x)[3:]
        v = self.p.speed
        mx = (self.Bp[0] @ b_x + v * self.u * self.T, self.Bp[1] @ b_x + v, self.Bp[2] @ b_x)
        mz = tuple(self.Bp[o] @ b_z for o in range(3))
        return mx, mz

    def leg(self, x, shift=0):
        """Planar kinematics (value, velocity, acceleration) of the left leg, or shifted by
        ``shift`` samples (the right leg: n/2)."""
        ang = self.angles(x)
        mx, mz = self.mid(x)
        roll = (lambda a: np.roll(a, shift)) if shift else (lambda a: a)
        th = [roll(a) for a in ang["thigh"]]
        kn = [roll(a) for a in ang["knee"]]
        e = [roll(a) for a in ang["pitch"]]
        off = self.off
        # the right hip's offset is the left's half a stride later, mirrored (x, z the same)
        ox = [roll(a) for a in (off.v[:, 0], off.d[:, 0], off.dd[:, 0])]
        oz = [roll(a) for a in (off.v[:, 2], off.d[:, 2], off.dd[:, 2])]
        hip = [np.stack([mx[o] + ox[o], mz[o] + oz[o]], -1) for o in range(3)]
        sh = [th[0] - kn[0], th[1] - kn[1], th[2] - kn[2]]
        L1, L2 = self.geo.lengths["thigh"], self.geo.lengths["shank"]

        def arm(L, ang_, along):
            """Point at distance L along the segment (angle from the vertical, distal forward):
            (L sin θ, −L cos θ) and its derivatives; ``along`` also rotates a local (cx, cz)."""
            a, ad, add = ang_
            s, c = np.sin(a), np.cos(a)
            v = np.stack([L * s, -L * c], -1)
            d = np.stack([L * c * ad, L * s * ad], -1)
            dd = np.stack([L * (c * add - s * ad * ad), L * (s * add + c * ad * ad)], -1)
            return v, d, dd

        def add(a, b):
            return [a[o] + b[o] for o in range(3)]
        knee = add(hip, arm(L1, th, None))
        ankle = add(knee, arm(L2, sh, None))

        def local_point(base, e_, q):
            """base + R_y(toes-up e)·(qx, qz) (the foot's frame, the toe-out yaw neglected)."""
            a, ad, add_ = e_
            s, c = np.sin(a), np.cos(a)
            px, pz = q[0] * c - q[2] * s, q[0] * s + q[2] * c
            dx, dz = -pz * ad, px * ad                                    # d/de (px, pz) = (−pz, px)
            ddx, ddz = -pz * add_ - px * ad * ad, px * add_ - pz * ad * ad
            return [base[0] + np.stack([px, pz], -1), base[1] + np.stack([dx, dz], -1),
                    base[2] + np.stack([ddx, ddz], -1)]
        geo = self.geo
        heel = local_point(ankle, e, geo.heel)
        mtp = local_point(ankle, e, geo.mtp)
        tm = [roll(a) for a in self.toes_m]
        et = [e[0] * tm[0], e[1] * tm[0] + e[0] * tm[1], e[2] * tm[0] + 2 * e[1] * tm[1] + e[0] * tm[2]]
        sp = self.seg
        sgn = "_l"
        coms = {
            "thigh": add(hip, arm(-sp["thigh" + sgn].com[2], th, None)),
            "shank": add(knee, arm(-sp["shank" + sgn].com[2], sh, None)),
            "foot": local_point(ankle, e, sp["foot" + sgn].com),
            "toes": local_point(mtp, et, sp["toes" + sgn].com),
        }
        # y angular acceleration (R_y(φ): φ = −θ for thigh and shank, −e for foot and toes)
        alpha = {"thigh": -th[2], "shank": -sh[2], "foot": -e[2], "toes": -et[2]}
        return dict(th=th, kn=kn, e=e, hip=hip, knee=knee, ankle=ankle, heel=heel, mtp=mtp, com=coms, alpha=alpha)

    def cop_x(self, x, legs=None):
        legs = legs or (self.leg(x), self.leg(x, self.n // 2))
        mx, mz = self.mid(x)
        num = np.zeros(self.n)
        den = np.zeros(self.n)
        for c, a, m in zip(self.up_com, self.up_acc, self.up_m):
            X, Z = c[:, 0] + mx[0], c[:, 2] + mz[0]
            AX, AZ = a[:, 0] + mx[2], a[:, 2] + mz[2]
            num += m * (X * (AZ + G) - Z * AX)
            den += m * (AZ + G)
        num -= self.up_Hdot_y
        for L in legs:
            for s, (cv, cd, ca) in L["com"].items():
                sp = self.seg[s + "_l"]
                m = sp.mass
                num += m * (cv[:, 0] * (ca[:, 1] + G) - cv[:, 1] * ca[:, 0])
                den += m * (ca[:, 1] + G)
                num -= sp.inertia[1, 1] * L["alpha"][s]
        return num / den, den

    def residuals(self, x):
        L = self.leg(x)
        R = self.leg(x, self.n // 2)
        w = self.w
        geo = self.geo
        cy = np.cos(self.yaw)
        hx, hz = L["heel"][0][:, 0], L["heel"][0][:, 1]
        mx, mz = L["mtp"][0][:, 0], L["mtp"][0][:, 1]
        mtp_fx, mtp_fz = cy * (geo.mtp[0] - geo.heel[0]), geo.mtp[2] - geo.heel[2]
        h, m = self.heel_on, self.mtp_on
        hs = h & (self.u >= self.slide)
        r = [w["planted"] * hx[hs], w["planted"] * hz[h], w["planted"] * (mx[m] - mtp_fx), w["planted"] * (mz[m] - mtp_fz)]
        a_t, a_k, a_e, b_x, b_z = self.unpack(x)
        for name, a in (("thigh", a_t), ("knee", a_k), ("pitch", a_e)):
            r.append(w["angle"] * (self.B[0] @ a))
            r.append(w["smooth"] * (self.B2n @ a))
        r += [w["acc"] * (self.Bp[2] @ b_x), w["acc"] * (self.Bp[2] @ b_z)]
        sw = ~self.stance
        r += [w["planted"] * np.minimum(0.0, hz[sw] - 0.01), w["planted"] * np.minimum(0.0, mz[sw] - mtp_fz - 0.01)]
        r += [w["planted"] * 0.1 * np.minimum(0.0, L["kn"][0] - np.deg2rad(2.0))]
        if self.w_land:
            ramp = np.clip((self.u - (1 - self.land)) / self.land, 0, 1)
            sel = ramp > 0
            hv = L["heel"][1][sel]
            r += [self.w_land * ramp[sel] * hv[:, 0], self.w_land * ramp[sel] * hv[:, 1]]
        if w["cop"]:
            P, _ = self.cop_x(x, (L, R))
            r.append(w["cop"] * (P - self.cop_target))
        return np.concatenate(r)

    def initial(self):
        x0 = np.zeros(self.n_par)
        L = self.leg(x0)
        m = 3 * self.m_k
        x0[m] = -np.mean(L["heel"][0][self.heel_on, 0])
        x0[m + self.m_p] = -np.mean(L["heel"][0][self.heel_on, 1])
        return x0

    def solve(self, x0=None, **kw):
        res = least_squares(self.residuals, self.initial() if x0 is None else x0, method="trf", x_scale="jac", **kw)
        self.x = res.x
        return res

    def report(self):
        L = self.leg(self.x)
        geo = self.geo
        cy = np.cos(self.yaw)
        h, m = self.heel_on, self.mtp_on
        err_h = np.hypot(L["heel"][0][h, 0], L["heel"][0][h, 1])
        err_m = np.hypot(L["mtp"][0][m, 0] - cy * (geo.mtp[0] - geo.heel[0]), L["mtp"][0][m, 1] - (geo.mtp[2] - geo.heel[2]))
        idx = np.arange(0, self.n, self.n // 20)
        print("planted: heel max %.2f mm, MTP max %.2f mm" % (1e3 * err_h.max(), 1e3 * err_m.max()))
        ang = self.angles(self.x)
        for k in ("thigh", "knee", "pitch"):
            d = np.rad2deg(ang[k][0] - self.ref[k][0])
            print(f"  {k} − people (deg) max |.| {np.abs(d).max():.1f}; by 5 %:", np.round(d[idx], 1))
        print("  knee (deg) by 5 %:", np.round(np.rad2deg(ang["knee"][0][idx]), 1))
        P, den = self.cop_x(self.x)
        print("  COP − target (mm) by 5 %:", np.round(1e3 * (P - self.cop_target)[idx], 0))
        print("  Fz/BW by 5 %:", np.round(den[idx] / (self.mass * G), 2))
        mx, mz = self.mid(self.x)
        print("  hip mid z (mm) by 5 %:", np.round(1e3 * mz[0][idx], 0), " vx", np.round(mx[1][idx], 2))


def walk_from(g: Gait, times):
    """The walker (3D, its IK and dynamics) on the solution's pelvis and feet."""
    p, geo = g.p, g.geo
    T = p.stride_time
    ang = g.angles(g.x)
    mx, mz = g.mid(g.x)
    v = p.speed
    cols = np.column_stack([ang["thigh"][0], ang["knee"][0], ang["pitch"][0], mx[0] - v * g.u * T, mz[0]])
    t = J.time_jet(times)
    rots = W.upper_rotations(t, p)
    R_p = rots["pelvis"]
    n = len(times)
    lin = J.Jet(v * times, np.full(n, v), np.zeros(n))
    mid_local = J.matmul(R_p, W.vec(np.broadcast_to(g.mid_local, (n, 3))))
    sway = J.cos((t - g.sway_phase * T) * (2 * np.pi / T)) * g.sway
    S = W._trig_eval(cols, T, times, 0.0)
    origin = J.stack([S[:, 3] + lin - mid_local[:, 0], sway, S[:, 4] - mid_local[:, 2]], -1)
    L1, L2 = geo.lengths["thigh"], geo.lengths["shank"]
    base = W._feet(t, p, geo, x_start=0.0, t0=0.0, slip=None)
    feet = {}
    for side, shift, sgn in (("left", 0.0, 1.0), ("right", 0.5 * T, -1.0)):
        Sj = W._trig_eval(cols, T, times - shift, 0.0)
        th, kn, e = Sj[:, 0], Sj[:, 1], Sj[:, 2]
        hip = W.apply(R_p, origin, geo.hjc[side])
        ankle_y = sgn * (0.5 * p.step_width - np.sin(g.yaw) * geo.heel[0])
        dy = J.const(np.full(n, ankle_y)) - hip[:, 1]
        px = J.sin(th) * L1 + J.sin(th - kn) * L2
        pz = J.cos(th) * L1 + J.cos(th - kn) * L2
        u = np.mod(times - shift, T) / T
        us = J.Jet(np.clip((u - p.stance_fraction) / (1 - p.stance_fraction), 0, 1),
                   np.where(u > p.stance_fraction, 1 / ((1 - p.stance_fraction) * T), 0.0), np.zeros(n))
        a_, b_ = MEDIAL_SHAPE
        bump = W._power(us, a_) * W._power(1.0 - us, b_) * (1.0 / ((a_ / (a_ + b_)) ** a_ * (b_ / (a_ + b_)) ** b_))
        ay = J.const(np.full(n, ankle_y)) - bump * (sgn * MEDIAL[0])
        dy = ay - hip[:, 1]
        ankle = J.stack([hip[:, 0] + px, ay, hip[:, 2] - J.sqrt(pz * pz - dy * dy)], -1)
        Rz = W.rot("z", J.const(np.full(n, sgn * g.yaw)))
        R = J.matmul(Rz, W.rot("y", -e))
        tm = [np.interp(u, np.append(g.u, 1.0), np.append(a, a[0])) for a in g.toes_m]
        m = J.Jet(*tm)
        R_toes = J.matmul(Rz, W.rot("y", -(e * m)))
        mtp = W.apply(R, ankle, geo.mtp)
        feet[side] = replace(base[side], R=R, ankle=ankle, R_toes=R_toes, mtp=mtp)
    kin = W.body_kinematics(t, p, geo, origin[..., :2], feet, origin[..., 2], strict=False, rotations=rots)
    ext = np.zeros((n, 3))
    dyn = W.dynamics(kin, g.seg, g.mass, ext, None)
    fo, c, tq, wl, delta, _ = W._loads(times, p, feet, dyn)
    return W.Walk(params=p, geo=geo, inertia=g.seg, t=times, kin=kin, dyn=dyn, foot_force=fo, foot_cop=c,
                  foot_free_moment=tq, weight_shift=wl, cop_correction=delta, ext_force=ext)


def lateral_solve(g: Gait, iters=8, n_grid=None):
    """The pelvis's lateral path by the walker's own COP solve (x, z and the feet fixed):
    returns the sway samples on a one-stride grid."""
    p, geo = g.p, g.geo
    T = p.stride_time
    n_grid = n_grid or int(round(T * 200))
    tg = np.arange(n_grid) * (T / n_grid)
    wk = walk_from(g, tg)
    feet = wk.kin.feet
    if LAT_COP is not None:
        a0, a1 = LAT_COP
        for side, fp in feet.items():
            sv = fp.stance_s
            sg = 1 if side == "left" else -1
            old = sg * (0.008 - 0.016 * sv)
            new = sg * (a0 - (a0 - a1) * sv)
            c = fp.nominal_cop.copy()
            c[:, 1] += new - old
            feet[side] = replace(fp, nominal_cop=c)
    t = J.time_jet(tg)
    rots = W.upper_rotations(t, p)
    known = {name: W.angular(R) for name, R in rots.items()}
    O = wk.kin.origin["pelvis"]
    xs = O[:, 0]
    y = O.v[:, 1].copy()
    zs = O[:, 2]
    for _ in range(iters):
        ys = W._trig_grid(y, T)
        kin = W.body_kinematics(t, p, geo, J.stack([xs, ys], -1), feet, zs, strict=False, rotations=rots)
        dyn = W.dynamics(kin, g.seg, g.mass, np.zeros((n_grid, 3)), None, known=known)
        f, c, tq, wl, delta, nominal = W._loads(tg, p, feet, dyn)
        com = dyn.com
        cy_ = com.v[:, 1] - ys.v
        cdd = com.dd[:, 1] - ys.dd
        fz = dyn.F[:, 2]
        beta = com.v[:, 2] * g.mass / fz
        rhs = nominal[:, 1] - cy_ + beta * cdd - dyn.M_req[:, 0] / fz
        y = W._solve_pelvis(beta, rhs[:, None], T)[:, 0]
    g.y_grid = (tg, y)
    return y


def walk_from_y(g: Gait, times):
    """walk_from with the solved lateral path (the feet as optimised)."""
    wk0 = walk_from(g, times)
    tg, yg = g.y_grid
    p = g.p
    Y = W._trig_eval(yg[:, None], p.stride_time, times, 0.0)[:, 0]
    O = wk0.kin.origin["pelvis"]
    t = J.time_jet(times)
    rots = W.upper_rotations(t, p)
    kin = W.body_kinematics(t, p, g.geo, J.stack([O[:, 0], Y], -1), wk0.kin.feet, O[:, 2], strict=False, rotations=rots)
    if LAT_COP is not None:
        a0, a1 = LAT_COP
        for side, fp in kin.feet.items():
            sv = fp.stance_s
            sg = 1 if side == "left" else -1
            c = fp.nominal_cop.copy()
            c[:, 1] += sg * (a0 - (a0 - a1) * sv) - sg * (0.008 - 0.016 * sv)
            kin.feet[side] = replace(fp, nominal_cop=c)
    n = len(times)
    dyn = W.dynamics(kin, g.seg, g.mass, np.zeros((n, 3)), None)
    fo, c, tq, wl, delta, _ = W._loads(times, p, kin.feet, dyn)
    return W.Walk(params=p, geo=g.geo, inertia=g.seg, t=times, kin=kin, dyn=dyn, foot_force=fo, foot_cop=c,
                  foot_free_moment=tq, weight_shift=wl, cop_correction=delta, ext_force=np.zeros((n, 3)))
