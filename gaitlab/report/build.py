"""A session's report from its results on disk. Nothing here computes a result: it reads
manifest.json, metrics.csv and cycles.csv, groups and averages what is there for display, and
draws it."""
from __future__ import annotations

import csv
import json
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


def _curves(cycles: list[dict], kinds: set) -> dict:
    """(variable, side) → array (n_cycles, 101) of the walking trials' cycles."""
    acc = defaultdict(dict)
    for r in cycles:
        if r.get("_kind") not in kinds:
            continue
        key = (r["variable"], r["side"])
        acc[key].setdefault((r["trial"], r["cycle"]), np.full(101, np.nan))[int(round(_f(r["percent"])))] = _f(r["value"])
    return {k: np.array(list(v.values())) for k, v in acc.items()}


def _grid_figure(curves, rows, kind: str, unit: str, norms, *, power: bool = False):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    present = [j for j in rows if any((f"{j}_{kind}_{p}", s) in curves for p in PLANES for s, _ in SIDES)]
    if power:
        present_p = [j for j in rows if any((f"{j}_power", s) in curves for s, _ in SIDES)]
    else:
        present_p = []
    if not present:
        return None
    nrow = len(present) + (1 if present_p else 0)
    fig, axes = plt.subplots(nrow, 3, figsize=(8.27, 1.9 * nrow + 0.6), squeeze=False, sharex=True)
    pct = np.linspace(0, 100, 101)

    def draw(ax, var, band):
        if band is not None:
            ax.fill_between(band[0], band[1], band[2], color="#bbb", alpha=0.5, lw=0, label="norm")
        for side, col in SIDES:
            c = curves.get((var, side))
            if c is None or not len(c):
                continue
            m, sd = np.nanmean(c, axis=0), np.nanstd(c, axis=0)
            ax.fill_between(pct, m - sd, m + sd, color=col, alpha=0.2, lw=0)
            ax.plot(pct, m, color=col, lw=1.3, label=f"{side} (n={len(c)})")
        ax.axhline(0, color="#888", lw=0.5)
        ax.tick_params(labelsize=7)

    for i, j in enumerate(present):
        for k, plane in enumerate(PLANES):
            ax = axes[i, k]
            draw(ax, f"{j}_{kind}_{plane}", _norm_band(norms, j, kind, plane))
            ax.set_title(f"{j.replace('_', ' ')} {plane}", fontsize=8)
            if k == 0:
                ax.set_ylabel(unit, fontsize=7)
    if present_p:
        for k, j in enumerate(present_p[:3]):
            ax = axes[-1, k]
            draw(ax, f"{j}_power", _norm_band(norms, j, "power", "sagittal"))
            ax.set_title(f"{j} power", fontsize=8)
            if k == 0:
                ax.set_ylabel("W/kg", fontsize=7)
        for k in range(len(present_p[:3]), 3):
            axes[-1, k].axis("off")
    for ax in axes[-1]:
        ax.set_xlabel("% gait cycle", fontsize=7)
    handles, labels = axes[0, 0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="lower center", fontsize=7, ncol=3, frameon=False)
    fig.tight_layout(rect=(0, 0.03, 1, 0.95))
    return fig


def _wbam_figure(curves):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    if not any((f"wbam_{p}", s) in curves for p in PLANES for s, _ in SIDES):
        return None
    fig, axes = plt.subplots(1, 3, figsize=(8.27, 2.6), squeeze=False)
    pct = np.linspace(0, 100, 101)
    for k, plane in enumerate(PLANES):
        ax = axes[0, k]
        for side, col in SIDES:
            c = curves.get((f"wbam_{plane}", side))
            if c is None or not len(c):
                continue
            m, sd = np.nanmean(c, axis=0), np.nanstd(c, axis=0)
            ax.fill_between(pct, m - sd, m + sd, color=col, alpha=0.2, lw=0)
            ax.plot(pct, m, color=col, lw=1.3, label=side)
        ax.axhline(0, color="#888", lw=0.5)
        ax.set_title(f"H {plane}", fontsize=8)
        ax.set_xlabel("% gait cycle (from that side's strike)", fontsize=7)
        ax.tick_params(labelsize=7)
    axes[0, 0].legend(fontsize=7)
    fig.tight_layout()
    return fig


def _mean_sd(values) -> str:
    v = np.array([x for x in values if np.isfinite(x)])
    if not v.size:
        return "–"
    return f"{v.mean():.3g} ± {v.std():.2g}" if v.size > 1 else f"{v[0]:.3g}"


def build_report(session_out: str | os.PathLike, *, norms: str | os.PathLike | None = None,
                 html: bool = True, pdf: bool = True) -> dict:
    """Write ``report.html`` and ``report.pdf`` into a session's output folder from the results
    there. ``norms``: a JSON of normative curves (Schwartz et al. 2008 layout) for the bands.
    Returns {"html": path, "pdf": path} of what was written."""
    out = Path(session_out)
    manifest = json.loads((out / "manifest.json").read_text())
    metrics = _read_csv(out / "metrics.csv")
    cycles = _read_csv(out / "cycles.csv")
    kinds = {t["name"]: t["kind"] for t in manifest["trials"]}
    for r in metrics + cycles:
        r["_kind"] = kinds.get(r["trial"], "")
    nrm = _load_norms(norms)
    subj, sess = manifest["subject"], manifest["session"]
    rep = Report(f"Gait report — subject {subj.get('id') or '?'}, session {sess.get('id') or '?'}")

    # 1 subject and session
    masses = {(t["info"].get("joint_loads") or {}).get("body_mass_kg") for t in manifest["trials"]} - {None}
    estimated = any((t["info"].get("joint_loads") or {}).get("body_mass_estimated") for t in manifest["trials"])
    mass = subj.get("mass_kg")
    mass_txt = (f"{mass:.1f} kg (given)" if mass is not None else
                f"{np.mean(list(masses)):.1f} kg (estimated from the plates)" if masses else "unknown")
    if mass is None and masses and not estimated:
        mass_txt = f"{np.mean(list(masses)):.1f} kg (from the files)"
    S = "Subject and session"
    rep.add_table(S, ["", ""], [["subject", subj.get("id") or "?"], ["session", sess.get("id") or "?"],
                               ["body mass", mass_txt],
                               ["height", f"{subj['height_m']:.2f} m" if subj.get("height_m") else "unknown"],
                               ["processed", manifest.get("created", "")],
                               ["session folder", sess.get("folder", "")]])
    for a in sess.get("assumptions", []):
        rep.add_text(S, f"Assumed: {a}", verdict="check")
    rep.add_table(S, ["trial", "kind", "status", "note"],
                  [[t["name"], t["kind"], t["status"], (t.get("error") or "")[:200]] for t in manifest["trials"]])

    # 2 data quality
    Q = "Data quality"
    rows = []
    for t in manifest["trials"]:
        if t["status"] != "ok":
            rows.append([t["name"], "stage", "bad", "", t.get("error", "")[:160]])
        for p in t.get("problems", []):
            rows.append([t["name"], p.get("code", ""), "bad" if p.get("severity") == "error" else "check", "",
                         p.get("message", "")[:160]])
    for r in metrics:
        v = verdict(r["metric"], _f(r["value"]))
        if v is not None and v[0] != "ok":
            rows.append([r["trial"], f"{r['metric']} {r['side']}".strip(), v[0], _f(r["value"]), v[1]])
    n_ok = sum(1 for r in metrics if (v := verdict(r["metric"], _f(r["value"]))) and v[0] == "ok")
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
        rep.add_table("Spatiotemporal", ["measure", "unit", "left (mean ± SD)", "right (mean ± SD)"], rows,
                      caption="Over every cycle of the walking trials.")

    # 4 kinematics and kinetics
    curves = _curves(cycles, {"walk"})
    K = "Kinematics and kinetics"
    fig = _grid_figure(curves, ANGLE_ROWS, "angle", "deg", nrm)
    if fig is not None:
        rep.add_figure(K, fig, "Joint and segment angles, mean ± SD per side over the walking trials' cycles"
                               + ("; grey: normative band" if nrm else ""))
    fig = _grid_figure(curves, MOMENT_ROWS, "moment", "N·m/kg", nrm, power=True)
    if fig is not None:
        rep.add_figure(K, fig, "Internal joint moments (extensor, plantarflexor, abductor, internal rotator "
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
    bcurves = _curves(cycles, walk - {""})
    fig = _wbam_figure(bcurves)
    if fig is not None:
        rep.add_figure(B, fig, "Whole-body angular momentum, normalised, mean ± SD per side")
    bal = ["wbam_range_sagittal", "wbam_range_frontal", "wbam_range_transverse", "peak_rcof_loading",
           "peak_rcof_pushoff", "mos_ap", "mos_ml", "placement_limit_sagittal_pct_stride",
           "placement_sagittal_pct_stride", "placement_margin_sagittal", "placement_limit_frontal_pct_step_width",
           "placement_margin_frontal", "foot_rolling_radius", "quasi_stiffness_ankle_dorsiflexion"]
    rows = [[m.replace("_", " "), units.get(m, ""), _mean_sd(by.get((m, "left"), [])), _mean_sd(by.get((m, "right"), []))]
            for m in bal if by.get((m, "left")) or by.get((m, "right"))]
    if rows:
        rep.add_table(B, ["measure", "unit", "left", "right"], rows,
                      caption="Placement rows are per leading foot; seed 003's healthy subjects: sagittal limit "
                              "42.8 ± 6.1 % of stride, placement 49.4 ± 4.0 %, frontal limit 65.3 ± 11.5 % of step width.")
    ev = [[r["trial"], r["side"], r["metric"].replace("_", " "), _f(r["value"]), r["unit"]] for r in metrics
          if r["metric"].startswith(("recovery_cycles", "slip_distance", "peak_slip_velocity", "rcof_steps_at_risk"))]
    if ev:
        rep.add_table(B, ["trial", "side", "measure", "value", "unit"], ev,
                      caption="Perturbation recovery (cycles back within ±2 SD of the first cycles) and slips.")

    # 6 pressure
    P = "Pressure"
    rows = [[r["trial"], r["side"], r["metric"].replace("_", " "), _f(r["value"]), r["unit"]] for r in metrics
            if r["metric"].startswith(("film_", "contact_area_", "peak_pressure_"))]
    if rows:
        rep.add_table(P, ["trial", "side", "measure", "value", "unit"], rows)

    # 7 provenance
    V = "Provenance"
    rep.add_table(V, ["library", "version"], [[k, v] for k, v in manifest.get("versions", {}).items()])
    pipe = manifest.get("pipeline", {})
    rep.add_text(V, f"Pipeline {pipe.get('source', '')}, sha256 {pipe.get('sha256', '')}")
    rep.add_table(V, ["input", "sha256"], [[i["file"], i["sha256"][:16] + "…"] for i in manifest.get("inputs", [])])

    written = {}
    if html:
        written["html"] = rep.save_html(out / "report.html")
    if pdf:
        written["pdf"] = rep.save_pdf(out / "report.pdf")
    import matplotlib.pyplot as plt
    plt.close("all")
    return written
