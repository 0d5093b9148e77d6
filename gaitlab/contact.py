"""The foot contact model (METHODS.md §11; seed 003 eqs. 3-1 to 3-9): visco-elastic contact
elements fixed in the foot, fitted to the forces the pressure film gave each element, with
Coulomb, viscous and torsional friction fitted to the plate's horizontal forces and free
moment.

Element law (Hunt & Crossley 1975): F = c xⁿ (1 + b ẋ) for penetration x > 0 (m), else 0,
with ẋ the penetration velocity (m/s). For a fixed n the law is linear in c and c·b, so both
come from non-negative least squares; n is searched on a grid in [1, 3], and the element's
contact height along the lab vertical on a grid around the height at which it first loads
(the penetration is measured from there: the film plane and the floor are not known to better
than a millimetre, and a millimetre changes the fit — seed 003, Figure 3-8).

Friction per element, from its normal force F and horizontal velocity v (lab x, y):
Coulomb −F μ_c v/|v| (smoothed: v/√(|v|² + ε²)) plus viscous −F μ_v v, with separate
coefficients along x and y (a treadmill belt slides sideways but not fore–aft: seed 003), and
a torsional moment −F (ϑ_v ω_z + ϑ_c ω_z/√(ω_z² + ε_ω²)) about each element from the foot's
angular velocity about the vertical. METHODS writes (ϑ_v + ϑ_c) ω_z, in which only the sum
could be identified; here the Coulomb part takes the sign of ω_z, as linear Coulomb friction
takes the direction of v. All friction coefficients are non-negative (NNLS).

Units: SI throughout (N, m, s, rad); time is the first axis of every array.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["hunt_crossley", "fit_element", "fit_friction", "ElementFit", "FootContactModel",
           "ContactModelResult", "contact_model", "N_GRID"]

#: exponents searched for each element
N_GRID = np.round(np.arange(1.0, 3.0001, 0.1), 10)
#: contact-height offsets searched around the height of first loading (m)
HEIGHT_GRID = np.arange(-0.003, 0.00301, 0.0005)
#: smoothing of the Coulomb direction (m/s) and of the torsional Coulomb sign (rad/s)
EPS_V = 0.01
EPS_W = 0.05


def hunt_crossley(x: np.ndarray, xdot: np.ndarray, *, c: float, b: float, n: float) -> np.ndarray:
    """Normal force (N) of a Hunt–Crossley element: c xⁿ (1 + b ẋ) where x > 0, else 0; a
    negative result (fast withdrawal) is 0 — the ground does not pull.

    Parameters
    ----------
    x : ndarray (n_frames,), m, penetration (positive into the ground)
    xdot : ndarray (n_frames,), m/s, its rate
    c : N/mⁿ; b : s/m; n : exponent
    """
    x = np.asarray(x, float)
    xp = np.where(x > 0, x, 0.0)
    return np.clip(c * xp ** n * (1.0 + b * np.asarray(xdot, float)), 0.0, None)


@dataclass(frozen=True)
class ElementFit:
    """One element's fitted law: ``c`` (N/mⁿ), ``b`` (s/m), ``n``, the contact height
    ``height`` (m, lab z of the element where penetration is 0), ``rms`` (N) of the fitted
    force against the element's force, ``peak`` (N) of that force."""
    c: float
    b: float
    n: float
    height: float
    rms: float
    peak: float


def _nnls2(a: np.ndarray, b: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """min ‖p a + q b − y‖ over p, q ≥ 0 for one column pair: :func:`_nnls2_batch` of one."""
    p, q, e = _nnls2_batch(a[:, None], b[:, None], y)
    return float(p[0]), float(q[0]), float(e[0])


def _nnls2_batch(A: np.ndarray, B: np.ndarray, y: np.ndarray):
    """min ‖p a + q b − y‖ over p, q ≥ 0 in closed form (the four cases of a 2-column NNLS),
    for many column pairs at once: A, B (m, j) → p, q, sum of squares (j,)."""
    aa, bb, ab = np.einsum("mj,mj->j", A, A), np.einsum("mj,mj->j", B, B), np.einsum("mj,mj->j", A, B)
    ay, by, yy = y @ A, y @ B, float(y @ y)
    det = aa * bb - ab * ab
    with np.errstate(invalid="ignore", divide="ignore"):
        p2 = (ay * bb - by * ab) / det
        q2 = (by * aa - ay * ab) / det
        s2 = np.where((det > 1e-300) & (p2 >= 0) & (q2 >= 0), yy - p2 * ay - q2 * by, np.inf)
        pa = np.where((aa > 0) & (ay > 0), ay / aa, 0.0)
        qb = np.where((bb > 0) & (by > 0), by / bb, 0.0)
    sa, sb = yy - pa * ay, yy - qb * by
    S = np.stack([s2, sa, sb, np.full_like(sa, yy)])
    k = np.argmin(S, axis=0)
    P = np.choose(k, [np.nan_to_num(p2), pa, np.zeros_like(pa), np.zeros_like(pa)])
    Q = np.choose(k, [np.nan_to_num(q2), np.zeros_like(pa), qb, np.zeros_like(pa)])
    return P, Q, np.maximum(np.min(S, axis=0), 0.0)


def fit_element(z: np.ndarray, zdot: np.ndarray, force: np.ndarray, *, n_grid=N_GRID,
                height_grid=HEIGHT_GRID, load_fraction: float = 0.02) -> ElementFit:
    """Fit F = c xⁿ (1 + b ẋ) to one element's force.

    Parameters
    ----------
    z, zdot : ndarray (n_frames,), m and m/s, the element's lab height and its rate
    force : ndarray (n_frames,), N, the element's measured normal force (NaN: not measured)
    n_grid : exponents to search
    height_grid : m, offsets of the contact height from the element's height at the first frame
        its force exceeds ``load_fraction`` of its peak

    For each (height, n), x = height − z and ẋ = −ż; c and c·b by NNLS over the frames where
    x > 0 (frames with x ≤ 0 the model holds at 0 and count in the error). Returns the pair
    with the least squared error over every measured frame.
    """
    z, zdot, f = (np.asarray(a, float) for a in (z, zdot, force))
    ok = np.isfinite(f) & np.isfinite(z) & np.isfinite(zdot)
    z, zdot, f = z[ok], zdot[ok], f[ok]
    peak = float(f.max()) if f.size else 0.0
    if peak <= 0:
        return ElementFit(0.0, 0.0, float("nan"), float("nan"), 0.0, 0.0)
    on = np.flatnonzero(f > load_fraction * peak)[0]

    def sse(h, n):
        """Squared error, c and c·b for each pair of contact heights ``h`` and exponents ``n``
        (arrays of one length): frames without penetration have a zero regressor, so their
        force counts whole in the error."""
        x = np.asarray(h, float)[None, :] - z[:, None]
        pen = x > 0
        a = np.where(pen, np.exp(np.asarray(n, float)[None, :] * np.log(np.where(pen, x, 1.0))), 0.0)
        p, q, e = _nnls2_batch(a, a * -zdot[:, None], f)
        return np.where(pen.sum(axis=0) >= 3, e, np.inf), p, q

    n_grid = np.asarray(n_grid, float)
    heights = z[on] + np.asarray(height_grid, float)
    # frames above every height searched never penetrate: their force is error whatever the
    # law, so leave them out of the search (the squared error differs by a constant)
    zf, zdf, ff = z, zdot, f
    near = z < heights.max() + 2 * (heights[1] - heights[0] if len(heights) > 1 else 5e-4)
    z, zdot, f = z[near], zdot[near], f[near]
    S = np.array([sse(np.full(len(n_grid), h), n_grid)[0] for h in heights])   # (heights, exponents)
    if not np.isfinite(S).any():
        return ElementFit(0.0, 0.0, float("nan"), float("nan"), float(np.sqrt(np.mean(f ** 2))), peak)
    # height and exponent trade off along a narrow valley: for every exponent at once, a
    # golden-section search of the height within one grid step of its best grid height
    step = float(np.min(np.diff(heights))) if len(heights) > 1 else 5e-4
    i = np.argmin(S, axis=0)
    lo, hi = heights[i] - step, heights[i] + step
    g = (np.sqrt(5) - 1) / 2
    a1, a2 = hi - g * (hi - lo), lo + g * (hi - lo)
    s1, s2 = sse(a1, n_grid)[0], sse(a2, n_grid)[0]
    for _ in range(26):                        # (2 step) · 0.618²⁶ ≈ 4e-9 m
        left = s1 < s2
        hi = np.where(left, a2, hi)
        lo = np.where(left, lo, a1)
        a1n = np.where(left, hi - g * (hi - lo), a2)
        a2n = np.where(left, a1, lo + g * (hi - lo))
        a1, a2 = a1n, a2n
        s1, s2 = sse(a1, n_grid)[0], sse(a2, n_grid)[0]
    hs = 0.5 * (lo + hi)
    e, P, Q = sse(hs, n_grid)
    grid_best = S[i, np.arange(len(n_grid))]
    hs = np.where(e <= grid_best, hs, heights[i])
    e = np.minimum(e, grid_best)
    j = int(np.argmin(e))
    n, h = float(n_grid[j]), float(hs[j])
    _, p, q = (float(v[0]) for v in sse(np.array([h]), np.array([n])))
    z, zdot, f = zf, zdf, ff
    model = hunt_crossley(h - z, -zdot, c=p, b=(q / p if p > 0 else 0.0), n=n)
    rms = float(np.sqrt(np.mean((model - f) ** 2)))
    return ElementFit(float(p), float(q / p) if p > 0 else 0.0, n, h, rms, peak)


def fit_friction(normal: np.ndarray, velocity: np.ndarray, omega_z: np.ndarray, force_xy: np.ndarray,
                 moment_z: np.ndarray, arm: np.ndarray, *, eps_v: float = EPS_V,
                 eps_w: float = EPS_W) -> dict:
    """Friction coefficients of one foot by non-negative least squares.

    Parameters
    ----------
    normal : ndarray (n_frames, k), N, each element's normal force (the fitted law's)
    velocity : ndarray (n_frames, k, 2), m/s, each element's horizontal velocity (lab x, y)
    omega_z : ndarray (n_frames,), rad/s, the foot's angular velocity about the vertical
    force_xy : ndarray (n_frames, 2), N, the measured horizontal force of the foot
    moment_z : ndarray (n_frames,), N·m, the measured vertical moment of the foot about the
        reference point of ``arm``
    arm : ndarray (n_frames, k, 2), m, each element's horizontal position from that point

    Returns {"mu_c": (x, y), "mu_v": (x, y) s/m, "theta_c": m, "theta_v": m·s}: the linear
    coefficients are fitted per axis to the horizontal force; the torsional ones to what the
    linear friction leaves of the vertical moment.
    """
    vx, vy = velocity[..., 0], velocity[..., 1]
    speed = np.sqrt(vx ** 2 + vy ** 2 + eps_v ** 2)
    out = {"mu_c": [], "mu_v": []}
    fl = np.zeros(velocity.shape)
    for k, v in enumerate((vx, vy)):
        a_c = -np.sum(normal * v / speed, axis=1)
        a_v = -np.sum(normal * v, axis=1)
        p, q, _ = _nnls2(a_c, a_v, force_xy[:, k])
        out["mu_c"].append(p)
        out["mu_v"].append(q)
        fl[..., k] = -normal * (p * v / speed + q * v)
    lin_mz = np.sum(arm[..., 0] * fl[..., 1] - arm[..., 1] * fl[..., 0], axis=1)
    tot = normal.sum(axis=1)
    a_v = -tot * omega_z
    a_c = -tot * omega_z / np.sqrt(omega_z ** 2 + eps_w ** 2)
    tc, tv, _ = _nnls2(a_c, a_v, moment_z - lin_mz)
    return {"mu_c": tuple(out["mu_c"]), "mu_v": tuple(out["mu_v"]), "theta_c": tc, "theta_v": tv}


@dataclass(frozen=True)
class FootContactModel:
    """The fitted contact model of one foot in one trial.

    Attributes
    ----------
    elements : list of ElementFit, one per contact element
    regions : tuple of str, each element's region
    friction : dict, see :func:`fit_friction`
    grf_model, grf_measured : ndarray (n_frames, 6): Fx, Fy, Fz (N) and Mx, My, Mz (N·m) about
        the foot segment's origin, lab axes; NaN where the foot was not measured
    rms : ndarray (6,), RMS model − measured per component over the measured, loaded frames
    """
    elements: list
    regions: tuple
    friction: dict
    grf_model: np.ndarray
    grf_measured: np.ndarray
    rms: np.ndarray


COMPONENTS = ("fx", "fy", "fz", "mx", "my", "mz")


@dataclass(frozen=True)
class ContactModelResult:
    """Result of the ``contact_model`` stage: per foot with contact elements."""
    time: np.ndarray
    feet: dict = field(default_factory=dict)
    body_weight: float = float("nan")          # N
    notes: dict = field(default_factory=dict)

    def metrics(self) -> list[dict]:
        rows = []
        bw = self.body_weight
        for side, m in self.feet.items():
            for comp, r in zip(COMPONENTS, m.rms):
                force = comp.startswith("f")
                rows.append(dict(side=side, metric=f"contact_fit_rms_{comp}", unit="N" if force else "N·m",
                                 value=float(r)))
                if np.isfinite(bw):
                    rows.append(dict(side=side, metric=f"contact_fit_rms_{comp}_bw",
                                     unit="1" if force else "m", value=float(r / bw)))
            if np.isfinite(bw):
                rows.append(dict(side=side, metric="element_fit_rms_bw", unit="1", value=float(m.rms[2] / bw)))
            f = m.friction
            rows += [dict(side=side, metric="friction_coulomb_x", unit="1", value=float(f["mu_c"][0])),
                     dict(side=side, metric="friction_coulomb_y", unit="1", value=float(f["mu_c"][1])),
                     dict(side=side, metric="friction_viscous_x", unit="s/m", value=float(f["mu_v"][0])),
                     dict(side=side, metric="friction_viscous_y", unit="s/m", value=float(f["mu_v"][1])),
                     dict(side=side, metric="friction_torsional_coulomb", unit="m", value=float(f["theta_c"])),
                     dict(side=side, metric="friction_torsional_viscous", unit="m·s", value=float(f["theta_v"]))]
            ns = [e.n for e in m.elements if np.isfinite(e.n)]
            if ns:
                rows.append(dict(side=side, metric="contact_exponent_median", unit="1", value=float(np.median(ns))))
        return rows

    def info(self) -> dict:
        out = {side: {"elements": [dict(region=r, c=e.c, b=e.b, n=e.n, height_m=e.height, rms_n=e.rms, peak_n=e.peak)
                                   for r, e in zip(m.regions, m.elements)],
                      "friction": {k: (list(v) if isinstance(v, tuple) else v) for k, v in m.friction.items()}}
               for side, m in self.feet.items()}
        if self.notes:
            out["notes"] = dict(self.notes)
        return out

    def timeseries(self) -> dict:
        if not self.feet:
            return {}
        cols = {"time_s": self.time}
        for side, m in self.feet.items():
            for k, comp in enumerate(COMPONENTS):
                cols[f"{side}_{comp}_model"] = m.grf_model[:, k]
                cols[f"{side}_{comp}_measured"] = m.grf_measured[:, k]
        return {"contact_model": cols}


def _rate_of(y: np.ndarray, time: np.ndarray) -> np.ndarray:
    return np.gradient(y, time, axis=0)


#: markers of a toes cluster (synthetic lab; seed 003's two-segment foot), by side letter
TOE_MARKERS = ("{S}HLX", "{S}TO2", "{S}TO3")
TOE_REGIONS = ("hallux", "toes")


def _frame_of(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A rigid frame (n, 3, 3), origin (n, 3) from three marker paths (n, 3): origin at ``a``,
    x toward ``b``, z normal to the three."""
    x = b - a
    x = x / np.linalg.norm(x, axis=1, keepdims=True)
    z = np.cross(x, c - a)
    z = z / np.linalg.norm(z, axis=1, keepdims=True)
    return np.stack([x, np.cross(z, x), z], axis=-1), a


def element_paths(local: np.ndarray, regions, *, foot_rotation, foot_origin, markers=None, side: str = "",
                  flat: np.ndarray | None = None) -> tuple[np.ndarray, str]:
    """Lab paths (n, k, 3) of elements fixed at ``local`` (k, 3) in the foot frame.

    Elements of the hallux and toes regions are carried by the toes when the toes' three
    markers (:data:`TOE_MARKERS`) are in ``markers``: their place in the toes' frame is their
    foot-frame place averaged over the ``flat`` frames (foot flat: heel and forefoot loaded,
    where the film lies as it did when calibrated). Otherwise the foot carries them (and they
    sink below the floor once the heel rises). Returns (paths, how the toes were carried)."""
    pos = foot_origin[:, None, :] + np.einsum("nij,kj->nki", foot_rotation, local)
    toe = np.array([r.split("_")[0] in TOE_REGIONS for r in regions])
    if not toe.any():
        return pos, "no toe elements"
    names = [m.format(S=side[:1].upper()) for m in TOE_MARKERS]
    if markers is None or not all(n in markers for n in names) or flat is None or not flat.any():
        return pos, "toe elements carried by the foot (no toes cluster or no foot-flat frames)"
    Rt, Ot = _frame_of(*(markers[n] for n in names))
    ok = flat & np.isfinite(Ot).all(axis=1) & np.isfinite(Rt).all(axis=(1, 2))
    if not ok.any():
        return pos, "toe elements carried by the foot (toes cluster not seen in foot-flat frames)"
    in_toes = np.einsum("nji,nkj->nki", Rt[ok], pos[ok][:, toe] - Ot[ok][:, None, :]).mean(axis=0)
    out = pos.copy()
    out[:, toe] = Ot[:, None, :] + np.einsum("nij,kj->nki", Rt, in_toes)
    return out, f"toe elements carried by the toes cluster ({', '.join(names)})"


def contact_model(trial, filtered_markers, contact_elements, joint_centres, wrenches, calibration=None,
                  joint_loads=None, gait_events=None, *,
                  n_min: float = 1.0, n_max: float = 3.0, n_step: float = 0.1,
                  height_search_m: float = 0.003, threshold_n: float = 20.0) -> ContactModelResult:
    """Stage: a Hunt–Crossley law per contact element and the foot's friction, fitted to the
    film's element forces and the plate, with the fit quality of all six ground-reaction
    components.

    The elements sit where ``contact_elements`` put them in the foot frame, on the film's plane
    (``calibration.film_to_foot[side].plane_z``); their lab paths come from the tracked foot of
    ``joint_centres``. Hallux and toe elements are carried by the foot segment too (the film's
    registration is to the foot). No kinematic adjustment is made (seed 003 shifts the joints by
    up to 2° so that the penetrations become consistent; here the contact height of each element
    is searched instead, within ``height_search_m``).

    The measured reference is the plate's unfiltered wrench of that foot; the six components are
    compared about the foot segment's origin over the frames the foot stood on a plate with more
    than ``threshold_n`` (``contact_fit_rms_*``, N and N·m, and as fractions of body weight: N/BW
    and N·m/BW = m); ``element_fit_rms_bw`` is the vertical one over body weight. Friction
    acts against sliding on the ground: on a treadmill (``gait_events.ground_velocity``) the
    elements' velocities are taken relative to the belt.
    """
    from .forceplates import estimate_body_mass, foot_wrenches
    from .pressure import _Times
    time = contact_elements.time
    n_grid = np.round(np.arange(n_min, n_max + 1e-9, n_step), 10)
    h_grid = np.arange(-height_search_m, height_search_m + 1e-9, 0.0005)
    notes = {}
    mass = getattr(joint_loads, "body_mass", None) if joint_loads is not None else None
    if mass is None:
        mass = trial.subject.mass
    if mass is None:
        mass = estimate_body_mass(trial.force_plates)
        if mass is not None:
            notes["body_mass"] = f"estimated from the plates: {mass:.1f} kg"
    bw = float(mass) * 9.81 if mass is not None else float("nan")
    raw = foot_wrenches(trial.force_plates, _Times(time), cutoff_hz=None, contacts=wrenches.contacts)
    P = joint_centres.poses
    # the ground's velocity (m/s, lab x): a treadmill belt's (gaitlab.events.ground_velocity)
    vg = float(getattr(gait_events, "ground_velocity", 0.0) or 0.0)

    def one(item):
        side, film = item
        sg = "_l" if side == "left" else "_r"
        f2f = calibration.film_to_foot.get(side) if calibration is not None and getattr(calibration, "film_to_foot", None) else None
        if film.elements_foot is None or f2f is None or "foot" + sg not in P.rotation:
            notes[side] = "no film-to-foot calibration or no tracked foot: no contact model"
            return None
        R, O = P.rotation["foot" + sg], P.origin["foot" + sg]
        k = len(film.elements_foot)
        local = np.column_stack([film.elements_foot, np.full(k, f2f.plane_z)])
        Fe = film.elements.force                                           # (n, k), NaN off-film
        reg = np.array([r.split("_")[0] for r in film.elements.region])
        with np.errstate(invalid="ignore", divide="ignore"):
            tot = np.nansum(Fe, axis=1)
            flat = (np.nansum(Fe[:, reg == "heel"], axis=1) > 0.15 * tot) \
                & (np.nansum(Fe[:, reg == "forefoot"], axis=1) > 0.15 * tot) & (tot > threshold_n)
        pos, how = element_paths(local, film.elements.region, foot_rotation=R, foot_origin=O,
                                 markers=filtered_markers.markers, side=side, flat=flat)
        notes[f"{side}_toes"] = how
        vel = _rate_of(pos, time)
        # friction acts against sliding on the ground: on a treadmill, relative to the belt
        slide = vel[..., :2].copy()
        slide[..., 0] -= vg
        fits = [fit_element(pos[:, e, 2], vel[:, e, 2], Fe[:, e], n_grid=n_grid, height_grid=h_grid)
                for e in range(k)]
        normal = np.column_stack([hunt_crossley(f.height - pos[:, e, 2], -vel[:, e, 2], c=f.c, b=f.b, n=f.n)
                                  if np.isfinite(f.n) else np.zeros(len(time)) for e, f in enumerate(fits)])
        # the measured wrench about the foot origin
        F, T, C = raw.force[side], raw.free_moment[side], raw.cop[side]
        meas = np.full((len(time), 6), np.nan)
        loaded = wrenches.measured[side] & np.isfinite(C[:, 0]) & (F[:, 2] > threshold_n) \
            & np.isfinite(Fe).all(axis=1) & np.isfinite(O).all(axis=1)
        meas[:, :3] = F
        Tv = np.nan_to_num(T) if T.ndim == 2 else np.column_stack([0 * T, 0 * T, np.nan_to_num(T)])
        meas[:, 3:] = np.cross(C - O, F) + Tv
        meas[~loaded] = np.nan
        # angular velocity about the vertical from R: ω× = Ṙ Rᵀ
        Rd = _rate_of(R, time)
        omega_z = np.einsum("nij,nkj->nik", Rd, R)[:, 1, 0]
        arm = pos[..., :2] - O[:, None, :2]
        fr = fit_friction(normal[loaded], slide[loaded], omega_z[loaded], meas[loaded, :2],
                          meas[loaded, 5], arm[loaded]) if loaded.sum() > 3 else \
            {"mu_c": (np.nan, np.nan), "mu_v": (np.nan, np.nan), "theta_c": np.nan, "theta_v": np.nan}
        model = np.full((len(time), 6), np.nan)
        if loaded.sum() > 3:
            vx, vy = slide[..., 0], slide[..., 1]
            sp = np.sqrt(vx ** 2 + vy ** 2 + EPS_V ** 2)
            fx = -normal * (fr["mu_c"][0] * vx / sp + fr["mu_v"][0] * vx)
            fy = -normal * (fr["mu_c"][1] * vy / sp + fr["mu_v"][1] * vy)
            fe = np.stack([fx, fy, normal], axis=-1)                       # (n, k, 3)
            tors = -normal.sum(axis=1) * (fr["theta_v"] * omega_z + fr["theta_c"] * omega_z / np.sqrt(omega_z ** 2 + EPS_W ** 2))
            model[:, :3] = fe.sum(axis=1)
            model[:, 3:] = np.cross(pos - O[:, None, :], fe).sum(axis=1)
            model[:, 5] += tors
            model[~wrenches.measured[side]] = np.nan
        rms = np.sqrt(np.nanmean((model[loaded] - meas[loaded]) ** 2, axis=0)) if loaded.any() else np.full(6, np.nan)
        return side, FootContactModel(fits, tuple(film.elements.region), fr, model, meas, rms)

    from .pressure import _per_film
    feet = dict(r for r in _per_film(one, list(contact_elements.films.items())) if r is not None)
    return ContactModelResult(time, feet, bw, notes)
