"""Data-quality stage: what a trial holds and how complete it is, before any modelling.

Metrics (tidy rows, see :mod:`gaitlab.pipeline`):

- ``trial_duration`` (s): marker data duration;
- ``peak_vertical_force_plate{k}`` (N): largest vertical force on the body from plate k;
- ``marker_gap_fraction`` (1): fraction of marker samples not seen, over all markers that are
  seen at least once;
- ``long_gap_markers`` (count): markers with a gap longer than ``long_gap_s``;
- ``lint_errors``, ``lint_warnings`` (count): problems the reader found (see ``gaitlab inspect``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import Problem
from .signal import gap_lengths
from .trial import Trial

__all__ = ["DataQuality", "data_quality"]


@dataclass(frozen=True)
class DataQuality:
    """Result of :func:`data_quality` (all SI)."""

    duration: float
    plate_peaks: tuple[tuple[str, float], ...]
    gap_fraction: float
    long_gap_markers: tuple[str, ...]
    long_gap_s: float
    problems: tuple[Problem, ...]

    def metrics(self) -> list[dict]:
        rows = [dict(metric="trial_duration", value=self.duration, unit="s")]
        rows += [dict(metric=f"peak_vertical_force_{name}", value=v, unit="N")
                 for name, v in self.plate_peaks]
        rows.append(dict(metric="marker_gap_fraction", value=self.gap_fraction, unit="1"))
        rows.append(dict(metric="long_gap_markers", value=float(len(self.long_gap_markers)), unit="count"))
        for sev in ("error", "warning"):
            rows.append(dict(metric=f"lint_{sev}s", unit="count",
                             value=float(sum(p.severity == sev for p in self.problems))))
        return rows


def data_quality(trial: Trial, *, long_gap_s: float = 0.2) -> DataQuality:
    """Completeness of a trial's markers and plates.

    Parameters
    ----------
    trial : Trial
    long_gap_s : float
        A marker gap longer than this (s) counts the marker in ``long_gap_markers``.
    """
    pos = trial.markers.positions
    missing = np.isnan(pos[..., 0])                      # (n_frames, n_markers)
    seen = ~missing.all(axis=0)
    frac = float(missing[:, seen].mean()) if seen.any() else 1.0
    longest = gap_lengths(missing) / trial.markers.rate
    long_ = tuple(lab for lab, g, s in zip(trial.markers.labels, longest, seen) if s and g > long_gap_s)
    peaks = tuple((fp.name, float(fp.force[:, 2].max(initial=0.0))) for fp in trial.force_plates)
    return DataQuality(duration=trial.duration, plate_peaks=peaks, gap_fraction=frac,
                       long_gap_markers=long_, long_gap_s=long_gap_s, problems=trial.problems)
