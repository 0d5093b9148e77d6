"""gaitlab: a gait-lab data pipeline, from C3D and pressure film to balance measures.

>>> import gaitlab
>>> trial = gaitlab.read_trial("walk01.c3d")            # doctest: +SKIP
>>> trial.force_plates[0].force.shape                    # doctest: +SKIP
(2272, 3)
"""
from __future__ import annotations

from .errors import C3DError, ConfigError, GaitlabError, InputError, PressureFileError, Problem, SessionError
from .trial import Analogs, Events, ForcePlate, Markers, ModelOutput, PressureFrames, Subject, Trial

__version__ = "0.1.0"

__all__ = ["read_trial", "write_c3d", "read_pressure", "read_session", "run",
           "Trial", "Markers", "Analogs", "ForcePlate", "PressureFrames", "Events", "Subject",
           "ModelOutput", "Problem", "GaitlabError", "InputError", "C3DError", "PressureFileError",
           "SessionError", "ConfigError", "__version__"]


def read_trial(path, **options) -> Trial:
    """Read a C3D file (see :func:`gaitlab.io.c3d.read_trial` for the options)."""
    from .io.c3d import read_trial as _read
    return _read(path, **options)


def write_c3d(trial: Trial, path, **options):
    """Write a trial as C3D (see :func:`gaitlab.io.c3d.write_c3d`)."""
    from .io.c3d import write_c3d as _write
    return _write(trial, path, **options)


def read_pressure(path, **options) -> PressureFrames:
    """Read a pressure film: Tekscan ASCII (.asf) or gaitlab NPZ (see :mod:`gaitlab.io.tekscan`)."""
    from .io.tekscan import read_pressure as _read
    return _read(path, **options)


def read_session(path, **options):
    """Read a session folder (session.toml beside its files; see :mod:`gaitlab.io.session`)."""
    from .io.session import read_session as _read
    return _read(path, **options)


def run(path, out, **options):
    """Run a pipeline on a session folder or a C3D file (see :func:`gaitlab.pipeline.run`)."""
    from .pipeline import run as _run
    return _run(path, out, **options)
