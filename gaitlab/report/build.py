"""A session's report from its results on disk. Nothing here computes a result: it reads
manifest.json, metrics.csv and cycles.csv, groups and averages what is there for display, and
draws it."""
from __future__ import annotations

import csv
import json
import multiprocessing
import os
from collections import defaultdict
from pathlib import Path

import numpy as np

from .core import Report

__all__ = ["build_report", "verdict"]

SIDES = (("left", "#c0392b"), ("right", "#1f6fb2"))
PLANES = ("sagittal", "frontal", "transverse")
ANGLE_ROWS = ("pelvis", "hip", "knee", "ankle", "foot_progression")
MOMENT_ROWS = ("hip", "knee", "ankle")
#: Plug-in Gait names of the normative curves (Schwartz et al. 2008): X sagittal, Y frontal, Z
#: transverse; moments there are N·mm/kg, powers in Z
_NORM_NAMES = {"pelvis": "Pelvis", "hip": "Hip", "knee": "Knee", "ankle": "Ankle",
               "foot_progression": "FootProgress"}

#: (metric prefix, check above, bad above, why) — the data-quality verdicts
QUALITY_RULES = [
    ("marker_gap_fraction", 0.05, 0.2, "share of marker samples missing"),
    ("tracking_residual_rms_", 0.003, 0.006, "RMS marker distance from the rigid-body fit (m)"),
    ("jc_residual_", 0.01, 0.02, "SCoRE residual of a functional joint centre (m)"),
    ("plate_contacts_flagged", 0.5, 99, "plate contacts left out (two feet, partly off, unsure)"),
    ("momentum_balance_rms", 0.2, 0.5, "dH/dt of the body against the plates' moment (N·m/kg)"),
    ("hip_moment_residual_rms", 0.2, 0.5, "top-down minus bottom-up hip moment (N·m/kg)"),
]


def _centre_methods_legend(methods: set) -> str:
    """What each joint-centre method in ``methods`` (as the manifest writes them) means, only
    those present: the report's legend for its per-trial table of centres."""
    from ..body import HJC_SCORE_MAX_OFFSET, SHOULDER_BELOW_ACROMION, score_rejected
    base = {m.split(" (")[0] for m in methods}
    out = []
    if "score" in base:
        out.append("score = SCoRE over the trial's own motion")
    regs = sorted(b for b in base if b in ("harrington", "davis_regression"))
    if regs:
        out.append(f"{', '.join(regs)} = pelvis regression{'s' if len(regs) > 1 else ''}")
    if "acromion_offset" in base:
        out.append(f"acromion_offset = {SHOULDER_BELOW_ACROMION * 1e3:.0f} mm below the acromion marker")
    if any(score_rejected(m) for m in methods):
        out.append(f"(SCoRE N mm off): SCoRE over the trial lay N mm from the regression, more than the "
                   f"{HJC_SCORE_MAX_OFFSET * 1e3:.0f} mm allowed (walking fixes a hip poorly along its flexion "
                   "axis), and was not used")
    known = {"score", "harrington", "davis_regression", "acromion_offset"}
    out += [f"{b} (see the manifest)" for b in sorted(base - known)]
    return "; ".join(out)


#: the longest message a report's table shows whole; a longer one is cut at a word, with "…"
MESSAGE_CHARS = 600


def _brief(text: str, limit: int = MESSAGE_CHARS) -> str:
    """``text`` whole, or cut at the last word before ``limit`` characters and marked "…"."""
    text = str(text)
    if len(text) <= limit:
        return text
    cut = text[:limit].rsplit(" ", 1)[0]
    return cut + " …"


def verdict(metric: str, value: float) -> tuple[str, str] | None:
    """("ok" | "check" | "bad", why) for a data-quality metric, or None if it has no rule."""
    for prefix, check, bad, why in QUALITY_RULES:
        if metric.startswith(prefix):
            if not np.isfinite(value):
                return "check", why + ": not computed"
            return ("bad" if value > bad else "check" if value > check else "ok"), why
    if metric == "film_sync_r":
        return ("ok" if value >= 0.95 else "check" if value >= 0.8 else "bad"), "film–plate correlation"
    return None


def _add(rep: Report, section: str, fig, caption: str) -> None:
    paint, height = fig
    rep.add_figure(section, paint, caption, height=height)


def _safe(name: str) -> str:
    from ..io.session import safe_name
    return safe_name(name)


def _read_csv(path: Path) -> list[dict]:
    if not path.exists():
        return []
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.DictReader(f))


def _f(x) -> float:
    try:
        return float(x)
    except (TypeError, ValueError):
        return float("nan")


def _load_norms(path) -> dict | None:
    if path is None:
        return None
    doc = json.loads(Path(path).read_text())
    if len(doc) == 1 and isinstance(next(iter(doc.values())), dict) and "Free" in next(iter(doc.values())):
        doc = next(iter(doc.values()))["Free"]
    return doc


def _norm_band(norms, joint: str, kind: str, plane: str):
    """(percent, lower, upper) arrays of a normative band in gaitlab's units, or None."""
    if not norms or joint not in _NORM_NAMES:
        return None
    key = f"{_NORM_NAMES[joint]}{ {'angle': 'Angles', 'moment': 'Moment', 'power': 'Power'}[kind] }"
    axis = "Z" if kind == "power" else {"sagittal": "X", "frontal": "Y", "transverse": "Z"}[plane]
    rows = norms.get(key, {}).get(axis)
    if not rows:
        return None
    a = np.asarray(rows, float)
    if not np.any(a[:, 1:]):
        return None
    scale = 1e-3 if kind == "moment" else 1.0          # Plug-in Gait moments: N·mm/kg
    return a[:, 0], a[:, 1] * scale, a[:, 2] * scale


def _read_cycles(path: Path) -> dict:
    """cycles.csv → {(trial, side, cycle, variable): array (101,) over 0–100 % of the cycle}
    (NaN where a percent has no value). The pipeline writes ``percent, value`` last, so each
    line is split from the right and its other fields (the curve's key, which may be quoted)
    are parsed once per curve; with the columns in another order, every line is parsed.
    The demo's 131 000 rows and their grouping take 0.47–0.56 s in a new process on the
    2-core VM, against 0.83–1.24 s for importing pandas, reading and pivoting with it."""
    with open(path, newline="", encoding="utf-8") as f:
        text = f.read()
    lines = text.splitlines()
    if not lines:
        return {}
    head = next(csv.reader(lines[:1]))
    need = ("trial", "side", "cycle", "variable", "percent", "value")
    missing = [c for c in need if c not in head]
    if missing:
        raise ValueError(f"{path}: no column(s) {', '.join(missing)} in its header")
    ik = [head.index(c) for c in need[:4]]
    body = [ln for ln in lines[1:] if ln]
    keyed: dict = {}
    try:
        if head[-2:] == ["percent", "value"]:
            groups: dict = {}
            for ln in body:
                pre, pc, val = ln.rsplit(",", 2)
                g = groups.get(pre)
                if g is None:
                    g = groups[pre] = ([], [])
                g[0].append(pc)
                g[1].append(val)
            for pre, g in groups.items():
                row = next(csv.reader([pre]))
                keyed[tuple(row[i] for i in ik)] = g
        else:
            ip, iv = head.index("percent"), head.index("value")
            for row in csv.reader(body):
                g = keyed.setdefault(tuple(row[i] for i in ik), ([], []))
                g[0].append(row[ip])
                g[1].append(row[iv])
    except (ValueError, IndexError):
        n = len(head)
        bad = next((i for i, row in enumerate(csv.reader(lines[1:]), start=2) if row and len(row) != n), None)
        where = f"line {bad}" if bad is not None else "a line (a quoted field across lines?)"
        raise ValueError(f"{path}: {where} has not the header's {n} fields") from None
    out = {}
    for key, (pc, val) in keyed.items():
        try:
            pct = np.rint(np.array(pc, float)).astype(int)
            v = np.array([x or "nan" for x in val], float)
        except ValueError:
            raise ValueError(f"{path}: the curve of trial {key[0]!r}, side {key[1]!r}, cycle {key[2]}, "
                             f"variable {key[3]!r} has a percent or value that is not a number") from None
        a = np.full(101, np.nan)
        ok = (pct >= 0) & (pct <= 100)
        a[pct[ok]] = v[ok]
        out[key] = a
    return out


def _curves(cycles: dict, kinds: set, kind_of: dict) -> dict:
    """(variable, side) → array (n_cycles, 101) of the cycles (``cycles``: from
    `_read_cycles`) of the trials whose kind (``kind_of``: trial → kind) is in ``kinds``."""
    grouped: dict = {}
    for (trial, side, cycle, var), a in cycles.items():
        if kind_of.get(trial, "") in kinds:
            grouped.setdefault((var, side), []).append(a)
    return {k: np.stack(v) for k, v in grouped.items()}


#: the look of a tick, as matplotlib's defaults draw it: outward marks 3.5 pt long and 0.8 pt
#: wide, their labels 3.5 pt beyond; the axis labels 4 pt beyond those
_TICK_LEN, _TICK_W, _TICK_PAD, _LABEL_PAD = 3.5, 0.8, 3.5, 4.0


def _style(ax, size: float = 7, *, xlabels: bool = True) -> None:
    """A gait-cycle axis: 0–100 % ticked every 25 %, at most four intervals on y (`_ticks`)."""
    ax.set_xlim(0, 100)
    _ticks(ax, x=[0.0, 25.0, 50.0, 75.0, 100.0], nbins=4, size=size, xlabels=xlabels)


def _ticks(ax, *, x=None, y=None, nbins: int = 4, size: float = 7, xlabels: bool = True) -> None:
    """Ticks on the bottom and left of ``ax``: at ``x`` and ``y`` where given, otherwise at most
    ``nbins`` intervals inside the view; labels ``size`` points, in the axis' own number format
    (the x labels only where ``xlabels``). Call it once the axes' data are drawn: the view is
    kept as it is then (inverted or not), so that the ticks stay those of the view.

    The ticks are drawn here rather than by matplotlib's axes, which build two marks, a grid
    line and two texts for every tick, and measure each label to place the axis label: that
    was 45 % of a joint grid's drawing time (1.1 s of the kinematics page's 2.4 s). Here each
    axis' marks are one line of tick markers and each label one text, with matplotlib's
    default look; the axis label sits beyond the widest label as estimated from its
    characters (digits 0.64 em, a sign 0.84 em: DejaVu Sans, the widest of the report's fonts)."""
    from matplotlib.lines import Line2D
    from matplotlib.markers import TICKDOWN, TICKLEFT
    from matplotlib.ticker import MaxNLocator, NullLocator
    from matplotlib.transforms import ScaledTranslation

    def where(given, lim):
        lo, hi = min(lim), max(lim)
        if given is not None:
            return [float(v) for v in given]
        eps = 1e-10 * (hi - lo)
        return [float(v) for v in MaxNLocator(nbins).tick_values(lo, hi) if lo - eps <= v <= hi + eps]

    xlim, ylim = ax.get_xlim(), ax.get_ylim()
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    xs, ys = where(x, xlim), where(y, ylim)
    pts = ax.figure.dpi_scale_trans
    off = lambda dx, dy: ScaledTranslation(dx / 72, dy / 72, pts)  # noqa: E731  (points)
    tx, ty = ax.get_xaxis_transform(), ax.get_yaxis_transform()
    for xy, tr, mk in (((xs, [0.0] * len(xs)), tx, TICKDOWN), (([0.0] * len(ys), ys), ty, TICKLEFT)):
        ax.add_artist(Line2D(*xy, transform=tr, ls="none", marker=mk, ms=_TICK_LEN, mew=_TICK_W, color="k",
                             clip_on=False))
    gap = _TICK_LEN + _TICK_PAD
    if xlabels:
        fmt = ax.xaxis.get_major_formatter()
        for v, lab in zip(xs, fmt.format_ticks(xs)):
            ax.text(v, 0, lab, transform=tx + off(0, -gap), ha="center", va="top", fontsize=size)
        if fmt.get_offset():
            ax.text(1, 0, fmt.get_offset(), transform=ax.transAxes + off(0, -gap - 1.2 * size),
                    ha="right", va="top", fontsize=size)
        ax.xaxis.set_label_coords(0.5, 0, transform=ax.transAxes + off(0, -gap - 1.2 * size - _LABEL_PAD))
    fmt = ax.yaxis.get_major_formatter()
    labels = fmt.format_ticks(ys)
    for v, lab in zip(ys, labels):
        ax.text(0, v, lab, transform=ty + off(-gap, 0), ha="right", va="center_baseline", fontsize=size)
    if fmt.get_offset():
        ax.text(0, 1, fmt.get_offset(), transform=ax.transAxes + off(0, 2), ha="left", va="bottom", fontsize=size)
    width = max((sum(0.84 if ch in "−-" else 0.64 for ch in lab) for lab in labels), default=0.0) * size
    ax.yaxis.set_label_coords(0, 0.5, transform=ax.transAxes + off(-gap - width - _LABEL_PAD, 0))
    ax.xaxis.set_major_locator(NullLocator())
    ax.yaxis.set_major_locator(NullLocator())


def _mean_sd_curves(ax, curves, var: str) -> None:
    """Each side's mean ± SD of ``var`` over its cycles (0–100 %), and the zero line."""
    pct = np.linspace(0, 100, 101)
    for side, col in SIDES:
        c = curves.get((var, side))
        if c is None or not len(c):
            continue
        m, sd = np.nanmean(c, axis=0), np.nanstd(c, axis=0)
        ax.fill_between(pct, m - sd, m + sd, color=col, alpha=0.2, lw=0)
        ax.plot(pct, m, color=col, lw=1.3, label=f"{side} (n={len(c)})")
    ax.axhline(0, color="#888", lw=0.5)


#: a curve whose every value is smaller than this (deg, N·m/kg, W/kg) is zero by construction
ZERO_CURVE = 1e-9


def _identically_zero(curves, var: str) -> bool:
    """Whether every side's cycles of ``var`` are zero to rounding (and there are some)."""
    cs = [curves.get((var, side)) for side, _ in SIDES]
    cs = [np.asarray(c, float) for c in cs if c is not None and len(c)]
    cs = [c for c in cs if np.isfinite(c).any()]          # a side with no finite value says nothing
    return bool(cs) and all(np.nanmax(np.abs(c)) < ZERO_CURVE for c in cs)


def _grid_figure(curves, rows, kind: str, unit: str, norms, *, power: bool = False):
    present = [j for j in rows if any((f"{j}_{kind}_{p}", s) in curves for p in PLANES for s, _ in SIDES)]
    if power:
        present_p = [j for j in rows if any((f"{j}_power", s) in curves for s, _ in SIDES)]
    else:
        present_p = []
    if not present:
        return None
    nrow = len(present) + (1 if present_p else 0)
    height = 1.9 * nrow + 0.6

    def draw(ax, var, band, bottom):
        if _identically_zero(curves, var):
            # a rotation the body model does not have (Plug-in Gait's foot takes the shank's y
            # axis: no ankle inversion): zero to rounding, whose 1e-15 scale would look like data
            ax.text(0.5, 0.5, "0 by this body model\n(it has no such rotation)", transform=ax.transAxes,
                    ha="center", va="center", fontsize=7, color="#666")
            ax.set_ylim(-1, 1)
            ax.axhline(0, color="#888", lw=0.5)
        else:
            if band is not None:
                ax.fill_between(band[0], band[1], band[2], color="#bbb", alpha=0.5, lw=0, label="norm")
            _mean_sd_curves(ax, curves, var)
        _style(ax, xlabels=bottom)
        if bottom:
            ax.set_xlabel("% gait cycle", fontsize=7)

    def paint(fig):
        axes = fig.subplots(nrow, 3, squeeze=False)
        _grid_axes(axes, present, present_p, kind, unit, norms, draw)
        handles, labels = axes[0, 0].get_legend_handles_labels()
        if handles:
            fig.legend(handles, labels, loc="lower center", fontsize=7, ncol=3, frameon=False)
        # fixed margins (tight_layout draws the figure once more: a third of the report's time)
        fig.subplots_adjust(left=0.08, right=0.98, bottom=0.75 / height, top=1 - 0.45 / height, hspace=0.45,
                            wspace=0.28)
    return paint, height


def _grid_axes(axes, present, present_p, kind, unit, norms, draw):
    """Rows joints, columns planes, and a row of powers; the lowest panel of each column is
    labelled in % of the cycle (``draw(ax, variable, band, bottom)``)."""
    n_p = len(present_p[:3])
    for i, j in enumerate(present):
        for k, plane in enumerate(PLANES):
            ax = axes[i, k]
            bottom = i == len(present) - 1 and k >= n_p
            draw(ax, f"{j}_{kind}_{plane}", _norm_band(norms, j, kind, plane), bottom)
            ax.set_title(f"{j.replace('_', ' ')} {plane}", fontsize=8)
            if k == 0:
                ax.set_ylabel(unit, fontsize=7)
    if present_p:
        for k, j in enumerate(present_p[:3]):
            ax = axes[-1, k]
            draw(ax, f"{j}_power", _norm_band(norms, j, "power", "sagittal"), True)
            ax.set_title(f"{j} power", fontsize=8)
            if k == 0:
                ax.set_ylabel("W/kg", fontsize=7)
        for k in range(n_p, 3):
            axes[-1, k].axis("off")


#: the six regions of a cycle (seed 003): initial double support, the halves of single stance,
#: second double support, the halves of swing
REGION_LABELS = ("IDS", "SS1", "SS2", "SDS", "SW1", "SW2")


def _region_bounds(by: dict) -> list | None:
    """Mean event percentages of both sides → the six regions' bounds (% of the cycle)."""
    def m(name):
        v = [x for s in ("left", "right") for x in by.get((name, s), []) if np.isfinite(x)]
        return float(np.mean(v)) if v else None
    ofo, ofs, fo = m("opposite_foot_off_percent"), m("opposite_foot_strike_percent"), m("stance_percent")
    if None in (ofo, ofs, fo):
        return None
    return [0.0, ofo, 0.5 * (ofo + ofs), ofs, fo, 0.5 * (fo + 100.0), 100.0]


def _wbam_figure(curves, bounds=None):
    if not any((f"wbam_{p}", s) in curves for p in PLANES for s, _ in SIDES):
        return None
    return (lambda fig: _wbam_paint(fig, curves, bounds)), 2.8


def _wbam_paint(fig, curves, bounds):
    axes = fig.subplots(1, 3, squeeze=False)
    for k, plane in enumerate(PLANES):
        ax = axes[0, k]
        if bounds is not None:
            for i, lab in enumerate(REGION_LABELS):
                ax.axvspan(bounds[i], bounds[i + 1], color="#e8e8e8" if i % 2 else "#f7f7f7", lw=0, zorder=0)
                ax.text(0.5 * (bounds[i] + bounds[i + 1]), 1.0, lab, transform=ax.get_xaxis_transform(),
                        ha="center", va="bottom", fontsize=5.5, color="#555")
        _mean_sd_curves(ax, curves, f"wbam_{plane}")
        ax.set_title(f"H {plane}", fontsize=8, pad=9)
        ax.set_xlabel("% gait cycle (from that side's strike)", fontsize=7)
        _style(ax)
    # below the panels, as in the joint grids: inside one, it covered that panel's troughs
    handles, labels = axes[0, 0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="lower center", fontsize=6.5, ncol=len(handles), frameon=False)
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.25, top=0.82, wspace=0.28)


def _placement_figure(steps: list, paths: dict):
    """Seed 003 Figure 4-4 in the manner of a plan view: for each step, the COM and net COP
    paths relative to the trailing foot's placement (lateral toward the leading foot),
    the sagittal and frontal limits, and the placement; beside it, limit and placement per step
    as % of stride over seed 003's healthy means ± SD."""
    if not steps:
        return None
    return (lambda fig: _placement_paint(fig, steps, paths)), 3.4


def _placement_paint(fig, steps, paths):
    ax, bx = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.3, 1]})
    for st in steps:
        col = dict(SIDES)[st["side"]]
        x0, y0 = _f(st.get("reference_cop_x_m")), _f(st.get("reference_cop_y_m"))
        if not np.isfinite(x0):
            continue
        px, py = _f(st["lead_cop_x_m"]) - x0, _f(st["lead_cop_y_m"]) - y0
        sgn = np.sign(py) or 1.0
        t, com, cop = paths.get(st["trial"], (None, None, None))
        if t is not None:
            sel = (t >= _f(st["strike_s"]) - 0.4) & (t <= _f(st["other_off_s"]))
            ax.plot(com[sel, 0] - x0, sgn * (com[sel, 1] - y0), color="#555", lw=0.8)
            ax.plot(cop[sel, 0] - x0, sgn * (cop[sel, 1] - y0), color=col, lw=0.6, alpha=0.7)
        ax.plot(px, sgn * py, "o", color=col, ms=4)
        lx, ly = _f(st["limit_sagittal_x_m"]) - x0, _f(st["limit_frontal_y_m"]) - y0
        ax.plot([lx, lx], [sgn * py - 0.04, sgn * py + 0.04], color=col, lw=0.9, ls="--")
        if np.isfinite(ly):
            ax.plot([px - 0.12, px + 0.12], [sgn * ly] * 2, color=col, lw=0.9, ls=":")
    ax.plot([0], [0], "s", color="k", ms=4)
    ax.set_xlabel("forward from the trailing foot's placement (m)", fontsize=7)
    ax.set_ylabel("toward the leading foot (m)", fontsize=7)
    ax.set_title("COM (grey), net COP, limits (-- sagittal, ·· frontal), placements (circles)", fontsize=7)
    _ticks(ax, nbins=5)
    k = np.arange(1, len(steps) + 1)
    ref = [_f(s.get("reference_cop_x_m")) for s in steps]
    lim = [100 * (_f(s["limit_sagittal_x_m"]) - r) / _f(s["stride_length_m"]) for s, r in zip(steps, ref)]
    plc = [100 * (_f(s["lead_cop_x_m"]) - r) / _f(s["stride_length_m"]) for s, r in zip(steps, ref)]
    bx.axhspan(42.76 - 6.11, 42.76 + 6.11, color="#bbb", alpha=0.35, lw=0, label="seed 003 limit")
    bx.axhspan(49.4 - 4.0, 49.4 + 4.0, color="#8fb8de", alpha=0.3, lw=0, label="seed 003 placement")
    bx.plot(k, lim, "v", color="#333", ms=4, label="limit")
    bx.plot(k, plc, "o", color="#1f6fb2", ms=4, label="placement")
    bx.set_xlabel("step", fontsize=7)
    bx.set_ylabel("% of stride from the trailing foot's placement", fontsize=7)
    _ticks(bx, x=k[::int(np.ceil(len(k) / 8))], nbins=5)          # at most eight steps numbered
    bx.legend(fontsize=6, loc="best")
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.14, top=0.86, wspace=0.25)


def _film_figure(films: dict, elements: dict):
    """Peak pressure per foot (toes up, the film's v to the left), each region outlined and
    named, the contact elements marked."""
    if not films:
        return None
    return (lambda fig: _film_paint(fig, films, elements)), 5.2


def _film_paint(fig, films, elements):
    n = len(films)
    w = (2.6 * n + 1.4) / 8.27                 # the maps' share of the page width
    axes = fig.subplots(1, n, squeeze=False, gridspec_kw=dict(left=0.08, right=0.08 + 0.75 * w, bottom=0.1, top=0.93))
    im = None
    vmax = max(np.nanmax([_f(x["peak_pressure_pa"]) for x in rows]) for rows in films.values()) / 1e3
    for ax, (label, rows) in zip(axes[0], films.items()):
        r = np.array([int(x["row"]) for x in rows])
        c = np.array([int(x["col"]) for x in rows])
        R, C = r.max() + 1, c.max() + 1
        grid = np.full((R, C), np.nan)
        grid[r, c] = [_f(x["peak_pressure_pa"]) / 1e3 for x in rows]
        region = np.full((R, C), "", dtype=object)
        region[r, c] = [x["region"] for x in rows]
        u = np.array([_f(x["u_m"]) for x in rows])
        v = np.array([_f(x["v_m"]) for x in rows])
        h = 0.5 * abs(np.diff(np.unique(u))[:1].sum() or 0.00508)
        # seen from above, toes up, the foot's left (+v) on the left: row 0 (the toe end) on top,
        # and the columns (v rising with the column) flipped so that the largest v is leftmost
        ext = (v.max() + h, v.min() - h, u.min() - h, u.max() + h)
        ax.set_facecolor("#f4f4f4")
        im = ax.imshow(np.ma.masked_less_equal(grid, 0)[:, ::-1], cmap="magma_r", extent=ext, origin="upper",
                       interpolation="nearest", vmin=0, vmax=vmax)
        xs = np.array([v[c == k].mean() for k in range(C)])          # each column's v
        ys = np.array([u[r == k].mean() for k in range(R)])          # each row's u
        for nm in sorted(set(region.ravel()) - {""}):
            sel = region == nm
            ax.contour(xs, ys, sel.astype(float), levels=[0.5], colors="#1b9e77", linewidths=0.9)
            rr, cc = np.nonzero(sel)
            ax.annotate(nm, (xs[cc].mean(), ys[rr].max()), xytext=(0, 4), textcoords="offset points",
                        fontsize=6.5, color="#0b6e4f", ha="center", va="bottom")
        el = elements.get(label, [])
        if el:
            ax.plot([e["v_m"] for e in el], [e["u_m"] for e in el], "+", color="#0070c0", ms=7, mew=1.3)
        ax.set_title(label, fontsize=8)
        ax.set_xlabel("v (m, to the left)", fontsize=7)
        ax.set_ylabel("u (m, from the heel)", fontsize=7)
        _ticks(ax, size=6.5)
    if im is not None:
        fig.colorbar(im, ax=axes[0].tolist(), shrink=0.8, label="peak pressure (kPa)")


def _contact_figure(rows: list, title: str):
    """The contact model's vertical force and sagittal moment against the plate's, per foot."""
    if not rows:
        return None
    return (lambda fig: _contact_paint(fig, rows, title)), 2.6


def _contact_paint(fig, rows, title):
    t = np.array([_f(r["time_s"]) for r in rows])
    axes = fig.subplots(1, 2)
    for ax, comp, unit in ((axes[0], "fz", "N"), (axes[1], "my", "N·m")):
        for side, col in SIDES:
            if f"{side}_{comp}_model" not in rows[0]:
                continue
            ax.plot(t, [_f(r[f"{side}_{comp}_measured"]) for r in rows], color=col, lw=1.2, label=f"{side} plate")
            ax.plot(t, [_f(r[f"{side}_{comp}_model"]) for r in rows], color=col, lw=0.8, ls="--", label=f"{side} model")
        ax.set_title(f"{comp.upper()} ({unit}), {title}", fontsize=8)
        ax.set_xlabel("time (s)", fontsize=7)
        _ticks(ax, nbins=5)
    axes[0].legend(fontsize=6)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.17, top=0.83, wspace=0.22)


def _mean_sd(values) -> str:
    """"mean ± SD" with three significant digits on the mean and the SD to the same decimal
    place (a spread below it shows as 0), or the one value, or "–"."""
    v = np.array([x for x in values if np.isfinite(x)])
    if not v.size:
        return "–"
    m = f"{v.mean():.3g}" if abs(v.mean()) < 1e3 else f"{v.mean():.0f}"
    if v.size == 1:
        return m
    sd = v.std()
    if "e" in m:
        return f"{m} ± {sd:.2g}"
    dec = len(m.split(".")[1]) if "." in m else 0
    return f"{m} ± {sd:.{dec}f}"


def build_report(session_out: str | os.PathLike, *, norms: str | os.PathLike | None = None,
                 html: bool = True, pdf: bool = True) -> dict:
    """Write ``report.html`` and ``report.pdf`` into a session's output folder from the results
    there. ``norms``: a JSON of normative curves (Schwartz et al. 2008 layout) for the bands.
    Returns {"html": path, "pdf": path} of what was written."""
    out = Path(session_out)
    manifest = json.loads((out / "manifest.json").read_text())
    metrics = _read_csv(out / "metrics.csv")
    kinds = {t["name"]: t["kind"] for t in manifest["trials"]}
    for r in metrics:
        r["_kind"] = kinds.get(r["trial"], "")
    cycles = _read_cycles(out / "cycles.csv") if (out / "cycles.csv").exists() else {}
    nrm = _load_norms(norms)
    subj, sess = manifest["subject"], manifest["session"]
    rep = Report(f"Gait report — subject {subj.get('id') or '?'}, session {sess.get('id') or '?'}")

    # 1 subject and session
    masses = {(t["info"].get("joint_loads") or {}).get("body_mass_kg") for t in manifest["trials"]} - {None}
    estimated = any((t["info"].get("joint_loads") or {}).get("body_mass_estimated") for t in manifest["trials"])
    mass = subj.get("mass_kg")
    mass_txt = (f"{mass:.1f} kg (given)" if mass is not None else
                f"{np.mean(list(masses)):.1f} kg (estimated from the steps that stood wholly on the plates"
                + (f"; per trial {min(masses):.1f}–{max(masses):.1f} kg)" if len(masses) > 1 else ")")
                if masses else "unknown")
    if mass is None and masses and not estimated:
        mass_txt = f"{np.mean(list(masses)):.1f} kg (from the files)"
    S = "Subject and session"
    rep.add_table(S, ["item", "value"], [["subject", subj.get("id") or "?"], ["session", sess.get("id") or "?"],
                               ["body mass", mass_txt],
                               ["height", f"{subj['height_m']:.2f} m" if subj.get("height_m") else "unknown"],
                               ["processed", manifest.get("created", "")],
                               ["session folder", sess.get("folder", "")]])
    for a in sess.get("assumptions", []):
        rep.add_text(S, f"Assumed: {a}", verdict="check")
    rep.add_table(S, ["trial", "kind", "status", "note"],
                  [[t["name"], t["kind"], t["status"], _brief(t.get("error") or "")] for t in manifest["trials"]])

    # 2 data quality
    Q = "Data quality"
    rows = []
    for t in manifest["trials"]:
        if t["status"] != "ok":
            rows.append([t["name"], "stage", "bad", "", _brief(t.get("error", ""))])
        for p in t.get("problems", []):
            rows.append([t["name"], p.get("code", ""), "bad" if p.get("severity") == "error" else "check", "",
                         _brief(p.get("message", ""))])
    n_ok = 0
    for r in metrics:
        v = verdict(r["metric"], _f(r["value"]))
        if v is None:
            continue
        if v[0] == "ok":
            n_ok += 1
        else:
            rows.append([r["trial"], f"{r['metric']} {r['side']}".strip(), v[0], _f(r["value"]), v[1]])
    rep.add_text(Q, f"{n_ok} quality figures within their limits; the rest are listed below "
                    f"(limits: {', '.join(f'{p} > {c:g} check, > {b:g} bad' for p, c, b, _ in QUALITY_RULES)}; "
                    "film_sync_r < 0.95 check, < 0.8 bad).", verdict="ok" if not rows else "check")
    if rows:
        rep.add_table(Q, ["trial", "item", "verdict", "value", "why"], rows)
    cal = manifest.get("calibration") or {}
    if cal.get("centres"):
        rep.add_table(Q, ["joint", "method / trial", "residual (mm)"],
                      [[j, c.get("trial") or "", 1e3 * c["residual_m"] if c.get("residual_m") is not None else float("nan")]
                       for j, c in cal["centres"].items()], caption="Functional joint centres of the session calibration.")
    centres = ("hip_l", "hip_r", "shoulder_l", "shoulder_r")
    how = [[t["name"]] + [((t["info"].get("joint_centres") or {}).get("methods") or {}).get(j, "") for j in centres]
           for t in manifest["trials"]]
    how = [r for r in how if any(m and m != "score_functional" for m in r[1:])]
    if how:
        rep.add_table(Q, ["trial", "hip left", "hip right", "shoulder left", "shoulder right"], how,
                      caption="How each trial's hip and shoulder centres were found where not from the "
                              f"session calibration: {_centre_methods_legend({m for r in how for m in r[1:] if m})}.")
    if cal.get("film_to_foot"):
        rep.add_table(Q, ["film", "residual (mm)", "angle (deg)"],
                      [[s, 1e3 * f["residual_m"], f["angle_deg"]] for s, f in cal["film_to_foot"].items()],
                      caption="Three-point film-to-foot calibration.")

    walk = {"walk", "perturbation", "slip", ""}
    by = defaultdict(list)
    for r in metrics:
        if r["_kind"] in walk:
            by[(r["metric"], r["side"])].append(_f(r["value"]))

    # 3 spatiotemporal
    st = ["walking_speed", "cadence", "stride_length", "step_length", "step_width", "stance_percent",
          "double_support_percent"]
    units = {r["metric"]: r["unit"] for r in metrics}
    rows = [[m.replace("_", " "), units.get(m, ""), _mean_sd(by.get((m, "left"), [])), _mean_sd(by.get((m, "right"), []))]
            for m in st if by.get((m, "left")) or by.get((m, "right"))]
    if rows:
        belts = [(r["trial"], _f(r["value"])) for r in metrics if r["metric"] == "treadmill_belt_speed"]
        on_belt = ("" if not belts else " On a treadmill (belt speed " + ", ".join(
            f"{tr} {v:.2f} m/s" for tr, v in belts) + "): lengths and speed are taken on the belt.")
        rep.add_table("Spatiotemporal", ["measure", "unit", "left (mean ± SD)", "right (mean ± SD)"], rows,
                      caption="Over every cycle of the walking trials." + on_belt)

    # 4 kinematics and kinetics
    curves = _curves(cycles, {"walk"}, kinds)
    K = "Kinematics and kinetics"
    fig = _grid_figure(curves, ANGLE_ROWS, "angle", "deg", nrm)
    if fig is not None:
        _add(rep, K, fig, "Joint and segment angles, mean ± SD per side over the walking trials' cycles"
                               + ("; grey: normative band" if nrm else ""))
    fig = _grid_figure(curves, MOMENT_ROWS, "moment", "N·m/kg", nrm, power=True)
    if fig is not None:
        _add(rep, K, fig, "Internal joint moments (extensor, plantarflexor, abductor, internal rotator "
                               "positive) and powers (generation positive), cycles with stance on a plate")
    peaks = [m for m in ("peak_hip_extensor_moment", "peak_hip_flexor_moment", "peak_knee_extensor_moment",
                         "peak_ankle_plantarflexor_moment", "peak_ankle_power", "strength_fraction_ankle_plantarflexor",
                         "strength_fraction_hip_extensor", "strength_fraction_knee_extensor") if by.get((m, "left")) or by.get((m, "right"))]
    if peaks:
        rep.add_table(K, ["measure", "unit", "left", "right"],
                      [[m.replace("_", " "), units.get(m, ""), _mean_sd(by.get((m, "left"), [])),
                        _mean_sd(by.get((m, "right"), []))] for m in peaks])

    # 5 balance
    B = "Balance"
    bcurves = _curves(cycles, walk - {""}, kinds)
    bounds = _region_bounds(by)
    fig = _wbam_figure(bcurves, bounds)
    if fig is not None:
        _add(rep, B, fig, "Whole-body angular momentum, normalised, mean ± SD per side"
                       + ("; shaded: the six regions (initial double support, single stance halves, second double "
                          "support, swing halves) at both sides' mean event times" if bounds else ""))
    steps, paths = [], {}
    for t in manifest["trials"]:
        if t["kind"] != "walk":
            continue
        d = out / "trials" / _safe(t["name"])
        st = _read_csv(d / "placements.csv")
        if st:
            bal = _read_csv(d / "balance.csv")
            if bal and "com_x_m" in bal[0]:
                paths[t["name"]] = (np.array([_f(r["time_s"]) for r in bal]),
                                    np.array([[_f(r["com_x_m"]), _f(r["com_y_m"])] for r in bal]),
                                    np.array([[_f(r["cop_x_m"]), _f(r["cop_y_m"])] for r in bal]))
            steps += [dict(r, trial=t["name"]) for r in st]
    fig = _placement_figure(steps, paths)
    if fig is not None:
        _add(rep, B, fig, "Foot-placement limits (seed 003 eqs. 4-5 to 4-14) beside the placements, walking trials; "
                               "paths over the 0.4 s before each strike and its double support")
    bal = ["wbam_range_sagittal", "wbam_range_frontal", "wbam_range_transverse", "peak_rcof_loading",
           "peak_rcof_pushoff", "mos_ap", "mos_ml", "placement_limit_sagittal_pct_stride",
           "placement_sagittal_pct_stride", "placement_margin_sagittal", "placement_limit_frontal_pct_step_width",
           "placement_margin_frontal", "foot_rolling_radius", "quasi_stiffness_ankle_dorsiflexion",
           "quasi_stiffness_knee_loading", "quasi_stiffness_hip_extension"]
    rows = [[m.replace("_", " "), units.get(m, ""), _mean_sd(by.get((m, "left"), [])), _mean_sd(by.get((m, "right"), []))]
            for m in bal if by.get((m, "left")) or by.get((m, "right"))]
    if rows:
        placed = any(r[0].startswith("placement") for r in rows)
        rep.add_table(B, ["measure", "unit", "left", "right"], rows,
                      caption="Placement rows are per leading foot; seed 003's healthy subjects: sagittal limit "
                              "42.8 ± 6.1 % of stride, placement 49.4 ± 4.0 %, frontal limit 65.3 ± 11.5 % of step "
                              "width." if placed else "")
    ev = [[r["trial"], r["side"], r["metric"].replace("_", " "), _f(r["value"]), r["unit"]] for r in metrics
          if r["metric"].startswith(("recovery_cycles", "slip_distance", "peak_slip_velocity", "rcof_steps_at_risk",
                                      "slip_phase_"))]
    if ev:
        rep.add_table(B, ["trial", "side", "measure", "value", "unit"], ev,
                      caption="Perturbation recovery (cycles back within ±2 SD of the first cycles) and slips (phases: S1 "
                              "single stance, S2 double stance, S3 single stance sliding, S4 double stance sliding).")

    # 6 pressure
    P = "Pressure"
    fm = {(r["trial"], r["side"], r["metric"]): _f(r["value"]) for r in metrics
          if r["metric"].startswith(("film_", "contact_area_", "peak_pressure_"))}
    pairs = sorted({(t, sd) for t, sd, _ in fm})
    if pairs:
        rep.add_table(P, ["trial", "side", "lag (s)", "sync r", "calibration ratio", "film COP − plate COP (mm)"],
                      [[t, sd, fm.get((t, sd, "film_lag"), np.nan), fm.get((t, sd, "film_sync_r"), np.nan),
                        fm.get((t, sd, "film_calibration_ratio"), np.nan),
                        1e3 * fm.get((t, sd, "film_cop_error_rms"), np.nan)] for t, sd in pairs],
                      caption="Film synchronisation to the plates, calibration (raw film / plate force) and the "
                              "film's COP against the plate's through the three-point calibration.")
        regs = sorted({m[len("contact_area_"):] for _, _, m in fm if m.startswith("contact_area_")})
        walk_trials = {t for t, k in kinds.items() if k == "walk"}
        rows = []
        for reg in regs:
            row = [reg]
            for side, _ in SIDES:
                a = [1e4 * v for (t, sd, m), v in fm.items() if m == f"contact_area_{reg}" and sd == side and t in walk_trials]
                pp = [1e-3 * v for (t, sd, m), v in fm.items() if m == f"peak_pressure_{reg}" and sd == side and t in walk_trials]
                row += [_mean_sd(a), _mean_sd(pp)]
            rows.append(row)
        if rows:
            rep.add_table(P, ["region", "left area (cm²)", "left peak (kPa)", "right area (cm²)", "right peak (kPa)"], rows,
                          caption="Per region over the walking trials (mean ± SD): the largest loaded area and the peak pressure.")
    films, elements = {}, {}
    for t in manifest["trials"]:
        if t["kind"] != "walk":
            continue
        d = out / "trials" / _safe(t["name"])
        for side, _ in SIDES:
            fr = _read_csv(d / f"film_{side}.csv")
            if fr and side not in {k.split()[0] for k in films}:
                films[f"{side} ({t['name']})"] = fr
                elements[f"{side} ({t['name']})"] = ((t["info"].get("contact_elements") or {}).get(side) or {}).get("elements", [])
    fig = _film_figure(films, elements)
    if fig is not None:
        _add(rep, P, fig, "Peak pressure per foot over a walking trial, regions outlined, contact elements (+)")
    cm = defaultdict(list)
    for r in metrics:
        if r["_kind"] == "walk" and r["metric"].startswith(("contact_fit_rms_", "friction_", "contact_exponent")):
            cm[(r["metric"], r["side"])].append(_f(r["value"]))
    if cm:
        rows = []
        for comp, unit in (("fx", "N"), ("fy", "N"), ("fz", "N"), ("mx", "N·m"), ("my", "N·m"), ("mz", "N·m")):
            row = [comp.upper(), unit]
            for side, _ in SIDES:
                row += [_mean_sd(cm.get((f"contact_fit_rms_{comp}", side), [])),
                        _mean_sd([100 * x for x in cm.get((f"contact_fit_rms_{comp}_bw", side), [])])]
            rows.append(row)
        rep.add_table(P, ["component", "unit", "left RMS", "left % BW", "right RMS", "right % BW"], rows,
                      caption="Contact model fit over the walking trials, each ground-reaction component about the "
                              "foot origin (moments: % of BW × 1 m). A poor fit means the tracked elements barely "
                              "penetrate — the kinematics cannot resolve the sole's millimetres (seed 003).")
        fr = [m for m in ("contact_exponent_median", "friction_coulomb_x", "friction_coulomb_y", "friction_viscous_x",
                          "friction_viscous_y", "friction_torsional_coulomb", "friction_torsional_viscous")
              if cm.get((m, "left")) or cm.get((m, "right"))]
        if fr:
            rep.add_table(P, ["contact model parameter", "unit", "left", "right"],
                          [[m.replace("_", " "), units.get(m, ""), _mean_sd(cm.get((m, "left"), [])),
                            _mean_sd(cm.get((m, "right"), []))] for m in fr])
        first = next((t for t in manifest["trials"] if t["kind"] == "walk"
                      and (out / "trials" / _safe(t["name"]) / "contact_model.csv").exists()), None)
        if first is not None:
            fig = _contact_figure(_read_csv(out / "trials" / _safe(first["name"]) / "contact_model.csv"), first["name"])
            if fig is not None:
                _add(rep, P, fig, "Contact model against the plate: vertical force and sagittal moment about the foot origin")

    # 7 provenance
    V = "Provenance"
    rep.add_table(V, ["library", "version"], [[k, v] for k, v in manifest.get("versions", {}).items()])
    pipe = manifest.get("pipeline", {})
    rep.add_text(V, f"Pipeline {pipe.get('source', '')}, sha256 {pipe.get('sha256', '')}")
    rep.add_table(V, ["input", "sha256"], [[i["file"], i["sha256"][:16] + "…"] for i in manifest.get("inputs", [])])

    written = {}
    child = None
    if html and pdf and "fork" in multiprocessing.get_all_start_methods():
        # the two renderings are independent: the PDF in a forked copy while the HTML is drawn
        # here (a 12-trial session: about 13 s → 7 s on 2 cores); a failed child is redone here.
        # matplotlib is imported first, once for both (about a second of each one's time)
        import matplotlib.backends.backend_pdf  # noqa: F401
        import matplotlib.backends.backend_svg  # noqa: F401
        import matplotlib.figure  # noqa: F401
        child = multiprocessing.get_context("fork").Process(target=rep.save_pdf, args=(out / "report.pdf",))
        child.start()
    if html:
        written["html"] = rep.save_html(out / "report.html")
    if pdf:
        if child is not None:
            child.join()
        if child is None or child.exitcode != 0:
            rep.save_pdf(out / "report.pdf")
        written["pdf"] = out / "report.pdf"
    return written
