"""Segment tracking: rigid-body poses from marker clusters by SVD (Söderkvist & Wedin 1993;
Challis 1995), batched over frames (METHODS.md §2).

For a cluster with reference positions a_i (in the segment's reference frame) and measured
positions b_i (lab frame) in one frame:
H = Σ w_i (b_i − b̄)(a_i − ā)ᵀ = U S Vᵀ, R = U diag(1, 1, det(U Vᵀ)) Vᵀ, t = b̄ − R ā, and the
residual ε = sqrt(Σ w_i ‖R a_i + t − b_i‖² / Σ w_i). A frame needs at least three visible,
non-collinear markers, else its pose is NaN.

Frames: the pose maps the segment's reference frame into the lab, ``p_lab = R p_ref + t``.
With references taken from a static trial in the lab frame (:func:`reference_from_static`),
the reference frame is the static trial's lab frame shifted to the cluster centroid; the
anatomical frame (ISB axes mapped into the lab frame: x anterior, y left, z proximal) is
related to it by a constant transform the joints stage provides.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from .frames import Transform
from .trial import Markers

__all__ = ["fit_poses", "SegmentPoses", "track", "reference_from_static", "PoseFit", "segment_poses",
           "fill_cluster_gaps"]

#: a marker further than this from its rigid-body fit (m) is dropped for that frame and the
#: pose refitted (swapped or artefact-laden marker)
OUTLIER_M = 0.01
#: tracking residual above which a frame is flagged (METHODS.md §2: 5 mm)
FLAG_RESIDUAL_M = 0.005


@dataclass(frozen=True)
class PoseFit:
    """Batch fit of one cluster: rotation (n, 3, 3), translation (n, 3) m, residual (n,) m,
    deviation (n, k) m of each marker from the fit (NaN where not used)."""
    rotation: np.ndarray
    translation: np.ndarray
    residual: np.ndarray
    deviation: np.ndarray


def fit_poses(measured: np.ndarray, reference: np.ndarray, weights: np.ndarray | None = None) -> PoseFit:
    """Least-squares rigid transforms of a marker cluster, all frames at once.

    Parameters
    ----------
    measured : ndarray, shape (n_frames, k, 3), m, lab frame; NaN where a marker is not seen
    reference : ndarray, shape (k, 3), m, segment reference frame
    weights : ndarray, shape (k,) or (n_frames, k), optional
        Marker weights (default 1); zero or NaN markers are ignored in that frame.

    Returns
    -------
    PoseFit
    """
    b = np.asarray(measured, float)
    a = np.asarray(reference, float)
    n, k, _ = b.shape
    w = np.ones((n, k)) if weights is None else np.broadcast_to(np.asarray(weights, float), (n, k)).copy()
    w = np.where(np.isnan(b).any(axis=2), 0.0, w)
    sw = w.sum(axis=1)
    enough = (w > 0).sum(axis=1) >= 3
    bz = np.nan_to_num(b)
    with np.errstate(invalid="ignore", divide="ignore"):
        b_bar = (w[..., None] * bz).sum(axis=1) / sw[:, None]
        a_bar = (w[..., None] * a[None]).sum(axis=1) / sw[:, None]
    db = bz - b_bar[:, None, :]
    da = a[None] - a_bar[:, None, :]
    H = np.nan_to_num(np.matmul(np.swapaxes(w[..., None] * db, 1, 2), da))   # Σ_k w b aᵀ
    U, S, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(U @ Vt))
    D = np.zeros((n, 3, 3))
    D[:, 0, 0] = 1.0
    D[:, 1, 1] = 1.0
    D[:, 2, 2] = d
    R = U @ D @ Vt
    t = b_bar - np.matmul(R, a_bar[..., None])[..., 0]
    # collinear (or too few) markers: the second singular value vanishes
    scale = np.maximum(S[:, 0], 1e-300)
    degenerate = ~enough | (S[:, 1] / scale < 1e-8)
    R[degenerate] = np.nan
    t[degenerate] = np.nan
    pred = np.matmul(a, np.swapaxes(R, 1, 2)) + t[:, None, :]                # R a + t
    dev = np.linalg.norm(pred - b, axis=2)
    dev = np.where(w > 0, dev, np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        res = np.sqrt(np.nansum(w * np.nan_to_num(dev) ** 2, axis=1) / sw)
    res[degenerate] = np.nan
    return PoseFit(R, t, res, dev)


def fill_cluster_gaps(markers: Markers, clusters: dict, *, edge_s: float = 0.05) -> tuple[Markers, np.ndarray]:
    """Gaps of cluster markers filled from the rest of their rigid cluster ("rigid-body fill").

    Where a marker of a cluster is missing and at least three others of it are seen, its
    position is predicted from their rigid-body fit (:func:`fit_poses`, the cluster's shape from
    this trial, :func:`gaitlab.body.cluster_shape`) and offset so that the fill meets the
    measured trajectory at both ends of the gap: the offset, in the cluster's frame (the
    measured marker there less its place in the shape, mean over ``edge_s`` s of seen frames
    next to each end; skin moves the marker relative to the cluster, not to the lab), runs
    linearly from one end to the other (at an end of the trial, the one seen end's offset
    throughout). A fill is then as continuous as the measurement on both sides, so a low-pass
    filter and two derivatives do not see a step where the gap starts or ends (left as NaN, a
    gap would split the filtered signal and switch the cluster's fit to fewer markers: a step
    in the segment's pose there, seen as a spike in its acceleration that grows with the
    square of the frame rate).

    Parameters
    ----------
    markers : Markers
        Raw (unfiltered) markers, m, lab frame; NaN where a marker is not seen.
    clusters : dict
        Segment → marker labels of a rigid cluster (labels absent from ``markers`` are ignored;
        a cluster needs four or more present markers to fill one of them).
    edge_s : float
        Span (s) of seen frames at each end of a gap over which the end offset is averaged.

    Returns
    -------
    (Markers, ndarray (n_markers,) int)
        New markers (the input unchanged) and the frames filled per marker.
    """
    from .body import cluster_shape
    from .signal import _runs
    pos = np.array(markers.positions, float)
    n = pos.shape[0]
    filled = np.zeros(len(markers.labels), int)
    k_edge = max(1, int(round(edge_s * markers.rate)))
    for labels in clusters.values():
        # a marker never seen has no place in the shape to fill it from
        labels = [m for m in labels if m in markers and np.isfinite(pos[:, markers.labels.index(m)]).any()]
        if len(labels) < 4:
            continue
        idx = [markers.labels.index(m) for m in labels]
        orig = pos[:, idx]
        meas = orig.copy()
        seen = ~np.isnan(orig).any(axis=2)
        if seen.all():
            continue
        # the cluster's shape from frames spread over the trial (at most ~1000: a shape, not a
        # pose, so a subsample does; the fill meets the measured ends whatever its small error)
        step = max(1, n // 1000)
        try:
            ref = cluster_shape(Markers(tuple(labels), orig[::step], markers.rate), labels)
        except ValueError:
            try:
                ref = cluster_shape(Markers(tuple(labels), orig, markers.rate), labels)
            except ValueError:       # no frame sees the whole cluster: no shape to fill from
                continue
        for c in np.flatnonzero(~seen.all(axis=0)):
            for a0, b0 in _runs(~seen[:, c]):
                # the gap and k_edge frames each side: fitted from the others alone, measured
                # markers only (no fill predicts another)
                lo, hi = max(0, a0 - k_edge), min(n, b0 + k_edge)
                others = orig[lo:hi].copy()
                others[:, c] = np.nan
                fit = fit_poses(others, ref)
                R, t = fit.rotation, fit.translation
                # the measured marker in the cluster's frame, less its place in the shape
                off = np.einsum("nji,nj->ni", R, orig[lo:hi, c] - t) - ref[c]
                ok = np.isfinite(off).all(axis=1)
                fillable = np.isfinite(t).all(axis=1)
                fillable[:a0 - lo] = False
                fillable[b0 - lo:] = False
                for a, b in _runs(fillable):
                    # offsets at the ends that border measured frames of this marker
                    before = np.flatnonzero(ok[:a]) if a == a0 - lo and a0 > 0 else np.array([], int)
                    after = np.flatnonzero(ok[b:]) + b if b == b0 - lo and b0 < n else np.array([], int)
                    d0 = off[before].mean(axis=0) if before.size else None
                    d1 = off[after].mean(axis=0) if after.size else None
                    d0 = d1 if d0 is None else d0
                    d1 = d0 if d1 is None else d1
                    if d0 is None:
                        d0 = d1 = np.zeros(3)
                    u = (np.arange(a, b) - a + 1.0) / (b - a + 1.0)
                    local = ref[c] + d0 + u[:, None] * (d1 - d0)
                    meas[lo + a:lo + b, c] = np.einsum("nij,nj->ni", R[a:b], local) + t[a:b]
                    filled[idx[c]] += b - a
        pos[:, idx] = meas
    return Markers(markers.labels, pos, markers.rate, markers.first_frame), filled


def reference_from_static(static: Markers, labels) -> np.ndarray:
    """Reference cluster geometry (k, 3) m from a static trial: the mean position of each
    marker over the frames where the whole cluster is seen, relative to the cluster centroid."""
    pos = static.select(labels).positions
    full = ~np.isnan(pos).any(axis=(1, 2))
    if full.sum() < 1:
        raise ValueError(f"no static frame sees all of {list(labels)}")
    mean = pos[full].mean(axis=0)
    return mean - mean.mean(axis=0)


@dataclass(frozen=True, eq=False)
class SegmentPoses:
    """Poses of tracked segments.

    Attributes
    ----------
    segments : tuple of str
    rotation : ndarray, shape (n_frames, n_segments, 3, 3)
        Segment reference frame → lab.
    origin : ndarray, shape (n_frames, n_segments, 3), m, lab frame
    residual : ndarray, shape (n_frames, n_segments), m
        RMS distance of the cluster markers from the fitted rigid body.
    dropped : dict segment → ndarray (n_frames, k) bool
        Markers left out of the fit as outliers (deviation > ``OUTLIER_M``).
    filled : Markers
        The input markers with cluster gaps filled from the rigid-body fit.
    rate : float
    """
    segments: tuple
    rotation: np.ndarray
    origin: np.ndarray
    residual: np.ndarray
    dropped: dict = field(default_factory=dict)
    filled: Markers | None = None
    rate: float = 100.0
    references: dict = field(default_factory=dict)   # segment → {label: (3,)}, as tracked
    outlier: float = OUTLIER_M

    def refit(self, markers: Markers) -> "SegmentPoses":
        """The same clusters tracked in other markers (e.g. filtered at another cut-off)."""
        return track(markers, self.references, outlier=self.outlier)

    def transform(self, segment: str) -> Transform:
        """``lab_from_<segment>`` over time (n, 4, 4)."""
        i = self.segments.index(segment)
        return Transform.from_rotation(self.rotation[:, i], self.origin[:, i], target="lab", source=segment)

    def metrics(self) -> list[dict]:
        rows = []
        for j, s in enumerate(self.segments):
            r = self.residual[:, j]
            if np.isfinite(r).any():
                base = s[:-2] if s.endswith(("_l", "_r")) else s
                rows.append(dict(metric=f"tracking_residual_rms_{base}", side=_side(s),
                                 value=float(np.sqrt(np.nanmean(r ** 2))), unit="m"))
            if s in self.dropped:
                rows.append(dict(metric=f"tracking_markers_dropped_{base}", side=_side(s),
                                 value=float(self.dropped[s].sum()), unit="count"))
        return rows


def _side(segment: str) -> str:
    return {"_l": "left", "_r": "right"}.get(segment[-2:], "")


def track(markers: Markers, clusters: dict, *, outlier: float = OUTLIER_M) -> SegmentPoses:
    """Track every segment of ``clusters`` (segment → {marker label: reference (3,)}).

    A marker deviating more than ``outlier`` from the fit is dropped for that frame (the worst
    one, while at least three remain) and the pose refitted; gaps of cluster markers are filled
    from the rigid-body fit in :attr:`SegmentPoses.filled`.
    """
    n = markers.n_frames
    segs = tuple(clusters)
    R = np.full((n, len(segs), 3, 3), np.nan)
    O = np.full((n, len(segs), 3), np.nan)
    res = np.full((n, len(segs)), np.nan)
    dropped = {}
    filled = np.array(markers.positions)

    def one(s):
        labels = list(clusters[s])
        ref = np.array([clusters[s][m] for m in labels], float)
        meas = markers.select(labels).positions
        fit = fit_poses(meas, ref)
        drop = np.zeros(meas.shape[:2], bool)
        for _ in range(max(len(labels) - 3, 0)):
            worst = np.nanargmax(np.nan_to_num(fit.deviation, nan=-1.0), axis=1)
            wdev = fit.deviation[np.arange(n), worst]
            bad = np.nan_to_num(wdev) > outlier
            usable = (~np.isnan(meas).any(axis=2) & ~drop).sum(axis=1) > 3
            bad &= usable
            if not bad.any():
                break
            drop[np.flatnonzero(bad), worst[bad]] = True
            m2 = meas.copy()
            m2[drop] = np.nan
            fit = fit_poses(m2, ref)
        pred = np.matmul(ref, np.swapaxes(fit.rotation, 1, 2)) + fit.translation[:, None, :]
        return labels, meas, fit, drop, pred

    # clusters are independent and numpy's linear algebra releases the GIL: one thread a core
    from concurrent.futures import ThreadPoolExecutor
    workers = max(1, min(len(segs), os.cpu_count() or 1))
    with ThreadPoolExecutor(max_workers=workers) as pool:
        fits = list(pool.map(one, segs))
    for j, (s, (labels, meas, fit, drop, pred)) in enumerate(zip(segs, fits)):
        R[:, j], O[:, j], res[:, j] = fit.rotation, fit.translation, fit.residual
        dropped[s] = drop
        idx = [markers.labels.index(m) for m in labels]
        gap = np.isnan(meas).any(axis=2)
        cur = filled[:, idx]
        cur[gap] = pred[gap]
        filled[:, idx] = cur
    return SegmentPoses(segs, R, O, res, dropped,
                        Markers(markers.labels, filled, markers.rate, markers.first_frame), markers.rate,
                        dict(clusters), outlier)


def segment_poses(trial, filtered_markers, calibration=None, *, model: str = "auto",
                  outlier_mm: float = 10.0) -> SegmentPoses:
    """Stage: technical segment poses by SVD for body models with marker clusters.

    ``cluster13`` (the synthetic lab's set): every segment tracked by all its markers, the
    cluster geometry taken from the session's static trial (``calibration``) or, without one,
    from this trial (:func:`gaitlab.body.cluster_shape`).
    ``ior`` (the IOR full-body set): its own clusters (:data:`gaitlab.body.IOR_CLUSTERS`), the
    geometry from this trial.
    ``pig_lower`` has no clusters (its frames are built from markers in each frame by the
    ``joint_centres`` stage): an empty result.
    """
    from .body import CLUSTER_LOWER, IOR_CLUSTERS, cluster_shape
    from .joints import _pick_model
    mk = filtered_markers.markers
    name = _pick_model(mk, model)
    if name == "ior":
        # the IOR set's clusters, their geometry from this trial (a session calibration holds
        # cluster13 references only)
        refs = {s: dict(zip(labels, cluster_shape(mk, labels)))
                for s, labels in IOR_CLUSTERS.items() if all(m in mk for m in labels)}
        return track(mk, refs, outlier=outlier_mm * 1e-3)
    if name != "cluster13":
        n = mk.n_frames
        return SegmentPoses((), np.zeros((n, 0, 3, 3)), np.zeros((n, 0, 3)), np.zeros((n, 0)), {}, mk, mk.rate)
    if calibration is not None and calibration.references:
        refs = {s: r for s, r in calibration.references.items() if all(m in mk for m in r)}
    else:
        refs = {s: dict(zip(labels, cluster_shape(mk, labels)))
                for s, labels in CLUSTER_LOWER.items() if all(m in mk for m in labels)}
    return track(mk, refs, outlier=outlier_mm * 1e-3)
