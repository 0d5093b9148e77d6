"""The ``gaitlab`` command.

    gaitlab inspect FILE [--json]          what a C3D or pressure file holds, and its problems
    gaitlab run PATH --out OUT [...]       run a pipeline on a C3D file, a session, or a batch
    gaitlab synth --out DIR [--seed N] [--treadmill]   write a synthetic session and its truth
    gaitlab demo [--out DIR]               synthesise a session (or use a real file) and run it

Exit codes: 0 ok, 1 some trials failed, 2 usage or input error. Bad input never shows a
Python traceback. Only the standard library is imported here; heavy modules load in the
subcommand that needs them, so ``gaitlab inspect`` answers quickly.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

EXIT_OK, EXIT_FAILED, EXIT_INPUT = 0, 1, 2


def _print_problems(problems: list[dict]) -> None:
    if not problems:
        print("problems: none")
        return
    print(f"problems ({len(problems)}):")
    for p in problems:
        print(f"  {p['severity']:<7} {p['code']}: {p['message']}")


def _inspect(args) -> int:
    path = Path(args.file)
    ext = path.suffix.lower()
    if ext in (".asf", ".npz"):
        from .io.tekscan import inspect_pressure
        info = inspect_pressure(path)
    else:
        from .io.c3d import inspect_c3d
        info = inspect_c3d(path)
    if args.json:
        print(json.dumps(info, indent=2, default=float))
    elif "frames" in info and ext in (".asf", ".npz"):
        print(f"file: {info['file']}")
        if "rows" in info:
            print(f"film: {info['rows']} × {info['cols']} sensels ({info['sensels_inside']} inside the "
                  f"sensor), pitch {info['pitch_m'][0] * 1e3:.2f} × {info['pitch_m'][1] * 1e3:.2f} mm")
            print(f"frames: {info['frames']} at {info['rate']:g} Hz ({info['duration']:.2f} s), "
                  f"{info['frames_loaded']} loaded; peak {info['peak_pressure_pa'] / 1e3:.0f} kPa, "
                  f"peak total force {info['peak_total_force_n']:.0f} N")
        _print_problems(info["problems"])
    else:
        print(f"file: {info['file']}")
        if info.get("frames"):
            ar = f", analogs {info['analog_rate']:g} Hz" if info.get("analog_rate") else ", no analogs"
            print(f"markers: {len(info['markers'])} at {info['point_rate']:g} Hz{ar}; "
                  f"{info['frames']} frames ({info['duration']:.2f} s)")
            ax = info.get("lab_from_capture", {})
            if ax:
                print(f"lab frame: x = capture {ax['x']}, y = {ax['y']}, z = {ax['z']}")
            for fp in info["force_plates"]:
                print(f"plate {fp['index']}: type {fp['type']}, peak Fz {fp['peak_fz_n']:.1f} N, "
                      f"loaded {fp['loaded_fraction']:.0%} of samples")
            if info["events"]:
                print(f"events: {len(info['events'])} ("
                      + ", ".join(f"{e['side'][:1].upper()}{e['kind']}@{e['time']:.3f}s" for e in info["events"][:8])
                      + (" ..." if len(info["events"]) > 8 else "") + ")")
            s = info["subject"]
            # a C3D stores them as float32: 69.993 kg, not 69.99299621582031
            mass = f"{s['mass_kg']:.5g}" if s.get("mass_kg") else "—"
            height = f"{s['height_m']:.4g}" if s.get("height_m") else "—"
            print(f"subject: {s.get('id') or '(no id)'}, mass {mass} kg, height {height} m")
            if info.get("model_outputs"):
                print(f"model outputs: {len(info['model_outputs'])}")
        _print_problems(info["problems"])
    errors = any(p["severity"] == "error" for p in info["problems"])
    unreadable = any(p["code"] == "unreadable" for p in info["problems"])
    return EXIT_INPUT if unreadable else (EXIT_FAILED if errors else EXIT_OK)


def _run(args) -> int:
    from .pipeline import run
    results = run(args.path, args.out, pipeline=args.pipeline, mass=args.mass, height=args.height,
                  force=args.force, progress=lambda m: print(m, file=sys.stderr, flush=True))
    failed = 0
    for r in results:
        failed += len(r.failed)
        if r.trials or r.skipped:
            print(r.out)
            # an up-to-date session keeps its reports (`gaitlab report` rebuilds them on demand)
            stale = not r.skipped or not ((r.out / "report.html").exists() and (r.out / "report.pdf").exists())
            if not args.no_report and stale and (r.out / "manifest.json").exists():
                _reports(r.out, args.norms)
    return EXIT_FAILED if failed else EXIT_OK


def _reports(out: Path, norms) -> dict:
    """Build a session's reports; a failure is reported, not fatal (the results stay)."""
    import time
    from .report import build_report
    t0 = time.perf_counter()
    try:
        written = build_report(out, norms=norms)
    except Exception as exc:  # the results on disk are intact; say why the report is missing
        print(f"gaitlab: report of {out} not built: {type(exc).__name__}: {exc}", file=sys.stderr)
        return {}
    print(f"report: {written['html']} and {written['pdf']} ({time.perf_counter() - t0:.1f} s)", file=sys.stderr)
    return written


def _report(args) -> int:
    out = Path(args.folder)
    if not (out / "manifest.json").exists():
        print(f"gaitlab: error: {out} has no manifest.json (run the pipeline first)", file=sys.stderr)
        return EXIT_INPUT
    written = _reports(out, args.norms)
    for p in written.values():
        print(p)
    return EXIT_OK if written else EXIT_FAILED


def _synth(args) -> int:
    import time
    from .synth import write_session
    t0 = time.perf_counter()
    folder = write_session(args.out, seed=args.seed, treadmill=args.treadmill)
    print(f"synthetic session written in {time.perf_counter() - t0:.1f} s "
          f"(truth in {Path(folder) / 'truth'})", file=sys.stderr)
    print(folder)
    return EXIT_OK


def _demo(args) -> int:
    """Synthesise a session and run it; also run gait-raw.c3d when GAITLAB_SHARED_DATA is set."""
    from .pipeline import run
    from .synth import write_session

    out = Path(args.out)
    say = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731
    say("demo: writing a synthetic session (static, functional, calibration, walking, "
        "perturbation and slip trials) ...")
    folder = write_session(out / "session", seed=0)
    say(f"demo: synthetic session written to {folder}")
    results = run(folder, out / "results", force=True, progress=say)
    shared = os.environ.get("GAITLAB_SHARED_DATA")
    real = Path(shared) / "c3d" / "plugin_gait" / "gait-raw.c3d" if shared else None
    if real is not None and real.exists():
        say(f"demo: also the real file {real} (body mass 75 kg assumed: the file stores none)")
        results += run(real, out / "results", mass=75.0, height=1.75, force=True, progress=say)
    failed = sum(len(r.failed) for r in results)
    norms = Path(shared) / "norms" / "Schwartz2008.json" if shared else None
    written = []
    for r in results:
        print(f"demo: results in {r.out} (manifest.json, metrics.csv, cycles.csv)")
        written.append(_reports(r.out, norms if norms is not None and norms.exists() else None))
    print(f"demo: summary of all sessions in {out / 'results' / 'summary.csv'}")
    for w in written:
        for kind in ("html", "pdf"):
            if kind in w:
                print(f"demo: {kind.upper()} report: {w[kind]}")
    return EXIT_FAILED if failed or not all(written) else EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="gaitlab", description="Gait-lab data pipeline.")
    p.add_argument("--version", action="store_true", help="print the version and exit")
    sub = p.add_subparsers(dest="command")
    s = sub.add_parser("inspect", help="what a C3D or pressure file holds, and every problem found")
    s.add_argument("file")
    s.add_argument("--json", action="store_true", help="one JSON object instead of text")
    s.set_defaults(func=_inspect)
    s = sub.add_parser("run", help="run a pipeline on a C3D file, a session folder or a batch")
    s.add_argument("path", help="a .c3d file, a session folder (session.toml) or a folder of sessions")
    s.add_argument("--out", required=True, help="output folder")
    s.add_argument("--pipeline", help="pipeline file (default: overground.toml)")
    s.add_argument("--mass", type=float, help="body mass in kg, where the files lack it")
    s.add_argument("--height", type=float, help="height in m, where the files lack it")
    s.add_argument("--force", action="store_true", help="recompute even if the outputs are up to date")
    s.add_argument("--no-report", action="store_true", help="do not write report.html and report.pdf")
    s.add_argument("--norms", help="normative curves (JSON, Schwartz et al. 2008 layout) for the report")
    s.set_defaults(func=_run)
    s = sub.add_parser("report", help="(re)build report.html and report.pdf of a session's results")
    s.add_argument("folder", help="OUT/<subject>/<session>")
    s.add_argument("--norms", help="normative curves (JSON, Schwartz et al. 2008 layout)")
    s.set_defaults(func=_report)
    s = sub.add_parser("synth", help="write a synthetic session with its known answers (truth/)")
    s.add_argument("--out", required=True)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--treadmill", action="store_true", help="a split-belt treadmill session")
    s.set_defaults(func=_synth)
    s = sub.add_parser("demo", help="synthesise a session and run the pipeline on it")
    s.add_argument("--out", default="demo_out")
    s.set_defaults(func=_demo)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.version:
        from . import __version__
        print(f"gaitlab {__version__}")
        return EXIT_OK
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_INPUT
    from .errors import GaitlabError
    try:
        return args.func(args)
    except GaitlabError as exc:
        print(f"gaitlab: error: {exc}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("gaitlab: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
