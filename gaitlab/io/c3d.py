"""C3D files: read a :class:`~gaitlab.trial.Trial`, lint a file, write one back.

Reading (on ezc3d) does, once and only here:

- markers to metres, invalid points (negative residual, or exactly (0, 0, 0)) to NaN, labels
  from POINT:LABELS, LABELS2, ... with subject prefixes removed and duplicates made unique;
- model outputs stored as points (POINT:ANGLES, MOMENTS, POWERS, ...) moved to
  ``trial.extras`` untouched;
- the capture system's vertical and walking axes detected and one rotation into the lab frame
  (+x walking, +y left, +z up) applied and recorded as ``trial.lab_from_capture``;
- force plates of types 1–4 computed by gaitlab from the analog channels and FORCE_PLATFORM
  parameters (METHODS.md §1): ZERO baseline subtracted, a positive ORIGIN z flipped (reported),
  force on the body, COP (NaN below the threshold) and free moment, in SI and the lab frame;
- events (EVENT group) in seconds and subject data (SUBJECTS, PROCESSING, SUBJECT groups).

Everything found on the way is a :class:`~gaitlab.errors.Problem`; ``read_trial`` raises a
:class:`~gaitlab.errors.C3DError` listing the error-severity ones, ``inspect_c3d`` returns all.
"""
from __future__ import annotations

import math
import os
import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import units
from ..errors import C3DError, InputError, Problem
from ..forceplates import N_CHANNELS, SUPPORTED_TYPES, channels_to_wrench, plate_axes, surface_wrench
from ..frames import Transform, axis_name, axis_vector
from ..signal import gap_lengths
from ..trial import Analogs, Events, ForcePlate, Markers, ModelOutput, Subject, Trial

__all__ = ["read_trial", "inspect_c3d", "write_c3d"]

#: C3D type groups that hold model outputs rather than markers.
_MODEL_GROUPS = {"ANGLES": "angle", "FORCES": "force", "MOMENTS": "moment", "POWERS": "power",
                 "SCALARS": "scalar", "REACTIONS": "reaction"}
_GAP_WARN_S = 0.2          # a marker gap longer than this is reported by lint
_COP_MARGIN_M = 0.02       # COP further than this outside the plate while loaded is reported
_COP_CHECK_N = 100.0       # ... checked only where Fz exceeds this (the COP is noisy near 20 N)
_NOISE_WARN_N = 3.0        # SD of an unloaded plate's vertical force above which lint warns


# --------------------------------------------------------------------------------------------
# low-level parameter access

def _load(path: Path):
    import ezc3d
    if not path.exists():
        raise InputError("no such file", file=str(path))
    if path.is_dir():
        raise InputError("is a folder, expected a C3D file", file=str(path))
    try:
        return ezc3d.c3d(str(path))
    except Exception as exc:  # ezc3d raises RuntimeError/IOError with C++ messages
        raise C3DError(f"not a readable C3D file ({exc})", file=str(path)) from None


def _param(c, group: str, name: str, default=None):
    try:
        return c["parameters"][group][name]["value"]
    except (KeyError, TypeError):
        return default


def _strings(v) -> list[str]:
    if v is None:
        return []
    return [str(s).strip() for s in np.asarray(v).ravel()]


def _scalar(v, default=None):
    if v is None:
        return default
    a = np.asarray(v).ravel()
    if a.size == 0:
        return default
    try:
        return float(a[0])
    except (TypeError, ValueError):
        return default


@dataclass
class _Raw:
    """What the reader pulls out of a C3D before building the Trial."""
    path: str
    point_rate: float
    analog_rate: float
    first_frame: int
    labels: list[str]
    positions_cap: np.ndarray                    # (n, m, 3) m, capture frame
    extras: dict[str, ModelOutput]
    analogs: Analogs | None
    plates_cap: list[ForcePlate]                 # in the capture frame
    events: Events
    subject: Subject
    x_screen: str | None
    stored_lab_from_capture: np.ndarray | None
    problems: list[Problem] = field(default_factory=list)


# --------------------------------------------------------------------------------------------
# markers

def _point_labels(c) -> list[str]:
    labels = _strings(_param(c, "POINT", "LABELS"))
    i = 2
    while _param(c, "POINT", f"LABELS{i}") is not None:
        labels += _strings(_param(c, "POINT", f"LABELS{i}"))
        i += 1
    return labels


def _strip_prefix(label: str, prefixes: list[str]) -> str:
    for p in prefixes:
        if p and label.startswith(p):
            return label[len(p):]
    return label.rsplit(":", 1)[-1] if ":" in label else label


def _unique(labels: list[str], problems: list[Problem], what: str) -> list[str]:
    seen: dict[str, int] = {}
    out, dups = [], []
    for s in labels:
        if s in seen:
            seen[s] += 1
            new = f"{s}_{seen[s]}"
            while new in seen:
                seen[s] += 1
                new = f"{s}_{seen[s]}"
            seen[new] = 1
            dups.append(f"{s}→{new}")
            out.append(new)
        else:
            seen[s] = 1
            out.append(s)
    if dups:
        msg = f"duplicate {what} labels made unique: {', '.join(dups)}"
        problems.append(Problem("duplicate_labels", "warning", msg))
        warnings.warn(msg, stacklevel=3)
    return out


def _read_points(c, problems: list[Problem]):
    pts = np.asarray(c["data"]["points"], float)          # (4, n_points, n_frames)
    res = np.asarray(c["data"]["meta_points"]["residuals"], float)
    n_points = pts.shape[1]
    raw_labels = _point_labels(c)
    if len(raw_labels) < n_points:
        raw_labels += [f"POINT{i + 1}" for i in range(len(raw_labels), n_points)]
    raw_labels = raw_labels[:n_points]
    prefixes = _strings(_param(c, "SUBJECTS", "LABEL_PREFIXES"))
    labels = [_strip_prefix(s, prefixes) for s in raw_labels]

    xyz = np.transpose(pts[:3], (2, 1, 0)).copy()          # (n_frames, n_points, 3)
    invalid = np.transpose(res[0], (1, 0)) < 0 if res.size else np.zeros(xyz.shape[:2], bool)
    invalid |= np.all(xyz == 0.0, axis=2)
    xyz[invalid] = np.nan

    # model outputs: labels named by the type groups
    kinds: dict[str, str] = {}
    tg = _strings(_param(c, "POINT", "TYPE_GROUPS"))
    groups = dict(zip(tg[0::2], [k.lower() for k in tg[1::2]])) if tg else {}
    for g, k in {**_MODEL_GROUPS, **groups}.items():
        for s in _strings(_param(c, "POINT", g)):
            if s:
                kinds[_strip_prefix(s, prefixes)] = k
    unit_of = {k: (_strings(_param(c, "POINT", f"{k.upper()}_UNITS")) or [""])[0]
               for k in set(kinds.values())}

    point_unit = (_strings(_param(c, "POINT", "UNITS")) or [""])[0]
    if not point_unit or not units.known(point_unit):
        problems.append(Problem("point_units_assumed", "info",
                                f"POINT:UNITS is {point_unit!r}; assumed millimetres"))
        point_unit = "mm"
    scale = units.factor(point_unit, "length")

    marker_idx, extras = [], {}
    extra_labels = _unique([s for s in labels if s in kinds], problems, "model output")
    ei = 0
    for i, s in enumerate(labels):
        if s in kinds:
            extras[extra_labels[ei]] = ModelOutput(xyz[:, i], unit_of[kinds[s]], kinds[s])
            ei += 1
        else:
            marker_idx.append(i)
    m_labels = _unique([labels[i] for i in marker_idx], problems, "marker")
    return m_labels, xyz[:, marker_idx] * scale, extras, scale, point_unit


# --------------------------------------------------------------------------------------------
# analogs and plates

def _rates(c, problems: list[Problem]) -> tuple[float, float]:
    point_rate = _scalar(_param(c, "POINT", "RATE"), c["header"]["points"]["frame_rate"])
    n_frames = c["data"]["points"].shape[2]
    n_samples = c["data"]["analogs"].shape[2]
    analog_rate = _scalar(_param(c, "ANALOG", "RATE"), c["header"]["analogs"]["frame_rate"]) or 0.0
    if n_samples and point_rate:
        ratio = analog_rate / point_rate
        stored = n_samples / max(n_frames, 1)
        if analog_rate <= 0 or abs(ratio - round(ratio)) > 1e-6:
            problems.append(Problem(
                "analog_rate_ratio", "error",
                f"ANALOG:RATE {analog_rate:g} Hz is not an integer multiple of POINT:RATE "
                f"{point_rate:g} Hz (the file stores {stored:g} analog samples per frame, i.e. "
                f"{stored * point_rate:g} Hz): analog and marker data cannot be aligned"))
        elif abs(stored - ratio) > 1e-6:
            problems.append(Problem(
                "analog_rate_ratio", "error",
                f"ANALOG:RATE {analog_rate:g} Hz implies {ratio:g} samples per frame but the file "
                f"stores {stored:g}"))
    return float(point_rate), float(analog_rate)


def _read_analogs(c, analog_rate: float, t0: float) -> Analogs | None:
    a = np.asarray(c["data"]["analogs"], float)
    if a.size == 0 or a.shape[2] == 0 or analog_rate <= 0:
        return None
    labels = _strings(_param(c, "ANALOG", "LABELS"))
    i = 2
    while _param(c, "ANALOG", f"LABELS{i}") is not None:
        labels += _strings(_param(c, "ANALOG", f"LABELS{i}"))
        i += 1
    n = a.shape[1]
    labels = (labels + [f"ANALOG{i + 1}" for i in range(len(labels), n)])[:n]
    u = _strings(_param(c, "ANALOG", "UNITS"))
    u = (u + [""] * n)[:n]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        labels = _unique(labels, [], "analog")
    return Analogs(tuple(labels), a[0].T, tuple(u), analog_rate, t0)


def _declared_moment_unit(units_: list[str], point_unit: str, plate: int,
                          problems: list[Problem]) -> None:
    """C3D plates store forces in N and moments in N × the point unit (N·mm for mm), whatever
    ANALOG:UNITS says (Vicon writes 'Nm' over N·mm data; ezc3d and Visual3D read them so).
    Report a declared moment unit that disagrees."""
    want = f"N{point_unit}"
    for u in units_:
        try:
            if units.quantity(u) == "moment" and units.factor(u) != units.factor(want, "moment"):
                problems.append(Problem(
                    "channel_units_ignored", "info",
                    f"plate {plate}: moment channels are declared {u!r}; C3D plates store moments in "
                    f"N·{point_unit} (the point unit), which was used"))
                return
        except KeyError:
            continue


def transducer_origin(origin: np.ndarray, plate_type: int) -> tuple[np.ndarray, bool]:
    """The transducer origin → surface centre vector (m, plate frame) from a plate's stored
    FORCE_PLATFORM:ORIGIN ``origin`` (m), and whether it was negated. For a type 2–4 plate a
    positive z means the file holds the surface-centre → transducer vector (the manufacturer's
    sheet); the vector wanted is its negation, all three components, as ezc3d and Visual3D read
    it. The momentum balance of c3d.org's Qualisys walk, whose plates store z > 0, agrees
    (``tests/test_c3d.py``): 0.315 N·m/kg RMS negated, 0.351 as stored."""
    if plate_type in (2, 3, 4) and origin[2] > 0:
        return -origin, True
    return origin, False


def _read_plates(c, analogs: Analogs | None, *, point_scale: float, point_unit: str,
                 point_rate: float, threshold: float, zero_baseline: bool,
                 problems: list[Problem]):
    n_used = int(_scalar(_param(c, "FORCE_PLATFORM", "USED"), 0) or 0)
    if n_used <= 0:
        return []
    types = np.asarray(_param(c, "FORCE_PLATFORM", "TYPE", []), int).ravel()
    corners = np.asarray(_param(c, "FORCE_PLATFORM", "CORNERS", []), float)
    origins = np.asarray(_param(c, "FORCE_PLATFORM", "ORIGIN", []), float)
    chans = np.asarray(_param(c, "FORCE_PLATFORM", "CHANNEL", []), int)
    cal = np.asarray(_param(c, "FORCE_PLATFORM", "CAL_MATRIX", []), float)
    zero = np.asarray(_param(c, "FORCE_PLATFORM", "ZERO", [0, 0]), int).ravel()
    zero = tuple(int(z) for z in (list(zero) + [0, 0])[:2])
    plates = []
    for i in range(n_used):
        p = i + 1
        try:
            ptype = int(types[i])
        except IndexError:
            problems.append(Problem("plate_parameters", "error",
                                    f"plate {p}: FORCE_PLATFORM:TYPE has no entry"))
            continue
        if ptype not in SUPPORTED_TYPES:
            problems.append(Problem("unsupported_plate_type", "error",
                                    f"plate {p} has TYPE {ptype}; gaitlab supports types 1–4"))
            continue
        need = N_CHANNELS[ptype]
        if chans.ndim != 2 or chans.shape[1] <= i or chans.shape[0] < need:
            problems.append(Problem("plate_parameters", "error",
                                    f"plate {p} (type {ptype}): FORCE_PLATFORM:CHANNEL lists fewer "
                                    f"than the {need} channels this type needs"))
            continue
        idx = chans[:need, i] - 1
        if analogs is None:
            problems.append(Problem("no_analog_data", "error",
                                    f"plate {p} (type {ptype}) is declared but the file holds no "
                                    "analog samples (ANALOG:USED is 0): its forces cannot be computed"))
            continue
        n_ch = len(analogs.labels)
        bad = [int(k) + 1 for k in idx if k < 0 or k >= n_ch]
        if bad:
            problems.append(Problem("channel_out_of_range", "error",
                                    f"plate {p}: FORCE_PLATFORM:CHANNEL names analog channel(s) "
                                    f"{bad}, but the file has {n_ch} (1–{n_ch})"))
            continue
        if len(set(idx.tolist())) != len(idx):
            problems.append(Problem("channel_out_of_range", "error",
                                    f"plate {p}: FORCE_PLATFORM:CHANNEL repeats a channel "
                                    f"({(idx + 1).tolist()})"))
            continue
        try:
            cn = corners[:, :, i].T * point_scale                  # (4, 3) m, capture
        except IndexError:
            problems.append(Problem("plate_parameters", "error",
                                    f"plate {p}: FORCE_PLATFORM:CORNERS has no entry"))
            continue
        if not np.all(np.isfinite(cn)) or np.linalg.norm(np.cross(cn[0] - cn[1], cn[0] - cn[3])) < 1e-6:
            problems.append(Problem("plate_parameters", "error",
                                    f"plate {p}: FORCE_PLATFORM:CORNERS do not span a surface"))
            continue
        stored = origins[:, i] * point_scale if origins.ndim == 2 and origins.shape[1] > i else np.zeros(3)
        origin, negated = transducer_origin(stored, ptype)
        if negated:
            problems.append(Problem(
                "origin_z_positive", "warning",
                f"plate {p}: FORCE_PLATFORM:ORIGIN is ({', '.join(f'{v * 1e3:.1f}' for v in stored)}) mm "
                f"with z > 0, but the transducer lies below the surface: the vector was negated "
                f"(as ezc3d and Visual3D do)"))

        ch = analogs.values[:, idx].copy()
        z0, z1 = zero
        if zero_baseline and z0 >= 1 and z1 >= z0:
            ratio = max(int(round(analogs.rate / point_rate)), 1)
            s0, s1 = (z0 - 1) * ratio, min(z1 * ratio, ch.shape[0])
            if s1 > s0:
                ch -= ch[s0:s1].mean(axis=0)

        # Forces in N, lengths in the point unit, moments in N × the point unit (C3D convention).
        fm = point_scale
        _declared_moment_unit([analogs.units[k] for k in idx], point_unit, p, problems)
        cal_i = None
        if ptype == 4:
            if cal.ndim != 3 or cal.shape[:2] != (6, 6) or cal.shape[2] <= i:
                problems.append(Problem("plate_parameters", "error",
                                        f"plate {p} is type 4 but FORCE_PLATFORM:CAL_MATRIX has no "
                                        "6×6 matrix for it"))
                continue
            cal_i = cal[:, :, i]
            f_p, m_s = channels_to_wrench(4, ch, origin=origin, cal_matrix=cal_i,
                                          force_factor=1.0, moment_factor=fm)
        else:
            fac = {1: [1, 1, 1, point_scale, point_scale, fm], 2: [1, 1, 1, fm, fm, fm],
                   3: [1] * 8}[ptype]
            f_p, m_s = channels_to_wrench(ptype, ch * np.asarray(fac, float), origin=origin)
        if not np.all(np.isfinite(ch)):
            problems.append(Problem("plate_channels_nonfinite", "warning",
                                    f"plate {p}: {int((~np.isfinite(ch)).any(axis=1).sum())} samples "
                                    "hold NaN or infinite channel values; the plate is unloaded there"))
            bad_rows = ~np.isfinite(f_p).all(axis=1) | ~np.isfinite(m_s).all(axis=1)
            f_p[bad_rows] = 0.0
            m_s[bad_rows] = 0.0

        r = plate_axes(cn)                                        # capture_from_plate
        # The C3D corner order makes the plate ẑ point into the floor: up is −ẑ.
        cop_p, free_p, loaded = surface_wrench(f_p, m_s, threshold=threshold, up_sign=-1.0)
        quiet = np.abs(f_p[:, 2]) < threshold
        if quiet.sum() > 0.1 * analogs.rate:
            noise = float(np.std(f_p[quiet, 2]))
            if noise > _NOISE_WARN_N:
                problems.append(Problem(
                    "plate_noise", "warning",
                    f"plate {p}: the unloaded vertical force fluctuates by {noise:.1f} N (SD), "
                    f"against a {threshold:g} N contact threshold: contacts and COP near the threshold "
                    "are unreliable; filter the plate or raise the threshold"))
        centre = cn.mean(axis=0)
        force = f_p @ r.T
        force[~loaded] = 0.0
        plates.append(ForcePlate(
            corners=cn, force=force, moment=free_p @ r.T, cop=centre + cop_p @ r.T,
            rate=analogs.rate, plate_type=ptype, index=i, channels=tuple(int(k) for k in idx),
            origin=origin, cal_matrix=cal_i, zero=zero, threshold=threshold,
            first_sample_time=analogs.first_sample_time, length_unit=point_unit))
    return plates


# --------------------------------------------------------------------------------------------
# events and subject

_STRIKE = re.compile(r"(foot|heel)\s*strike|^[lr]?(hs|fs|ic)$|initial\s*contact|contact", re.I)
_OFF = re.compile(r"(foot|toe)\s*off|^[lr]?(to|fo)$", re.I)


def _read_events(c) -> Events:
    n = int(_scalar(_param(c, "EVENT", "USED"), 0) or 0)
    if n <= 0:
        return Events()
    t = np.asarray(_param(c, "EVENT", "TIMES", []), float)
    if t.ndim == 2 and t.shape[0] == 2:
        times = 60.0 * t[0, :n] + t[1, :n]
    else:
        times = t.ravel()[:n]
    labels = (_strings(_param(c, "EVENT", "LABELS")) + [""] * n)[:n]
    contexts = (_strings(_param(c, "EVENT", "CONTEXTS")) + [""] * n)[:n]
    kinds, sides = [], []
    for lab, ctx in zip(labels, contexts):
        kinds.append("foot_strike" if _STRIKE.search(lab) else "foot_off" if _OFF.search(lab) else "general")
        side = ctx.lower() if ctx.lower() in ("left", "right") else ""
        if not side and lab[:1] in "LR" and kinds[-1] != "general" and len(lab) <= 3:
            side = "left" if lab[0] == "L" else "right"
        sides.append(side)
    return Events(times, tuple(kinds), tuple(sides), tuple(labels))


def _length_m(v) -> float | None:
    """A stored length: values above 3 are taken as millimetres (Vicon PROCESSING), else m."""
    x = _scalar(v)
    if x is None or not math.isfinite(x) or x <= 0:
        return None
    return x * 1e-3 if x > 3.0 else x


def _read_subject(c) -> Subject:
    names = _strings(_param(c, "SUBJECTS", "NAMES")) or _strings(_param(c, "SUBJECT", "NAME"))
    sid = names[0] if names else ""
    mass = _scalar(_param(c, "PROCESSING", "Bodymass")) or _scalar(_param(c, "SUBJECT", "WEIGHT"))
    mass = mass if mass and math.isfinite(mass) and mass > 0 else None
    height = _length_m(_param(c, "PROCESSING", "Height")) or _length_m(_param(c, "SUBJECT", "HEIGHT"))
    sex = (_strings(_param(c, "SUBJECT", "GENDER")) or _strings(_param(c, "GAITLAB", "SEX")) or [""])[0].lower()
    sex = {"f": "female", "m": "male"}.get(sex, sex if sex in ("female", "male") else "")
    legs = {}
    for side, key in (("left", "LeftLegLength"), ("right", "RightLegLength")):
        v = _length_m(_param(c, "PROCESSING", key))
        if v:
            legs[side] = v
    return Subject(id=sid, mass=mass, height=height, sex=sex, leg_length=legs)


# --------------------------------------------------------------------------------------------
# axes

def _detect_axes(raw: _Raw, vertical: str, forward: str) -> tuple[Transform, list[Problem]]:
    notes: list[Problem] = []
    if raw.stored_lab_from_capture is not None and vertical == "auto" and forward == "auto":
        r = raw.stored_lab_from_capture
        return Transform.from_rotation(r, target="lab", source="capture"), notes
    # vertical
    if vertical != "auto":
        up = axis_vector(vertical)
    elif raw.plates_cap:
        # the C3D corner order makes each plate's ẑ point into the floor: up is −ẑ
        up = axis_vector(axis_name(np.mean([-plate_axes(p.corners)[:, 2] for p in raw.plates_cap], axis=0)))
        centres = np.array([p.corners.mean(axis=0) for p in raw.plates_cap])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            height = np.nanmedian(raw.positions_cap @ up) - centres.mean(axis=0) @ up
        if np.isfinite(height) and height < 0:
            notes.append(Problem(
                "plate_corner_order", "error",
                f"the plates' corners make {axis_name(up)} the upward normal, but the markers lie "
                f"{-height * 1e3:.0f} mm below the plate surfaces along it: FORCE_PLATFORM:CORNERS "
                "are not in the C3D order"))
    else:
        up = _vertical_from_markers(raw.positions_cap)
        if up is None:
            up = axis_vector("+Z")
            notes.append(Problem("axes_assumed", "info",
                                 "no plates and too few markers to find the vertical: assumed +Z up"))
        else:
            notes.append(Problem("axes_assumed", "info",
                                 f"no plates: vertical taken as {axis_name(up)} from the marker spread"))
    # forward
    if forward != "auto":
        fwd = axis_vector(forward)
        # a walkway is walked both ways: a trial that travels against the given axis faces its
        # own walking direction along it (as Plug-in Gait takes the progression per trial), so
        # that anteroposterior measures (margins, placements, progression angles) keep their sign
        travel = _forward_from_markers(raw.positions_cap, up)
        if travel is not None and travel @ fwd < -0.5:
            fwd = -fwd
            notes.append(Problem("walking_against_forward", "info",
                                 f"the markers travel along capture {axis_name(fwd)}, against the given "
                                 f"forward {forward}: this trial's lab x is capture {axis_name(fwd)}"))
    else:
        fwd = _forward_from_markers(raw.positions_cap, up)
        if fwd is None:
            hint = raw.x_screen
            cand = axis_vector(hint) if hint and hint.strip().lstrip("+-").lower() in "xyz" else None
            if cand is None or abs(cand @ up) > 0.5:
                cand = next(axis_vector(a) for a in ("+X", "+Y", "+Z") if abs(axis_vector(a) @ up) < 0.5)
            fwd = cand
            notes.append(Problem("axes_assumed", "info",
                                 f"the markers do not travel (static or treadmill trial): walking "
                                 f"direction assumed along capture {axis_name(fwd)}"))
    if abs(fwd @ up) > 1e-9:
        raise C3DError(f"walking axis {axis_name(fwd)} is not horizontal (vertical is {axis_name(up)})",
                       file=raw.path)
    left = np.cross(up, fwd)
    r = np.vstack([fwd, left, up])                  # rows: lab axes in capture coordinates
    return Transform.from_rotation(r, target="lab", source="capture"), notes


def _vertical_from_markers(pos: np.ndarray) -> np.ndarray | None:
    ok = np.isfinite(pos).all(axis=2)
    if ok.sum(axis=1).max(initial=0) < 4:
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        spread = np.nanmedian(np.nanmax(pos, axis=1) - np.nanmin(pos, axis=1), axis=0)
        axis = int(np.nanargmax(spread))
        sign = 1.0 if np.nanmedian(pos[..., axis]) >= 0 else -1.0
    v = np.zeros(3)
    v[axis] = sign
    return v


def _forward_from_markers(pos: np.ndarray, up: np.ndarray) -> np.ndarray | None:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        centroid = np.nanmean(pos, axis=1)             # (n, 3)
    ok = np.isfinite(centroid).all(axis=1)
    if ok.sum() < 2:
        return None
    c = centroid[ok]
    d = c[-1] - c[0]
    d = d - (d @ up) * up
    if np.linalg.norm(d) < 0.3:
        return None
    return axis_vector(axis_name(d))


# --------------------------------------------------------------------------------------------
# reading

def _read_raw(path: Path, *, threshold: float, zero_baseline: bool) -> _Raw:
    c = _load(path)
    problems: list[Problem] = []
    point_rate, analog_rate = _rates(c, problems)
    first = int(c["header"]["points"]["first_frame"]) + 1      # ezc3d reports 0-based
    labels, pos, extras, scale, point_unit = _read_points(c, problems)
    t0 = (first - 1) / point_rate if point_rate else 0.0
    analogs = _read_analogs(c, analog_rate, t0)
    plates = _read_plates(c, analogs, point_scale=scale, point_unit=point_unit,
                                   point_rate=point_rate, threshold=threshold,
                                   zero_baseline=zero_baseline, problems=problems)
    stored = _param(c, "GAITLAB", "LAB_FROM_CAPTURE")
    stored = np.asarray(stored, float).reshape(3, 3, order="F") if stored is not None else None
    return _Raw(str(path), point_rate, analog_rate, first, labels, pos, extras, analogs, plates,
                _read_events(c), _read_subject(c),
                (_strings(_param(c, "POINT", "X_SCREEN")) or [None])[0], stored, problems)


def _to_lab(plate: ForcePlate, lab: Transform) -> ForcePlate:
    from dataclasses import replace
    return replace(plate, corners=lab.apply(plate.corners), force=lab.rotate(plate.force),
                   moment=lab.rotate(plate.moment), cop=lab.apply(plate.cop))


def _post_checks(trial: Trial, problems: list[Problem]) -> None:
    """Checks that need the lab frame: force sign, COP inside plate, gaps, body mass."""
    for fp in trial.force_plates:
        p = fp.index + 1
        fz = fp.force[:, 2]
        # negative vertical force on the body: the computation gives loaded == (Fz >= threshold)
        # in the plate's own up direction; after the lab rotation Fz must be positive.
        if np.any(fz <= -fp.threshold):
            problems.append(Problem(
                "negative_vertical_force", "error",
                f"plate {p}: the vertical force on the body is negative while loaded (down to "
                f"{fz.min():.0f} N): corners, channel signs or the vertical axis are inconsistent"))
        if fp.n_samples and 5.0 < fz.min() < _COP_CHECK_N:
            baseline = ("no baseline is given (FORCE_PLATFORM:ZERO starts at 0)" if fp.zero[0] < 1
                        else f"the ZERO baseline (frames {fp.zero[0]}–{fp.zero[1]}) did not remove it")
            problems.append(Problem(
                "plate_offset", "warning",
                f"plate {p}: the vertical force never falls below {fz.min():.1f} N, as an uncorrected "
                f"offset does; {baseline}. The COP and contact times of this plate are unreliable"))
        heavy = fz > _COP_CHECK_N
        if heavy.sum() >= max(int(0.1 * fp.rate), 3):
            r_ = plate_axes(fp.corners)
            loc = (fp.cop[heavy] - fp.centre) @ r_
            span = loc.max(axis=0) - loc.min(axis=0)
            if min(span[0], span[1]) < 2e-3 and max(span[0], span[1]) > 0.05:
                flat = "x" if span[0] < span[1] else "y"
                ch_name = "My" if flat == "x" else "Mx"
                problems.append(Problem(
                    "cop_path_degenerate", "warning",
                    f"plate {p}: over {heavy.sum() / fp.rate:.2f} s of loading the COP moves "
                    f"{max(span[:2]) * 1e3:.0f} mm along the plate's "
                    f"{'y' if flat == 'x' else 'x'} axis but only {min(span[:2]) * 1e3:.1f} mm along {flat}: "
                    f"the {ch_name} channel looks dead, clipped or mis-scaled"))
        if heavy.any():
            r = plate_axes(fp.corners)
            local = (fp.cop[heavy] - fp.centre) @ r
            half = np.abs((fp.corners - fp.centre) @ r).max(axis=0)
            out = (np.abs(local[:, 0]) > half[0] + _COP_MARGIN_M) | (np.abs(local[:, 1]) > half[1] + _COP_MARGIN_M)
            if out.any():
                worst = np.max(np.maximum(np.abs(local[:, 0]) - half[0], np.abs(local[:, 1]) - half[1]))
                problems.append(Problem(
                    "cop_outside_plate", "warning",
                    f"plate {p}: the COP lies outside the plate in {out.mean():.0%} of the samples "
                    f"with Fz > {_COP_CHECK_N:g} N (up to {worst * 1e3:.0f} mm beyond its edge): "
                    "check ORIGIN, CORNERS and the moment channels"))
    pos = trial.markers.positions
    if pos.size:
        gap = np.isnan(pos[..., 0])
        limit = max(int(round(_GAP_WARN_S * trial.markers.rate)), 1)
        runs = gap_lengths(gap)
        never_seen = gap.all(axis=0)
        never = [lab for lab, nv in zip(trial.markers.labels, never_seen) if nv]
        long_gaps = [f"{lab} ({r / trial.markers.rate:.2f} s)"
                     for lab, r, nv in zip(trial.markers.labels, runs, never_seen) if not nv and r > limit]
        if long_gaps:
            problems.append(Problem("marker_gaps", "warning",
                                    f"{len(long_gaps)} marker(s) have gaps longer than {_GAP_WARN_S} s: "
                                    + ", ".join(long_gaps[:12]) + (" ..." if len(long_gaps) > 12 else "")))
        if never:
            problems.append(Problem("markers_never_seen", "info",
                                    f"{len(never)} marker(s) are never seen: " + ", ".join(never[:12])))
    if trial.subject.mass is None:
        problems.append(Problem("missing_body_mass", "warning" if trial.force_plates else "info",
                                "no body mass in the file: give it in session.toml or with --mass "
                                "(else it is estimated from the steps that stand wholly on the plates, "
                                "and reported so)"))


def _build(path, *, name, kind, vertical, forward, threshold, zero_baseline=True) -> Trial:
    path = Path(path)
    raw = _read_raw(path, threshold=threshold, zero_baseline=zero_baseline)
    lab, notes = _detect_axes(raw, vertical, forward)
    markers = Markers(tuple(raw.labels), lab.apply(raw.positions_cap), raw.point_rate, raw.first_frame)
    plates = tuple(_to_lab(p, lab) for p in raw.plates_cap)
    problems = raw.problems + notes
    trial = Trial(markers=markers, analogs=raw.analogs, force_plates=plates, events=raw.events,
                  subject=raw.subject, source=str(path), name=name or path.stem,
                  lab_from_capture=lab, extras=raw.extras, kind=kind)
    _post_checks(trial, problems)
    from dataclasses import replace
    return replace(trial, problems=tuple(problems))


def read_trial(path: str | os.PathLike, *, name: str | None = None, kind: str = "walk",
               vertical: str = "auto", forward: str = "auto", plate_threshold: float = 20.0,
               zero_baseline: bool = True, strict: bool = True) -> Trial:
    """Read a C3D file into a :class:`~gaitlab.trial.Trial` in SI units and the lab frame.

    Parameters
    ----------
    path : path-like
        The C3D file.
    name : str, optional
        Trial name; default the file stem.
    kind : str
        Trial kind (``walk``, ``static``, ...), recorded on the trial.
    vertical, forward : str
        Capture axes (``"+Z"``, ``"-X"``, ...) that point up and along the walk, or ``"auto"``
        to detect them (vertical from the plate normals, else the marker spread; forward from
        the markers' travel). A session can fix them so that all its trials share one frame.
    plate_threshold : float
        Vertical force in N below which the COP is undefined (NaN) and the wrench zero.
    zero_baseline : bool
        Subtract the mean of the FORCE_PLATFORM:ZERO frames from each plate channel (default;
        the C3D convention). ezc3d's own plate helper does not, so comparisons with it turn
        this off.
    strict : bool
        If True (default), error-severity problems raise :class:`~gaitlab.errors.C3DError`;
        if False, plates with errors are left out and the problems kept on the trial.

    Returns
    -------
    Trial
        ``trial.problems`` lists what was found, fixed or assumed.

    Raises
    ------
    InputError, C3DError
        The file is missing, unreadable or has error-severity problems (when ``strict``).
    """
    trial = _build(path, name=name, kind=kind, vertical=vertical, forward=forward,
                   threshold=plate_threshold, zero_baseline=zero_baseline)
    errors = [p for p in trial.problems if p.severity == "error"]
    if strict and errors:
        raise C3DError("; ".join(f"{p.message} [{p.code}]" for p in errors), file=str(path),
                       trial=name)
    return trial


def inspect_c3d(path: str | os.PathLike, *, plate_threshold: float = 20.0) -> dict:
    """What a C3D file holds and every problem found, as one JSON-ready dict.

    Never raises for a bad file: an unreadable one gives a single error problem.

    Returns
    -------
    dict
        Keys ``file, markers, point_rate, analog_rate, frames, duration, force_plates, events,
        subject, lab_from_capture, problems``.
    """
    path = Path(path)
    try:
        t = _build(path, name=None, kind="walk", vertical="auto", forward="auto",
                   threshold=plate_threshold)
    except InputError as exc:
        return {"file": str(path), "markers": [], "point_rate": None, "analog_rate": None,
                "frames": 0, "duration": 0.0, "force_plates": [], "events": [], "subject": {},
                "problems": [Problem("unreadable", "error", exc.message).as_dict()]}
    plates = []
    for fp in t.force_plates:
        plates.append({"index": fp.index + 1, "type": fp.plate_type,
                       "channels": [t.analogs.labels[k] for k in fp.channels] if t.analogs else [],
                       "peak_fz_n": round(float(fp.force[:, 2].max(initial=0.0)), 2),
                       "loaded_fraction": round(float(fp.loaded.mean()) if fp.n_samples else 0.0, 4),
                       "centre_m": [round(float(x), 4) for x in fp.centre]})
    s = t.subject
    return {
        "file": str(path),
        "markers": list(t.markers.labels),
        "point_rate": t.markers.rate,
        "analog_rate": t.analogs.rate if t.analogs else None,
        "frames": t.markers.n_frames,
        "duration": round(t.duration, 4),
        "force_plates": plates,
        "events": [{"time": round(float(tt), 4), "kind": k, "side": sd, "label": lb}
                   for tt, k, sd, lb in zip(t.events.times, t.events.kinds, t.events.sides, t.events.labels)],
        "subject": {"id": s.id, "mass_kg": s.mass, "height_m": s.height, "sex": s.sex,
                    "leg_length_m": dict(s.leg_length)},
        "model_outputs": sorted(t.extras),
        "lab_from_capture": {"x": axis_name(t.lab_from_capture.rotation[0]),
                             "y": axis_name(t.lab_from_capture.rotation[1]),
                             "z": axis_name(t.lab_from_capture.rotation[2])},
        "problems": [p.as_dict() for p in t.problems],
    }


# --------------------------------------------------------------------------------------------
# writing

def _add_int_param(c, group: str, name: str, value) -> None:
    """Write an INT parameter (ezc3d's add_parameter stores integer lists as floats, which
    other readers, ezc3d's own plate helper among them, refuse for USED, TYPE, CHANNEL, ZERO)."""
    from ezc3d import ezc3d as swig
    a = np.atleast_1d(np.asarray(value, dtype=int))
    p = swig.Parameter(name, "")
    p.set(swig.VecInt([int(x) for x in a.ravel(order="F")]), list(a.shape))
    c["parameters"].add_parameter(group, p)


def _ascii_unit(u: str) -> str:
    return u.replace("·", "").replace("²", "2")


def write_c3d(trial: Trial, path: str | os.PathLike, *, point_unit: str = "mm") -> Path:
    """Write ``trial`` as a C3D file that :func:`read_trial` reads back equal.

    Markers are written in the capture frame (``trial.lab_from_capture`` undone) in
    ``point_unit``; analog channels as stored, with their units; force plates as
    FORCE_PLATFORM parameters over those channels (gaitlab recomputes the wrenches on reading);
    events, subject data and the lab rotation (group GAITLAB) are written too. Values are stored
    as 32-bit floats, so a round trip is exact to float32 precision (about 1e-7 relative).

    The file is written to a temporary name and renamed, so a reader never sees half a file.

    Returns
    -------
    Path
        The path written.
    """
    import ezc3d

    path = Path(path)
    lab = trial.lab_from_capture
    cap = lab.inverse()
    f = 1.0 / units.factor(point_unit, "length")
    m = trial.markers
    pos = cap.apply(m.positions) * f                                   # (n, k, 3)
    labels = list(m.labels)
    extra_items = list(trial.extras.items())
    data = [pos] + [e.values[:, None, :] for _, e in extra_items]
    xyz = np.concatenate(data, axis=1) if data else np.zeros((m.n_frames, 0, 3))
    labels += [k for k, _ in extra_items]
    n_frames, n_pts = xyz.shape[:2]
    pts = np.ones((4, n_pts, n_frames))
    pts[:3] = np.transpose(np.nan_to_num(xyz, nan=0.0), (2, 1, 0))
    res = np.where(np.isnan(xyz[..., 0]).T, -1.0, 0.0)[None]

    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = np.array([m.rate])
    c["parameters"]["POINT"]["LABELS"]["value"] = labels
    c["parameters"]["POINT"]["DESCRIPTIONS"]["value"] = [""] * len(labels)
    c["data"]["points"] = pts
    c["data"]["meta_points"] = {"residuals": res}
    c.add_parameter("POINT", "UNITS", [point_unit])
    kinds: dict[str, list[str]] = {}
    units_of: dict[str, str] = {}
    for k, e in extra_items:
        kinds.setdefault(e.kind, []).append(k)
        units_of[e.kind] = e.unit
    groups = []
    for kind, labs in kinds.items():
        g = kind.upper() + "S"
        c.add_parameter("POINT", g, labs)
        c.add_parameter("POINT", f"{kind.upper()}_UNITS", [units_of[kind]])
        groups += [g, kind.upper()]
    if groups:
        c.add_parameter("POINT", "TYPE_GROUPS", groups)

    a = trial.analogs
    if a is not None and a.n_samples:
        ratio = a.rate / m.rate
        if abs(ratio - round(ratio)) > 1e-9 or a.n_samples != int(round(ratio)) * m.n_frames:
            raise C3DError(f"cannot write: {a.n_samples} analog samples at {a.rate:g} Hz do not fill "
                           f"{m.n_frames} frames at {m.rate:g} Hz", file=str(path), trial=trial.name)
        c["parameters"]["ANALOG"]["RATE"]["value"] = np.array([a.rate])
        c["parameters"]["ANALOG"]["LABELS"]["value"] = list(a.labels)
        c["parameters"]["ANALOG"]["DESCRIPTIONS"]["value"] = [""] * len(a.labels)
        c["parameters"]["ANALOG"]["SCALE"]["value"] = np.ones(len(a.labels))
        c["parameters"]["ANALOG"]["OFFSET"]["value"] = np.zeros(len(a.labels))
        c["parameters"]["ANALOG"]["UNITS"]["value"] = [_ascii_unit(u) for u in a.units]
        values = np.array(a.values, copy=True)
        for fp in trial.force_plates:       # channels follow the point unit (C3D convention)
            k = units.factor(fp.length_unit, "length") * f
            if k != 1.0 and fp.plate_type in (1, 2):
                # type 1: COPx, COPy (length) and Tz (N·length); type 2: Mx, My, Mz
                values[:, [fp.channels[j] for j in (3, 4, 5)]] *= k
        c["data"]["analogs"] = values.T[None].copy()
    if trial.force_plates:
        fps = trial.force_plates
        n_ch = max(len(fp.channels) for fp in fps)
        chan = np.zeros((n_ch, len(fps)), int)
        corners = np.zeros((3, 4, len(fps)))
        origin = np.zeros((3, len(fps)))
        for j, fp in enumerate(fps):
            chan[:len(fp.channels), j] = np.asarray(fp.channels) + 1
            corners[:, :, j] = (cap.apply(fp.corners) * f).T
            origin[:, j] = fp.origin * f
        _add_int_param(c, "FORCE_PLATFORM", "USED", [len(fps)])
        _add_int_param(c, "FORCE_PLATFORM", "TYPE", [fp.plate_type for fp in fps])
        _add_int_param(c, "FORCE_PLATFORM", "ZERO", list(fps[0].zero))
        c.add_parameter("FORCE_PLATFORM", "CORNERS", corners)
        c.add_parameter("FORCE_PLATFORM", "ORIGIN", origin)
        _add_int_param(c, "FORCE_PLATFORM", "CHANNEL", chan)
        if any(fp.cal_matrix is not None for fp in fps):
            cal = np.zeros((6, 6, len(fps)))
            for j, fp in enumerate(fps):
                cal[:, :, j] = fp.cal_matrix if fp.cal_matrix is not None else np.eye(6)
                cal[3:, :, j] *= units.factor(fp.length_unit, "length") * f   # moment rows
            c.add_parameter("FORCE_PLATFORM", "CAL_MATRIX", cal)
    ev = trial.events
    if len(ev):
        ctx = {"left": "Left", "right": "Right", "": "General"}
        lab_of = {"foot_strike": "Foot Strike", "foot_off": "Foot Off"}
        for t, k, s, lb in zip(ev.times, ev.kinds, ev.sides, ev.labels):
            c.add_event([0.0, float(t)], context=ctx[s], label=lab_of.get(k, lb or "Event"))
    s = trial.subject
    c.add_parameter("SUBJECTS", "NAMES", [s.id or ""])
    _add_int_param(c, "SUBJECTS", "USED", [1])
    if s.mass is not None:
        c.add_parameter("PROCESSING", "Bodymass", [float(s.mass)])
    if s.height is not None:
        c.add_parameter("PROCESSING", "Height", [float(s.height) * 1e3])
    for side, key in (("left", "LeftLegLength"), ("right", "RightLegLength")):
        if side in s.leg_length:
            c.add_parameter("PROCESSING", key, [float(s.leg_length[side]) * 1e3])
    if s.sex:
        c.add_parameter("GAITLAB", "SEX", [s.sex])
    c.add_parameter("GAITLAB", "LAB_FROM_CAPTURE", np.asarray(lab.rotation, float))
    c["header"]["points"]["first_frame"] = m.first_frame - 1

    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}.c3d")
    try:
        c.write(str(tmp))
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path
