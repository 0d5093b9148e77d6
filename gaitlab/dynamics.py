"""Inverse dynamics: 3D Newton–Euler along a chain of segments (METHODS.md §5; Winter 2009;
Dumas et al. 2004), vectorised over time.

For a segment with centre of mass C, distal point D and proximal point P, the wrench its
proximal neighbour applies to it (force F_P, moment M_P about P) follows from the wrench on its
distal end (F_D applied at D, moment M_D) and its motion:

    F_P = m a_C − m g − F_D
    M_P = I α + ω × I ω − M_D − (D − C) × F_D − (P − C) × F_P,   I = R I_local Rᵀ

The next segment up takes (−F_P, −M_P) at its distal point. Everything is in the lab frame
(N, N·m, m), g = (0, 0, −9.81) m/s². Moments here are the wrench ON the segment; the internal
joint moment of the clinical convention (extensor, plantarflexor positive) is the moment the
distal segment's proximal joint receives, expressed in the joint frame by the kinetics stage.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SegmentState", "newton_euler_step", "newton_euler_chain", "combine", "GRAVITY"]

GRAVITY = np.array([0.0, 0.0, -9.81])


@dataclass(frozen=True)
class SegmentState:
    """One segment's kinematics and inertia over time.

    Attributes
    ----------
    mass : float, kg
    inertia_local : ndarray (3, 3), kg·m², about the COM, segment frame
    rotation : ndarray (n, 3, 3), lab_from_segment
    com : ndarray (n, 3), m;  com_acc : ndarray (n, 3), m/s²
    omega, alpha : ndarray (n, 3), rad/s, rad/s², lab frame
    proximal : ndarray (n, 3), m, the proximal joint centre
    """
    mass: float
    inertia_local: np.ndarray
    rotation: np.ndarray
    com: np.ndarray
    com_acc: np.ndarray
    omega: np.ndarray
    alpha: np.ndarray
    proximal: np.ndarray


def newton_euler_step(seg: SegmentState, force_distal: np.ndarray, moment_distal: np.ndarray,
                      point_distal: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Proximal wrench (F_P, M_P about P), both (n, 3), of one segment."""
    R = seg.rotation
    I = R @ seg.inertia_local @ np.swapaxes(R, 1, 2)
    Iw = np.einsum("nij,nj->ni", I, seg.omega)
    F_P = seg.mass * (seg.com_acc - GRAVITY) - force_distal
    with np.errstate(invalid="ignore"):
        M_P = (np.einsum("nij,nj->ni", I, seg.alpha) + np.cross(seg.omega, Iw) - moment_distal
               - np.cross(np.nan_to_num(point_distal) - seg.com, force_distal)
               - np.cross(seg.proximal - seg.com, F_P))
    return F_P, M_P


def newton_euler_chain(chain: list[SegmentState], *, force: np.ndarray | None = None,
                       moment: np.ndarray | None = None, point: np.ndarray | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
    """Proximal wrenches of a chain ordered distal → proximal.

    Parameters
    ----------
    chain : list of SegmentState, distal first (e.g. foot, shank, thigh)
    force, moment, point : ndarray (n, 3), optional
        External wrench on the first segment: force (N) applied at ``point`` (m; e.g. the COP)
        with ``moment`` (N·m; e.g. the free moment). None: a free end (a swinging limb, the head).

    Returns
    -------
    list of (F_P, M_P) per segment, the wrench its proximal neighbour applies to it (lab frame,
    moment about its proximal joint centre).
    """
    n = chain[0].com.shape[0]
    F = np.zeros((n, 3)) if force is None else np.nan_to_num(force)
    M = np.zeros((n, 3)) if moment is None else np.nan_to_num(moment)
    D = chain[0].com if point is None else np.where(np.isnan(point), chain[0].com, point)
    out = []
    for seg in chain:
        F_P, M_P = newton_euler_step(seg, F, M, D)
        out.append((F_P, M_P))
        F, M, D = -F_P, -M_P, seg.proximal
    return out


def combine(wrenches, point: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sum of wrenches (force, moment, point of application), each (n, 3), as one force and one
    moment about ``point`` (n, 3)."""
    F = sum(np.nan_to_num(f) for f, _, _ in wrenches)
    M = sum(np.nan_to_num(m) + np.cross(np.nan_to_num(p) - point, np.nan_to_num(f)) for f, m, p in wrenches)
    return F, M
