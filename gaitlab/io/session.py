"""Session folders: ``session.toml`` beside the C3D and pressure files it names.

.. code-block:: toml

    [subject]
    id = "S01"
    mass_kg = 72.0        # optional: estimated from the plates when absent, and reported so
    height_m = 1.75
    sex = "female"

    [session]
    id = "2026-12-12"
    body_model = "cluster13"
    vertical = "+Z"       # optional: capture axes shared by all trials (else detected per trial)
    forward = "+X"

    [[trials]]
    name = "walk01"
    file = "walk01.c3d"
    kind = "walk"         # static | functional | calibration | walk | perturbation | slip | standing
    pressure = { left = "walk01_L.asf", right = "walk01_R.asf" }

Keys are checked strictly: a misspelt one is refused with the closest valid key suggested,
before anything is read. A folder without ``session.toml`` is inferred from its C3D files,
and what was assumed is said in ``Session.assumptions``.
"""
from __future__ import annotations

import difflib
import os
import re
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..errors import SessionError
from ..trial import Subject

__all__ = ["Session", "TrialSpec", "read_session", "session_from_file", "check_keys",
           "TRIAL_KINDS", "safe_name"]

TRIAL_KINDS = ("static", "functional", "calibration", "walk", "perturbation", "slip", "standing")

_SUBJECT_KEYS = {"id", "mass_kg", "height_m", "sex", "leg_length_left_m", "leg_length_right_m"}
_SESSION_KEYS = {"id", "body_model", "vertical", "forward", "date", "notes"}
_TRIAL_KEYS = {"name", "file", "kind", "pressure", "notes"}
_TOP_KEYS = {"subject", "session", "trials"}


def check_keys(given, allowed, *, where: str, file: str | None = None) -> None:
    """Refuse keys of ``given`` that are not in ``allowed``, suggesting the closest valid one."""
    for key in given:
        if key not in allowed:
            close = difflib.get_close_matches(key, sorted(allowed), n=1, cutoff=0.6)
            hint = f"; did you mean {close[0]!r}?" if close else f"; valid keys: {', '.join(sorted(allowed))}"
            raise SessionError(f"unknown key {key!r} in {where}{hint}", file=file)


def safe_name(text: str, *, fallback: str = "unnamed") -> str:
    """A folder-safe version of an id: letters, digits, '.', '_' and '-' only, never '.' or '..'.

    ``"<script>alert(1)</script>"`` → ``"_script_alert_1___script_"``; ``"../x"`` → ``"_.._x"``
    is not possible: path separators become ``_`` and leading dots are dropped.
    """
    s = re.sub(r"[^A-Za-z0-9._-]", "_", str(text)).lstrip(".")
    return s[:100] or fallback


@dataclass(frozen=True)
class TrialSpec:
    """One trial of a session: its name, C3D file, kind and pressure films (side → file)."""
    name: str
    file: Path
    kind: str = "walk"
    pressure: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Session:
    """A session: subject, id, trials and the options shared by all its trials."""
    folder: Path
    subject: Subject
    id: str
    trials: tuple[TrialSpec, ...]
    body_model: str = "cluster13"
    vertical: str = "auto"
    forward: str = "auto"
    toml_file: Path | None = None
    assumptions: tuple[str, ...] = ()

    @property
    def inputs(self) -> list[Path]:
        """Every input file of the session (session.toml, C3D and pressure files)."""
        out = [self.toml_file] if self.toml_file else []
        for t in self.trials:
            out.append(t.file)
            out.extend(t.pressure.values())
        return out


def _num(v, key, file, *, positive=True):
    if not isinstance(v, (int, float)) or isinstance(v, bool):
        raise SessionError(f"{key} must be a number, got {v!r}", file=file)
    if positive and v <= 0:
        raise SessionError(f"{key} must be positive, got {v!r}", file=file)
    return float(v)


def read_session(path: str | os.PathLike, *, mass: float | None = None,
                 height: float | None = None) -> Session:
    """Read a session folder (or its ``session.toml``).

    Parameters
    ----------
    path : path-like
        The folder, or the session.toml inside it.
    mass, height : float, optional
        kg and m, overriding (or supplying) the subject's values.

    Raises
    ------
    SessionError
        Malformed TOML, an unknown or misspelt key, a trial kind not in :data:`TRIAL_KINDS`,
        duplicate trial names, or a named file that does not exist.
    """
    path = Path(path)
    folder = path.parent if path.is_file() else path
    toml_file = path if path.is_file() else folder / "session.toml"
    if not folder.is_dir():
        raise SessionError("no such session folder", file=str(folder))
    if not toml_file.exists():
        return _infer(folder, mass=mass, height=height)
    f = str(toml_file)
    try:
        doc = tomllib.loads(toml_file.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise SessionError(f"not valid TOML ({exc})", file=f) from None
    check_keys(doc, _TOP_KEYS, where="session.toml", file=f)
    subj = doc.get("subject", {})
    sess = doc.get("session", {})
    check_keys(subj, _SUBJECT_KEYS, where="[subject]", file=f)
    check_keys(sess, _SESSION_KEYS, where="[session]", file=f)
    legs = {}
    for side in ("left", "right"):
        k = f"leg_length_{side}_m"
        if k in subj:
            legs[side] = _num(subj[k], k, f)
    m = mass if mass is not None else (_num(subj["mass_kg"], "mass_kg", f) if "mass_kg" in subj else None)
    h = height if height is not None else (_num(subj["height_m"], "height_m", f) if "height_m" in subj else None)
    sex = str(subj.get("sex", "")).lower()
    if sex not in ("", "female", "male"):
        raise SessionError(f"sex must be 'female' or 'male', got {subj['sex']!r}", file=f)
    subject = Subject(id=str(subj.get("id", folder.name)), mass=m, height=h, sex=sex, leg_length=legs)
    trials, names = [], set()
    raw_trials = doc.get("trials", [])
    if not isinstance(raw_trials, list) or not raw_trials:
        raise SessionError("no [[trials]] listed", file=f)
    for i, t in enumerate(raw_trials):
        check_keys(t, _TRIAL_KEYS, where=f"[[trials]] #{i + 1}", file=f)
        if "file" not in t:
            raise SessionError(f"[[trials]] #{i + 1} has no 'file'", file=f)
        name = str(t.get("name", Path(t["file"]).stem))
        if name in names:
            raise SessionError(f"two trials are named {name!r}", file=f)
        names.add(name)
        kind = str(t.get("kind", "walk"))
        if kind not in TRIAL_KINDS:
            close = difflib.get_close_matches(kind, TRIAL_KINDS, n=1)
            hint = f"; did you mean {close[0]!r}?" if close else f"; use one of {', '.join(TRIAL_KINDS)}"
            raise SessionError(f"trial {name!r}: unknown kind {kind!r}{hint}", file=f)
        c3d = folder / t["file"]
        if not c3d.exists():
            raise SessionError(f"trial {name!r}: file {t['file']!r} does not exist", file=f)
        pressure = {}
        for side, pf in dict(t.get("pressure", {})).items():
            if side not in ("left", "right"):
                raise SessionError(f"trial {name!r}: pressure side must be 'left' or 'right', got {side!r}",
                                   file=f)
            if not (folder / pf).exists():
                raise SessionError(f"trial {name!r}: pressure file {pf!r} does not exist", file=f)
            pressure[side] = folder / pf
        trials.append(TrialSpec(name=name, file=c3d, kind=kind, pressure=pressure))
    return Session(folder=folder, subject=subject, id=str(sess.get("id", folder.name)),
                   trials=tuple(trials), body_model=str(sess.get("body_model", "cluster13")),
                   vertical=str(sess.get("vertical", "auto")), forward=str(sess.get("forward", "auto")),
                   toml_file=toml_file)


_KIND_WORDS = [("static", "static"), ("cal", "calibration"), ("func", "functional"),
               ("star", "functional"), ("slip", "slip"), ("pert", "perturbation"),
               ("stand", "standing")]


def _kind_from_name(stem: str) -> str:
    s = stem.lower()
    return next((k for w, k in _KIND_WORDS if w in s), "walk")


def _infer(folder: Path, *, mass, height) -> Session:
    files = sorted(p for p in folder.iterdir() if p.suffix.lower() == ".c3d")
    if not files:
        raise SessionError("no session.toml and no C3D files in the folder", file=str(folder))
    trials = tuple(TrialSpec(name=p.stem, file=p, kind=_kind_from_name(p.stem)) for p in files)
    notes = [f"no session.toml: {len(trials)} C3D file(s) taken as trials, kinds guessed from "
             "their names (" + ", ".join(f"{t.name}={t.kind}" for t in trials) + ")",
             "subject id and data taken from the C3D files"]
    return Session(folder=folder, subject=Subject(id="", mass=mass, height=height),
                   id=folder.name, trials=trials, assumptions=tuple(notes))


def session_from_file(path: str | os.PathLike, *, mass: float | None = None,
                      height: float | None = None, kind: str | None = None) -> Session:
    """A one-trial session for a lone C3D file (``gaitlab run walk.c3d``)."""
    path = Path(path)
    if not path.exists():
        raise SessionError("no such file", file=str(path))
    k = kind or _kind_from_name(path.stem)
    return Session(folder=path.parent, subject=Subject(id="", mass=mass, height=height),
                   id=path.stem, trials=(TrialSpec(name=path.stem, file=path, kind=k),),
                   assumptions=(f"single file: one {k} trial; subject from the file",))
