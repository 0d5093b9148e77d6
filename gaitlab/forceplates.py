"""Force plates: wrenches, COP and free moment from analog channels (METHODS.md §1).

Pure numpy, vectorised over samples: channel values in, wrenches out. The C3D reader supplies
the channels and the FORCE_PLATFORM parameters in SI; nothing here reads files. Plate-to-foot
assignment and the ``wrenches`` stage (each foot's ground reaction at the marker times) are at
the end.

Conventions
-----------
Plate frame (from the four CORNERS, in the C3D order): x̂ = c1 − c2, ẑ = x̂ × (c1 − c4),
ŷ = ẑ × x̂, normalised; ẑ points into the floor. The surface centre is the mean of the corners.
ORIGIN is the vector from the transducer origin to the surface centre, in the plate frame
(z < 0: the transducer lies below the surface). The channel values of types 1–4 are the wrench acting on the body,
expressed in the plate frame.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["plate_axes", "channels_to_wrench", "surface_wrench", "SUPPORTED_TYPES",
           "N_CHANNELS", "estimate_body_mass", "PlateContact", "assign_feet", "FootWrenches",
           "foot_wrenches", "wrenches"]

SUPPORTED_TYPES = (1, 2, 3, 4)
#: Channels each plate type reads.
N_CHANNELS = {1: 6, 2: 6, 3: 8, 4: 6}


def plate_axes(corners: np.ndarray) -> np.ndarray:
    """Rotation whose columns are the plate's x̂, ŷ, ẑ in the corners' frame.

    Parameters
    ----------
    corners : ndarray, shape (4, 3)
        Corners in the C3D order, any length unit.

    Returns
    -------
    ndarray, shape (3, 3)
        ``R`` with ``v_frame = R @ v_plate``.
    """
    c = np.asarray(corners, float)
    x = c[0] - c[1]
    x = x / np.linalg.norm(x)
    z = np.cross(x, c[0] - c[3])
    z = z / np.linalg.norm(z)
    y = np.cross(z, x)
    return np.column_stack([x, y, z])


def channels_to_wrench(plate_type: int, ch: np.ndarray, *, origin: np.ndarray,
                       cal_matrix: np.ndarray | None = None, force_factor: float = 1.0,
                       moment_factor: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Force and moment about the surface centre, in the plate frame, for types 1 to 4.

    Parameters
    ----------
    plate_type : {1, 2, 3, 4}
    ch : ndarray, shape (n, 6) or (n, 8)
        Channel values. Type 1: Fx Fy Fz (N) COPx COPy (m, plate frame, from the surface
        centre) Tz (N·m). Type 2: Fx Fy Fz (N) Mx My Mz (N·m). Type 3: fx12 fx34 fy14 fy23
        fz1 fz2 fz3 fz4 (N). Type 4: the six signals the calibration matrix takes, in the
        file's units.
    origin : ndarray, shape (3,), m
        Transducer origin → surface centre, plate frame (z < 0). Type 3: (a, b, az0).
    cal_matrix : ndarray, shape (6, 6), optional
        Type 4 only: ``[F; M] = cal_matrix @ ch``.
    force_factor, moment_factor : float
        Type 4 only: multipliers that convert the force rows of ``cal_matrix @ ch`` to N and
        its moment rows to N·m (the matrix works in the file's units).

    Returns
    -------
    force, moment : ndarray, shape (n, 3)
        N and N·m, plate frame, moment about the surface centre.
    """
    ch = np.asarray(ch, float)
    o = np.asarray(origin, float)
    if plate_type == 1:
        f = ch[:, 0:3]
        cop = np.column_stack([ch[:, 3], ch[:, 4], np.zeros(len(ch))])
        with np.errstate(invalid="ignore"):
            m_s = np.cross(cop, f)
        m_s[:, 2] += ch[:, 5]
        return f, m_s
    if plate_type == 2:
        f, m_o = ch[:, 0:3], ch[:, 3:6]
    elif plate_type == 4:
        out = ch @ np.asarray(cal_matrix, float).T
        f, m_o = out[:, 0:3] * force_factor, out[:, 3:6] * moment_factor
    elif plate_type == 3:
        fx12, fx34, fy14, fy23, fz1, fz2, fz3, fz4 = ch.T
        a, b, az0 = o
        f = np.column_stack([fx12 + fx34, fy14 + fy23, fz1 + fz2 + fz3 + fz4])
        m_o = np.column_stack([b * (fz1 + fz2 - fz3 - fz4),
                               a * (-fz1 + fz2 + fz3 - fz4),
                               b * (fx34 - fx12) + a * (fy14 - fy23)])
        o = np.array([0.0, 0.0, az0])
    else:
        raise ValueError(f"channels_to_wrench handles types 1 to 4, not {plate_type}")
    # M_s = M_o + F × ORIGIN (moment transported from the transducer to the surface centre)
    with np.errstate(invalid="ignore"):
        return f, m_o + np.cross(f, o)


def surface_wrench(force: np.ndarray, moment_centre: np.ndarray, *, threshold: float,
                   up_sign: float = -1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """COP and free moment from a wrench about the surface centre (plate frame).

    Parameters
    ----------
    force, moment_centre : ndarray, shape (n, 3)
        N and N·m, plate frame.
    threshold : float
        Vertical force (N, on the body, upward) below which the COP is undefined.
    up_sign : float
        Sign of the upward vertical along plate ẑ (−1: ẑ points into the floor).

    Returns
    -------
    cop : ndarray, shape (n, 3), m, plate frame relative to the surface centre (z = 0)
        NaN where unloaded.
    free_moment : ndarray, shape (n, 3), N·m, plate frame
        ``M_s − COP × F``; zero where unloaded.
    loaded : ndarray, shape (n,), bool
    """
    f = np.asarray(force, float)
    m = np.asarray(moment_centre, float)
    fz = f[:, 2]
    loaded = (up_sign * fz) >= threshold
    with np.errstate(divide="ignore", invalid="ignore"):
        cop = np.column_stack([-m[:, 1] / fz, m[:, 0] / fz, np.zeros_like(fz)])
    with np.errstate(invalid="ignore"):
        free = m - np.cross(cop, f)
    cop[~loaded] = np.nan
    free[~loaded] = 0.0
    return cop, free, loaded


def estimate_body_mass(plates, *, strikes=None, steps=None, g: float = 9.81,
                       min_fraction: float = 0.95) -> float | None:
    """Body mass (kg) from the mean total vertical force, where the plates carry the whole body.

    Parameters
    ----------
    plates : sequence of ForcePlate (same rate and start)
    strikes : array of foot-strike times of one side (s), optional
        With them, the mean is taken over the whole strides between the first and the last (a
        treadmill, where every step lands on a plate); without them or ``steps``, over the
        whole record (a static trial).
    steps : sequence of (start, end) s, optional
        Windows from one foot strike to the next during which all the body's ground contact
        stood on the plates (:meth:`FootWrenches.measured_steps`): the mean over them. From one
        heel strike to the next the COM's vertical velocity comes back to what it was (to
        within the gait's asymmetry), so the mean vertical force is the weight. A stride on a
        walkway whose steps do not all land on plates is not such a window: in a double support
        the foot off the plates carries up to the whole weight (c3d.org's Qualisys walk: a
        trailing foot on the floor for 95 ms of the stride from plate 1 put the mass 6.5 % low).
    min_fraction : float
        The estimate is refused (None) unless the summed vertical force exceeds 20 N in at least
        this fraction of the window: feet off the plates would bias it low.
    """
    if not plates:
        return None
    if strikes is not None and steps is not None:
        raise ValueError("estimate_body_mass: give strikes or steps, not both")
    fz = sum(np.nan_to_num(p.force[:, 2]) for p in plates)
    t = plates[0].time
    sel = np.ones_like(fz, bool)
    if steps is not None:
        sel = np.zeros_like(fz, bool)
        for a, b in steps:
            sel |= (t >= a) & (t < b)
    elif strikes is not None and len(strikes) >= 2:
        sel = (t >= strikes[0]) & (t < strikes[-1])
    if sel.sum() < 2 or (fz[sel] > 20.0).mean() < min_fraction:
        return None
    return float(fz[sel].mean() / g)


# ------------------------------------------------------------------ plates to feet

#: a contact is flagged when the COP lies farther than this from its foot's heel–toe line (m)
#: in more than :data:`COP_OFF_FOOT_FRACTION` of its loaded samples (two feet on one plate)
COP_OFF_FOOT_M = 0.06
COP_OFF_FOOT_FRACTION = 0.1


def _point_segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (k,) from points p (k, 2) to the segments a–b (k, 2)."""
    ab = b - a
    s = np.clip(np.einsum("ki,ki->k", p - a, ab) / np.maximum(np.einsum("ki,ki->k", ab, ab), 1e-12), 0, 1)
    return np.linalg.norm(p - (a + s[:, None] * ab), axis=1)


def _inside(points: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """Whether points (k, 2) lie inside the convex quadrilateral ``corners`` (4, 2) (either winding)."""
    c = corners[:, :2]
    signs = []
    for i in range(4):
        a, b = c[i], c[(i + 1) % 4]
        signs.append((b[0] - a[0]) * (points[:, 1] - a[1]) - (b[1] - a[1]) * (points[:, 0] - a[0]))
    s = np.stack(signs, 1)
    return (s >= 0).all(1) | (s <= 0).all(1)


@dataclass(frozen=True)
class PlateContact:
    """One loaded interval of one plate and the foot that stood on it.

    Attributes
    ----------
    plate : int, 1-based plate number
    side : str, ``"left"``, ``"right"`` or ``""`` (no foot markers)
    strike, off : float, s (NaN where the contact runs past the record)
    confidence : float in [0, 1]
        1 − (mean COP distance to the chosen foot) / (to the other foot).
    two_feet : bool
        The COP left the chosen foot's heel–toe line by more than :data:`COP_OFF_FOOT_M` in more
        than :data:`COP_OFF_FOOT_FRACTION` of the contact, or the other foot was on the plate.
    partly_off : bool
        The foot's heel marker at strike or its toe marker at push-off lay outside the plate.
    """
    plate: int
    side: str
    strike: float
    off: float
    confidence: float
    two_feet: bool = False
    partly_off: bool = False

    @property
    def flagged(self) -> bool:
        """Excluded from kinetics: unsure, two feet, partly off, or cut by the record's ends."""
        return (not self.side or self.confidence < 0.5 or self.two_feet or self.partly_off
                or not (np.isfinite(self.strike) and np.isfinite(self.off)))

    def as_dict(self) -> dict:
        return dict(plate=self.plate, side=self.side, strike=self.strike, off=self.off,
                    confidence=round(self.confidence, 3), two_feet=self.two_feet,
                    partly_off=self.partly_off, flagged=self.flagged)


#: foot landmarks by role, as Plug-in Gait names them and as the ISB/IOR-style sets (Qualisys,
#: Leardini et al. 2007) do: heel (calcaneus), toe (a metatarsal head), ankle (lateral
#: malleolus), lateral (fifth metatarsal head)
FOOT_LANDMARKS = {"heel": ("HEE", "_FCC"), "toe": ("TOE", "_FM2", "_FM1"), "ankle": ("ANK", "_FAL"),
                  "lateral": ("MT5", "_FM5", "ANK", "_FAL")}


def foot_marker(markers, S: str, role: str) -> str | None:
    """The label of a foot landmark (``role`` in :data:`FOOT_LANDMARKS`) on side ``S`` ("L"/"R")
    that the markers have and see in most frames, or None."""
    for suffix in FOOT_LANDMARKS[role]:
        name = S + suffix
        if name in markers and np.isfinite(markers[name]).all(axis=1).mean() > 0.5:
            return name
    return None


def _foot_markers(markers, S: str) -> tuple[str | None, str | None, list[str]]:
    names = [n for n in (foot_marker(markers, S, r) for r in ("heel", "toe", "ankle")) if n]
    heel = foot_marker(markers, S, "heel") or foot_marker(markers, S, "ankle")
    return heel, foot_marker(markers, S, "toe"), names


def assign_feet(plate, markers, contacts) -> list[PlateContact]:
    """Which foot stood on each contact of one plate, with a confidence and flags.

    Parameters
    ----------
    plate : ForcePlate
    markers : Markers (lab frame, m), e.g. the filtered ones
    contacts : list of (strike, off) in s (:func:`gaitlab.events.plate_contacts`)

    The foot is the one whose heel, toe and ankle markers lie nearest the COP on average over
    the contact (the swinging foot passes close by only briefly). The contact is flagged
    ``two_feet`` when the COP strays from that foot's heel–toe line (:data:`COP_OFF_FOOT_M`)
    — two feet on one plate put it between them — or when the other foot's heel and toe are
    both over the plate at mid-contact; ``partly_off`` when the heel marker at strike or the
    toe marker at push-off is outside the plate's corners.
    """
    out = []
    feet = {side: _foot_markers(markers, S) for side, S in (("left", "L"), ("right", "R"))}

    def at(label, t):
        x = markers[label]
        return np.column_stack([np.interp(t, markers.time, x[:, k]) for k in range(3)])

    for strike, off in contacts:
        lo = strike if np.isfinite(strike) else plate.time[0]
        hi = off if np.isfinite(off) else plate.time[-1]
        sel = (plate.time >= lo) & (plate.time <= hi) & plate.loaded
        if not sel.any():
            out.append(PlateContact(plate.index + 1, "", strike, off, 0.0))
            continue
        t = plate.time[sel][:: max(1, int(round(plate.rate / markers.rate)))]
        cop = plate.cop[sel][:: max(1, int(round(plate.rate / markers.rate)))][:, :2]
        dist = {}
        for side, (_, _, names) in feet.items():
            if not names:
                continue
            pts = np.stack([at(n, t)[:, :2] for n in names], axis=1)                # (k, m, 2)
            dm = np.linalg.norm(pts - cop[:, None, :], axis=2)
            seen = np.isfinite(dm).any(axis=1)          # frames where some foot marker is seen
            d = np.full(len(t), np.nan)
            d[seen] = np.nanmin(dm[seen], axis=1)
            if np.isfinite(d).any():
                dist[side] = float(np.nanmean(d))
        if not dist:
            out.append(PlateContact(plate.index + 1, "", strike, off, 0.0))
            continue
        order = sorted(dist, key=dist.get)
        side = order[0]
        conf = 1.0 if len(order) == 1 else float(1 - dist[side] / max(dist[order[1]], 1e-9))
        heel, toe, _ = feet[side]
        two, part = False, False
        if heel and toe:
            d = _point_segment_distance(cop, at(heel, t)[:, :2], at(toe, t)[:, :2])
            two = bool(np.nanmean(d > COP_OFF_FOOT_M) > COP_OFF_FOOT_FRACTION)
            k = max(1, len(t) // 5)
            part = bool(not _inside(at(heel, t[:1])[:, :2], plate.corners).all()
                        or not _inside(at(toe, t[-k:][:1])[:, :2], plate.corners).all())
            other = feet[order[1]] if len(order) > 1 else (None, None, [])
            if other[0] and other[1]:
                # the other foot standing on the plate (not swinging over it): its heel and toe
                # over the plate and within 3 cm of their lowest heights, for a tenth of the contact
                ph, pt = at(other[0], t), at(other[1], t)
                low = ((ph[:, 2] < np.nanmin(markers[other[0]][:, 2]) + 0.03)
                       & (pt[:, 2] < np.nanmin(markers[other[1]][:, 2]) + 0.03))
                on = _inside(ph[:, :2], plate.corners) & _inside(pt[:, :2], plate.corners) & low
                two = two or bool(on.mean() > COP_OFF_FOOT_FRACTION)
        out.append(PlateContact(plate.index + 1, side, strike, off, conf, two, part))
    return out


# ------------------------------------------------------------------ wrenches stage

@dataclass(frozen=True)
class FootWrenches:
    """Result of the ``wrenches`` stage: the ground reaction on each foot at the marker times.

    Attributes
    ----------
    time : ndarray (n,), s, the marker frames
    force : dict side → ndarray (n, 3), N, lab frame, the force on the foot (zero when unloaded)
    cop : dict side → ndarray (n, 3), m, lab frame (NaN when unloaded)
    free_moment : dict side → ndarray (n, 3), N·m, about the COP (vertical)
    measured : dict side → ndarray (n,) bool, frames inside an unflagged plate contact of that
        foot (only these frames' kinetics are trusted)
    contacts : list of PlateContact, every plate's
    cutoff_hz : float or None, the low-pass applied to the plate wrenches
    """
    time: np.ndarray
    force: dict
    cop: dict
    free_moment: dict
    measured: dict
    contacts: list
    cutoff_hz: float | None

    def stance_measured(self, side: str, strike: float, off: float) -> bool:
        """Whether one unflagged plate contact of ``side`` covers the stance strike → off
        (within 20 ms at each end)."""
        return any(c.side == side and not c.flagged and abs(c.strike - strike) <= 0.02
                   and abs(c.off - off) <= 0.02 for c in self.contacts)

    def measured_steps(self, events) -> list[tuple[float, float]]:
        """The steps, from one foot strike to the next of either foot ((start, end) s), during
        which all the body's ground contact stood on unflagged plate contacts: every stance of
        either foot that overlaps the step is covered by one (:meth:`stance_measured`). A stance
        whose strike or off the record does not hold is not known to be measured, nor is any
        step it overlaps; without events of both feet there are none."""
        stances = []
        for side in ("left", "right"):
            fs, fo = events.of("foot_strike", side), events.of("foot_off", side)
            if not (fs.size or fo.size):
                return []
            for s in fs:
                after = fo[fo > s]
                o = after[0] if after.size else np.inf
                if (fs > s).any() and fs[fs > s][0] < o:          # the next strike came first: off missed
                    o = np.inf
                stances.append((s, o, bool(np.isfinite(o) and self.stance_measured(side, s, o))))
            before = fo[fo < fs.min()] if fs.size else fo
            if before.size:                                         # a stance begun before the record
                stances.append((-np.inf, before[0], False))
        strikes = np.sort(np.concatenate([events.of("foot_strike", s) for s in ("left", "right")]))
        out = []
        for a, b in zip(strikes[:-1], strikes[1:]):
            over = [ok for s, o, ok in stances if s < b and o > a]
            if b > a and over and all(over):
                out.append((float(a), float(b)))
        return out

    def metrics(self) -> list[dict]:
        """Counts of plate contacts excluded for two feet on a plate, or a foot partly off it
        (``plate_contacts_flagged``, all exclusions, is a metric of ``gait_events``)."""
        return [dict(metric="plate_contacts_two_feet", unit="count",
                     value=float(sum(c.two_feet for c in self.contacts))),
                dict(metric="plate_contacts_partly_off", unit="count",
                     value=float(sum(c.partly_off for c in self.contacts)))]

    def info(self) -> dict:
        return {"contacts": [c.as_dict() for c in self.contacts], "cutoff_hz": self.cutoff_hz}

    def timeseries(self) -> dict:
        cols = {"time_s": self.time}
        for side in ("left", "right"):
            for k, ax in enumerate("xyz"):
                cols[f"{side}_grf_{ax}_N"] = self.force[side][:, k]
            for k, ax in enumerate("xy"):
                cols[f"{side}_cop_{ax}_m"] = self.cop[side][:, k]
            cols[f"{side}_free_moment_z_Nm"] = self.free_moment[side][:, 2]
        return {"grf": cols}


def foot_wrenches(plates, markers, *, cutoff_hz: float | None = 6.0, threshold: float = 20.0,
                  min_contact: float = 0.1, contacts: list | None = None) -> FootWrenches:
    """Plate wrenches assigned to the feet, low-passed, at the marker times.

    Each plate's force and its moment about the surface centre are low-passed (zero-lag
    Butterworth, ``cutoff_hz``; None: unfiltered) at the analog rate — filtering the COP
    itself would spread its ill-conditioned ends — then interpolated to the marker times, kept
    only inside the plate's contacts, and summed per foot over its unflagged contacts
    (several plates of a walkway, or the belts of a split-belt treadmill). The COP and the
    free moment are recomputed from the sum on the plane of the plates' surfaces, and are NaN/
    zero where the foot's vertical force is below ``threshold``.
    """
    from .events import plate_contacts
    from .signal import lowpass
    tm = markers.time
    n = len(tm)
    F = {s: np.zeros((n, 3)) for s in ("left", "right")}
    M0 = {s: np.zeros((n, 3)) for s in ("left", "right")}
    measured = {s: np.zeros(n, bool) for s in ("left", "right")}
    z_surface = {s: [] for s in ("left", "right")}
    all_contacts = []
    for fp in plates:
        if contacts is None:
            cs = plate_contacts(fp.force[:, 2], rate=fp.rate, t0=fp.first_sample_time,
                                threshold=threshold, min_contact=min_contact)
            pcs = assign_feet(fp, markers, cs)
        else:
            pcs = [c for c in contacts if c.plate == fp.index + 1]
        all_contacts += pcs
        o = fp.centre
        f = np.nan_to_num(fp.force)
        with np.errstate(invalid="ignore"):
            m = np.where(fp.loaded[:, None], np.cross(np.nan_to_num(fp.cop) - o, f) + np.nan_to_num(fp.moment), 0.0)
        if cutoff_hz is not None:
            f = lowpass(f, rate=fp.rate, cutoff=cutoff_hz)
            m = lowpass(m, rate=fp.rate, cutoff=cutoff_hz)
        fi = np.column_stack([np.interp(tm, fp.time, f[:, k], left=0, right=0) for k in range(3)])
        mi = np.column_stack([np.interp(tm, fp.time, m[:, k], left=0, right=0) for k in range(3)])
        mi = mi + np.cross(o, fi)                     # about the lab origin
        for c in pcs:
            if c.flagged:
                continue
            inside = (tm >= c.strike) & (tm <= c.off)
            F[c.side][inside] += fi[inside]
            M0[c.side][inside] += mi[inside]
            measured[c.side] |= inside
            z_surface[c.side].append(o[2])
    cop, free = {}, {}
    for s in ("left", "right"):
        z0 = float(np.mean(z_surface[s])) if z_surface[s] else 0.0
        fx, fy, fz = F[s].T
        loaded = fz >= threshold
        with np.errstate(invalid="ignore", divide="ignore"):
            x = np.where(loaded, (z0 * fx - M0[s][:, 1]) / fz, np.nan)
            y = np.where(loaded, (M0[s][:, 0] + z0 * fy) / fz, np.nan)
        p = np.column_stack([x, y, np.where(loaded, z0, np.nan)])
        tz = np.where(loaded, M0[s][:, 2] - (np.nan_to_num(x) * fy - np.nan_to_num(y) * fx), 0.0)
        F[s][~loaded] = 0.0
        cop[s] = p
        free[s] = np.column_stack([np.zeros(n), np.zeros(n), tz])
    return FootWrenches(tm, F, cop, free, measured, all_contacts, cutoff_hz)


def wrenches(trial, filtered_markers, *, cutoff_hz: float | None = None, threshold_n: float = 20.0,
             min_contact_s: float = 0.1) -> FootWrenches:
    """Stage: plate contacts assigned to the feet (flagged when two feet share a plate or a
    foot is partly off it) and each foot's ground reaction, low-passed with ``cutoff_hz``
    (None: the markers' cut-off, as Kristianslund et al. 2012 advise), at the marker times."""
    cut = filtered_markers.cutoff_hz if cutoff_hz is None else cutoff_hz
    return foot_wrenches(trial.force_plates, filtered_markers.markers, cutoff_hz=cut,
                         threshold=threshold_n, min_contact=min_contact_s)
