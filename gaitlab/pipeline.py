"""The stage table, pipeline files, and running a session.

A stage is a plain function. Its positional parameters are named after the results it needs
(``trial`` or an earlier stage's name); its keyword-only parameters are its options, bound
from the TOML table of the same name; its name is the name of its result. The table below is
the only registry: no decorators, no discovery.

A pipeline file:

.. code-block:: toml

    stages = ["data_quality"]
    [read]                       # options of gaitlab.io.c3d.read_trial
    plate_threshold = 20.0
    [data_quality]
    long_gap_s = 0.2
    [run]
    on_error = "continue"        # or "stop"

Every key is checked before anything runs; a misspelt one is refused with the closest valid
key. A result object may offer ``metrics()`` (rows ``metric, value, unit`` and optionally
``side, cycle``) and ``cycles()`` (rows ``side, cycle, variable, unit, percent, value``); the
runner adds ``subject, session, trial`` and writes ``metrics.csv`` and ``cycles.csv``.
"""
from __future__ import annotations

import csv
import difflib
import hashlib
import inspect
import io
import json
import os
import platform
import time
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Callable

from . import __version__
from .errors import ConfigError, GaitlabError, InputError, SessionError, StageError
from .io.session import Session, read_session, safe_name, session_from_file
from .balance import balance_metrics
from .contact import contact_model
from .dynamics import joint_loads
from .events import gait_events
from .forceplates import wrenches
from .joints import joint_angles, joint_centres
from .pressure import contact_elements
from .quality import data_quality
from .signal import filtered_markers
from .tracking import segment_poses

__all__ = ["STAGES", "Pipeline", "load_pipeline", "run", "run_session", "SessionResult", "code_fingerprint",
           "METRIC_COLUMNS", "CYCLE_COLUMNS", "DEFAULT_PIPELINE"]

#: The stage table, in pipeline order. Later issues add kinematics, kinetics, balance, ...
STAGES: dict[str, Callable] = {
    "data_quality": data_quality,
    "filtered_markers": filtered_markers,
    "wrenches": wrenches,
    "contact_elements": contact_elements,
    "gait_events": gait_events,
    "segment_poses": segment_poses,
    "joint_centres": joint_centres,
    "joint_angles": joint_angles,
    "joint_loads": joint_loads,
    "contact_model": contact_model,
    "balance_metrics": balance_metrics,
}

METRIC_COLUMNS = ["subject", "session", "trial", "side", "cycle", "metric", "value", "unit"]
CYCLE_COLUMNS = ["subject", "session", "trial", "side", "cycle", "variable", "unit", "percent", "value"]
DEFAULT_PIPELINE = Path(__file__).parent / "pipelines" / "overground.toml"

_READ_OPTIONS = {"vertical": str, "forward": str, "plate_threshold": float, "zero_baseline": bool}
_RUN_OPTIONS = {"on_error": ("continue", "stop")}


def _suggest(key: str, valid) -> str:
    close = difflib.get_close_matches(key, sorted(valid), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else f"; valid: {', '.join(sorted(valid)) or '(none)'}"


def _stage_inputs(func, *, required_only: bool = False) -> list[str]:
    """Positional parameters: the results a stage takes (those with a default are optional)."""
    return [p.name for p in inspect.signature(func).parameters.values()
            if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)
            and not (required_only and p.default is not inspect.Parameter.empty)]


def _stage_options(func) -> dict[str, inspect.Parameter]:
    return {p.name: p for p in inspect.signature(func).parameters.values() if p.kind == p.KEYWORD_ONLY}


def _check_type(value, default, where: str, file: str | None):
    if default is inspect.Parameter.empty or default is None:
        return value
    if isinstance(default, bool):
        ok = isinstance(value, bool)
    elif isinstance(default, float):
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        value = float(value) if ok else value
    else:
        ok = isinstance(value, type(default))
    if not ok:
        raise ConfigError(f"{where} must be {type(default).__name__}, got {value!r}", file=file)
    return value


@dataclass(frozen=True)
class Pipeline:
    """A checked pipeline: the stages in order, each with its bound options."""
    stages: tuple[str, ...]
    options: dict = field(default_factory=dict)        # stage -> {option: value}
    read: dict = field(default_factory=dict)
    on_error: str = "continue"
    text: str = ""
    source: str = "<default>"

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.text.encode()).hexdigest()


def load_pipeline(path: str | os.PathLike | None = None, *, text: str | None = None) -> Pipeline:
    """Read and check a pipeline file (default: ``overground.toml`` shipped with gaitlab).

    Raises
    ------
    ConfigError
        Unknown stage, table or option (with the closest valid name), wrong option type, or a
        stage whose inputs are not produced earlier in the list.
    """
    src = "<text>" if text is not None else str(path or DEFAULT_PIPELINE)
    if text is None:
        p = Path(path) if path is not None else DEFAULT_PIPELINE
        if not p.exists():
            raise ConfigError("no such pipeline file", file=str(p))
        text = p.read_text()
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"not valid TOML ({exc})", file=src) from None
    stages = doc.get("stages")
    if not isinstance(stages, list) or not stages or not all(isinstance(s, str) for s in stages):
        raise ConfigError("'stages' must be a non-empty list of stage names", file=src)
    for s in stages:
        if s not in STAGES:
            raise ConfigError(f"unknown stage {s!r}{_suggest(s, STAGES)}", file=src)
    if len(set(stages)) != len(stages):
        raise ConfigError("a stage is listed twice in 'stages'", file=src)
    available = {"trial", "calibration"}     # calibration: the session's (None without one)
    for s in stages:
        missing = [i for i in _stage_inputs(STAGES[s], required_only=True) if i not in available]
        if missing:
            raise ConfigError(f"stage {s!r} needs {', '.join(missing)}, which no earlier stage "
                              "produces; add it before", file=src)
        available.add(s)
    valid_tables = set(stages) | {"stages", "read", "run"}
    for key in doc:
        if key not in valid_tables:
            if key in STAGES:
                raise ConfigError(f"table [{key}] configures a stage that is not in 'stages'", file=src)
            raise ConfigError(f"unknown table or key {key!r}{_suggest(key, valid_tables)}", file=src)
    options = {}
    for s in stages:
        table = doc.get(s, {})
        if not isinstance(table, dict):
            raise ConfigError(f"[{s}] must be a table", file=src)
        params = _stage_options(STAGES[s])
        bound = {}
        for k, v in table.items():
            if k not in params:
                raise ConfigError(f"unknown option {k!r} for stage {s!r}{_suggest(k, params)}", file=src)
            bound[k] = _check_type(v, params[k].default, f"[{s}] {k}", src)
        options[s] = bound
    read = dict(doc.get("read", {}))
    for k, v in read.items():
        if k not in _READ_OPTIONS:
            raise ConfigError(f"unknown option {k!r} in [read]{_suggest(k, _READ_OPTIONS)}", file=src)
        t = _READ_OPTIONS[k]
        if t is float and isinstance(v, int) and not isinstance(v, bool):
            v = float(v)
        if not isinstance(v, t) or (t is not bool and isinstance(v, bool)):
            raise ConfigError(f"[read] {k} must be {t.__name__}, got {v!r}", file=src)
        read[k] = v
    runopt = dict(doc.get("run", {}))
    for k, v in runopt.items():
        if k not in _RUN_OPTIONS:
            raise ConfigError(f"unknown option {k!r} in [run]{_suggest(k, _RUN_OPTIONS)}", file=src)
        if v not in _RUN_OPTIONS[k]:
            raise ConfigError(f"[run] {k} must be one of {_RUN_OPTIONS[k]}, got {v!r}", file=src)
    return Pipeline(stages=tuple(stages), options=options, read=read,
                    on_error=runopt.get("on_error", "continue"), text=text, source=src)


# --------------------------------------------------------------------------------------------
# running

@dataclass
class TrialOutcome:
    name: str
    file: str
    kind: str
    status: str                      # "ok" | "failed"
    error: str = ""
    problems: list = field(default_factory=list)
    timings: dict = field(default_factory=dict)
    metrics: list = field(default_factory=list)
    cycles: list = field(default_factory=list)
    timeseries: dict = field(default_factory=dict)     # name -> {column: array}
    skipped: list = field(default_factory=list)        # stages not run after a failure
    info: dict = field(default_factory=dict)           # stage -> what it chose (model, methods)


@dataclass
class SessionResult:
    """What running one session produced."""
    folder: Path
    out: Path
    subject: str
    session: str
    trials: list[TrialOutcome]
    skipped: bool = False            # True when the outputs were up to date

    @property
    def failed(self) -> list[TrialOutcome]:
        return [t for t in self.trials if t.status != "ok"]


def _sha256(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _atomic_write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "w", newline="") as f:
        f.write(text)
    os.replace(tmp, path)


def _csv(rows: list[dict], columns: list[str]) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, extrasaction="ignore", lineterminator="\n")
    w.writeheader()
    for r in rows:
        # float() first: a numpy float (a float subclass) would be written as "np.float64(…)"
        w.writerow({k: ("" if r.get(k) is None else (repr(float(r[k])) if isinstance(r.get(k), float) else r[k]))
                    for k in columns})
    return buf.getvalue()


def _columns_csv(cols: dict) -> str:
    """Columns of equal length as CSV (numbers to 6 significant digits, NaN as empty; text
    columns as they are)."""
    import numpy as np
    names = list(cols)
    arrays = [np.asarray(cols[k]) for k in names]
    txt = []
    for a in arrays:
        if a.dtype.kind in "fiub":
            a = a.astype(float)
            t = np.char.mod("%.6g", a)
            t[np.isnan(a)] = ""
        else:
            t = a.astype(str)
        txt.append(t)
    buf = io.StringIO()
    buf.write(",".join(names) + "\n")
    if txt and len(txt[0]):
        buf.write("\n".join(",".join(r) for r in np.column_stack(txt).tolist()) + "\n")
    return buf.getvalue()


def _merge_subject(file_subject, session_subject):
    """Session values win where given; the file fills the rest."""
    s, f = session_subject, file_subject
    return replace(f, id=s.id or f.id, mass=s.mass if s.mass is not None else f.mass,
                   height=s.height if s.height is not None else f.height, sex=s.sex or f.sex,
                   leg_length={**dict(f.leg_length), **dict(s.leg_length)})


def _session_calibration(session: Session, pipe: Pipeline, say):
    """Static references and functional joint centres for the cluster model, computed once per
    session before its trials (only when the pipeline tracks segments). A failure is noted, not
    fatal: the trials then calibrate themselves."""
    if "segment_poses" not in pipe.stages:
        return None
    from .body import calibrate
    from .io.c3d import read_trial
    from .signal import filtered_markers as _filter
    opts = pipe.options.get("filtered_markers", {})
    read_opts = {"vertical": session.vertical, "forward": session.forward, **pipe.read}
    static, functional = None, {}
    for spec in session.trials:
        if spec.kind not in ("static", "functional"):
            continue
        try:
            t = read_trial(spec.file, name=spec.name, kind=spec.kind, strict=False, **read_opts)
            mk = _filter(t, **opts).markers
        except Exception as exc:
            say(f"calibration: {spec.name} left out ({exc})")
            continue
        if spec.kind == "static" and static is None:
            static = mk
        elif spec.kind == "functional":
            functional[spec.name] = mk
    if static is None and not functional:
        return None
    try:
        cal = calibrate(static, functional)
    except Exception as exc:
        say(f"calibration failed ({type(exc).__name__}: {exc}); each trial calibrates itself")
        return None
    if cal.centres:
        say("calibration: " + ", ".join(f"{j} from {cal.source[j]} ({cal.residual[j] * 1e3:.1f} mm)"
                                        for j in sorted(cal.centres)))
    # the film-to-foot transforms, from a calibration trial standing on floor markers
    for spec in session.trials:
        if spec.kind != "calibration" or not spec.pressure:
            continue
        try:
            from .body import cluster_lower_body
            from .io.tekscan import read_pressure
            from .pressure import film_calibration
            from .tracking import track
            t = read_trial(spec.file, name=spec.name, kind=spec.kind, strict=False, **read_opts)
            t = replace(t, pressure={side: read_pressure(p, side=side) for side, p in spec.pressure.items()})
            mk = _filter(t, **opts).markers
            refs = {k: r for k, r in (cal.references or {}).items() if all(m in mk for m in r)}
            poses, _ = cluster_lower_body(mk, track(mk, refs) if refs else None, cal)
            films = film_calibration(t, mk, poses)
        except Exception as exc:
            say(f"film calibration: {spec.name} left out ({type(exc).__name__}: {exc})")
            continue
        if films:
            cal = replace(cal, film_to_foot=films)
            say("film calibration: " + ", ".join(f"{s} residual {f.residual * 1e3:.1f} mm" for s, f in films.items()))
        break
    return cal


def _run_trial(spec, session: Session, pipe: Pipeline, subject_id: str, calibration=None) -> TrialOutcome:
    from .io.c3d import read_trial
    from .io.tekscan import read_pressure

    out = TrialOutcome(name=spec.name, file=str(spec.file), kind=spec.kind, status="ok")
    t0 = time.perf_counter()
    try:
        read_opts = {"vertical": session.vertical, "forward": session.forward, **pipe.read}
        trial = read_trial(spec.file, name=spec.name, kind=spec.kind, **read_opts)
        pressure = {side: read_pressure(p, side=side) for side, p in spec.pressure.items()}
        trial = replace(trial, subject=_merge_subject(trial.subject, session.subject), pressure=pressure)
        out.problems = [p.as_dict() for p in trial.problems]
        out.timings["read"] = round(time.perf_counter() - t0, 4)
        results = {"trial": trial, "calibration": calibration}
        keys = dict(subject=subject_id, session=session.id, trial=spec.name)
        for s in pipe.stages:
            func = STAGES[s]
            needs = _stage_inputs(func, required_only=True)
            if any(n not in results for n in needs):
                out.skipped.append(s)          # an upstream stage failed
                continue
            t1 = time.perf_counter()
            try:
                args = [results.get(n) for n in _stage_inputs(func)]   # optional ones may be None
                res = func(*args, **pipe.options.get(s, {}))
            except Exception as exc:  # a stage's error or bug: report it, keep the rest of the trial
                msg = exc.message if isinstance(exc, GaitlabError) else f"{type(exc).__name__}: {exc}"
                err = StageError(f"stage {s!r} failed: {msg}", file=str(spec.file), trial=spec.name)
                out.status = "failed"
                out.error = "; ".join(filter(None, [out.error, str(err)]))
                continue
            results[s] = res
            out.timings[s] = round(time.perf_counter() - t1, 4)
            if hasattr(res, "metrics"):
                out.metrics += [{**keys, "side": "", "cycle": "", **row} for row in res.metrics()]
            if hasattr(res, "cycles"):
                out.cycles += [{**keys, **row} for row in res.cycles()]
            if hasattr(res, "timeseries"):
                out.timeseries.update(res.timeseries())
            if hasattr(res, "info"):
                out.info[s] = res.info()
            if hasattr(res, "stage_problems"):         # findings a stage makes about the trial
                out.problems += [p.as_dict() for p in res.stage_problems()]
    except GaitlabError as exc:
        out.status, out.error = "failed", str(exc)
        out.metrics, out.cycles = [], []
    return out


_CODE_HASH: str | None = None


def code_fingerprint() -> str:
    """SHA-256 of gaitlab's own code and pipeline files (every ``*.py`` and ``*.toml`` of the
    package, by relative path and content): part of the key under which a session's results are
    reused, so that a change of the code that computes them (a fix, a new default) recomputes
    them even where the version number is the same. Computed once per process (~10 ms)."""
    global _CODE_HASH
    if _CODE_HASH is None:
        root = Path(__file__).resolve().parent
        h = hashlib.sha256()
        for f in sorted(p for p in root.rglob("*") if p.suffix in (".py", ".toml") and p.is_file()):
            h.update(f.relative_to(root).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
        _CODE_HASH = h.hexdigest()
    return _CODE_HASH


def _versions() -> dict:
    import numpy
    v = {"gaitlab": __version__, "gaitlab_code": code_fingerprint()[:16], "python": platform.python_version(),
         "numpy": numpy.__version__}
    for mod in ("scipy", "ezc3d"):
        try:
            v[mod] = __import__(mod).__version__
        except Exception:
            pass
    return v


def run_session(session: Session, out: str | os.PathLike, *, pipeline: Pipeline | None = None,
                force: bool = False, progress: Callable[[str], None] | None = None) -> SessionResult:
    """Run ``pipeline`` on every trial of ``session`` and write the outputs under ``out``.

    Writes ``OUT/<subject>/<session>/manifest.json``, ``metrics.csv`` and ``cycles.csv``
    (atomically), and rebuilds ``OUT/summary.csv`` from every session under ``OUT``. A trial
    that fails is recorded (status, error text) and the others still run; with
    ``on_error = "stop"`` the session stops at the first failure, writing what it has.
    When the inputs, the pipeline and gaitlab's version and code (:func:`code_fingerprint`) are
    unchanged since the last complete run, nothing is recomputed (``SessionResult.skipped``)
    unless ``force``.
    """
    pipe = pipeline or load_pipeline()
    say = progress or (lambda msg: None)
    out = Path(out)
    subject_id = session.subject.id
    if not subject_id:
        from .io.c3d import read_trial  # subject id from the first trial's file
        try:
            subject_id = read_trial(session.trials[0].file, strict=False).subject.id
        except InputError:
            subject_id = ""
    subject_id = subject_id or "unknown"
    folder = out / safe_name(subject_id) / safe_name(session.id)
    inputs = [{"file": str(p), "sha256": _sha256(p)} for p in session.inputs]
    key = hashlib.sha256(json.dumps({"v": __version__, "code": code_fingerprint(), "pipeline": pipe.sha256,
                                     "inputs": inputs,
                                     "mass": session.subject.mass, "height": session.subject.height},
                                    sort_keys=True).encode()).hexdigest()
    manifest_path = folder / "manifest.json"
    if not force and manifest_path.exists():
        try:
            old = json.loads(manifest_path.read_text())
            if old.get("key") == key and all(t["status"] == "ok" for t in old["trials"]) \
                    and (folder / "metrics.csv").exists():
                say(f"{subject_id}/{session.id}: up to date, nothing to do")
                return SessionResult(session.folder, folder, subject_id, session.id, [], skipped=True)
        except (ValueError, KeyError):
            pass
    outcomes = []
    n = len(session.trials)
    calibration = _session_calibration(session, pipe, say)
    for i, spec in enumerate(session.trials, 1):
        t0 = time.perf_counter()
        o = _run_trial(spec, session, pipe, subject_id, calibration)
        outcomes.append(o)
        say(f"[{i}/{n}] {subject_id}/{session.id}/{spec.name}: {o.status} "
            f"({time.perf_counter() - t0:.2f} s)" + (f" — {o.error}" if o.error else ""))
        if o.status != "ok" and pipe.on_error == "stop":
            say("on_error = 'stop': the remaining trials were not run")
            break
    metrics = [r for o in outcomes for r in o.metrics]
    cycles = [r for o in outcomes for r in o.cycles]
    for o in outcomes:                  # per-frame results: trials/<trial>/<name>.csv
        for name, cols in o.timeseries.items():
            _atomic_write(folder / "trials" / safe_name(o.name) / f"{name}.csv", _columns_csv(cols))
    _atomic_write(folder / "metrics.csv", _csv(metrics, METRIC_COLUMNS))
    _atomic_write(folder / "cycles.csv", _csv(cycles, CYCLE_COLUMNS))
    manifest = {
        "key": key, "versions": _versions(), "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "pipeline": {"source": pipe.source, "sha256": pipe.sha256, "text": pipe.text},
        "subject": {"id": subject_id, "mass_kg": session.subject.mass, "height_m": session.subject.height},
        "session": {"id": session.id, "folder": str(session.folder), "assumptions": list(session.assumptions)},
        "calibration": calibration.info() if calibration is not None else None,
        "inputs": inputs,
        "trials": [{"name": o.name, "file": o.file, "kind": o.kind, "status": o.status, "error": o.error,
                    "skipped_stages": o.skipped, "problems": o.problems, "info": o.info,
                    "timings_s": o.timings}
                   for o in outcomes],
    }
    _atomic_write(manifest_path, json.dumps(manifest, indent=2, default=str) + "\n")
    _write_summary(out)
    return SessionResult(session.folder, folder, subject_id, session.id, outcomes)


def _write_summary(out: Path) -> None:
    rows = []
    for f in sorted(out.glob("*/*/metrics.csv")):
        with open(f, newline="") as fh:
            rows += list(csv.DictReader(fh))
    _atomic_write(out / "summary.csv", _csv(rows, METRIC_COLUMNS))


def find_sessions(path: Path) -> list[Path]:
    """Session folders at or one level below ``path`` (those with a session.toml)."""
    if (path / "session.toml").exists():
        return [path]
    return sorted(p for p in path.iterdir() if p.is_dir() and (p / "session.toml").exists())


def run(path: str | os.PathLike, out: str | os.PathLike, *, pipeline: str | os.PathLike | None = None,
        mass: float | None = None, height: float | None = None, force: bool = False,
        progress: Callable[[str], None] | None = None) -> list[SessionResult]:
    """Run a pipeline on a C3D file, a session folder, or a folder of session folders.

    Parameters
    ----------
    path : path-like
        A ``.c3d`` file (one trial), a folder with ``session.toml`` (or only C3D files, whose
        session is inferred), or a folder whose sub-folders are sessions (a batch).
    out : path-like
        Output root; see DESIGN.md for the layout.
    pipeline : path-like, optional
        Pipeline file; default ``overground.toml``.
    mass, height : float, optional
        kg and m, when the files and session.toml lack them.
    force : bool
        Recompute even when the outputs are up to date.
    progress : callable, optional
        Called with one line of text per trial.

    Returns
    -------
    list of SessionResult
    """
    pipe = load_pipeline(pipeline)       # checked before anything is read
    path = Path(path)
    if not path.exists():
        raise InputError("no such file or folder", file=str(path))
    if path.is_file() and path.suffix.lower() == ".c3d":
        sessions = [session_from_file(path, mass=mass, height=height)]
    elif path.is_file() and path.name == "session.toml":
        sessions = [read_session(path, mass=mass, height=height)]
    elif path.is_dir():
        folders = find_sessions(path)
        if len(folders) > 1 or (folders and folders[0] != path):
            return _run_batch(folders, out, pipe, mass=mass, height=height, force=force,
                              progress=progress)
        sessions = [read_session(path, mass=mass, height=height)]
    else:
        raise InputError("expected a .c3d file, a session.toml or a session folder", file=str(path))
    return [run_session(s, out, pipeline=pipe, force=force, progress=progress) for s in sessions]


def _run_batch(folders, out, pipe, *, mass, height, force, progress) -> list[SessionResult]:
    """Each session on its own: a malformed session is recorded and the others still run."""
    say = progress or (lambda msg: None)
    results = []
    for f in folders:
        try:
            s = read_session(f, mass=mass, height=height)
        except SessionError as exc:
            say(f"{f.name}: failed — {exc}")
            results.append(SessionResult(f, Path(out), "", f.name, [TrialOutcome(
                name="(session)", file=str(f / "session.toml"), kind="", status="failed",
                error=str(exc))]))
            continue
        results.append(run_session(s, out, pipeline=pipe, force=force, progress=progress))
    return results
