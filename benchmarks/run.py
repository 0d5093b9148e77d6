"""gaitlab's performance harness. Run with `make bench`; results go to benchmarks/results/.

Each case is timed as the median of several repeats on the machine it runs on; the figures are
recorded with the machine's core count so that notes can compare like with like. Timings are
never asserted in tests.
"""
from __future__ import annotations

import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _median_time(fn, repeats=5):
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bench_read(tmp: Path) -> dict:
    """Reading a 60 s trial (200 Hz markers, 2000 Hz analogs, two plates) vs ezc3d's raw read."""
    import ezc3d
    from gaitlab.io.c3d import read_trial, write_c3d
    from gaitlab.synth import demo_walk
    trial, _ = demo_walk(duration=60.0, point_rate=200.0, analog_rate=2000.0)
    path = write_c3d(trial, tmp / "long.c3d")
    raw = _median_time(lambda: ezc3d.c3d(str(path)))
    ours = _median_time(lambda: read_trial(path))
    plates = _median_time(lambda: ezc3d.c3d(str(path), extract_forceplat_data=True), repeats=3)
    return {"case": "read_trial 60 s, 200/2000 Hz, 7 markers, 2 plates",
            "file_mb": round(path.stat().st_size / 2**20, 2),
            "ezc3d_raw_read_s": round(raw, 4), "gaitlab_read_trial_s": round(ours, 4),
            "ezc3d_with_its_plate_extraction_s": round(plates, 4)}


def bench_inspect(tmp: Path) -> dict:
    """Wall time of `gaitlab inspect FILE` as a user runs it (a new process)."""
    from gaitlab.io.c3d import write_c3d
    from gaitlab.synth import demo_walk
    trial, _ = demo_walk(duration=10.0)
    path = write_c3d(trial, tmp / "short.c3d")
    cmd = [sys.executable, "-m", "gaitlab.cli", "inspect", str(path)]
    wall = _median_time(lambda: subprocess.run(cmd, capture_output=True, check=True), repeats=5)
    bare = _median_time(lambda: subprocess.run([sys.executable, "-c", "pass"], check=True), repeats=5)
    return {"case": "gaitlab inspect (10 s trial), new process", "wall_s": round(wall, 3),
            "python_startup_s": round(bare, 3)}


def bench_pressure(tmp: Path) -> dict:
    import numpy as np
    from gaitlab.io.tekscan import read_asf, write_asf
    from gaitlab.trial import PressureFrames
    rng = np.random.default_rng(0)
    film = PressureFrames(rng.uniform(0, 3e5, (6000, 60, 21)).astype(np.float32), pitch=0.00508,
                          rate=100.0)
    path = write_asf(film, tmp / "film.asf")
    return {"case": "read_asf 60 s film at 100 Hz, 60 x 21", "file_mb": round(path.stat().st_size / 2**20, 1),
            "read_s": round(_median_time(lambda: read_asf(path), repeats=3), 3)}


def bench_synth(tmp: Path) -> dict:
    """Writing the default synthetic session (15 trials, films, truth), and one 4-stride walk."""
    from gaitlab.synth import write_session
    from gaitlab.synth.walker import WalkerParams, generate_walk
    t0 = time.perf_counter()
    write_session(tmp / "syn", seed=0)
    full = time.perf_counter() - t0
    p = WalkerParams()
    walk = _median_time(lambda: generate_walk(p, duration=4 * p.stride_time, rate=100.0), repeats=3)
    size = sum(f.stat().st_size for f in (tmp / "syn").rglob("*") if f.is_file())
    return {"case": "synthetic session (default) and one 4-stride walk at 100 Hz",
            "session_s": round(full, 2), "session_mb": round(size / 2**20, 1), "walk_s": round(walk, 3)}


def _full_body_markers():
    """The walker's full marker set over 60 s at 200 Hz with 0.5 mm of noise: (Markers, the
    marker set {label: (segment, local position)})."""
    import numpy as np
    from gaitlab.synth.markers import marker_set
    from gaitlab.synth.walker import WalkerParams, generate_walk, geometry
    from gaitlab.trial import Markers
    p = WalkerParams()
    w = generate_walk(p, duration=60.0, rate=200.0)
    mset = marker_set(geometry(p), p.height)
    labels = tuple(mset)
    pos = np.stack([w.kin.origin[s].v + np.einsum("nij,j->ni", w.kin.R[s].v, loc)
                    for s, loc in (mset[k] for k in labels)], axis=1)
    pos += np.random.default_rng(0).normal(0, 5e-4, pos.shape)
    return Markers(labels, pos, 200.0), mset


def bench_tracking(tmp: Path) -> dict:
    """SVD tracking of a 60 s, 200 Hz trial with all 15 segments (86 markers)."""
    from gaitlab.tracking import track
    mk, mset = _full_body_markers()
    clusters = {}
    for k, (s, loc) in mset.items():
        clusters.setdefault(s, {})[k] = loc
    secs = _median_time(lambda: track(mk, clusters), repeats=3)
    return {"case": "track 60 s at 200 Hz, 15 segments, 86 markers", "frames": mk.n_frames,
            "track_s": round(secs, 3)}


def bench_filter_gaps(tmp: Path) -> dict:
    """The filtered_markers stage on a 60 s, 200 Hz full-body trial whose cluster markers have
    40 gaps of 0.2 s: with the rigid-body fill of cluster gaps (the default) and without."""
    import numpy as np
    from gaitlab.body import CLUSTER_LOWER
    from gaitlab.signal import filtered_markers
    from gaitlab.trial import Trial
    mk, _ = _full_body_markers()
    pos = np.array(mk.positions)
    rng = np.random.default_rng(1)
    cands = [mk.labels.index(m) for labels in CLUSTER_LOWER.values() for m in labels if m in mk]
    for j in rng.choice(cands, 40, replace=False):
        a = int(rng.integers(0, mk.n_frames - 40))
        pos[a:a + 40, j] = np.nan
    trial = Trial(markers=type(mk)(mk.labels, pos, mk.rate, mk.first_frame))
    fill = _median_time(lambda: filtered_markers(trial), repeats=3)
    bare = _median_time(lambda: filtered_markers(trial, fill_clusters=False), repeats=3)
    return {"case": "filtered_markers 60 s at 200 Hz, 86 markers, 40 cluster gaps of 0.2 s",
            "frames": mk.n_frames, "with_fill_s": round(fill, 3), "without_fill_s": round(bare, 3)}


def bench_body_model(tmp: Path) -> dict:
    """The joint_centres stage (the cluster model: SCoRE hips and shoulders, landmark frames
    carried by their clusters) on a 60 s, 200 Hz full-body trial, its poses tracked."""
    from gaitlab.joints import joint_centres
    from gaitlab.signal import filtered_markers
    from gaitlab.tracking import segment_poses
    from gaitlab.trial import Trial
    mk, _ = _full_body_markers()
    trial = Trial(markers=mk)
    fm = filtered_markers(trial)
    sp = segment_poses(trial, fm)
    secs = _median_time(lambda: joint_centres(trial, fm, sp), repeats=3)
    return {"case": "joint_centres 60 s at 200 Hz, cluster model, 15 segments", "frames": mk.n_frames,
            "joint_centres_s": round(secs, 3)}


def bench_kinetics(tmp: Path) -> dict:
    """Inverse dynamics of a 60 s, 200 Hz full-body walk (15 segments): spline derivatives of
    the poses, the tree Newton–Euler, JCS moments and powers — the joint_loads stage's work
    after its inputs exist."""
    import types
    import numpy as np
    from gaitlab.dynamics import jcs_moment, joint_power, leg_loads, segment_states
    from gaitlab.synth.walker import SEGMENTS, WalkerParams, generate_walk
    p = WalkerParams()
    w = generate_walk(p, duration=60.0, rate=200.0)
    poses = types.SimpleNamespace(rotation={s: w.kin.R[s].v for s in SEGMENTS},
                                  origin={s: w.kin.origin[s].v for s in SEGMENTS})
    ground = {}
    for side in ("left", "right"):
        free = np.zeros_like(w.foot_force[side])
        free[:, 2] = w.foot_free_moment[side]
        ground[side] = (w.foot_force[side], free, w.foot_cop[side])

    def run():
        st = segment_states(poses, w.inertia, rate=200.0)
        loads = leg_loads(st, ground)
        for sg, side in (("_l", "left"), ("_r", "right")):
            for j, a, b in (("hip", "pelvis", "thigh"), ("knee", "thigh", "shank"), ("ankle", "shank", "foot")):
                pa = a if a == "pelvis" else a + sg
                F, M = loads.proximal[b + sg]
                jcs_moment(M, poses.rotation[pa], poses.rotation[b + sg], joint=j, side=side)
                joint_power(M, st[b + sg].omega, st[pa].omega)
        return st

    total = _median_time(run, repeats=5)
    st = segment_states(poses, w.inertia, rate=200.0)
    ne = _median_time(lambda: leg_loads(st, ground), repeats=5)
    return {"case": "inverse dynamics 60 s at 200 Hz, 15 segments", "frames": len(w.t),
            "derivatives_and_id_s": round(total, 3), "tree_newton_euler_s": round(ne, 3)}


def bench_film_elements(tmp: Path) -> dict:
    """Conditioning (spatial, temporal), regions (whole trial) and contact elements of a 60 s
    synthetic film at 100 Hz, two feet (the contact_elements stage's film work, the feet in two
    threads as the stage runs them; and one after the other)."""
    import numpy as np
    from gaitlab.pressure import (_per_film, condition, contact_elements_of, film_coordinates, name_regions,
                                  trial_regions)
    from gaitlab.synth.film import film_frames, film_layout
    from gaitlab.synth.walker import WalkerParams, geometry
    geo = geometry(WalkerParams())
    t = np.arange(6000) / 100.0
    phase = (t % 1.03) / 1.03
    fz = np.where(phase < 0.62, 700 * np.sin(np.pi * phase / 0.62) + 50, 0.0)
    cop = np.column_stack([-0.04 + 0.22 * np.clip(phase / 0.62, 0, 1), np.zeros_like(t)])
    films = {side: (film_frames(fz, cop, film_layout(geo, side)), film_layout(geo, side).mask)
             for side in ("left", "right")}

    def one(item):
        side, (v, mask) = item
        c = condition(v, mask, rate=100.0)
        xy = film_coordinates(c.shape[1:], 0.00508)
        lab = trial_regions(c)
        contact_elements_of(c, lab, name_regions(lab, xy, side=side), xy, area=0.00508 ** 2)

    feet = list(films.items())
    return {"case": "film conditioning + regions + elements, 60 s at 100 Hz, 60 x 20, two feet",
            "seconds": round(_median_time(lambda: _per_film(one, feet), repeats=5), 3),
            "seconds_one_foot_after_the_other": round(_median_time(lambda: [one(f) for f in feet], repeats=3), 3)}


def bench_report(tmp: Path) -> dict:
    """Building report.html and report.pdf of the default synthetic session (12 trials) from its
    results on disk, as `gaitlab report` does: in this process, and as the command in a new one."""
    from gaitlab.pipeline import load_pipeline, run_session
    from gaitlab.io.session import read_session
    from gaitlab.report import build_report
    from gaitlab.synth import write_session
    folder = write_session(tmp / "rep", seed=0)
    res = run_session(read_session(folder), tmp / "rep_out", pipeline=load_pipeline())
    both = _median_time(lambda: build_report(res.out), repeats=3)
    html = _median_time(lambda: build_report(res.out, pdf=False), repeats=3)
    # as a user runs it: a new process, imports and all
    cmd = [sys.executable, "-m", "gaitlab.cli", "report", str(res.out)]
    cold = _median_time(lambda: subprocess.run(cmd, capture_output=True, check=True), repeats=3)
    return {"case": "report of the default synthetic session (12 trials), HTML + PDF",
            "trials": len(res.trials), "html_and_pdf_s": round(both, 2), "html_only_s": round(html, 2),
            "gaitlab_report_new_process_s": round(cold, 2)}


CASES = {"read": bench_read, "inspect": bench_inspect, "pressure": bench_pressure, "synth": bench_synth,
         "tracking": bench_tracking, "filter_gaps": bench_filter_gaps, "body_model": bench_body_model,
         "kinetics": bench_kinetics,
         "film_elements": bench_film_elements, "report": bench_report}


def main(argv=None) -> None:
    """``python benchmarks/run.py [CASE ...]``: all cases, or those named; a partial run updates
    only its cases in results/latest.json."""
    names = list(argv if argv is not None else sys.argv[1:]) or list(CASES)
    unknown = [n for n in names if n not in CASES]
    if unknown:
        raise SystemExit(f"unknown case(s) {unknown}; cases: {', '.join(CASES)}")
    out = HERE / "results" / "latest.json"     # foundation.json: the figures of the first issue
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        cases = [CASES[n](tmp) for n in names]
    results = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                           "platform": platform.platform()},
               "when": time.strftime("%Y-%m-%dT%H:%M:%S"), "cases": cases}
    if len(names) < len(CASES) and out.exists():
        old = json.loads(out.read_text())
        mine = {c["case"] for c in cases}
        results["cases"] = [c for c in old.get("cases", []) if c["case"] not in mine] + cases
    out.write_text(json.dumps(results, indent=2) + "\n")
    print(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
