"""The synthetic walker: 15 rigid segments with exact kinematics and consistent ground reactions.

Construction (everything a function of time carried as a :class:`~gaitlab.synth.jets.Jet`,
so velocities and accelerations are exact):

1. Legs and feet: the solved gait of :mod:`gaitlab.synth.gait`, people's mean hip, knee and
   ankle flexion minimally corrected so that the stance foot is planted (heel rocker, foot flat,
   forefoot rocker about the MTP joint while the toes lie flat) and the sagittal COP follows the
   nominal heel-to-toe path. The feet follow its forward kinematics in stance and swing alike
   (one smooth path: no junction at toe off or heel strike); footprints advance one stride per
   cycle (on a treadmill the belt carries them back).
2. Pelvis. Prescribed orientation (tilt, obliquity, rotation: the Schwartz et al. 2008 mean
   curves, :data:`UPPER_BODY`; the stance side higher in loading response, the leading side
   forward at heel strike). Its height is the solved gait's (lowered only where a leg could not
   reach its foot, as in a slip). Its horizontal and lateral path is solved on a periodic grid,
   by conjugate gradients in Fourier space (:func:`_solve_pelvis`), so that the whole-body
   centre of pressure follows the force-weighted nominal path of the feet in contact exactly
   (the COP lies under the stance foot by construction); the solved gait's own path is its start
   and differs from the result by millimetres.
3. Legs by inverse kinematics from the hip joint centres to the ankles (knee a hinge, in the
   plane of the hip–ankle line and the foot's forward axis); trunk, head and arms by
   prescribed rotations (:func:`upper_rotations`: the trunk and head as a person's, measured,
   the trunk counter-rotating against the pelvis; each arm swings against its own leg).
4. Ground reactions from the whole-body dynamics: F = Σ mᵢ(aᵢ + g ẑ) − F_ext, and the moment
   about the COM from dH/dt. They are shared between the feet in double support by the weight
   shift G(t) (0 at heel strike, 1 at the other foot's toe off; see :func:`_loads`), and a
   squeeze between them along the line of their COPs points each foot's force as nearly as it
   can at a point :data:`DS_VP_HEIGHT` above the COM (the leading foot brakes, the trailing one
   pushes off) without changing the net force, COP or moments. The net COP and the total free
   moment are exact. Each foot's COP is its nominal path plus one common
   correction δ (reported as ``cop_correction``; small once the pelvis solve has converged).
5. Segment parameters (:func:`inertia`): de Leva, with the pelvis, trunk, head, forearms and
   feet placed by the pipeline's body-model rules, so the walker is the body the model
   describes.

Frames: lab (+x walking, +y left, +z up); segment frames x anterior, y left, z proximal
(foot and toes: x along the foot), all parallel to the lab at upright standing.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..body import SEGMENTS_15, segment_parameters
from . import jets as J

G = 9.81
SEGMENTS = tuple(SEGMENTS_15)
#: shape of the double-support weight shift (0: linear; 1: zero slope at the ends)
WEIGHT_SHIFT_A = 0.5
PARENT = {"pelvis": None, "trunk": "pelvis", "head": "trunk",
          "thigh_l": "pelvis", "thigh_r": "pelvis", "shank_l": "thigh_l", "shank_r": "thigh_r",
          "foot_l": "shank_l", "foot_r": "shank_r", "toes_l": "foot_l", "toes_r": "foot_r",
          "upper_arm_l": "trunk", "upper_arm_r": "trunk",
          "forearm_l": "upper_arm_l", "forearm_r": "upper_arm_r"}
#: joint name → (proximal segment, distal segment)
JOINTS = {"lumbar": ("pelvis", "trunk"), "neck": ("trunk", "head"),
          "hip_l": ("pelvis", "thigh_l"), "hip_r": ("pelvis", "thigh_r"),
          "knee_l": ("thigh_l", "shank_l"), "knee_r": ("thigh_r", "shank_r"),
          "ankle_l": ("shank_l", "foot_l"), "ankle_r": ("shank_r", "foot_r"),
          "mtp_l": ("foot_l", "toes_l"), "mtp_r": ("foot_r", "toes_r"),
          "shoulder_l": ("trunk", "upper_arm_l"), "shoulder_r": ("trunk", "upper_arm_r"),
          "elbow_l": ("upper_arm_l", "forearm_l"), "elbow_r": ("upper_arm_r", "forearm_r")}


@dataclass(frozen=True)
class WalkerParams:
    """What the walker looks like and how it walks (SI units)."""
    mass: float = 70.0
    height: float = 1.75
    sex: str = "female"
    speed: float = 1.25                 # m/s (overground; belt speed on a treadmill)
    cadence: float = 116.0              # steps/min
    step_width: float = 0.10            # m, between heel centres
    stance_fraction: float = 0.60
    toe_out_deg: float = 6.0
    treadmill: bool = False

    @property
    def stride_time(self) -> float:
        return 120.0 / self.cadence

    @property
    def stride_length(self) -> float:
        return self.speed * self.stride_time


@dataclass(frozen=True)
class Geometry:
    """Segment lengths and joint/landmark positions in segment frames (m)."""
    lengths: dict
    hjc: dict            # side -> hip joint centre in the pelvis frame
    lumbar: np.ndarray   # L5/S1 in the pelvis frame
    neck: np.ndarray     # C7/T1 in the trunk frame
    shoulder: dict       # side -> shoulder centre in the trunk frame
    heel: np.ndarray     # heel contact point in the foot frame (foot origin = ankle centre)
    mtp: np.ndarray      # MTP joint / forefoot pivot in the foot frame
    toe_tip: np.ndarray  # in the toes frame (origin = MTP)
    ankle_height: float


#: the MTP joint's distance ahead of the ankle, in foot lengths. With the heel off, the COP
#: cannot lie behind this pivot, so it sets the push-off lever and the late-stance ankle moment:
#: at 0.60 (as before stop 29; 0.16 m at 1.75 m) the solved gait's ankle band is 0.78, at 0.57
#: 0.88, at 0.55 0.94, at 0.52 0.98. c3d.org's Qualisys subject's metatarsal heads lie 0.44 of the
#: foot ahead of its ankle centres (0.106–0.109 m; the first MTP joint lies further forward than
#: the fifth). 0.55 keeps the synthetic film's toe pads beyond 80 % of its 0.305 m length, where
#: the pipeline names them toes (:func:`gaitlab.synth.film.film_layout`)
MTP_FRACTION = 0.55


def geometry(p: WalkerParams) -> Geometry:
    h = p.height
    L = {"thigh": 0.245 * h, "shank": 0.246 * h, "foot": 0.152 * h, "trunk": 0.26 * h,
         "head": 0.14 * h, "upper_arm": 0.186 * h, "forearm": 0.254 * h, "pelvis": 0.11 * h,
         "toes": 0.035 * h}
    ah = 0.039 * h                                 # ankle centre above the floor
    heel = np.array([-0.20 * L["foot"], 0.0, -ah])
    mtp = np.array([MTP_FRACTION * L["foot"], 0.0, -ah + 0.012])
    return Geometry(
        lengths=L,
        hjc={"left": np.array([-0.035 * h, 0.05 * h, -0.045 * h]),
             "right": np.array([-0.035 * h, -0.05 * h, -0.045 * h])},
        lumbar=np.array([-0.055 * h, 0.0, 0.012 * h]), neck=np.array([-0.02 * h, 0.0, L["trunk"]]),
        shoulder={"left": np.array([-0.01 * h, 0.105 * h, L["trunk"] - 0.03 * h]),
                  "right": np.array([-0.01 * h, -0.105 * h, L["trunk"] - 0.03 * h])},
        heel=heel, mtp=mtp, toe_tip=np.array([L["toes"], 0.0, -0.012]), ankle_height=ah)


def inertia(p: WalkerParams, geo: Geometry) -> dict:
    """Segment parameters (de Leva) of every segment, scaled to the walker.

    Thighs, shanks and upper arms: de Leva along their joint-centre lengths. The pelvis, trunk,
    head, forearms (with the hands) and feet are placed by the rules the pipeline's body model
    documents (:func:`gaitlab.body.inertial_model`, applied to the walker's own markers and joint
    centres in the upright pose), so that the walker and the model it is measured with describe
    the same body: a synthetic test then checks the pipeline's measurement, not its model's
    approximations, which only real data can judge. The toes keep :data:`TOE_MASS_FRACTION` of
    the foot's mass; the foot takes the rest, its COM placed so that foot and toes together,
    lying flat, have the whole foot's COM, and its inertia the same share of the whole foot's.
    """
    from ..body import ModelPoses, inertial_model
    from .markers import marker_set
    L = geo.lengths
    out = {}
    for name in SEGMENTS:
        base = name.rsplit("_", 1)[0] if name.endswith(("_l", "_r")) else name
        direction = +1 if base in ("trunk", "head", "pelvis") else -1
        out[name] = segment_parameters(name, body_mass=p.mass, length=L[base], sex=p.sex, direction=direction)
    # the upright pose: every frame parallel to the lab
    t = J.time_jet(np.zeros(1))
    kin = pose_kinematics(t, p, geo, pelvis_origin=J.const(np.array([[0.0, 0.0, 1.0]])),
                          pelvis_R=J.const(np.eye(3)[None]), rel={})
    R = {s: kin.R[s].v for s in SEGMENTS}
    O = {s: kin.origin[s].v for s in SEGMENTS}
    markers = {lab: O[seg] + R[seg][0] @ local for lab, (seg, local) in marker_set(geo, p.height).items()}
    joints = {j: O[dist] for j, (_, dist) in JOINTS.items()}
    model, _ = inertial_model(ModelPoses(R, O, joints, {}), markers, body_mass=p.mass, sex=p.sex)
    for name in ("pelvis", "trunk", "head", "forearm_l", "forearm_r"):
        out[name] = model[name]
    for sg in ("_l", "_r"):
        whole, toes = model["foot" + sg], out["toes" + sg]
        m_f = whole.mass - toes.mass
        com = (whole.mass * whole.com - toes.mass * (geo.mtp + toes.com)) / m_f
        out["foot" + sg] = type(whole)(m_f, com, whole.inertia * (m_f / whole.mass), whole.length)
    return out


# ------------------------------------------------------------------------------ helpers

def s5(u: J.Jet) -> J.Jet:
    """Quintic smoothstep 6u⁵ − 15u⁴ + 10u³ (zero 1st and 2nd derivatives at 0 and 1)."""
    u2 = u * u
    return u2 * u * (10.0 + u * (-15.0 + 6.0 * u))


def clip01(u: J.Jet) -> J.Jet:
    """Clamp to [0, 1]; outside, the value is constant (derivatives zero)."""
    lo, hi = u.v < 0, u.v > 1
    v = np.clip(u.v, 0, 1)
    d = np.where(lo | hi, 0.0, u.d)
    dd = np.where(lo | hi, 0.0, u.dd)
    return J.Jet(v, d, dd)


def where(mask, a: J.Jet, b: J.Jet) -> J.Jet:
    m = np.asarray(mask)
    a, b = J._j(a), J._j(b)
    shape = np.broadcast_shapes(a.shape, b.shape)
    mm = m.reshape(m.shape + (1,) * (len(shape) - m.ndim))
    return J.Jet(np.where(mm, a.v, b.v), np.where(mm, a.d, b.d), np.where(mm, a.dd, b.dd))


_ROT_SLOTS = {  # (row, col) of cos, −sin, sin and the unit entry for each axis
    "x": ((1, 1), (2, 2), (1, 2), (2, 1), (0, 0)),
    "y": ((0, 0), (2, 2), (2, 0), (0, 2), (1, 1)),
    "z": ((0, 0), (1, 1), (0, 1), (1, 0), (2, 2)),
}


def rot(axis: str, angle: J.Jet) -> J.Jet:
    """Rotation matrices (n, 3, 3) about a coordinate axis, with their time derivatives."""
    c, s = J.cos(angle), J.sin(angle)
    (c1, c2, ms, ps, one) = _ROT_SLOTS[axis]
    out = []
    for k, (cc, ss) in enumerate(((c.v, s.v), (c.d, s.d), (c.dd, s.dd))):
        m = np.zeros(angle.shape + (3, 3))
        m[(..., *c1)] = cc
        m[(..., *c2)] = cc
        m[(..., *ms)] = -ss
        m[(..., *ps)] = ss
        if k == 0:
            m[(..., *one)] = 1.0
        out.append(m)
    return J.Jet(*out)


def cardan(seq: str, a, b, c) -> J.Jet:
    return J.matmul(J.matmul(rot(seq[0], a), rot(seq[1], b)), rot(seq[2], c))


def apply(R: J.Jet, p: J.Jet, local) -> J.Jet:
    """Point fixed in a segment: p + R @ local (local constant (3,) or (n, 3))."""
    loc = np.broadcast_to(np.asarray(local, float), p.shape)
    return p + J.matmul(R, J.const(loc))


def columns(x: J.Jet, y: J.Jet, z: J.Jet) -> J.Jet:
    return J.stack([x, y, z], -1)


# ------------------------------------------------------------------------------ feet

@dataclass
class FootPath:
    R: J.Jet                 # (n, 3, 3) foot orientation
    ankle: J.Jet             # (n, 3)
    R_toes: J.Jet
    mtp: J.Jet
    in_stance: np.ndarray    # (n,) bool
    stance_s: np.ndarray     # phase in stance [0, 1] (NaN in swing)
    nominal_cop: np.ndarray  # (n, 3) nominal COP under the foot (NaN in swing)
    strikes: np.ndarray      # heel-strike times
    offs: np.ndarray         # toe-off times


#: where the nominal COP reaches the MTP joint (phase of stance), and how far beyond it (m) it
#: goes by toe off: it leaves the heel briskly, passes under the midfoot and reaches the
#: metatarsal heads by the other foot's strike, as measured COP paths do (at 0.97 of the way by
#: then, as before stop 29, the ankle moment in late stance was 2.1–2.2 N·m/kg against people's
#: 1.2; the COP 16–20 cm ahead of the ankle)
COP_AT_MTP, COP_BEYOND_MTP = 0.85, 0.045


def _stance_timing(tv: np.ndarray, p: WalkerParams, t0: float):
    """For times ``tv`` (n,) and a foot striking at ``t0`` + kT: the stride index k, the time
    since that strike (s), whether the foot is in stance, and the stance phase (0 … 1)."""
    T, ts = p.stride_time, p.stance_fraction * p.stride_time
    k = np.floor((tv - t0) / T)
    tau = tv - t0 - k * T
    return k, tau, tau <= ts, tau / ts


def nominal_cop_local(s: np.ndarray, side: str, geo: Geometry):
    """The nominal COP under a foot at stance phases ``s``, in its foot frame (x from the ankle,
    lateral positive to the foot's outside... here + to the left): heel + 2 cm → MTP joint by
    :data:`COP_AT_MTP` → :data:`COP_BEYOND_MTP` beyond it at toe off; lateral to medial by
    1.6 cm. Returns (x, y) arrays."""
    s = np.clip(s, 0.0, 1.0)
    a = COP_AT_MTP
    prog = 1.0 - (1.0 - np.clip(s / a, 0.0, 1.0)) ** 2
    x = geo.heel[0] + 0.02 + (geo.mtp[0] - geo.heel[0] - 0.02) * prog + COP_BEYOND_MTP * np.clip((s - a) / (1 - a), 0, 1)
    y = (1 if side == "left" else -1) * (0.008 - 0.016 * s)
    return x, y


def foot_path(t: J.Jet, p: WalkerParams, geo: Geometry, side: str, *, x0: float, t0: float,
              slip: "SlipSpec | None" = None) -> FootPath:
    """Pose of one foot and its toes over time: the solved gait's (:mod:`gaitlab.synth.gait`),
    the left foot's path, the right's mirrored, striking at ``t0`` + kT with its heel at ``x0``
    + k·stride (on a treadmill at ``x0``, carried back by the belt). A ``slip`` of this foot
    carries it forward in its slipping stance, and its swing back to its next footprint.
    """
    from .gait import people_gait
    T = p.stride_time
    tv = t.v
    n = t.shape
    ankle, R, R_toes = people_gait(p).foot(tv - t0)
    if side == "right":
        f = np.array([1.0, -1.0, 1.0])
        ankle = J.Jet(ankle.v * f, ankle.d * f, ankle.dd * f)
        R, R_toes = _mirror(R), _mirror(R_toes)
    k, tau, stance, s = _stance_timing(tv, p, t0)
    shift = J.const(np.full(n, x0))
    if p.treadmill:                    # the gait seen from the belt: carried back at its speed
        shift = shift - (t - t0) * p.speed
    if slip is not None and slip.side == side:
        tj = t - J.const(t0 + k * T)
        D = slip.displacement(tj, k)                               # in the slipping stance
        u_sw = clip01((tj - p.stance_fraction * T) * (1.0 / ((1 - p.stance_fraction) * T)))
        back = (1.0 - _s7(u_sw)) * (slip.distance * (k == slip.stride))      # its swing back
        shift = shift + where(stance, D, back)
    off = J.stack([shift, J.const(np.zeros(n)), J.const(np.zeros(n))], -1)
    ankle = ankle + off
    mtp = apply(R, ankle, geo.mtp)
    yaw = np.deg2rad(p.toe_out_deg) * (1 if side == "left" else -1)
    x_rel, lat = nominal_cop_local(s, side, geo)
    heel_x = shift.v + k * p.stride_length           # the footprint's heel (on a treadmill x0 − vτ)
    cop = np.column_stack([heel_x + np.cos(yaw) * (x_rel - geo.heel[0]) - np.sin(yaw) * lat,
                           (0.5 if side == "left" else -0.5) * p.step_width + np.sin(yaw) * (x_rel - geo.heel[0])
                           + np.cos(yaw) * lat, np.zeros(len(tv))])
    cop[~stance] = np.nan
    ks = np.arange(np.floor((tv[0] - t0) / T) - 1, np.floor((tv[-1] - t0) / T) + 2)
    strikes = t0 + ks * T
    return FootPath(R=R, ankle=ankle, R_toes=R_toes, mtp=mtp, in_stance=stance,
                    stance_s=np.where(stance, np.clip(s, 0, 1), np.nan), nominal_cop=cop, strikes=strikes,
                    offs=strikes + p.stance_fraction * T)


def _mirror(R: J.Jet) -> J.Jet:
    """M R M with M = diag(1, −1, 1): a rotation seen in the mirror y → −y."""
    f = np.array([1.0, -1.0, 1.0])
    f = f[:, None] * f[None, :]
    return J.Jet(R.v * f, R.d * f, R.dd * f)


def _s7(u: J.Jet) -> J.Jet:
    """Septic smoothstep 35u⁴ − 84u⁵ + 70u⁶ − 20u⁷ (C3 at 0 and 1)."""
    u2 = u * u
    return u2 * u2 * (35.0 + u * (-84.0 + u * (70.0 - 20.0 * u)))


def _feet(t: J.Jet, p: WalkerParams, geo: Geometry, *, x_start: float, t0: float, slip) -> dict:
    """Both feet's paths: the left strikes at ``t0`` from ``x_start``, the right half a stride
    later and (overground) half a stride further."""
    return {"left": foot_path(t, p, geo, "left", x0=x_start, t0=t0, slip=slip),
            "right": foot_path(t, p, geo, "right", x0=x_start + 0.5 * (0 if p.treadmill else p.stride_length),
                               t0=t0 + 0.5 * p.stride_time, slip=slip)}


@dataclass(frozen=True)
class SlipSpec:
    """A slip: in stance ``stride`` of ``side`` the foot slides forward by ``distance`` (m),
    starting ``onset`` s after heel strike and lasting ``duration`` s (quintic profile)."""
    side: str
    stride: int
    distance: float = 0.25
    onset: float = 0.03
    duration: float = 0.25

    def displacement(self, tau: J.Jet, k) -> J.Jet:
        """Slide (m) at ``tau`` s after the heel strike of stance ``k``."""
        u = clip01((tau - self.onset) * (1.0 / self.duration))
        on = (np.asarray(k) == self.stride).astype(float)
        return s5(u) * (self.distance * on)


# ------------------------------------------------------------------------------ the body

@dataclass
class Kinematics:
    R: dict       # segment -> Jet (n, 3, 3)
    origin: dict  # segment -> Jet (n, 3): joint centre at the segment's proximal end
    feet: dict    # side -> FootPath
    reach_max: float = 0.0   # longest hip–ankle distance in stance (m)


def leg_ik(hip: J.Jet, ankle: J.Jet, foot_R: J.Jet, L1: float, L2: float, strict: bool = True):
    d = ankle - hip
    ell = J.norm(d)
    dh = d * J.reciprocal(ell).expand(-1)
    if np.any(ell.v >= L1 + L2):
        if strict:
            raise ValueError(f"the leg cannot reach the foot ({ell.v.max():.3f} m > {L1 + L2:.3f} m): "
                             "pelvis too high for the footprints")
        over = ell.v >= 0.999 * (L1 + L2)               # while the solve converges only
        raw_max = float(ell.v.max())
        ell = J.Jet(np.where(over, 0.999 * (L1 + L2), ell.v), np.where(over, 0, ell.d), np.where(over, 0, ell.dd))
        dh = d * J.reciprocal(J.norm(d)).expand(-1)
    else:
        raw_max = float(ell.v.max())
    cos_a = (L1 ** 2 + ell * ell - L2 ** 2) * J.reciprocal(ell * (2 * L1))
    sin_a = J.sqrt(1.0 - cos_a * cos_a)
    f = foot_R[..., 0]
    f = f - dh * J.dot(f, dh).expand(-1)
    e = J.normalize(f)
    u = dh * cos_a.expand(-1) + e * sin_a.expand(-1)
    knee = hip + u * L1
    s = J.normalize(ankle - knee)
    y = J.normalize(J.cross(e, dh))
    z_t, z_s = -u, -s
    R_thigh = columns(J.cross(y, z_t), y, z_t)
    R_shank = columns(J.cross(y, z_s), y, z_s)
    return R_thigh, R_shank, knee, raw_max


@dataclass(frozen=True)
class Pull:
    """An external force on the trunk (N, lab frame) applied at ``point`` (trunk frame) from
    ``start`` for ``duration`` s."""
    force: tuple = (44.5, 0.0, 0.0)
    start: float = 2.0
    duration: float = 0.5
    point: tuple = (0.0, 0.0, 0.0)

    def at(self, t: np.ndarray) -> np.ndarray:
        on = (t >= self.start) & (t < self.start + self.duration)
        return on[:, None] * np.asarray(self.force, float)[None, :]


def _reach(geo: Geometry, knee_deg):
    """Hip–ankle distance (m) at a knee flexion (deg; scalar or array)."""
    L1, L2 = geo.lengths["thigh"], geo.lengths["shank"]
    return np.sqrt(L1 ** 2 + L2 ** 2 + 2 * L1 * L2 * np.cos(np.deg2rad(knee_deg)))


#: The pelvis, trunk and head orientations in the lab over the stride (deg; the left heel
#: strikes at phase 0): per segment and angle of the z-x-y Cardan sequence (rotation about the
#: vertical, + turning left; obliquity/roll about the walking direction, + left side up, the
#: segment's top tipping to the right; tilt/pitch, + anterior), the mean and the (cos, sin)
#: coefficients of harmonics 1 and 3 (rotation, obliquity: they change sign from step to step)
#: or 2 and 4 (tilt: the same each step). The pelvis is the mean curve of Schwartz et al.
#: (2008, free speed: ``data/norms``); the trunk and head are what the subject of c3d.org's
#: Qualisys sample did (IOR full-body markers, 1.5 strides at 1.45 m/s: trunk rotation ±5.4°
#: against the pelvis's ±4.3°, the trunk leaning 1.5° towards the leading leg at each heel
#: strike, the head within ±1.5° of level). The means are the walker's own upright posture
#: (pelvis tilt 10°, trunk lean 4°, head 2°), not the subject's. Both fits are re-derived from
#: the files by ``tests/test_synth.py::test_upper_body_is_the_measured_one``.
UPPER_BODY = {
    "pelvis": {"yaw": (0.0, {1: (-3.75, -2.10), 3: (-0.35, 0.37)}),
               "roll": (0.0, {1: (1.85, 2.12), 3: (-1.19, 0.22)}),
               "pitch": (10.0, {2: (0.41, -0.72), 4: (0.15, -0.03)})},
    "trunk": {"yaw": (0.0, {1: (4.98, -2.15), 3: (-0.02, 0.42)}),
              "roll": (0.0, {1: (-1.47, -0.26), 3: (0.28, -0.11)}),
              "pitch": (4.0, {2: (1.03, -1.32), 4: (0.27, -0.30)})},
    "head": {"yaw": (0.0, {1: (2.03, -0.96), 3: (0.33, -0.06)}),
             "roll": (0.0, {1: (-0.22, 0.72), 3: (-0.16, 0.59)}),
             "pitch": (2.0, {2: (0.23, -1.22), 4: (0.01, -0.10)})},
}


def _upper_angle(t: J.Jet, omega: float, mean: float, harmonics: dict) -> J.Jet:
    coeffs = [np.deg2rad(mean)] + [tuple(np.deg2rad(harmonics.get(k, (0.0, 0.0))))
                                   for k in range(1, max(harmonics) + 1)]
    return J.fourier(t, omega, coeffs)


def upper_rotations(t: J.Jet, p: WalkerParams) -> dict:
    """The rotations (segment → Jet (n, 3, 3)) of the pelvis, trunk, head and arms: prescribed
    functions of time that do not depend on the pelvis path, so a solve computes them once.
    The pelvis, trunk and head follow :data:`UPPER_BODY` in the lab; the arms swing relative to
    the trunk."""
    w = 2 * np.pi / p.stride_time
    R = {seg: cardan("zxy", *(_upper_angle(t, w, *UPPER_BODY[seg][a]) for a in ("yaw", "roll", "pitch")))
         for seg in ("pelvis", "trunk", "head")}
    R_t = R["trunk"]
    for side, sg in (("left", "_l"), ("right", "_r")):
        ph = np.pi if side == "left" else 0.0
        # arms swing opposite to the ipsilateral leg (the left arm back at the left heel strike):
        # shoulder flexion 8° ± 18°, elbow 25° ± 12°, most flexed with the arm forward
        flex = J.fourier(t + ph / w, w, [np.deg2rad(-8.0), (np.deg2rad(-18.0), 0.0)])
        abd = J.const(np.full(t.shape, np.deg2rad(6.0) * (1 if side == "left" else -1)))
        R_ua = J.matmul(R_t, cardan("yxz", flex, abd, J.const(np.zeros(t.shape))))
        elbow = J.fourier(t + ph / w, w, [np.deg2rad(-25.0), (np.deg2rad(-12.0), 0.0)])
        R["upper_arm" + sg] = R_ua
        R["forearm" + sg] = J.matmul(R_ua, rot("y", elbow))
    return R


def _pelvis_origin(pelvis_xy: J.Jet, pelvis_z: J.Jet) -> J.Jet:
    return J.stack([pelvis_xy[..., 0], pelvis_xy[..., 1], pelvis_z], -1)


def _hips(R_p: J.Jet, geo: Geometry, origin_p: J.Jet) -> dict:
    """The hip joint centres (side → Jet (n, 3), m) for a pelvis rotation and origin: all a
    pelvis-height refit needs of the body, and where :func:`body_kinematics` hangs the legs."""
    return {side: apply(R_p, origin_p, geo.hjc[side]) for side in ("left", "right")}


def body_kinematics(t: J.Jet, p: WalkerParams, geo: Geometry, pelvis_xy: J.Jet, feet: dict,
                    pelvis_z: J.Jet, strict: bool = True, rotations: dict | None = None) -> Kinematics:
    """All segment poses for a given pelvis path (the solve provides it); ``rotations``: those of
    :func:`upper_rotations` at ``t``, if already computed."""
    R = dict(upper_rotations(t, p) if rotations is None else rotations)
    R_p = R["pelvis"]
    origin_p = _pelvis_origin(pelvis_xy, pelvis_z)
    hips = _hips(R_p, geo, origin_p)
    O = _upper_origins(R, origin_p, geo)
    reach = 0.0
    for side, sg in (("left", "_l"), ("right", "_r")):
        fp = feet[side]
        hip = hips[side]
        R_th, R_sh, knee, ell = leg_ik(hip, fp.ankle, fp.R, geo.lengths["thigh"], geo.lengths["shank"],
                                       strict=strict)
        reach = max(reach, ell)
        R["thigh" + sg], O["thigh" + sg] = R_th, hip
        R["shank" + sg], O["shank" + sg] = R_sh, knee
        R["foot" + sg], O["foot" + sg] = fp.R, fp.ankle
        R["toes" + sg], O["toes" + sg] = fp.R_toes, fp.mtp
    return Kinematics(R=R, origin=O, feet=feet, reach_max=reach)


def _upper_origins(R: dict, origin_p: J.Jet, geo: Geometry) -> dict:
    """Origins (segment → Jet (n, 3)) of the pelvis, trunk, head and arms, from their rotations
    ``R`` (:func:`upper_rotations`) and the pelvis origin."""
    O = {"pelvis": origin_p, "trunk": apply(R["pelvis"], origin_p, geo.lumbar)}
    O["head"] = apply(R["trunk"], O["trunk"], geo.neck)
    for side, sg in (("left", "_l"), ("right", "_r")):
        sh = apply(R["trunk"], O["trunk"], geo.shoulder[side])
        O["upper_arm" + sg] = sh
        O["forearm" + sg] = apply(R["upper_arm" + sg], sh, [0, 0, -geo.lengths["upper_arm"]])
    return O


@dataclass
class Dynamics:
    com: J.Jet                # (n, 3)
    H: np.ndarray             # (n, 3) angular momentum about the COM, kg·m²/s
    dH: np.ndarray            # (n, 3) its derivative
    F: np.ndarray             # (n, 3) total ground reaction, N
    M_req: np.ndarray         # (n, 3) moment the ground must supply about the COM, N·m
    seg_com: dict             # segment -> Jet (n, 3)
    omega: dict               # segment -> (n, 3) angular velocity, lab frame
    alpha: dict
    H_seg: dict               # segment -> (n, 3) contribution to H


def angular(R: J.Jet):
    """ω and α (lab frame) from R, Ṙ, R̈: ω̂ = Ṙ Rᵀ, α̂ = R̈ Rᵀ − ω̂²."""
    Rt = np.swapaxes(R.v, -1, -2)
    W = R.d @ Rt
    A = R.dd @ Rt - W @ W
    w = np.stack([W[..., 2, 1], W[..., 0, 2], W[..., 1, 0]], -1)
    a = np.stack([A[..., 2, 1], A[..., 0, 2], A[..., 1, 0]], -1)
    return w, a


def dynamics(kin: Kinematics, params: dict, mass: float, ext_force: np.ndarray,
             ext_point: np.ndarray | None, known: dict | None = None) -> Dynamics:
    """Whole-body dynamics of posed segments; ``known``: segment → (ω, α) already computed
    (by :func:`angular`) for segments whose rotation is known in advance."""
    seg_com, omega, alpha = {}, {}, {}
    total = None
    known = known or {}
    for name in SEGMENTS:
        sp = params[name]
        c = apply(kin.R[name], kin.origin[name], sp.com)
        seg_com[name] = c
        omega[name], alpha[name] = known[name] if name in known else angular(kin.R[name])
        total = c * sp.mass if total is None else total + c * sp.mass
    com = total * (1.0 / mass)
    H = np.zeros(com.shape)
    dH = np.zeros(com.shape)
    H_seg = {}
    for name in SEGMENTS:
        sp = params[name]
        Rv = kin.R[name].v
        Iw = Rv @ sp.inertia @ np.swapaxes(Rv, -1, -2)
        r = seg_com[name].v - com.v
        v = seg_com[name].d - com.d
        a = seg_com[name].dd - com.dd
        w, al = omega[name], alpha[name]
        Iw_w = np.einsum("nij,nj->ni", Iw, w)
        h_i = sp.mass * np.cross(r, v) + Iw_w
        H_seg[name] = h_i
        H += h_i
        dH += sp.mass * np.cross(r, a) + np.einsum("nij,nj->ni", Iw, al) + np.cross(w, Iw_w)
    F = mass * (com.dd + np.array([0.0, 0.0, G])) - ext_force
    M_ext = np.zeros_like(F) if ext_point is None else np.cross(ext_point - com.v, ext_force)
    return Dynamics(com=com, H=H, dH=dH, F=F, M_req=dH - M_ext, seg_com=seg_com, omega=omega,
                    alpha=alpha, H_seg=H_seg)


# ------------------------------------------------------------------------------ the solve

def _solve_pelvis(beta: np.ndarray, b: np.ndarray, period: float) -> np.ndarray:
    """x (n, q) with (I − diag(β) D₂) x = b, D₂ the second derivative of the periodic
    trigonometric interpolant on n points over ``period`` (Nyquist term dropped), β (n,) > 0.

    Divided by β the system is symmetric positive definite, diag(1/β) + L with L = −D₂
    diagonal in Fourier space, so it is solved by conjugate gradients preconditioned with
    (mean(1/β) + L)⁻¹, two FFTs a step (κ ≤ max β / min β, about 2 in walking: ~15 steps to a
    residual of 1e-13), instead of factorising the dense n × n matrix (n³/3: 0.05 s at
    n = 828, each iteration of the solve). With some β ≤ 0 (no load), or if the iteration
    stalls, the dense system is solved.
    """
    n = len(beta)
    k = np.arange(n // 2 + 1)
    w2 = (2 * np.pi * k / period) ** 2
    if n % 2 == 0:
        w2[-1] = 0.0                                  # the Nyquist term is dropped
    w2 = w2[:, None]

    def L(x):
        return np.fft.irfft(w2 * np.fft.rfft(x, axis=0), n=n, axis=0)

    if np.all(beta > 0):
        ib = (1.0 / beta)[:, None]
        c = float(ib.mean())

        def precond(r):
            return np.fft.irfft(np.fft.rfft(r, axis=0) / (c + w2), n=n, axis=0)

        rhs = b * ib
        scale = np.linalg.norm(rhs, axis=0)
        scale[scale == 0] = 1.0
        x = precond(rhs)
        r = rhs - (ib * x + L(x))
        z = precond(r)
        d = z
        rz = np.sum(r * z, axis=0)
        for _ in range(200):
            Ad = ib * d + L(d)
            alpha = rz / np.sum(d * Ad, axis=0)
            x = x + alpha * d
            r = r - alpha * Ad
            if np.max(np.linalg.norm(r, axis=0) / scale) < 1e-13:
                return x
            z = precond(r)
            rz_new = np.sum(r * z, axis=0)
            d = z + (rz_new / rz) * d
            rz = rz_new
    D2 = -L(np.eye(n))
    return np.linalg.solve(np.eye(n) - beta[:, None] * D2, b)


def _trig_coefficients(values: np.ndarray, period: float):
    """One-sided Fourier coefficients of periodic samples (the Nyquist term dropped, so the
    interpolant is real) and their angular frequencies."""
    n = len(values)
    c = np.fft.rfft(values, axis=0) / n
    if n % 2 == 0:
        c[-1] = 0.0
    return c, 2 * np.pi * np.arange(len(c)) / period


def _trig_eval(values: np.ndarray, period: float, t: np.ndarray, t_grid0: float) -> J.Jet:
    """The periodic trigonometric interpolant of ``values`` (grid from t_grid0 over one
    period) and its two derivatives at times ``t`` (exact for the interpolant). ``values`` may
    hold several signals as columns (n, q): the phases are computed once for all."""
    c, wk = _trig_coefficients(np.asarray(values, float), period)
    scale = np.where(wk == 0, 1.0, 2.0)
    cs = c * (scale if c.ndim == 1 else scale[:, None])
    w = wk if c.ndim == 1 else wk[:, None]
    ph = np.exp(1j * np.outer(np.asarray(t) - t_grid0, wk))     # (m, K)
    return J.Jet(np.real(ph @ cs), np.real(ph @ (cs * 1j * w)), np.real(ph @ (cs * -(w ** 2))))


def _trig_grid(values: np.ndarray, period: float) -> J.Jet:
    """:func:`_trig_eval` at the grid's own times, by FFT: the same interpolant (Nyquist term
    dropped), in O(n log n)."""
    n = len(values)
    c, wk = _trig_coefficients(np.asarray(values, float), period)
    return J.Jet(np.fft.irfft(c * n, n=n), np.fft.irfft(c * n * 1j * wk, n=n),
                 np.fft.irfft(c * n * -(wk ** 2), n=n))


@dataclass
class Walk:
    """A generated walk: kinematics, dynamics and foot loads at times ``t``."""
    params: WalkerParams
    geo: Geometry
    inertia: dict
    t: np.ndarray
    kin: Kinematics
    dyn: Dynamics
    foot_force: dict          # side -> (n, 3) N
    foot_cop: dict            # side -> (n, 3) m (NaN when unloaded)
    foot_free_moment: dict    # side -> (n,) N·m about +z
    weight_shift: np.ndarray  # (n,) share of the vertical load on the left foot
    cop_correction: np.ndarray  # (n, 3) δ: how far the COPs had to move from the nominal paths
    ext_force: np.ndarray
    pelvis_coeffs: dict = field(default_factory=dict)

    @property
    def events(self) -> dict:
        out = {}
        for side, fp in self.kin.feet.items():
            sel = lambda a: a[(a >= self.t[0]) & (a <= self.t[-1])]  # noqa: E731
            out[side] = {"foot_strike": sel(fp.strikes), "foot_off": sel(fp.offs)}
        return out


#: height (m) above the COM of the point the feet's forces point at, as nearly as a squeeze
#: between them allows, in double support (people's ground reactions point at a "virtual
#: pivot" ~0.1–0.3 m above the COM; None: both feet carry a share of the same resultant)
DS_VP_HEIGHT = 0.15
#: the leading foot's share of the load over which its squeeze fades in after its strike
DS_FADE = 0.2
#: the trailing foot's share of the load (as a fraction of DS_FADE) over which the squeeze fades
#: out before its toe off: 0.2 % of the load, the last ~0.4 ms. Over 5 % (the last ~10 ms) the
#: fade put a +0.07 N·m/kg spike into the leading hip's moment, which 100 Hz samples caught
#: anywhere from its foot to its top; over 20–40 % it raised the hip's loading peak to
#: 0.9–1.06 N·m/kg. The squeeze needed there is small by itself (~0.003 BW)
FADE_OUT = 0.01


def _weight_shift(p: WalkerParams, feet: dict) -> np.ndarray:
    """Share (n,) of the vertical load on the left foot (see :func:`_loads`)."""
    T, ts = p.stride_time, p.stance_fraction * p.stride_time
    sl, sr = feet["left"].stance_s, feet["right"].stance_s
    in_l, in_r = feet["left"].in_stance, feet["right"].in_stance
    both = in_l & in_r
    lead_left = both & (np.nan_to_num(sl, nan=9) < np.nan_to_num(sr, nan=9))
    s_lead = np.where(lead_left, sl, sr)
    u = np.clip(np.nan_to_num(s_lead) * ts / (ts - 0.5 * T), 0.0, 1.0)
    # weight shift: sigmoid in the middle, slope ½ at both ends, so a foot's load rises from
    # zero at heel strike and falls to zero at toe off briskly, as plates record it
    g = u - WEIGHT_SHIFT_A * np.sin(2 * np.pi * u) / (2 * np.pi)
    w_l = np.where(in_l & ~in_r, 1.0, 0.0)
    return np.where(both, np.where(lead_left, g, 1.0 - g), w_l)


def _loads(t: np.ndarray, p: WalkerParams, feet: dict, dyn: Dynamics):
    """Share the total ground reaction between the feet; COPs and free moments.

    Single support: the stance foot takes everything. Double support: the leading foot (the
    one that struck last, i.e. with the smaller stance phase) takes G(u) = u − a sin(2πu)/2π
    (a = :data:`WEIGHT_SHIFT_A`), u running 0 → 1 from its heel strike to the other foot's toe
    off; the trailing foot takes 1 − G.
    """
    n = len(t)
    w_l = _weight_shift(p, feet)
    in_r = feet["right"].in_stance
    w = {"left": w_l, "right": np.where(in_r, 1.0 - w_l, 0.0)}
    F = dyn.F
    com = dyn.com.v
    # net COP from the moment balance (floor z = 0): exact
    fz = F[:, 2]
    dz = -com[:, 2]
    px = com[:, 0] + (dz * F[:, 0] - dyn.M_req[:, 1]) / fz
    py = com[:, 1] + (dyn.M_req[:, 0] + dz * F[:, 1]) / fz
    P = np.column_stack([px, py, np.zeros(n)])
    d = P - com
    T_total = dyn.M_req[:, 2] - (d[:, 0] * F[:, 1] - d[:, 1] * F[:, 0])
    nominal = sum(np.nan_to_num(feet[k].nominal_cop) * w[k][:, None] for k in ("left", "right"))
    delta = P - nominal
    delta[:, 2] = 0.0
    out_f, out_c, out_t = {}, {}, {}
    for k in ("left", "right"):
        out_f[k] = F * w[k][:, None]
        c = feet[k].nominal_cop + delta
        c[w[k] <= 0] = np.nan
        out_c[k] = c
        out_t[k] = T_total * w[k]
    # double support: a horizontal squeeze ±s·û between the feet along the line joining their
    # COPs (so the net force, the net COP and every moment stay exactly as they were), s making
    # each foot's force point as nearly as it can at a point DS_VP_HEIGHT above the COM: the
    # leading foot brakes while the trailing one pushes off, as people's do, instead of both
    # carrying a share of the same resultant
    both = (w["left"] > 0) & (w["right"] > 0)
    if DS_VP_HEIGHT is not None and both.any():
        cl, cr = out_c["left"][both], out_c["right"][both]
        dc = cl - cr
        dc[:, 2] = 0.0
        u = dc / np.linalg.norm(dc, axis=1, keepdims=True)
        vp = com[both] + np.array([0.0, 0.0, DS_VP_HEIGHT])
        num = np.zeros(both.sum())
        den = np.zeros(both.sum())
        for k, sgn, c in (("left", 1.0, cl), ("right", -1.0, cr)):
            e = vp - c
            g = np.cross(out_f[k][both], e)
            h = sgn * np.cross(u, e)
            num += np.sum(g * h, axis=1)
            den += np.sum(h * h, axis=1)
        # faded in as the leading foot's share of the load grows to DS_FADE after its strike, and
        # out over the trailing foot's last FADE_OUT · DS_FADE of it (a foot with no load takes no
        # horizontal force), smoothly (C2)
        sl = np.nan_to_num(feet["left"].stance_s, nan=9.0)[both]
        sr = np.nan_to_num(feet["right"].stance_s, nan=9.0)[both]
        share = np.where(sl < sr, w["left"][both], w["right"][both])
        fade = (s5(J.const(np.clip(share / DS_FADE, 0.0, 1.0))).v
                * s5(J.const(np.clip((1.0 - share) / (FADE_OUT * DS_FADE), 0.0, 1.0))).v)
        sq = -num / den * fade
        out_f["left"][both] += sq[:, None] * u
        out_f["right"][both] -= sq[:, None] * u
    return out_f, out_c, out_t, w["left"], delta, nominal


#: penalty (s⁴) on the pelvis height's second derivative where a slip or pull makes a leg cap
#: it: harmonics of angular frequency ω are kept by 1 / (1 + μω⁴)
PELVIS_Z_SMOOTHING = 1e-5
#: solve iterations on which the pelvis height is refitted, and how far each refit moves it
#: towards the fit (the horizontal path follows between refits)
REFITS, RELAX = (2, 3, 4, 5, 6), 0.7
#: least knee flexion (deg) any leg is given: the pelvis is lowered where a leg would be
#: straighter (the solved gait's legs keep ≥ 3°, :data:`gaitlab.synth.gait.KNEE_MIN_DEG`; a
#: slip's sliding foot needs the pelvis lower)
KNEE_FLOOR_DEG = 1.5


def _pelvis_height_cap(hips: dict, feet: dict, geo: Geometry, z_now: np.ndarray) -> np.ndarray:
    """The highest pelvis (n,) at which every leg still reaches its ankle with
    :data:`KNEE_FLOOR_DEG` of flexion (``hips``: side → hip centres (n, 3) with the pelvis
    origin at height ``z_now``; heights move the whole body)."""
    cap = np.full(z_now.shape, np.inf)
    reach = _reach(geo, KNEE_FLOOR_DEG)
    for side in ("left", "right"):
        hip, ank = hips[side], feet[side].ankle.v
        dxy2 = np.sum((hip[:, :2] - ank[:, :2]) ** 2, axis=1)
        cap = np.minimum(cap, ank[:, 2] + np.sqrt(np.maximum(reach ** 2 - dxy2, 1e-4)) - (hip[:, 2] - z_now))
    return cap


def _smooth_periodic(values: np.ndarray, period: float, mu: float) -> np.ndarray:
    """Periodic samples smoothed by a penalty ``mu`` on their second derivative: each harmonic
    of angular frequency ω scaled by 1 / (1 + μ ω⁴) (the minimiser of Σ(z − v)² + μ Σ z̈²)."""
    c = np.fft.rfft(values)
    w = 2 * np.pi * np.arange(len(c)) / period
    return np.fft.irfft(c / (1.0 + mu * w ** 4), n=len(values))


def _fit_pelvis_height(target: np.ndarray, cap: np.ndarray, period: float, mu: float) -> np.ndarray:
    """A smooth periodic pelvis height near ``target`` and nowhere above ``cap``: the target
    itself where it is under the cap; else it is lowered where its smoothed version overshoots
    the cap, a few times, then the whole curve by what still overshoots."""
    if np.all(target <= cap):
        return target
    goal = np.minimum(target, cap)
    z = _smooth_periodic(goal, period, mu)
    for _ in range(8):
        over = z - cap
        if over.max() <= 0:
            break
        goal = goal - 1.5 * np.maximum(over, 0.0)
        z = _smooth_periodic(goal, period, mu)
    return z - max(0.0, float((z - cap).max()))


def generate_walk(p: WalkerParams, *, duration: float, rate: float, t0: float = 0.0,
                  slip: SlipSpec | None = None, pull: Pull | None = None,
                  settle: int = 4, x_start: float = 0.0, cop_share: float = 0.45,
                  solve_rate: float | None = None) -> Walk:
    """Generate a walk of ``duration`` s sampled at ``rate`` Hz (the pelvis solve treats one
    stride, or with a slip or pull the whole trial in whole strides, as one period in the
    walker's moving frame).

    The feet and the pelvis height are the solved gait's (:func:`gaitlab.synth.gait.people_gait`);
    the pelvis's horizontal and lateral path is solved here so that the COP follows the nominal
    path exactly. The height is refitted on the iterations :data:`REFITS`, once the horizontal
    path has settled and again as it converges: it stays the gait's wherever every leg reaches
    its foot with :data:`KNEE_FLOOR_DEG` of knee flexion, and is lowered, smoothed by
    :data:`PELVIS_Z_SMOOTHING`, where one would not (a slip's sliding foot); ``settle``
    iterations follow.

    With a ``pull``, the unperturbed walk is converged first and the pull brought in over four
    iterations (continuation). The walker resists it partly with its ankles: a share
    ``cop_share`` (45 %: at 50 % the COP of the perturbation trial left the foot in 5.0 % of its
    loaded frames) of the COP displacement the pull would cause is let happen (the COP moves
    forward under the foot), the rest is taken up by the pelvis path. A slip is brought in the
    same way.
    """
    geo = geometry(p)
    params = inertia(p, geo)
    mass = sum(sp.mass for sp in params.values())
    T = p.stride_time
    # a plain walk repeats every stride (in the walker's moving frame): solve one stride, which
    # is exact for all of them; a slip or pull makes the whole trial one period
    n_str = 1 if slip is None and pull is None else int(np.ceil(duration / T))
    period = n_str * T
    # the pelvis path is a trigonometric polynomial, exact at any output rate; a grid coarser
    # than the output lets the COP stray further from the nominal path (50 Hz: 14 mm, 100: 2 mm)
    n_grid = int(round(period * (solve_rate or rate)))
    tg = t0 + np.arange(n_grid) * (period / n_grid)
    t = J.time_jet(tg)
    v = 0.0 if p.treadmill else p.speed
    feet = _feet(t, p, geo, x_start=x_start, t0=t0, slip=slip)
    # initial pelvis path, and its height's target: the solved gait's (its lateral sway too)
    from .gait import people_gait
    rots = upper_rotations(t, p)
    o_gait = people_gait(p).pelvis_origin(tg - t0, upper_rotations(J.time_jet(tg - t0), p)).v
    x = o_gait[:, 0] + x_start - (p.speed if p.treadmill else 0.0) * (tg - t0)
    y = o_gait[:, 1]
    z = z_gait = o_gait[:, 2]
    ext_full = pull.at(tg) if pull is not None else np.zeros((n_grid, 3))
    special = pull is not None or slip is not None
    # pelvis heights are refitted on these iterations (after the horizontal path has settled,
    # and again once a pull or slip is at full strength); `settle` more keep them fixed
    refit = set(REFITS) | ({7, 8, 9} if special else set())
    n_it = max(refit) + 1 + settle
    floor = _reach(geo, KNEE_FLOOR_DEG)
    # the pelvis, trunk, head and arm rotations and their ω, α: the same on every iteration
    known = {name: angular(R) for name, R in rots.items()}

    def within_reach(xy, z):
        """Kinematics, with the pelvis lowered (uniformly) as far as needed for no leg to be
        straighter than the floor allows: the least Δz with |hip − Δz ẑ − ankle| ≤ floor."""
        kin = body_kinematics(t, p, geo, xy, feet, _trig_grid(z, period), strict=False, rotations=rots)
        if kin.reach_max <= floor:
            return kin, z
        drop = 0.0
        for sg, side in (("_l", "left"), ("_r", "right")):
            d = kin.origin["thigh" + sg].v - kin.feet[side].ankle.v
            dxy2 = np.minimum(d[:, 0] ** 2 + d[:, 1] ** 2, floor ** 2)
            drop = max(drop, float(np.max(d[:, 2] - np.sqrt(floor ** 2 - dxy2))))
        z = z - drop
        return body_kinematics(t, p, geo, xy, feet, _trig_grid(z, period), strict=False, rotations=rots), z

    slip_ramp = None                # the slip's share the feet were last computed with
    for it in range(n_it):
        ramp = float(np.clip((it - 2) / 4, 0.0, 1.0)) if special else 1.0
        ext = ramp * ext_full
        if slip is not None and ramp != slip_ramp:   # continuation: the slip grows to its full distance
            feet = _feet(t, p, geo, x_start=x_start, t0=t0, slip=replace(slip, distance=ramp * slip.distance))
            slip_ramp = ramp
        xs = _trig_grid(x - v * (tg - t0), period) + J.Jet(v * (tg - t0), np.full(n_grid, v), np.zeros(n_grid))
        ys = _trig_grid(y, period)
        xy = J.stack([xs, ys], -1)
        if it < min(refit):
            kin = body_kinematics(t, p, geo, xy, feet, _trig_grid(z, period), strict=False, rotations=rots)
        else:
            if it in refit:
                zj = _trig_grid(z, period)
                hips = _hips(rots["pelvis"], geo, _pelvis_origin(xy, zj))
                cap = _pelvis_height_cap({s: h.v for s, h in hips.items()}, feet, geo, zj.v)
                z_fit = _fit_pelvis_height(z_gait, cap, period, PELVIS_Z_SMOOTHING)
                z = z + RELAX * (z_fit - z)        # part-way: the horizontal path follows
            kin, z = within_reach(xy, z)
        point = apply(kin.R["trunk"], kin.origin["trunk"], pull.point).v if pull is not None else None
        dyn = dynamics(kin, params, mass, ext, point, known=known)
        f, c, tq, wl, delta, nominal = _loads(tg, p, feet, dyn)
        com = dyn.com
        cxy = com.v[:, :2] - np.column_stack([xs.v, ys.v])
        cdd = com.dd[:, :2] - np.column_stack([xs.dd, ys.dd])
        fz = dyn.F[:, 2]
        beta = com.v[:, 2] * mass / fz
        target = nominal.copy()
        if pull is not None:        # the share of the pull's COP displacement the ankles allow
            M_ext = dyn.dH - dyn.M_req
            target[:, 0] += cop_share * (com.v[:, 2] * ext[:, 0] + M_ext[:, 1]) / fz
            target[:, 1] += cop_share * (com.v[:, 2] * ext[:, 1] - M_ext[:, 0]) / fz
        rhs_x = target[:, 0] - cxy[:, 0] + beta * cdd[:, 0] - com.v[:, 2] * ext[:, 0] / fz + dyn.M_req[:, 1] / fz
        rhs_y = target[:, 1] - cxy[:, 1] + beta * cdd[:, 1] - com.v[:, 2] * ext[:, 1] / fz - dyn.M_req[:, 0] / fz
        lin = v * (tg - t0)
        # (I − β D2) x̃ = rhs − v t  (the linear ramp has no second derivative)
        sol = _solve_pelvis(beta, np.column_stack([rhs_x - lin, rhs_y]), period)
        x, y = sol[:, 0] + lin, sol[:, 1]
    # the last horizontal update moved the hips a little: keep every leg within reach
    xs = _trig_grid(x - v * (tg - t0), period) + J.Jet(v * (tg - t0), np.full(n_grid, v), np.zeros(n_grid))
    _, z = within_reach(J.stack([xs, _trig_grid(y, period)], -1), z)
    return _finish(p, geo, params, mass, t0, period, x, y, z, rate, duration, slip, pull, x_start)


def _finish(p, geo, params, mass, t0, period, x_grid, y_grid, z_grid, rate, duration, slip, pull,
            x_start) -> Walk:
    """Evaluate the converged walker at the output times (any rate: the pelvis path is a
    trigonometric polynomial, so it is exact between grid points too)."""
    n_out = int(round(duration * rate))
    to = t0 + np.arange(n_out) / rate
    return evaluate(p, geo, params, mass, t0, period, x_grid, y_grid, z_grid, to, slip, pull, x_start)


def evaluate(p, geo, params, mass, t0, period, x_grid, y_grid, z_grid, times, slip=None, pull=None,
             x_start=0.0) -> Walk:
    v = 0.0 if p.treadmill else p.speed
    n_grid = len(x_grid)
    tg = t0 + np.arange(n_grid) * (period / n_grid)
    t = J.time_jet(times)
    xyz = _trig_eval(np.column_stack([x_grid - v * (tg - t0), y_grid, z_grid]), period, times, t0)
    xs = xyz[:, 0] + J.Jet(v * (times - t0), np.full(len(times), v), np.zeros(len(times)))
    ys, zs = xyz[:, 1], xyz[:, 2]
    feet = _feet(t, p, geo, x_start=x_start, t0=t0, slip=slip)
    kin = body_kinematics(t, p, geo, J.stack([xs, ys], -1), feet, zs)
    ext = pull.at(times) if pull is not None else np.zeros((len(times), 3))
    point = apply(kin.R["trunk"], kin.origin["trunk"], pull.point).v if pull is not None else None
    dyn = dynamics(kin, params, mass, ext, point)
    f, c, tq, wl, delta, _ = _loads(times, p, feet, dyn)
    return Walk(params=p, geo=geo, inertia=params, t=times, kin=kin, dyn=dyn, foot_force=f, foot_cop=c,
                foot_free_moment=tq, weight_shift=wl, cop_correction=delta, ext_force=ext,
                pelvis_coeffs={"x": x_grid, "y": y_grid, "z": z_grid, "period": period, "t0": t0})


# ------------------------------------------------------------------------------ posed bodies

def standing_height(geo: Geometry) -> float:
    """Pelvis origin height (m) when standing upright with the feet flat."""
    return geo.ankle_height + geo.lengths["thigh"] + geo.lengths["shank"] - geo.hjc["left"][2]


def pose_kinematics(t: J.Jet, p: WalkerParams, geo: Geometry, *, pelvis_origin: J.Jet,
                    pelvis_R: J.Jet, rel: dict) -> Kinematics:
    """Forward kinematics: every segment from its parent and a joint rotation.

    ``rel`` maps a joint name of :data:`JOINTS` to a rotation Jet (n, 3, 3) of the distal
    segment relative to the proximal one; joints not given stay at the upright posture
    (identity), so with ``rel = {}`` the body stands with every segment frame parallel to the
    pelvis frame.
    """
    L = geo.lengths
    R, O = {"pelvis": pelvis_R}, {"pelvis": pelvis_origin}
    local_origin = {
        "trunk": geo.lumbar, "head": geo.neck,
        "thigh_l": geo.hjc["left"], "thigh_r": geo.hjc["right"],
        "shank_l": [0, 0, -L["thigh"]], "shank_r": [0, 0, -L["thigh"]],
        "foot_l": [0, 0, -L["shank"]], "foot_r": [0, 0, -L["shank"]],
        "toes_l": geo.mtp, "toes_r": geo.mtp,
        "upper_arm_l": geo.shoulder["left"], "upper_arm_r": geo.shoulder["right"],
        "forearm_l": [0, 0, -L["upper_arm"]], "forearm_r": [0, 0, -L["upper_arm"]],
    }
    joint_of = {d: j for j, (_, d) in JOINTS.items()}
    for seg in SEGMENTS[1:]:
        parent = PARENT[seg]
        rj = rel.get(joint_of[seg])
        R[seg] = R[parent] if rj is None else J.matmul(R[parent], rj)      # R · I is R: no product
        O[seg] = apply(R[parent], O[parent], local_origin[seg])
    return Kinematics(R=R, origin=O, feet={})


def joint_rotation(flex: J.Jet, abd: J.Jet, rot_: J.Jet, *, side: str = "left",
                   hanging: bool = True) -> J.Jet:
    """Rotation of a distal segment: flexion about y, then ab/adduction about x, then axial
    rotation about z (mobile axes). For a segment hanging from its joint (legs, arms),
    flexion moves its distal end forward; abduction moves it laterally."""
    sgn = 1.0 if side == "left" else -1.0
    f = -flex if hanging else flex
    return cardan("yxz", f, sgn * abd, sgn * rot_)


#: the distal subtree of each leg joint the truth loads are computed for
LEG_SUBTREES = {"ankle": ("foot", "toes"), "knee": ("shank", "foot", "toes"),
                "hip": ("thigh", "shank", "foot", "toes")}


def leg_joint_loads(w: "Walk") -> dict:
    """Exact joint reactions of the legs, by the momentum balance of each joint's distal subtree
    (not the segment-by-segment recursion the pipeline uses, so it is an independent truth).

    For joint J with distal subtree S (e.g. the knee: shank, foot, toes) and the ground reaction
    (F at the COP p, free moment T) on the foot:

        F_J = Σ_S m_i (a_i − g) − F
        M_J = Σ_S [I_i α_i + ω_i × I_i ω_i + (c_i − J) × m_i (a_i − g)] − (p − J) × F − T

    the force and moment (about J, lab frame) that the proximal segment applies to the subtree.

    Returns
    -------
    dict "{joint}_{l|r}" → (F (n, 3) N, M (n, 3) N·m)
    """
    g = np.array([0.0, 0.0, -G])
    out = {}
    for side, sg in (("left", "_l"), ("right", "_r")):
        F_grf = np.nan_to_num(w.foot_force[side])
        cop = w.foot_cop[side]
        T = np.zeros_like(F_grf)
        T[:, 2] = np.nan_to_num(w.foot_free_moment[side])
        for joint, segs in LEG_SUBTREES.items():
            J = w.kin.origin[segs[0] + sg].v
            F = -F_grf.copy()
            M = -T - np.cross(np.where(np.isnan(cop), J, cop) - J, F_grf)
            for s in segs:
                sp = w.inertia[s + sg]
                R = w.kin.R[s + sg].v
                I = R @ sp.inertia @ np.swapaxes(R, 1, 2)
                om, al = w.dyn.omega[s + sg], w.dyn.alpha[s + sg]
                c = w.dyn.seg_com[s + sg]
                ma = sp.mass * (c.dd - g)
                F = F + ma
                M = M + (np.einsum("nij,nj->ni", I, al) + np.cross(om, np.einsum("nij,nj->ni", I, om))
                         + np.cross(c.v - J, ma))
            out[joint + sg] = (F, M)
    return out
