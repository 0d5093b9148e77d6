"""Dynamic balance (METHODS.md §6–9, §12): whole-body angular momentum, required coefficient of
friction, foot-placement limits, margin of stability, perturbation recovery, slips, foot
rolling radius and joint quasi-stiffness.

Plain functions (numpy in, numpy out, time first, SI, lab frame: +x walking, +y left, +z up)
and the ``balance_metrics`` stage that applies them to a trial. Sagittal-plane angular momentum
is about +y (forward pitch positive), frontal about +x, transverse about +z.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .dynamics import GRAVITY, stance_mask

__all__ = ["angular_momentum", "AngularMomentum", "normalise_momentum", "momentum_balance",
           "rcof", "rcof_peaks", "extrapolated_com", "placement_limit_sagittal",
           "placement_limit_frontal", "recovery_cycles", "recovery_band_floor", "slip_measures", "slip_phases", "phase_runs",
           "SLIP_PHASES", "rolling_radius",
           "quasi_stiffness", "cycle_regions", "Balance", "balance_metrics"]

G = -GRAVITY[2]
_trapz = getattr(np, "trapezoid", None) or np.trapz      # numpy < 2 names it trapz
PLANES = ("sagittal", "frontal", "transverse")
#: lab axis of each plane's angular momentum
PLANE_AXIS = {"sagittal": 1, "frontal": 0, "transverse": 2}


# ------------------------------------------------------------------ angular momentum

@dataclass(frozen=True)
class AngularMomentum:
    """Whole-body angular momentum about the COM.

    Attributes
    ----------
    H : ndarray (n, 3), kg·m²/s, lab frame
    contributions : dict segment → ndarray (n, 3), kg·m²/s (they sum to H)
    com, com_vel, com_acc : ndarray (n, 3): m, m/s, m/s² (the body's COM)
    mass : float, kg (sum of the segments')
    """
    H: np.ndarray
    contributions: dict
    com: np.ndarray
    com_vel: np.ndarray
    com_acc: np.ndarray
    mass: float


def angular_momentum(states: dict) -> AngularMomentum:
    """H = Σ_i [(r_i − r_G) × m_i (v_i − v_G) + R_i I_i R_iᵀ ω_i] (METHODS §6, seed 003 eq. 4-1).

    ``states``: segment → :class:`gaitlab.dynamics.SegmentState` with ``com_vel``; all the
    body's segments (their masses should sum to the body mass)."""
    segs = list(states)
    M = sum(states[s].mass for s in segs)
    c = sum(states[s].mass * states[s].com for s in segs) / M
    v = sum(states[s].mass * states[s].com_vel for s in segs) / M
    a = sum(states[s].mass * states[s].com_acc for s in segs) / M
    contrib = {}
    for s in segs:
        st = states[s]
        I = st.rotation @ st.inertia_local @ np.swapaxes(st.rotation, 1, 2)
        contrib[s] = (st.mass * np.cross(st.com - c, st.com_vel - v)
                      + np.einsum("nij,nj->ni", I, st.omega))
    return AngularMomentum(sum(contrib.values()), contrib, c, v, a, float(M))


def normalise_momentum(H: np.ndarray, *, mass: float, height: float | None = None,
                       speed: float | None = None, com_height: float | None = None,
                       method: str = "height") -> tuple[np.ndarray, str]:
    """Dimensionless H: ``"height"`` divides by M·h·√(g·h) (h = standing height), ``"speed"``
    by M·V·h_COM (Herr & Popovic 2008: walking speed, mean COM height). Returns (H, divisor
    description)."""
    if method == "height":
        if height is None:
            raise ValueError("normalising H by M·h·√(g·h) needs the subject's height (session "
                             "subject.height_m or --height), or use normalisation = \"speed\"")
        return H / (mass * height * np.sqrt(G * height)), "M·h·sqrt(g·h)"
    if method == "speed":
        return H / (mass * speed * com_height), "M·V·h_COM"
    raise ValueError(f"unknown normalisation {method!r}: 'height' or 'speed'")


def momentum_balance(H: np.ndarray, com: np.ndarray, ground: dict, *, rate: float) -> tuple[np.ndarray, np.ndarray]:
    """dH/dt of the segments (spline derivative) and Σ_k (COP_k − r_G) × F_k + T_k from the
    ground reactions ``ground`` (side → (F, free moment, COP), each (n, 3)), both (n, 3) N·m.
    Their difference is the momentum-balance mismatch (zero for exact data)."""
    from .signal import derivative
    dH = derivative(H, rate=rate, order=1)
    tau = np.zeros_like(H)
    for F, T, p in ground.values():
        tau += np.cross(np.where(np.isnan(p), com, p) - com, np.nan_to_num(F)) + np.nan_to_num(T)
    return dH, tau


# ------------------------------------------------------------------ friction

def rcof(force: np.ndarray, *, threshold: float) -> np.ndarray:
    """Required coefficient of friction (n,): √(Fx² + Fy²)/Fz where Fz ≥ ``threshold`` (N), else
    NaN. ``force`` (n, 3), N, on the foot."""
    f = np.asarray(force, float)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(f[:, 2] >= threshold, np.hypot(f[:, 0], f[:, 1]) / f[:, 2], np.nan)


#: least rise (RCOF units) after a local minimum of the RCOF for it to count as the trough
#: before a loading (or, mirrored, after a push-off) peak: smaller wiggles are the plates'
#: noise over the small vertical force just after the threshold (a 0.0001 wiggle on the
#: falling transient of a 200 Hz record once passed for the trough, and the peak counted was
#: that transient, 68 % above the true loading peak)
RCOF_MIN_RISE = 0.01
#: the loading and the push-off windows of :func:`rcof_peaks`: the first and the last fractions
#: of stance
RCOF_LOADING_WINDOW, RCOF_PUSHOFF_WINDOW = 0.25, 0.4


def rcof_peaks(r: np.ndarray, time: np.ndarray, strike: float, off: float) -> tuple[float, float]:
    """(loading peak, push-off peak) of one stance's RCOF.

    Loading: the first 25 % of stance (:data:`RCOF_LOADING_WINDOW`). The RCOF is large for a
    sample or two after Fz crosses the threshold (a small Fz in the denominator); as in the
    rising-COF method of Chang et al. (2012) the peak counted is the maximum after the curve's
    first trough, i.e. on its rise: the first local minimum after which the curve rises by at
    least :data:`RCOF_MIN_RISE` (a heel-strike transient before it is passed over), or, where
    there is none, the window's first sample if the curve starts rising; NaN where the window
    holds the transient alone.
    Push-off: the maximum over the last 40 % of stance (:data:`RCOF_PUSHOFF_WINDOW`). The RCOF
    often rises all the way to toe off, the propulsive shear falling no faster than the load
    (with a shoulder where the other foot strikes), and its peak is then its last sample above
    the threshold (:func:`rcof_pushoff_at_toe_off`). Until stop 32 push-off was the loading rule
    mirrored (the maximum before the last trough, NaN without one): on such a curve it gave the
    shoulder or the end, or nothing, as a dip of about :data:`RCOF_MIN_RISE` at the shoulder
    went, so noise decided; the maximum moves with the data only as much as they move."""
    def peak(x):
        x = x[np.isfinite(x)]
        if x.size < 3:
            return np.nan
        d = np.diff(x)
        minima = np.flatnonzero((d[:-1] <= 0) & (d[1:] > 0)) + 1      # interior local minima
        later_max = np.maximum.accumulate(x[::-1])[::-1]              # max of x[i:]
        troughs = minima[later_max[minima] - x[minima] >= RCOF_MIN_RISE]
        if troughs.size:
            return float(later_max[troughs[0]])
        return float(x.max()) if d[0] > 0 else np.nan

    load = (time >= strike) & (time <= strike + RCOF_LOADING_WINDOW * (off - strike))
    push = _pushoff_window(r, time, strike, off)
    return peak(r[load]), (float(push.max()) if push.size else np.nan)


def _pushoff_window(r: np.ndarray, time: np.ndarray, strike: float, off: float) -> np.ndarray:
    """The RCOF samples above the threshold (finite) over one stance's push-off window."""
    push = r[(time >= off - RCOF_PUSHOFF_WINDOW * (off - strike)) & (time <= off)]
    return push[np.isfinite(push)]


def rcof_pushoff_at_toe_off(r: np.ndarray, time: np.ndarray, strike: float, off: float) -> bool:
    """Whether one stance's push-off RCOF peak (:func:`rcof_peaks`, the window's maximum) is its
    last sample above the threshold: a curve that rises all the way to toe off."""
    push = _pushoff_window(r, time, strike, off)
    return bool(push.size) and push[-1] == push.max()


# ------------------------------------------------------------------ stability

def extrapolated_com(com: np.ndarray, com_vel: np.ndarray, *, leg_length: float) -> np.ndarray:
    """Hof et al. (2005) extrapolated COM ξ = x + v/ω0, ω0 = √(g/l), l = 1.2 × leg length;
    (n, 3) m (z left as the COM's)."""
    w0 = np.sqrt(G / (1.2 * leg_length))
    xi = com + com_vel / w0
    xi[:, 2] = com[:, 2]
    return xi


def _window(t0: float, t1: float, n: int = 400) -> np.ndarray:
    return np.linspace(t0, t1, n)


def _at(time, x, tt):
    x = np.asarray(x, float)
    if x.ndim == 1:
        return np.interp(tt, time, x)
    return np.column_stack([np.interp(tt, time, x[:, k]) for k in range(x.shape[1])])


def _loads(time, tt, mass, com_acc, force):
    """m (a + g ẑ) over ``tt`` (k, 3): the total ground reaction where it was measured, else from
    the COM acceleration."""
    if force is not None:
        return _at(time, np.nan_to_num(force), tt)
    return mass * (_at(time, com_acc, tt) - GRAVITY)


def placement_limit_sagittal(time, *, com, H, cop_trailing_hs, weight_shift, strike: float, toe_off: float,
                             mass: float | None = None, com_acc=None, force=None) -> float:
    """The forward limit F2x (m, lab x) on the leading foot's COP for one double support (seed
    003 eqs. 4-5 to 4-10; METHODS §8): the placement that brings H_y to zero at toe off,

        F2x = [H_y(HS) + ∫ m R_z a_x − ∫ m (a_z + g)(F1x − c_x) + F1x ∫ m (a_z + g) G]
              / ∫ m (a_z + g) G,     R_z = −c_z,

    integrals from heel strike to the contralateral toe off. ``weight_shift`` (n,): G(t), the
    leading foot's share of the vertical load; ``cop_trailing_hs``: F1 (3,). m (a + g ẑ) is the
    total ground reaction ``force`` (n, 3) N where both feet stood on plates, else
    ``mass`` × (``com_acc`` + g ẑ)."""
    tt = _window(strike, toe_off)
    c = _at(time, com, tt)
    f = _loads(time, tt, mass, com_acc, force)
    g_ = np.interp(tt, time, weight_shift)
    Hy0 = float(np.interp(strike, time, H[:, 1]))
    F1x = float(cop_trailing_hs[0])
    num = Hy0 + _trapz(-c[:, 2] * f[:, 0], tt) - _trapz(f[:, 2] * (F1x - c[:, 0]), tt) + F1x * _trapz(f[:, 2] * g_, tt)
    return float(num / _trapz(f[:, 2] * g_, tt))


def placement_limit_frontal(time, *, com, H, toe_off: float, mid_swing: float, mass: float | None = None,
                            com_acc=None, force=None) -> float:
    """The mediolateral limit F2y (m, lab y) on the stance foot's COP over the first half of
    swing (toe off → mid-swing, the COP held at the stance foot, G = 1): where H_x reaches zero
    at mid-swing from its value at toe off (from dH_x/dt = m[R_y (a_z + g) − R_z a_y]):

        F2y = [−H_x(TO) + ∫ m (a_z + g) c_y + ∫ m R_z a_y] / ∫ m (a_z + g),

    m (a + g ẑ) as in :func:`placement_limit_sagittal`."""
    tt = _window(toe_off, mid_swing)
    c = _at(time, com, tt)
    f = _loads(time, tt, mass, com_acc, force)
    Hx0 = float(np.interp(toe_off, time, H[:, 0]))
    num = -Hx0 + _trapz(f[:, 2] * c[:, 1], tt) + _trapz(-c[:, 2] * f[:, 1], tt)
    return float(num / _trapz(f[:, 2], tt))


# ------------------------------------------------------------------ recovery, slips, shapes

def recovery_band_floor(baseline_curves: np.ndarray, *, sample_fraction: float) -> np.ndarray:
    """The least half-width (n_points,) of the recovery band of :func:`recovery_cycles`, from the
    baseline cycles' curves (n_baseline, n_points) over phases 0…1: 2 % of their mean curve's
    range (noise-free cycles are nearly identical, so two of them give a poor SD), and at each
    point how far the mean curve moves when the cycle is shifted by one sample of event timing
    either way (``sample_fraction``: one sample interval over the cycle's duration; events are
    timed to the sample). Without the second a cycle whose events fell one sample apart from the
    baseline's could read as unrecovered wherever H is steep or sharply peaked."""
    mean = np.asarray(baseline_curves, float).mean(axis=0)
    phase = np.linspace(0.0, 1.0, len(mean))
    moved = np.maximum(np.abs(np.interp(phase + sample_fraction, phase, mean) - mean),
                       np.abs(np.interp(phase - sample_fraction, phase, mean) - mean))
    return np.maximum(0.02 * float(np.ptp(mean)), moved)


def recovery_cycles(curves: np.ndarray, *, baseline: int = 2, min_halfwidth: float = 0.0,
                    inside_fraction: float = 0.95) -> tuple[int | None, float]:
    """Cycles to recover after a perturbation, from time-normalised curves (n_cycles, 101).

    The band is the mean ± 2 SD of the first ``baseline`` cycles (half-width at least
    ``min_halfwidth``, a number or one per point: :func:`recovery_band_floor`); a cycle is
    inside when at least ``inside_fraction`` of its points are
    (a noise spike does not count as a perturbation). The first cycle leaving it is the
    perturbed one; the count runs from it to the first later cycle inside again (1: back
    within the next cycle).
    Returns (count: 0 if no cycle leaves the band, None if the last cycle is still outside;
    peak deviation from the band's mean)."""
    base = curves[:baseline]
    mean, sd = base.mean(axis=0), base.std(axis=0, ddof=1) if baseline > 1 else np.zeros(curves.shape[1])
    half = np.maximum(2 * sd, min_halfwidth)
    outside = (np.abs(curves - mean) > half).mean(axis=1) > 1 - inside_fraction
    dev = float(np.abs(curves[baseline:] - mean).max()) if len(curves) > baseline else 0.0
    after = np.flatnonzero(outside[baseline:])
    if not after.size:
        return 0, dev
    first = baseline + after[0]
    back = np.flatnonzero(~outside[first + 1:])
    return (int(back[0] + 1) if back.size else None), dev


def slip_measures(heel: np.ndarray, time: np.ndarray, strike: float, off: float, *,
                  min_distance: float = 0.03, stop_speed: float = 0.1):
    """Slip of one stance from the heel marker (n, 3) m, over the first half of the stance
    (before heel-off moves the heel forward in every step): the heel's forward (x) travel
    between the slip's onset — its first minimum of forward speed after heel strike — and the
    return of that speed below ``stop_speed`` m/s, and the peak forward speed in between. A
    stance whose heel travels less than ``min_distance`` is no slip: None. Returns dict(onset,
    end, distance, peak_velocity)."""
    from .signal import derivative
    sel = (time >= strike) & (time <= strike + 0.5 * (off - strike))
    if sel.sum() < 8:
        return None
    t = time[sel]
    x = heel[sel, 0]
    if not np.isfinite(x).all():
        return None
    v = derivative(x, rate=1.0 / np.median(np.diff(t)))
    d = np.diff(v)
    mins = np.flatnonzero((d[:-1] < 0) & (d[1:] >= 0)) + 1
    i0 = int(mins[0]) if mins.size else 0
    ipk = i0 + int(np.argmax(v[i0:]))
    after = np.flatnonzero(v[ipk:] < stop_speed)
    i1 = ipk + int(after[0]) if after.size else len(t) - 1
    dist = float(x[i1] - x[i0])
    if dist < min_distance:
        return None
    return {"onset": float(t[i0]), "end": float(t[i1]), "distance": dist, "peak_velocity": float(v[ipk])}


#: slip phases (seed 000, Fig. 2): S1 single stance, S2 double stance, S3 single-stance slip,
#: S4 double-stance slip (one or both feet slipping); 0: no foot on the ground
SLIP_PHASES = {0: "none", 1: "S1", 2: "S2", 3: "S3", 4: "S4"}


def slip_phases(contact: dict, slipping: dict) -> np.ndarray:
    """The phase of every frame (n,) int, 0–4 as :data:`SLIP_PHASES`, from each foot's contact
    (side → (n,) bool) and whether it slides (side → (n,) bool, only meaningful in contact)."""
    feet = np.sum([contact[s] for s in contact], axis=0)
    slide = np.any([contact[s] & slipping[s] for s in contact], axis=0)
    return np.select([feet == 1, feet >= 2], [np.where(slide, 3, 1), np.where(slide, 4, 2)], 0)


def phase_runs(time: np.ndarray, phase: np.ndarray) -> list[tuple[str, float, float]]:
    """Runs of one phase: [(name, start s, end s), ...] in time order."""
    if not len(phase):
        return []
    cut = np.flatnonzero(np.diff(phase)) + 1
    starts, ends = np.r_[0, cut], np.r_[cut, len(phase)]
    return [(SLIP_PHASES[int(phase[a])], float(time[a]), float(time[b - 1])) for a, b in zip(starts, ends)]


def rolling_radius(points: np.ndarray) -> tuple[float, float]:
    """Least-squares circle (Kåsa fit) through 2D points (k, 2) m: (radius m, RMS residual m)."""
    p = points[np.isfinite(points).all(axis=1)]
    if len(p) < 5:
        return np.nan, np.nan
    A = np.column_stack([2 * p, np.ones(len(p))])
    b = (p ** 2).sum(axis=1)
    (cx, cy, k), *_ = np.linalg.lstsq(A, b, rcond=None)
    r = np.sqrt(k + cx ** 2 + cy ** 2)
    return float(r), float(np.sqrt(np.mean((np.hypot(*(p - [cx, cy]).T) - r) ** 2)))


def quasi_stiffness(angle: np.ndarray, moment: np.ndarray) -> tuple[float, float]:
    """Slope (moment unit per rad) of moment against angle over one phase, and its R²."""
    ok = np.isfinite(angle) & np.isfinite(moment)
    if ok.sum() < 4 or np.ptp(angle[ok]) == 0:
        return np.nan, np.nan
    k, b = np.polyfit(angle[ok], moment[ok], 1)
    pred = k * angle[ok] + b
    ss = np.sum((moment[ok] - moment[ok].mean()) ** 2)
    return float(k), float(1 - np.sum((moment[ok] - pred) ** 2) / ss) if ss > 0 else np.nan


def _ankle_dorsiflexion(a):
    """Controlled dorsiflexion: the first third's plantarflexion minimum → the maximum dorsiflexion."""
    i = int(np.nanargmin(a[: max(len(a) // 3, 2)]))
    return i, int(np.nanargmax(a))


def _knee_loading(a):
    """Weight acceptance: the strike → the knee's flexion peak in the first 40 % of stance."""
    return 0, int(np.nanargmax(a[: max(int(0.4 * len(a)), 2)]))


def _hip_extension(a):
    """Stance extension: the first 30 %'s flexion peak → the stance's extension peak."""
    i = int(np.nanargmax(a[: max(int(0.3 * len(a)), 2)]))
    return i, i + int(np.nanargmin(a[i:]))


#: (joint, phase) → the phase's first and last stance samples from the joint's sagittal angle
#: over the stance (rad: dorsiflexion, flexion positive). Moments are internal, plantarflexor
#: and extensor positive, so a joint resisting its motion as a spring has a positive slope.
STIFFNESS_PHASES = {("ankle", "dorsiflexion"): _ankle_dorsiflexion, ("knee", "loading"): _knee_loading,
                    ("hip", "extension"): _hip_extension}


def cycle_regions(strike, c_off, c_strike, off, next_strike) -> dict:
    """The six regions of a gait cycle (seed 003): (start, end) s of initial double support,
    first and second half of single stance, second double support, first and second half of
    swing."""
    ms = 0.5 * (c_off + c_strike)
    sw = 0.5 * (off + next_strike)
    return {"ids": (strike, c_off), "ss1": (c_off, ms), "ss2": (ms, c_strike),
            "sds": (c_strike, off), "sw1": (off, sw), "sw2": (sw, next_strike)}


# ------------------------------------------------------------------ the stage

@dataclass(frozen=True)
class Balance:
    """Result of the ``balance_metrics`` stage (tidy rows, curves and per-frame series)."""
    rows: list
    curves: list
    series: dict
    notes: dict = field(default_factory=dict)
    steps: list = field(default_factory=list)      # one dict per foot placement (see placements)

    def metrics(self) -> list[dict]:
        return list(self.rows)

    def cycles(self) -> list[dict]:
        return list(self.curves)

    def timeseries(self) -> dict:
        out = {"balance": self.series} if self.series else {}
        if self.steps:
            out["placements"] = {k: np.array([s[k] for s in self.steps]) for k in self.steps[0]}
        return out

    def info(self) -> dict:
        return dict(self.notes)


def _curve(time, y, t0, t1):
    return np.interp(t0 + (t1 - t0) * np.linspace(0, 1, 101), time, y, left=np.nan, right=np.nan)


def balance_metrics(trial, filtered_markers, wrenches, gait_events, joint_loads=None, joint_angles=None, *,
                    normalisation: str = "height", rcof_threshold_bw: float = 0.1,
                    rcof_cutoff_hz: float | None = None, available_cof: float | None = None,
                    baseline_cycles: int = 2) -> Balance:
    """Stage: whole-body angular momentum, momentum balance, RCOF, foot-placement limits, margin
    of stability, recovery (perturbation trials), slips, rolling radius and quasi-stiffness.

    What needs what: RCOF and slips need only the plates and markers (so they are reported
    even where no body model fits); the margin of stability, rolling radius and quasi-stiffness
    need ``joint_loads``; H and the placement limits a whole-body model (trunk, head, arms).

    Options: ``normalisation`` of H ("height": M·h·√(g·h), "speed": M·V·h_COM);
    ``rcof_threshold_bw``: RCOF only where Fz exceeds this fraction of body weight;
    ``rcof_cutoff_hz``: low-pass of the plate forces for RCOF (None: unfiltered, as friction
    studies use them — a 6–10 Hz filter lowers the loading peak by about 0.02);
    ``available_cof``: with it, ``rcof_steps_at_risk`` counts the steps whose loading peak
    exceeds it; ``baseline_cycles``: the unperturbed cycles at the start of a perturbation
    trial that define the ±2 SD band (at least ±2 % of their range).
    """
    from .forceplates import estimate_body_mass, foot_marker, foot_wrenches
    mk = filtered_markers.markers
    jl = joint_loads if joint_loads is not None and joint_loads.states else None
    time = wrenches.time
    rate = 1.0 / np.median(np.diff(time))
    ev = gait_events.events
    # positions at different times, and velocities, are taken on the ground the feet stand on:
    # a treadmill belt moves at vg (m/s, lab x; gaitlab.events.ground_velocity), overground 0
    vg = float(getattr(gait_events, "ground_velocity", 0.0) or 0.0)
    xhat = np.array([1.0, 0.0, 0.0])
    notes, rows, curves = {}, [], []
    if jl is not None:
        mass, ground, states = jl.body_mass, jl.ground, jl.states
    else:
        ground = {s: (wrenches.force[s], wrenches.free_moment[s], wrenches.cop[s]) for s in ("left", "right")}
        states = {}
        mass = trial.subject.mass
        if mass is None:
            steps = wrenches.measured_steps(ev)
            mass = estimate_body_mass(trial.force_plates, steps=steps) if steps else None
            if mass is not None:
                notes["body_mass"] = f"estimated from the plates: {mass:.1f} kg"
        notes["kinetics"] = "no joint_loads: RCOF and slips only"
    if mass is None or not np.isfinite(mass):
        return Balance([], [], {}, {"skipped": "no body mass (none given, none estimable from the plates)"})
    whole = all(s in states for s in ("trunk", "head", "pelvis")) and any(s.startswith("upper_arm") for s in states)
    series = {"time_s": time}
    com = com_vel = com_acc = None
    if whole:
        am = angular_momentum(states)
        com, com_vel, com_acc = am.com, am.com_vel, am.com_acc
    elif "pelvis" in states:
        notes["com"] = ("no upper body in the model: no whole-body H or placement limits; the COM for the "
                        "margin of stability is approximated by the pelvis COM")
        p = states["pelvis"]
        com, com_vel, com_acc = p.com, p.com_vel, p.com_acc
    valid = (jl.valid["left"] & jl.valid["right"]) if jl is not None else np.zeros(len(time), bool)
    height = trial.subject.height
    Hn = None
    if vg:
        notes["ground"] = (f"a treadmill: the belt moves at {abs(vg):.3f} m/s; speeds, the margin of "
                           "stability, slips and placements are taken in its frame")
    if whole:
        speed = float(np.nanmean(com_vel[:, 0] - vg))
        method = normalisation if (normalisation != "height" or height is not None) else "speed"
        if method != normalisation:
            notes["normalisation"] = "no subject height: H normalised by M·V·h_COM instead of M·h·√(g·h)"
        Hn, how = normalise_momentum(am.H, mass=mass, height=height, speed=abs(speed),
                                     com_height=float(np.nanmean(com[:, 2])), method=method)
        notes["wbam_normalised_by"] = how
        for k, plane in enumerate(("frontal", "sagittal", "transverse")):
            series[f"wbam_{plane}"] = Hn[:, k]
        for k, ax in enumerate("xyz"):
            series[f"com_{ax}_m"] = com[:, k]
        # the net COP of both feet, where every loaded foot was measured
        fz = {s: ground[s][0][:, 2] for s in ("left", "right")}
        ok = np.all([wrenches.measured[s] | (fz[s] <= 0) for s in fz], axis=0) & ((fz["left"] + fz["right"]) > 0)
        with np.errstate(invalid="ignore", divide="ignore"):
            net = sum(np.nan_to_num(ground[s][2][:, :2]) * np.clip(fz[s], 0, None)[:, None] for s in fz) \
                / (np.clip(fz["left"], 0, None) + np.clip(fz["right"], 0, None))[:, None]
        net[~ok] = np.nan
        series["cop_x_m"], series["cop_y_m"] = net[:, 0], net[:, 1]
        dH, tau = momentum_balance(am.H, com, ground, rate=rate)
        if valid.any():
            rows.append(dict(metric="momentum_balance_rms", unit="N·m/kg",
                             value=float(np.sqrt(np.nanmean(np.sum((dH - tau)[valid] ** 2, axis=1))) / mass)))
    # RCOF per foot
    thr = rcof_threshold_bw * mass * G
    raw = foot_wrenches(trial.force_plates, mk, cutoff_hz=rcof_cutoff_hz, contacts=wrenches.contacts)
    r_foot = {s: rcof(raw.force[s], threshold=thr) for s in ("left", "right")}
    for s in ("left", "right"):
        series[f"{s}_rcof"] = np.where(wrenches.measured[s], r_foot[s], np.nan)
    # leg length for the extrapolated COM
    legs = dict(trial.subject.leg_length)
    hips = [states[s].proximal for s in ("thigh_l", "thigh_r") if s in states]
    xi = None
    if com is not None and (legs or hips):
        leg = float(np.mean(list(legs.values()))) if legs else float(np.nanpercentile(np.concatenate([h[:, 2] for h in hips]), 95))
        if not legs:
            notes["leg_length"] = f"not given: {leg:.3f} m, the hip centres' 95th-percentile height"
        xi = extrapolated_com(com, com_vel - vg * xhat, leg_length=leg)
    com_g = com - vg * time[:, None] * xhat if (vg and com is not None) else com   # belt frame
    other = {"left": "right", "right": "left"}
    stride_by_side = {}
    for r in gait_events.spatiotemporal:
        if r["metric"] == "stride_length":
            stride_by_side.setdefault(r["side"], []).append(r["value"])
    n_risk = 0
    rising_to_off = []                 # stances whose push-off RCOF rises to toe off
    steps = []
    slipping = {s: np.zeros(len(time), bool) for s in ("left", "right")}
    for side in ("left", "right"):
        S = side[0].upper()
        fs, fo = ev.of("foot_strike", side), ev.of("foot_off", side)
        cfs, cfo = ev.of("foot_strike", other[side]), ev.of("foot_off", other[side])
        hn = foot_marker(mk, S, "heel") or foot_marker(mk, S, "ankle")
        ln = foot_marker(mk, S, "lateral")
        heel = mk[hn] if hn else None
        lateral = mk[ln] if ln else None
        heel_g = heel - vg * mk.time[:, None] * xhat if heel is not None else None   # belt frame
        for c, t0 in enumerate(fs, start=1):
            if not (time[0] <= t0 <= time[-1]):
                continue
            # margin of stability at this foot strike (not within 50 ms of the record's ends,
            # where the filter and the spline derivative of the COM have edge effects)
            if heel is not None and xi is not None and time[0] + 0.05 <= t0 <= time[-1] - 0.05:
                x_i = _at(time, xi, np.array([t0]))[0]
                h = _at(mk.time, heel, np.array([t0]))[0]
                rows.append(dict(side=side, cycle=c, metric="mos_ap", unit="m", value=float(h[0] - x_i[0])))
                if lateral is not None:
                    lat = _at(mk.time, lateral, np.array([t0]))[0]
                    ml = lat[1] - x_i[1] if side == "left" else x_i[1] - lat[1]
                    rows.append(dict(side=side, cycle=c, metric="mos_ml", unit="m", value=float(ml)))
            off = fo[fo > t0]
            if not off.size:
                continue
            off = off[0]
            # RCOF of this stance, where it stood on a plate
            if wrenches.stance_measured(side, t0, off):
                lp, pp = rcof_peaks(r_foot[side], time, t0, off)
                rows.append(dict(side=side, cycle=c, metric="peak_rcof_loading", unit="1", value=lp))
                rows.append(dict(side=side, cycle=c, metric="peak_rcof_pushoff", unit="1", value=pp))
                if np.isfinite(pp) and rcof_pushoff_at_toe_off(r_foot[side], time, t0, off):
                    rising_to_off.append(f"{side} {c}")
                if available_cof is not None and np.isfinite(lp) and lp > available_cof:
                    n_risk += 1
                st = (time >= t0) & (time <= off)
                y = _curve(time[st], r_foot[side][st], t0, off)
                curves += [dict(side=side, cycle=c, variable="rcof_stance", unit="1", percent=float(p), value=float(v))
                           for p, v in zip(np.linspace(0, 100, 101), y) if np.isfinite(v)]
            # slips: any stance whose heel slides
            if heel is not None:
                sl = slip_measures(_at(mk.time, heel_g, time), time, t0, off)
                if sl is not None:
                    slipping[side] |= (time >= sl["onset"]) & (time <= sl["end"])
                    rows.append(dict(side=side, cycle=c, metric="slip_distance", unit="m", value=sl["distance"]))
                    rows.append(dict(side=side, cycle=c, metric="peak_slip_velocity", unit="m/s", value=sl["peak_velocity"]))
                    rows.append(dict(side=side, cycle=c, metric="slip_onset", unit="s", value=sl["onset"]))
            # rolling radius: the COP path from heel strike to the other foot's strike, in the
            # shank frame with its origin at the ankle (Hansen et al. 2004), sagittal (x, z)
            sg = "_l" if side == "left" else "_r"
            nxt = cfs[cfs > t0]
            if wrenches.stance_measured(side, t0, off) and nxt.size and f"shank{sg}" in states:
                sel = (time >= t0) & (time <= min(nxt[0], off)) & np.isfinite(ground[side][2][:, 0])
                sh = states[f"shank{sg}"]
                ankle = states[f"foot{sg}"].proximal
                loc = np.einsum("nji,nj->ni", sh.rotation[sel], ground[side][2][sel] - ankle[sel])
                rad, _ = rolling_radius(loc[:, [0, 2]])
                rows.append(dict(side=side, cycle=c, metric="foot_rolling_radius", unit="m", value=rad))
            # quasi-stiffness (seed 002; Shamaei et al. 2013) of each stance phase where the
            # joint works as a spring: see STIFFNESS_PHASES
            if jl is not None and joint_angles is not None and wrenches.stance_measured(side, t0, off):
                st = (time >= t0) & (time <= off)
                for (joint, phase), window in STIFFNESS_PHASES.items():
                    if (joint, side) not in joint_angles.angles or (joint, side) not in jl.moments:
                        continue
                    ang = joint_angles.angles[(joint, side)][st, 0]
                    mom = jl.moments[(joint, side)][st, 0]
                    if np.isfinite(ang).sum() <= 8:
                        continue
                    i_a, i_b = window(ang)
                    if i_b - i_a >= 4:
                        k, r2 = quasi_stiffness(ang[i_a:i_b + 1], mom[i_a:i_b + 1])
                        rows.append(dict(side=side, cycle=c, metric=f"quasi_stiffness_{joint}_{phase}",
                                         unit="N·m/kg/rad", value=k))
                        rows.append(dict(side=side, cycle=c, metric=f"quasi_stiffness_{joint}_{phase}_r2",
                                         unit="1", value=r2))
            if not whole:
                continue
            # foot placement: this foot leads; double support to the other foot's toe off
            c_off = cfo[cfo > t0]
            if not c_off.size:
                continue
            c_off = c_off[0]
            lead, trail = side, other[side]
            # COPs in the ground's frame (the lab's overground)
            F1 = _at(time, ground[trail][2], np.array([t0]))[0] - vg * t0 * xhat
            F2 = _at(time, ground[lead][2], np.array([c_off]))[0] - vg * c_off * xhat
            if not (np.isfinite(F1).all() and np.isfinite(F2).all()):
                continue
            both = (time >= t0) & (time <= c_off)
            measured = wrenches.measured[lead][both].all() and wrenches.measured[trail][both].all()
            fl, ft = ground[lead][0][:, 2], ground[trail][0][:, 2]
            if measured:
                with np.errstate(invalid="ignore", divide="ignore"):
                    Gt = np.clip(np.nan_to_num(fl / (fl + ft)), 0, 1)
                notes["weight_shift"] = "measured: Fz_lead / (Fz_lead + Fz_trail)"
            else:
                u = np.clip((time - t0) / (c_off - t0), 0, 1)
                Gt = 3 * u ** 2 - 2 * u ** 3
                notes["weight_shift"] = "assumed where a foot was off the plates: G = 3u² − 2u³"
            total = (ground[lead][0] + ground[trail][0]) if measured else None
            lim = placement_limit_sagittal(time, mass=mass, com=com_g, com_acc=com_acc, H=am.H, force=total,
                                           cop_trailing_hs=F1, weight_shift=Gt, strike=t0, toe_off=c_off)
            stride = np.mean(stride_by_side.get(lead, [])) if stride_by_side.get(lead) else np.nan
            # the percentages are taken from the trailing foot's own placement (seed 003 Figure
            # 4-4: "relative to the previous foot placement of the contralateral leg"), i.e. its
            # COP when the leading foot last left the ground — defined as F2 is for the leading foot
            prev_off = fo[fo < t0]
            ref = (_at(time, ground[trail][2], prev_off[-1:])[0] - vg * prev_off[-1] * xhat
                   if prev_off.size else np.full(3, np.nan))
            # positions reported as they stand in the lab at the other foot's toe off (the
            # ground's frame and the lab's coincide then); overground they are the lab's
            snap = float(vg * c_off)
            rows += [dict(side=lead, cycle=c, metric="placement_limit_sagittal", unit="m", value=lim + snap),
                     dict(side=lead, cycle=c, metric="placement_margin_sagittal", unit="m", value=float(F2[0] - lim))]
            if np.isfinite(ref[0]):
                rows += [dict(side=lead, cycle=c, metric="placement_limit_sagittal_pct_stride", unit="%",
                              value=float(100 * (lim - ref[0]) / stride)),
                         dict(side=lead, cycle=c, metric="placement_sagittal_pct_stride", unit="%",
                              value=float(100 * (F2[0] - ref[0]) / stride))]
            rows.append(dict(side=lead, cycle=c, metric="placement_weight_shift_measured", unit="1",
                             value=float(measured)))
            step = dict(side=lead, cycle=c, strike_s=float(t0), other_off_s=float(c_off),
                        trailing_cop_x_m=float(F1[0] + snap), trailing_cop_y_m=float(F1[1]),
                        reference_cop_x_m=float(ref[0] + snap), reference_cop_y_m=float(ref[1]),
                        lead_cop_x_m=float(F2[0] + snap), lead_cop_y_m=float(F2[1]),
                        limit_sagittal_x_m=float(lim + snap), limit_frontal_y_m=np.nan, stride_length_m=float(stride),
                        weight_shift_measured=float(measured))
            steps.append(step)
            # frontal: the trailing foot swings from c_off to its next strike; first half of swing
            t_next = cfs[cfs > c_off]
            if t_next.size and t_next[0] <= time[-1]:
                ms = 0.5 * (c_off + t_next[0])
                single = (time >= c_off) & (time <= ms)
                total = ground[lead][0] if wrenches.measured[lead][single].all() else None
                limy = placement_limit_frontal(time, mass=mass, com=com, com_acc=com_acc, H=am.H, force=total,
                                               toe_off=c_off, mid_swing=ms)
                width = F2[1] - F1[1]
                step["limit_frontal_y_m"] = float(limy)
                rows += [dict(side=lead, cycle=c, metric="placement_limit_frontal", unit="m", value=limy),
                         dict(side=lead, cycle=c, metric="placement_limit_frontal_pct_step_width", unit="%",
                              value=float(100 * (limy - F1[1]) / width)),
                         dict(side=lead, cycle=c, metric="placement_margin_frontal", unit="m",
                              value=float((F2[1] - limy) * np.sign(width)))]
    if available_cof is not None:
        rows.append(dict(metric="rcof_steps_at_risk", unit="count", value=float(n_risk)))
    if rising_to_off:
        notes["rcof_pushoff"] = (f"rises all the way to toe off in {', '.join(rising_to_off)}: the push-off "
                                 f"peak there is its last value above the threshold ({rcof_threshold_bw:.0%} "
                                 "of body weight), which sets it")
    # slip phases S1–S4 where a slip was found: contact from the events (strike to off)
    if any(v.any() for v in slipping.values()):
        contact = {side: stance_mask(ev, side, time) for side in ("left", "right")}
        ph = slip_phases(contact, slipping)
        series["slip_phase"] = ph.astype(float)
        runs = phase_runs(time, ph)
        notes["slip_phases"] = " → ".join(f"{n} {a:.2f}–{b:.2f} s" for n, a, b in runs)
        dt = 1.0 / rate
        for k in (1, 2, 3, 4):
            rows.append(dict(metric=f"slip_phase_s{k}_duration", unit="s", value=float(np.sum(ph == k) * dt)))
    # H per cycle: curves, ranges, regions; the frontal swing relation; recovery
    if Hn is not None:
        swing_pairs = []
        for side in ("left", "right"):
            fs, fo = ev.of("foot_strike", side), ev.of("foot_off", side)
            cfs, cfo = ev.of("foot_strike", other[side]), ev.of("foot_off", other[side])
            per_plane = {p: [] for p in PLANES}
            durations = {p: [] for p in PLANES}
            for c, (t0, t1) in enumerate(zip(fs[:-1], fs[1:]), start=1):
                if t0 < time[0] or t1 > time[-1]:
                    continue
                for plane in PLANES:
                    y = _curve(time, Hn[:, PLANE_AXIS[plane]], t0, t1)
                    if not np.isfinite(y).all():
                        continue
                    per_plane[plane].append(y)
                    durations[plane].append(t1 - t0)
                    curves += [dict(side=side, cycle=c, variable=f"wbam_{plane}", unit="1", percent=float(p), value=float(v))
                               for p, v in zip(np.linspace(0, 100, 101), y)]
                    rows.append(dict(side=side, cycle=c, metric=f"wbam_range_{plane}", unit="1", value=float(np.ptp(y))))
                off, c_off, c_on = fo[(fo > t0) & (fo < t1)], cfo[(cfo > t0) & (cfo < t1)], cfs[(cfs > t0) & (cfs < t1)]
                if off.size and c_off.size and c_on.size:
                    for reg, (a, b) in cycle_regions(t0, c_off[0], c_on[0], off[0], t1).items():
                        sel = (time >= a) & (time <= b)
                        if sel.sum() >= 2:
                            for plane in PLANES:
                                rows.append(dict(side=side, cycle=c, metric=f"wbam_region_range_{plane}_{reg}", unit="1",
                                                 value=float(np.ptp(Hn[sel, PLANE_AXIS[plane]]))))
                    ms = 0.5 * (off[0] + t1)
                    h0, h1 = np.interp([off[0], ms], time, Hn[:, 0])
                    swing_pairs.append((h0, h1 - h0))
            if trial.kind == "perturbation":
                for plane in PLANES:
                    cur = np.array(per_plane[plane])
                    if len(cur) > baseline_cycles + 1:
                        # two baseline cycles give a poor SD: the band is at least 2 % of
                        # the baseline's range wide, and as wide as one sample of event timing
                        floor = recovery_band_floor(
                            cur[:baseline_cycles],
                            sample_fraction=1.0 / (rate * float(np.mean(durations[plane][:baseline_cycles]))))
                        n, dev = recovery_cycles(cur, baseline=baseline_cycles, min_halfwidth=floor)
                        rows.append(dict(side=side, metric=f"recovery_cycles_{plane}", unit="count",
                                         value=float(n) if n is not None else np.nan))
                        rows.append(dict(side=side, metric=f"recovery_peak_deviation_{plane}", unit="1", value=dev))
        if len(swing_pairs) >= 3:
            a, b = np.array(swing_pairs).T
            rows.append(dict(metric="wbam_frontal_swing_r", unit="1", value=float(np.corrcoef(a, b)[0, 1])))
    return Balance(rows, curves, series, notes, steps)
