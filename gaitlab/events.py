"""Gait events, cycles and spatiotemporal metrics (METHODS.md §9).

- From the plates: foot strike and foot off where the vertical force crosses a threshold
  (default 20 N), interpolated between samples, contacts shorter than a minimum dropped; each
  contact assigned to the foot whose heel/toe markers are nearest to its mean COP, with a
  confidence (1 − nearest/second-nearest distance).
- From the kinematics (Zeni et al. 2008): foot strike at the maxima of the heel's forward
  position relative to the pelvis, foot off at the minima of the toe's, for steps off the plates;
  where a plate saw the same event, the mean plate − Zeni difference calibrates them.
- C3D events are used when the file has them, and their difference from the detected events is
  reported (``event_c3d_difference_rms``, s).

Spatiotemporal metrics per side and cycle (a cycle runs from a foot strike to the next of the
same side): ``walking_speed`` (m/s), ``cadence`` (steps/min), ``stride_length``,
``step_length``, ``step_width`` (m, from the heel markers at foot strike, or the ankle markers
where the heel is not seen), ``stance_percent`` (the foot off), ``double_support_percent``,
``opposite_foot_off_percent`` and ``opposite_foot_strike_percent`` (% of the cycle: the
events that bound the cycle's phases, as Vicon's "Opposite Foot Off/Contact").

Lengths and the speed are measured on the ground the feet stand on. On a treadmill that ground
moves: its velocity is the stance heels' (:func:`ground_velocity`), and positions at different
times are compared in its frame (x − v·t), so that a stride is the belt's travel under the
foot, not the near-zero displacement in the lab. The belt's speed is reported
(``treadmill_belt_speed``, m/s) where the ground moves.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .trial import Events

__all__ = ["plate_contacts", "zeni_events", "GaitEvents", "gait_events", "spatiotemporal", "ground_velocity"]

#: a ground moving slower than this (m/s) is taken as still: overground, the stance heels'
#: estimate is marker noise and skin motion (the synthetic walks 0.2–0.8 mm/s, gait-raw.c3d
#: 3.5 mm/s, the Qualisys walk 23 mm/s), and no treadmill walk is this slow
GROUND_STILL_M_S = 0.1


def _crossing(f: np.ndarray, i: int, level: float, rising: bool) -> float:
    """Sub-sample index where ``f`` crosses ``level`` between samples i and i + 1."""
    return i + (level - f[i]) / (f[i + 1] - f[i])


def _extrapolated(f: np.ndarray, i: int, threshold: float, rising: bool, max_samples: float) -> float:
    """Time (sample index) of zero force, extrapolated linearly from the threshold crossing at
    i and the crossing of twice the threshold; the threshold crossing if that is not found
    within ``max_samples`` or the slope does not point to zero."""
    t1 = _crossing(f, i, threshold, rising)
    step = 1 if rising else -1
    j = i + step
    limit = int(max_samples) + 2
    while 0 <= j < len(f) - 1 and abs(j - i) <= limit:
        a, b = f[j], f[j + 1]
        if (rising and a < 2 * threshold <= b) or (not rising and a >= 2 * threshold > b):
            t2 = _crossing(f, j, 2 * threshold, rising)
            dt = t2 - t1 if rising else t1 - t2
            if 0 < dt <= max_samples:
                return t1 - dt if rising else t1 + dt
            break
        j += step
    return t1


def plate_contacts(fz: np.ndarray, *, rate: float, t0: float = 0.0, threshold: float = 20.0,
                   min_contact: float = 0.1, extrapolate: bool = True) -> list[tuple[float, float]]:
    """Contacts (strike, off) in s where ``fz`` (N, on the body) exceeds ``threshold``.

    The threshold detects a contact; its times are those where the force, extrapolated linearly
    from the threshold and twice-threshold crossings, reaches zero (at most 30 ms before or
    after the threshold crossing), or the threshold crossings themselves with
    ``extrapolate=False``. Crossings are interpolated between samples. A contact shorter than
    ``min_contact`` s is dropped; one still on at either end of the record keeps NaN for the
    crossing it does not contain.
    """
    f = np.nan_to_num(np.asarray(fz, float))
    on = f >= threshold
    max_s = 0.03 * rate
    d = np.diff(on.astype(np.int8))
    ups, downs = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    out = []
    starts = list(ups) if not on[0] else [-1] + list(ups)
    ends = list(downs) if not on[-1] else list(downs) + [len(f) - 1]
    for a, b in zip(starts, ends):
        if a < 0:
            ts = np.nan
        else:
            ts = t0 + (_extrapolated(f, a, threshold, True, max_s) if extrapolate
                       else _crossing(f, a, threshold, True)) / rate
        if b >= len(f) - 1 and on[-1]:
            te = np.nan
        else:
            te = t0 + (_extrapolated(f, b, threshold, False, max_s) if extrapolate
                       else _crossing(f, b, threshold, False)) / rate
        if np.isfinite(ts) and np.isfinite(te) and te - ts < min_contact:
            continue
        out.append((float(ts), float(te)))
    return out


def _extrema(x: np.ndarray, kind: str, min_separation: int) -> np.ndarray:
    """Indices of local maxima (or minima) separated by at least ``min_separation`` samples."""
    from scipy.signal import find_peaks
    y = np.asarray(x, float)
    ok = np.isfinite(y)
    if ok.sum() < 3:
        return np.zeros(0, int)
    y = np.interp(np.arange(len(y)), np.flatnonzero(ok), y[ok])
    peaks, _ = find_peaks(y if kind == "max" else -y, distance=max(min_separation, 1),
                          prominence=0.05 * np.ptp(y))
    return peaks


def _subsample_peak(y: np.ndarray, i: int) -> float:
    if 0 < i < len(y) - 1 and np.isfinite(y[i - 1:i + 2]).all():
        y0, y1, y2 = y[i - 1:i + 2]
        den = y0 - 2 * y1 + y2
        if den != 0:
            return i + 0.5 * (y0 - y2) / den
    return float(i)


def zeni_events(heel: np.ndarray, toe: np.ndarray, pelvis: np.ndarray, *, rate: float,
                t0: float = 0.0, min_stride: float = 0.6) -> dict:
    """Foot strike and foot off of one foot by Zeni et al. (2008).

    Parameters
    ----------
    heel, toe, pelvis : ndarray (n, 3), m, lab frame (+x walking); pelvis: e.g. the sacrum
    min_stride : float, s; extrema closer than 40 % of this are merged

    Returns
    -------
    dict ``{"foot_strike": times (s), "foot_off": times (s)}``
    """
    sep = int(0.4 * min_stride * rate)
    h = heel[:, 0] - pelvis[:, 0]
    t = toe[:, 0] - pelvis[:, 0]
    hs = [t0 + _subsample_peak(h, i) / rate for i in _extrema(h, "max", sep)]
    to = [t0 + _subsample_peak(-t, i) / rate for i in _extrema(t, "min", sep)]
    return {"foot_strike": np.array(hs), "foot_off": np.array(to)}


@dataclass(frozen=True)
class GaitEvents:
    """Result of the ``gait_events`` stage.

    Attributes
    ----------
    events : Events
        The events used downstream (C3D ones when the file has them, else detected).
    detected : Events
        Events found from the plates (preferred) and the kinematics.
    source : str
        ``"c3d"`` or ``"detected"``.
    contacts : list of dict
        Per plate contact: plate, side, strike, off, confidence, flagged (True when two feet
        may share the plate or the assignment is unsure).
    spatiotemporal : list of dict
        Tidy metric rows.
    c3d_difference_rms : float or None, s
    """
    events: Events
    detected: Events
    source: str
    contacts: list
    spatiotemporal: list
    c3d_difference_rms: float | None = None
    kinematic_offsets: dict | None = None     # kind → s added to Zeni's events (from the plates)
    #: velocity (m/s, lab x) of the ground under the feet: a treadmill belt's (negative: it
    #: carries the feet backwards), 0 overground (:func:`ground_velocity`)
    ground_velocity: float = 0.0

    def metrics(self) -> list[dict]:
        rows = list(self.spatiotemporal)
        if self.ground_velocity:
            rows.append(dict(metric="treadmill_belt_speed", value=abs(self.ground_velocity), unit="m/s"))
        if self.c3d_difference_rms is not None:
            rows.append(dict(metric="event_c3d_difference_rms", value=self.c3d_difference_rms, unit="s"))
        # contacts cut by the record's ends are unusable but no fault of the data: not counted
        rows.append(dict(metric="plate_contacts_flagged", unit="count",
                         value=float(sum(c["flagged"] and np.isfinite(c["strike"]) and np.isfinite(c["off"])
                                         for c in self.contacts))))
        return rows

    def info(self) -> dict:
        return {"source": self.source, "contacts": self.contacts,
                "kinematic_offsets_s": self.kinematic_offsets or {}}


def _heel_label(markers, S: str) -> str:
    """The heel marker, or the ankle marker where the heel is never seen (Plug-in Gait files
    often lack HEE in dynamic trials)."""
    for name in (f"{S}HEE", f"{S}ANK"):
        if name in markers and np.isfinite(markers[name]).all(axis=1).mean() > 0.5:
            return name
    return ""


def ground_velocity(events: Events, markers) -> float:
    """Forward velocity (m/s, lab x) of the ground under the feet: the median over every stance
    of the heel marker's forward travel over the flat-foot part of the stance (20–45 % of it,
    between the heel's landing and its rise) divided by its duration. On a treadmill it is
    the belt's velocity (the belt carries the stance foot backwards: negative); overground,
    where the heel stands still, it is taken as 0 below :data:`GROUND_STILL_M_S`. A median, so
    that one slipping stance does not move it. 0 where no stance has a seen heel."""
    v = []
    for side, S in (("left", "L"), ("right", "R")):
        heel = _heel_label(markers, S)
        if not heel:
            continue
        x = markers[heel][:, 0]
        ok = np.isfinite(x)
        if ok.sum() < 2:
            continue
        tk, xk = markers.time[ok], x[ok]
        offs = events.of("foot_off", side)
        for t0 in events.of("foot_strike", side):
            off = offs[offs > t0]
            if not off.size:
                continue
            a, b = t0 + 0.2 * (off[0] - t0), t0 + 0.45 * (off[0] - t0)
            if a < tk[0] or b > tk[-1]:
                continue
            xa, xb = np.interp([a, b], tk, xk)
            v.append((xb - xa) / (b - a))
    if not v:
        return 0.0
    g = float(np.median(v))
    return g if abs(g) >= GROUND_STILL_M_S else 0.0


def spatiotemporal(events: Events, markers, *, ground_velocity: float = 0.0) -> list[dict]:
    """Tidy spatiotemporal rows per side and cycle (see the module docstring); positions at
    different times compared in the frame of the ground, which moves at ``ground_velocity``
    (m/s, lab x; a treadmill belt's)."""
    rows = []

    def at(label, t):
        x = markers[label]
        p = np.array([np.interp(t, markers.time, x[:, k]) for k in range(3)])
        p[0] -= ground_velocity * t
        return p

    for side, S, other in (("left", "L", "right"), ("right", "R", "left")):
        fs = events.of("foot_strike", side)
        fo = events.of("foot_off", side)
        cfs = events.of("foot_strike", other)
        cfo = events.of("foot_off", other)
        heel, cheel = _heel_label(markers, S), _heel_label(markers, "R" if S == "L" else "L")
        if not heel or not cheel:
            continue
        for c, (t0, t1) in enumerate(zip(fs[:-1], fs[1:]), start=1):
            T = t1 - t0
            off = fo[(fo > t0) & (fo < t1)]
            c_off = cfo[(cfo > t0) & (cfo < t1)]
            c_on = cfs[(cfs > t0) & (cfs < t1)]
            if not (off.size and c_off.size and c_on.size):
                continue
            p0, p1 = at(heel, t0), at(heel, t1)
            pc = at(cheel, c_on[0])
            stride = abs(p1[0] - p0[0])
            vals = {"walking_speed": (stride / T, "m/s"), "cadence": (120.0 / T, "steps/min"),
                    "stride_length": (stride, "m"), "step_length": (abs(p1[0] - pc[0]), "m"),
                    "step_width": (abs(p1[1] - pc[1]), "m"),
                    "stance_percent": (100 * (off[0] - t0) / T, "%"),
                    "double_support_percent": (100 * ((c_off[0] - t0) + (off[0] - c_on[0])) / T, "%"),
                    "opposite_foot_off_percent": (100 * (c_off[0] - t0) / T, "%"),
                    "opposite_foot_strike_percent": (100 * (c_on[0] - t0) / T, "%")}
            rows += [dict(side=side, cycle=c, metric=m, value=float(v), unit=u) for m, (v, u) in vals.items()]
    return rows


def gait_events(trial, filtered_markers, wrenches=None, *, plate_threshold_n: float = 20.0,
                min_contact_s: float = 0.1, use_c3d_events: bool = True) -> GaitEvents:
    """Stage: gait events from the plates and the kinematics, cycles' spatiotemporal metrics.

    The plate contacts and their feet come from ``wrenches`` when that stage ran, else they are
    found here (:func:`gaitlab.forceplates.assign_feet`); flagged contacts give no events."""
    from .forceplates import assign_feet
    mk = filtered_markers.markers
    found = {(k, s): [] for k in ("foot_strike", "foot_off") for s in ("left", "right")}
    if wrenches is not None:
        pcs = list(wrenches.contacts)
    else:
        pcs = []
        for fp in trial.force_plates:
            cs = plate_contacts(fp.force[:, 2], rate=fp.rate, t0=fp.first_sample_time,
                                threshold=plate_threshold_n, min_contact=min_contact_s)
            pcs += assign_feet(fp, mk, [c for c in cs if np.isfinite(c[0]) and np.isfinite(c[1])])
    contacts = [c.as_dict() for c in pcs]
    for c in pcs:
        if not c.flagged:
            found[("foot_strike", c.side)].append(c.strike)
            found[("foot_off", c.side)].append(c.off)
    pelvis = mk["SACR"] if "SACR" in mk else None
    if pelvis is None and "LPSI" in mk and "RPSI" in mk:
        pelvis = 0.5 * (mk["LPSI"] + mk["RPSI"])
    if pelvis is None and "LASI" in mk and "RASI" in mk:
        pelvis = 0.5 * (mk["LASI"] + mk["RASI"])
    offsets = {}
    # a standing or functional trial has no steps: Zeni's extrema would be noise
    if pelvis is not None and trial.kind not in ("static", "functional", "calibration"):
        zeni = {}
        for side, S in (("left", "L"), ("right", "R")):
            heel = _heel_label(mk, S)
            if heel and f"{S}TOE" in mk:
                zeni[side] = zeni_events(mk[heel], mk[f"{S}TOE"], pelvis, rate=mk.rate, t0=mk.time[0])
        # Zeni's events are biased (the heel's, let alone the ankle's, forward excursion peaks
        # before contact): where a plate saw the same event, the mean plate − Zeni difference
        # of that kind calibrates the kinematic events of the trial
        for k in ("foot_strike", "foot_off"):
            d = []
            for side, z in zeni.items():
                plate_t = np.array(found[(k, side)])
                for t in z[k]:
                    if plate_t.size and np.abs(plate_t - t).min() <= 0.15:
                        d.append(plate_t[np.argmin(np.abs(plate_t - t))] - t)
            offsets[k] = float(np.mean(d)) if d else 0.0
        for side, z in zeni.items():
            for k in ("foot_strike", "foot_off"):
                plate_t = np.array(found[(k, side)])
                for t in z[k]:          # a plate event of the same kind wins within 0.15 s
                    if not plate_t.size or np.abs(plate_t - t).min() > 0.15:
                        found[(k, side)].append(float(t) + offsets[k])
    times, kinds, sides = [], [], []
    for (k, s), ts in found.items():
        times += ts
        kinds += [k] * len(ts)
        sides += [s] * len(ts)
    detected = Events(np.array(times), tuple(kinds), tuple(sides))
    c3d = trial.events
    has_c3d = use_c3d_events and any(k != "general" for k in c3d.kinds)
    used = c3d if has_c3d else detected
    diff = None
    if has_c3d and len(detected):
        d = []
        for t, k, s in zip(c3d.times, c3d.kinds, c3d.sides):
            cand = detected.of(k, s)
            if cand.size and np.abs(cand - t).min() < 0.15:
                d.append(np.abs(cand - t).min())
        diff = float(np.sqrt(np.mean(np.square(d)))) if d else None
    vg = ground_velocity(used, mk) if trial.kind not in ("static", "functional", "calibration") else 0.0
    return GaitEvents(used, detected, "c3d" if has_c3d else "detected", contacts,
                      spatiotemporal(used, mk, ground_velocity=vg), diff, offsets, vg)
