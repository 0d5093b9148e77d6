"""Joint centres and axes from segment poses (METHODS.md §3).

- :func:`score`: SCoRE (Ehrig et al. 2006). Find the point fixed in the proximal segment and
  the point fixed in the distal segment whose trajectories coincide: least squares on
  [R_p  −R_d] [c_p; c_d] = t_d − t_p stacked over frames. The centre is the mean of the two
  transformed points; the RMS of their difference is the residual (seed 003 reports 3.2 mm).
- :func:`sara`: SARA (Ehrig et al. 2007) for hinge axes. The axis is the right singular vector
  of the smallest singular value of the stacked [R_p −R_d], i.e. the direction, in both
  segment frames, along which the SCoRE solution is free.

Poses are ``lab_from_segment`` rotations (n, 3, 3) and translations (n, 3) in m; the results
are in each segment's own frame. Frames with a NaN pose are skipped.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["JointCentre", "score", "JointAxis", "sara"]


@dataclass(frozen=True)
class JointCentre:
    """A functional joint centre.

    Attributes
    ----------
    in_proximal, in_distal : ndarray (3,), m, in each segment's frame
    trajectory : ndarray (n, 3), m, lab frame (mean of the two transformed points)
    residual : float, m
        RMS distance between the two transformed points over the frames used.
    method : str
    frames_used : int
    """
    in_proximal: np.ndarray
    in_distal: np.ndarray
    trajectory: np.ndarray
    residual: float
    method: str = "score"
    frames_used: int = 0


def _valid(*arrays) -> np.ndarray:
    ok = np.ones(len(arrays[0]), bool)
    for a in arrays:
        ok &= np.isfinite(a.reshape(len(a), -1)).all(axis=1)
    return ok


def score(R_p: np.ndarray, t_p: np.ndarray, R_d: np.ndarray, t_d: np.ndarray, *,
          min_frames: int = 10) -> JointCentre:
    """SCoRE joint centre of two segments over a trial with enough range of motion."""
    ok = _valid(R_p, t_p, R_d, t_d)
    if ok.sum() < min_frames:
        raise ValueError(f"SCoRE needs at least {min_frames} frames with both segments tracked, got {ok.sum()}")
    A = np.concatenate([R_p[ok], -R_d[ok]], axis=2).reshape(-1, 6)       # (3n, 6)
    b = (t_d[ok] - t_p[ok]).reshape(-1)
    x, *_ = np.linalg.lstsq(A, b, rcond=None)
    c_p, c_d = x[:3], x[3:]
    P = np.einsum("nij,j->ni", R_p, c_p) + t_p
    D = np.einsum("nij,j->ni", R_d, c_d) + t_d
    diff = np.linalg.norm(P - D, axis=1)
    return JointCentre(c_p, c_d, 0.5 * (P + D), float(np.sqrt(np.nanmean(diff[ok] ** 2))), "score", int(ok.sum()))


@dataclass(frozen=True)
class JointAxis:
    """A functional hinge axis: unit direction in each segment frame, a point on it (the
    SCoRE-type least-squares point), and the ratio of the two smallest singular values (small
    = well-defined hinge)."""
    in_proximal: np.ndarray
    in_distal: np.ndarray
    point_proximal: np.ndarray
    point_distal: np.ndarray
    conditioning: float
    frames_used: int = 0


def sara(R_p: np.ndarray, t_p: np.ndarray, R_d: np.ndarray, t_d: np.ndarray, *,
         min_frames: int = 10) -> JointAxis:
    """SARA hinge axis of two segments."""
    ok = _valid(R_p, t_p, R_d, t_d)
    if ok.sum() < min_frames:
        raise ValueError(f"SARA needs at least {min_frames} frames with both segments tracked, got {ok.sum()}")
    A = np.concatenate([R_p[ok], -R_d[ok]], axis=2).reshape(-1, 6)
    b = (t_d[ok] - t_p[ok]).reshape(-1)
    _, S, Vt = np.linalg.svd(A, full_matrices=False)
    v = Vt[-1]
    a_p, a_d = v[:3] / np.linalg.norm(v[:3]), v[3:] / np.linalg.norm(v[3:])
    # same sense: the two directions coincide in the lab frame
    lab_p = np.einsum("nij,j->ni", R_p[ok], a_p)
    lab_d = np.einsum("nij,j->ni", R_d[ok], a_d)
    if np.mean(np.einsum("ni,ni->n", lab_p, lab_d)) < 0:
        a_d = -a_d
    x, *_ = np.linalg.lstsq(A, b, rcond=None)          # minimum-norm point on the axis
    return JointAxis(a_p, a_d, x[:3], x[3:], float(S[-1] / S[-2]), int(ok.sum()))
