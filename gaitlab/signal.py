"""Signals: numpy in, numpy out, time on axis 0 unless an ``axis`` says otherwise.

Gap analysis now; filtering, gap filling, resampling and cross-correlation lag join it with
the kinematics stages. scipy.signal is imported inside the functions that use it (it costs
about a second), never at module level.
"""
from __future__ import annotations

import numpy as np

__all__ = ["gap_lengths"]


def gap_lengths(missing: np.ndarray, axis: int = 0) -> np.ndarray:
    """Longest run of True along ``axis`` for each column of a boolean array.

    Parameters
    ----------
    missing : ndarray of bool, shape (n_frames, n_markers)
    axis : int
        The time axis.

    Returns
    -------
    ndarray of int, shape (n_markers,)
    """
    m = np.moveaxis(np.asarray(missing, bool), axis, 0)
    n = m.shape[0]
    if n == 0:
        return np.zeros(m.shape[1:], int)
    # run length ending at each sample: cumulative count reset at every False (vectorised)
    idx = np.arange(1, n + 1)[:, None] * np.ones(m.shape[1:], int)
    last_false = np.maximum.accumulate(np.where(~m, idx, 0), axis=0)
    return (idx - last_false).max(axis=0)
