"""Subject reports, HTML and PDF, built from a session's results on disk (manifest.json,
metrics.csv, cycles.csv). The report computes nothing: it reads, groups, draws and writes.

:class:`Report` collects sections of text, tables and matplotlib figures (as ``mne.Report``
does) and writes them as one self-contained HTML file (figures embedded as data URIs, no
external URL, script or font; every text from the inputs escaped) and as a PDF with selectable
text and vector figures. :func:`build_report` assembles the sections of a session.
"""
from __future__ import annotations

from .core import Report
from .build import build_report

__all__ = ["Report", "build_report"]
