"""One exception family and the problem records that lint and readers share.

Every message names the file, the trial (where there is one) and what is wrong, so that a
batch log line is enough to find and fix the input.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Severity = Literal["error", "warning", "info"]

__all__ = ["GaitlabError", "InputError", "C3DError", "PressureFileError", "ConfigError",
           "SessionError", "StageError", "Problem"]


class GaitlabError(Exception):
    """Base of every error gaitlab raises on purpose (bad input, bad configuration).

    Parameters
    ----------
    message : str
        What is wrong, in a sentence.
    file : str, optional
        The file concerned.
    trial : str, optional
        The trial concerned.
    """

    def __init__(self, message: str, *, file: str | None = None, trial: str | None = None):
        self.message = message
        self.file = None if file is None else str(file)
        self.trial = trial
        super().__init__(self._render())

    def _render(self) -> str:
        where = []
        if self.file:
            where.append(self.file)
        if self.trial:
            where.append(f"trial {self.trial!r}")
        return f"{': '.join(where)}: {self.message}" if where else self.message


class InputError(GaitlabError):
    """A file or folder given to gaitlab cannot be used."""


class C3DError(InputError):
    """A C3D file is unreadable, malformed or describes something gaitlab does not support."""


class PressureFileError(InputError):
    """A pressure-film export is unreadable or malformed."""


class SessionError(InputError):
    """A session folder or its session.toml is malformed."""


class ConfigError(GaitlabError):
    """A pipeline file or an option is invalid (unknown key, wrong type)."""


class StageError(GaitlabError):
    """A pipeline stage could not compute its result for a trial."""


@dataclass(frozen=True)
class Problem:
    """One finding about an input: what lint reports and readers record.

    Attributes
    ----------
    code : str
        Stable machine-readable identifier, e.g. ``"origin_z_positive"``.
    severity : {"error", "warning", "info"}
        ``error``: results from this item would be wrong or cannot be computed;
        ``warning``: results are computed but deserve a look (or a fix was applied);
        ``info``: something the user should know (an assumption made).
    message : str
        One sentence a lab engineer can act on.
    """

    code: str
    severity: Severity
    message: str

    def as_dict(self) -> dict:
        return {"code": self.code, "severity": self.severity, "message": self.message}
