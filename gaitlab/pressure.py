"""In-shoe pressure films to regions and contact elements (METHODS.md §10; seed 003, chapter 3).

Films are (n_frames, rows, cols) arrays in Pa with a sensel mask (:class:`gaitlab.trial.
PressureFrames`); row 0 is at the toe end (as Tekscan exports). Film coordinates of a sensel:
u along the foot from the heel end of the film (m), v across it to the film's left (m). Plain
functions, numpy in and out, then the ``contact_elements`` stage.

- Conditioning: a Gaussian spatial smoothing of each frame (normalised by the mask, so the
  insole's edge is not darkened), a zero-lag temporal low-pass of each sensel, and a quintic
  spline resampling to the motion-capture rate.
- Synchronisation: the film's summed force against the plate's vertical force of that foot by
  cross-correlation, bounded search, sub-sample peak (:func:`gaitlab.signal.lag`).
- Calibration: each frame scaled so that its summed force equals the foot's measured vertical
  force (where the foot is loaded).
- Regions: breadth-first growth from the largest sensel over its 8 neighbours while the value is
  at least 1 % of the maximum, repeated on what is left. Over a whole trial at once this is
  8-connected labelling of each frame's thresholded image (:func:`regions`); :func:`bfs_regions`
  is the plain breadth-first search the tests compare it with.
- Contact elements: force-weighted k-means per region on the sensel positions (seed defaults 4
  heel, 4 midfoot/forefoot, 1 hallux, 1 toes), each sensel's force given to its nearest element.
"""
from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

__all__ = ["film_coordinates", "condition", "film_lag", "calibrate", "regions", "bfs_regions",
           "trial_regions", "name_regions", "region_table", "frame_region_table", "contact_elements_of", "ContactElements",
           "contact_elements", "REGION_FRACTION", "ELEMENTS_PER_REGION", "FilmToFoot", "register_2d",
           "film_spots", "three_point_calibration", "film_calibration"]

#: a region grows over sensels of at least this fraction of the (frame's) maximum
REGION_FRACTION = 0.01
#: contact elements per named region (seed 003)
ELEMENTS_PER_REGION = {"heel": 4, "midfoot": 4, "forefoot": 4, "hallux": 1, "toes": 1}


def film_coordinates(shape: tuple[int, int], pitch) -> np.ndarray:
    """Sensel centres (rows, cols, 2) in film coordinates (u from the heel end, v to the left), m."""
    rows, cols = shape
    p = np.broadcast_to(np.asarray(pitch, float), (2,))
    u = (rows - 1 - np.arange(rows))[:, None] * p[0] + 0.5 * p[0] + 0 * np.arange(cols)[None, :]
    v = (np.arange(cols)[None, :] - (cols - 1) / 2) * p[1] + 0 * np.arange(rows)[:, None]
    return np.stack([u, v], axis=-1)


def _band(m: int, sigma: float) -> np.ndarray:
    """(m, m) matrix of a 1-D Gaussian smoothing with zero padding: the same weights as
    ``scipy.ndimage.gaussian_filter1d(..., mode="constant")`` (radius 4σ, normalised)."""
    r = int(4.0 * sigma + 0.5)
    k = np.arange(-r, r + 1)
    w = np.exp(-0.5 * (k / sigma) ** 2)
    w /= w.sum()
    i = np.arange(m)
    d = i[None, :] - i[:, None]                         # column − row
    A = np.zeros((m, m))
    near = np.abs(d) <= r
    A[near] = w[d[near] + r]
    return A


def _smooth_filter(values: np.ndarray, mask: np.ndarray, *, rate: float, spatial_sigma: float,
                   cutoff_hz: float | None) -> np.ndarray:
    """The linear part of :func:`condition`: mask-normalised spatial smoothing, then the
    temporal low-pass; (n, rows, cols), 0 outside the mask."""
    from .signal import lowpass
    # smoothing and filtering in single precision (a film's own resolution is far coarser;
    # half the memory traffic)
    x = np.where(mask, np.asarray(values, np.float32), np.float32(0))
    n, R, C = x.shape
    if spatial_sigma > 0:
        # separable Gaussian as two small matrix products (one BLAS call each, 5× faster than
        # ndimage's line-by-line filter on 60 × 20 frames); divided by the smoothed mask so the
        # insole's edge is not darkened, and zero outside the insole
        Ar = _band(R, spatial_sigma).astype(np.float32)
        Ac = _band(C, spatial_sigma).astype(np.float32)
        w = Ar @ mask.astype(np.float32) @ Ac.T
        inv = np.where(mask & (w > 1e-9), 1.0 / np.where(w > 1e-9, w, 1.0), 0.0).astype(np.float32)
        x = np.matmul(Ar, (x.reshape(-1, C) @ Ac.T).reshape(n, R, C))
        x *= inv
    if cutoff_hz is not None and cutoff_hz < 0.5 * rate:
        x = lowpass(x.reshape(n, -1), rate=rate, cutoff=cutoff_hz).reshape(n, R, C)
    return x


def _floored(x: np.ndarray, noise_floor: float) -> np.ndarray:
    """``x`` as float64 with values below ``noise_floor`` (and NaN) set to 0; float64 input is
    floored in place (the callers pass arrays of their own)."""
    out = np.asarray(x, float)
    out[~(out >= noise_floor)] = 0.0                       # NaN too
    return out


def condition(values: np.ndarray, mask: np.ndarray, *, rate: float, spatial_sigma: float = 0.5,
              cutoff_hz: float | None = 10.0, noise_floor: float = 1000.0, new_rate: float | None = None,
              t0: float = 0.0, new_t0: float | None = None, n_out: int | None = None) -> np.ndarray:
    """Smoothed, low-passed and resampled pressure (n_out, rows, cols), Pa, ≥ 0, 0 outside the mask.

    Parameters
    ----------
    values : (n, rows, cols) Pa;  mask : (rows, cols) bool
    rate : film rate, Hz
    spatial_sigma : Gaussian σ in sensels (0: none)
    cutoff_hz : zero-lag Butterworth cut-off of each sensel (None: none)
    noise_floor : Pa; values below it are set to 0 (the filters' ringing, and the film's
        resolution: without it a nearly unloaded frame's 1 %-of-maximum level joins everything)
    new_rate, new_t0, n_out : the output grid (film clock); None: the film's own frames
    """
    lin = _smooth_filter(values, mask, rate=rate, spatial_sigma=spatial_sigma, cutoff_hz=cutoff_hz)
    if new_rate is not None:
        lin = _resampled(lin, rate=rate, new_rate=new_rate, t0=t0, new_t0=new_t0, n_out=n_out)
    return _floored(lin, noise_floor)


def _resampled(x: np.ndarray, *, rate, new_rate, t0, new_t0, n_out) -> np.ndarray:
    from .signal import resample
    n, R, C = x.shape
    y = resample(x.reshape(n, -1), rate=rate, new_rate=new_rate, t0=t0, new_t0=new_t0, n_out=n_out)
    np.nan_to_num(y, copy=False)                            # outside the film's span
    return y.reshape(len(y), R, C)


def film_lag(total: np.ndarray, fz: np.ndarray, *, rate: float, max_lag: float = 0.5) -> tuple[float, float]:
    """Delay (s) of the film's summed force ``total`` behind the plate's ``fz`` (same times and
    rate), and the correlation at the peak (:func:`gaitlab.signal.lag`)."""
    from .signal import lag
    return lag(total, fz, rate=rate, max_lag=max_lag)


def calibrate(values: np.ndarray, fz: np.ndarray, *, area: float, threshold: float = 20.0) -> tuple[np.ndarray, float]:
    """Scale each frame (n, rows, cols) so its summed force (Σ p · area, N) equals ``fz`` (n,) N
    where the foot is loaded (fz ≥ ``threshold`` and the film reads something); other frames
    are zeroed. Returns the calibrated frames and the median raw/measured force ratio."""
    total = values.sum(axis=(1, 2)) * area
    ok = (fz >= threshold) & (total > 0)
    scale = np.divide(fz, total, out=np.zeros_like(total, dtype=float), where=ok)
    ratio = float(np.median(total[ok] / fz[ok])) if ok.any() else float("nan")
    return values * scale[:, None, None], ratio


def _label_frames(v: np.ndarray, fraction: float) -> tuple[np.ndarray, int, np.ndarray]:
    """One 3-D labelling of the loaded frames of ``v`` (n, rows, cols) with a structure that
    connects within frames only: sensels ≥ ``fraction`` × their frame's maximum (and > 0),
    8-connected. Returns (labels (n_loaded, rows, cols), count, indices of the loaded frames);
    each label is one region of one frame, labels in raster order."""
    from scipy import ndimage
    flat = v.reshape(v.shape[0], -1)
    peak = flat.max(axis=1)
    live = np.flatnonzero(peak > 0)                # unloaded frames have no regions
    w = flat[live]
    on = (w >= (fraction * peak[live])[:, None]) & (w > 0)
    structure = np.zeros((3, 3, 3), bool)
    structure[1] = True
    lab, k = ndimage.label(on.reshape((len(live),) + v.shape[1:]), structure=structure)
    return lab, int(k), live


def regions(values: np.ndarray, *, fraction: float = REGION_FRACTION) -> tuple[np.ndarray, np.ndarray]:
    """Regions of every frame at once: (labels (n, rows, cols) int, 0 = none; count (n,)).

    Labels within a frame are numbered by their peak pressure (1 = the region of the largest
    sensel), as the breadth-first search finds them; a sensel belongs to a region when it is
    ≥ ``fraction`` × the frame's maximum and 8-connected to it. No per-frame Python loop: one
    3D labelling with a structure that connects within frames only."""
    v = np.asarray(values)
    n = v.shape[0]
    out = np.zeros(v.shape, np.int32)
    count = np.zeros(n, int)
    lab, k, live = _label_frames(v, fraction)
    if k == 0:
        return out, count
    w = v[live]
    flat = lab.ravel()
    idx = np.flatnonzero(flat)
    lab_on = flat[idx]
    pk = np.full(k + 1, -np.inf)
    np.maximum.at(pk, lab_on, w.ravel()[idx])
    pk = pk[1:]
    # labels are given in raster order and never join frames: frame f holds a contiguous run
    last = np.maximum.accumulate(lab.reshape(len(live), -1).max(axis=1))
    frame = np.searchsorted(last, np.arange(1, k + 1))
    # renumber by frame, then by decreasing peak
    order = np.lexsort((-pk, frame))
    rank = np.empty(k, np.int32)
    first = np.r_[0, np.flatnonzero(np.diff(frame[order])) + 1]
    pos = np.arange(k) - np.repeat(first, np.diff(np.r_[first, k]))
    rank[order] = pos + 1
    sub = np.zeros(lab.size, np.int32)
    sub[idx] = rank[lab_on - 1]
    out[live] = sub.reshape(lab.shape)
    count[live] = np.bincount(frame, minlength=len(live))
    return out, count


def bfs_regions(frame: np.ndarray, *, fraction: float = REGION_FRACTION) -> np.ndarray:
    """The plain breadth-first search of seed 003 on one frame (rows, cols): from the largest
    unassigned sensel grow over the 8 neighbours while the value is ≥ ``fraction`` × the frame's
    maximum; repeat on what is left. Labels (rows, cols), 1 = the first region found."""
    f = np.asarray(frame, float)
    lab = np.zeros(f.shape, int)
    if f.max(initial=0.0) <= 0:
        return lab
    level = fraction * f.max()
    k = 0
    while True:
        cand = np.where((lab == 0) & (f >= level) & (f > 0), f, -np.inf)
        if not np.isfinite(cand).any():
            return lab
        start = np.unravel_index(np.argmax(cand), f.shape)
        k += 1
        lab[start] = k
        q = deque([start])
        while q:
            r, c = q.popleft()
            for dr in (-1, 0, 1):
                for dc in (-1, 0, 1):
                    rr, cc = r + dr, c + dc
                    if (0 <= rr < f.shape[0] and 0 <= cc < f.shape[1] and lab[rr, cc] == 0
                            and f[rr, cc] >= level and f[rr, cc] > 0):
                        lab[rr, cc] = k
                        q.append((rr, cc))


def trial_regions(values: np.ndarray, *, fraction: float = REGION_FRACTION, min_share: float = 0.01) -> np.ndarray:
    """The regions of a whole trial (rows, cols) int, 0 = none.

    Every frame's regions (:func:`regions`) are joined where they share a sensel, across
    frames: a region of the trial is a connected set of frame regions. (The peak-pressure
    image would not do: it joins the hallux and the lesser toes, loaded together at different
    levels.) Trial regions carrying less than ``min_share`` of the trial's summed force (a few
    sensels flickering at the threshold) are dropped. Numbered by decreasing summed force."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    v = np.asarray(values)
    n, R, C = v.shape
    # each frame's regions as `regions` finds them, without its renumbering by peak: one label
    # per frame region is all the joining needs
    lab, K, _ = _label_frames(v, fraction)
    if K == 0:
        return np.zeros((R, C), int)
    idx = np.flatnonzero(lab)
    node = lab.ravel()[idx] - 1                                       # frame region id
    cell = idx % (R * C)
    g = coo_matrix((np.ones(len(node)), (node, K + cell)), shape=(K + R * C, K + R * C))
    _, comp = connected_components(g, directed=False)
    used = np.zeros(R * C, bool)
    used[cell] = True
    smap = np.where(used, comp[K:], -1).reshape(R, C)
    load = v.sum(axis=0)
    ids = [c for c in np.unique(smap) if c >= 0]
    total = load[smap >= 0].sum()
    keep = sorted((c for c in ids if load[smap == c].sum() >= min_share * total),
                  key=lambda c: -load[smap == c].sum())
    out = np.zeros((R, C), int)
    for k, c in enumerate(keep, start=1):
        out[smap == c] = k
    return out


def name_regions(labels: np.ndarray, xy: np.ndarray, *, side: str = "") -> dict:
    """Anatomical names for the regions of a label image (rows, cols) from their centroids in
    film coordinates ``xy`` (rows, cols, 2): along the film, u < 35 % heel, 35–55 % midfoot,
    55–80 % forefoot, beyond toes; of the toe regions the most medial is the hallux when the
    side is known. Names are made unique with a number; label → name."""
    length = xy[..., 0].max() + xy[..., 0].min()
    out, toes = {}, []
    for k in range(1, labels.max() + 1):
        sel = labels == k
        if not sel.any():
            continue
        u, v = xy[sel].mean(axis=0)
        f = u / length
        name = "heel" if f < 0.35 else "midfoot" if f < 0.55 else "forefoot" if f < 0.8 else "toes"
        if name == "toes":
            toes.append((k, v))
        out[k] = name
    if side in ("left", "right") and toes:
        # medial is to the film's right (−v) on the left foot, to its left (+v) on the right
        medial = min(toes, key=lambda kv: kv[1] if side == "left" else -kv[1])[0]
        out[medial] = "hallux"
    seen: dict = {}
    for k in sorted(out):
        n = out[k]
        seen[n] = seen.get(n, 0) + 1
        if seen[n] > 1:
            out[k] = f"{n}_{seen[n]}"
    return out


def region_table(values: np.ndarray, labels: np.ndarray, names: dict, *, area: float) -> list[dict]:
    """One row per region: name, contact_area_m2 (the largest loaded area of any frame),
    peak_pressure_pa, frames_loaded."""
    rows = []
    for k, name in names.items():
        sel = labels == k
        v = values[:, sel]
        loaded = v > 0
        rows.append({"name": name, "contact_area_m2": float(loaded.sum(axis=1).max(initial=0) * area),
                     "peak_pressure_pa": float(v.max(initial=0.0)),
                     "frames_loaded": int(loaded.any(axis=1).sum())})
    return rows


def _name_of(u_frac: np.ndarray) -> np.ndarray:
    return np.where(u_frac < 0.35, "heel", np.where(u_frac < 0.55, "midfoot", np.where(u_frac < 0.8, "forefoot", "toes")))


def frame_region_table(values: np.ndarray, xy: np.ndarray, *, area: float, side: str = "",
                       fraction: float = REGION_FRACTION) -> list[dict]:
    """Regions as each frame shows them, named by their centroid along the film (as
    :func:`name_regions`; of two toe regions in a frame the medial one is the hallux when the
    side is known) and summarised per name: the largest area any frame gives it
    (contact_area_m2), its peak pressure, and the frames it appears in. A real foot is one
    connected region in mid-stance; its heel, forefoot and toes show apart at heel strike and
    push-off, which is what this table reports."""
    from scipy import ndimage
    v = np.asarray(values, float)
    lab, count = regions(v, fraction=fraction)
    n = v.shape[0]
    K = int(count.sum())
    if K == 0:
        return []
    offset = np.r_[0, np.cumsum(count)[:-1]]
    gid = np.where(lab > 0, lab + offset[:, None, None], 0)
    idx = np.arange(1, K + 1)
    length = xy[..., 0].max() + xy[..., 0].min()
    u = ndimage.mean(np.broadcast_to(xy[..., 0], v.shape), gid, idx)
    w = ndimage.mean(np.broadcast_to(xy[..., 1], v.shape), gid, idx)
    size = ndimage.sum(np.ones(v.shape), gid, idx)
    peak = ndimage.maximum(v, gid, idx)
    frame = np.repeat(np.arange(n), count)
    names = _name_of(u / length).astype(object)
    if side in ("left", "right"):
        toes = np.flatnonzero(names == "toes")
        for f in np.unique(frame[toes]):
            sel = toes[frame[toes] == f]
            names[sel[np.argmin(w[sel] if side == "left" else -w[sel])]] = "hallux"
    rows = []
    for name in ("heel", "midfoot", "forefoot", "hallux", "toes"):
        sel = names == name
        if sel.any():
            rows.append({"name": name, "contact_area_m2": float(size[sel].max() * area),
                         "peak_pressure_pa": float(peak[sel].max()), "frames_loaded": int(len(np.unique(frame[sel])))})
    return rows


@dataclass(frozen=True)
class ContactElements:
    """Contact elements of one film.

    Attributes
    ----------
    positions : ndarray (k, 2), m, film coordinates (u, v)
    region : tuple of str, the region of each element
    force : ndarray (n, k), N, each element's share of the film's force per frame
    sensel_element : ndarray (rows, cols) int, the element of each sensel (−1: none)
    """
    positions: np.ndarray
    region: tuple
    force: np.ndarray
    sensel_element: np.ndarray


def contact_elements_of(values: np.ndarray, labels: np.ndarray, names: dict, xy: np.ndarray, *,
                        area: float, per_region: dict | None = None, seed: int = 0) -> ContactElements:
    """Force-weighted k-means of each region's sensel positions (weights: each sensel's force
    summed over the trial) into ``per_region[name]`` elements (default
    :data:`ELEMENTS_PER_REGION`; numbered names take their base name's count); each sensel's
    force goes to its nearest element of its region."""
    from sklearn.cluster import KMeans
    per = dict(ELEMENTS_PER_REGION, **(per_region or {}))
    load = values.sum(axis=0) * area                         # (rows, cols) N·frames
    pos, reg = [], []
    owner = np.full(labels.shape, -1)
    for k, name in names.items():
        sel = (labels == k) & (load > 0)
        if not sel.any():
            continue
        pts, w = xy[sel], load[sel]
        m = min(per.get(name.split("_")[0], 1), len(pts))
        km = KMeans(n_clusters=m, n_init=4, random_state=seed).fit(pts, sample_weight=w)
        base = len(pos)
        pos += list(km.cluster_centers_)
        reg += [name] * m
        d = np.linalg.norm(pts[:, None, :] - km.cluster_centers_[None], axis=2)
        owner[sel] = base + np.argmin(d, axis=1)
    P = np.array(pos).reshape(-1, 2)
    flat = values.reshape(values.shape[0], -1) * area
    o = owner.ravel()
    F = np.zeros((values.shape[0], len(P)))
    for e in range(len(P)):                                   # per element, not per frame
        F[:, e] = flat[:, o == e].sum(axis=1)
    return ContactElements(P, tuple(reg), F, owner)


# ------------------------------------------------------------------ three-point calibration

@dataclass(frozen=True)
class FilmToFoot:
    """The film's placement under the foot: foot (x, y) = R (u, v) + t.

    Attributes
    ----------
    transform : ndarray (3, 3), planar homogeneous, film (u, v) m → foot frame (x, y) m
    residual : float, m, RMS distance of the three registered points
    spots : ndarray (3, 2), m, the spots' centroids in film coordinates
    plane_z : float, m, the film's plane (the floor under the standing foot) along the foot's z
    """
    transform: np.ndarray
    residual: float
    spots: np.ndarray
    plane_z: float = 0.0          # m, the sole's plane in the foot frame (the floor at calibration)

    @property
    def angle_deg(self) -> float:
        return float(np.degrees(np.arctan2(self.transform[1, 0], self.transform[0, 0])))

    def apply(self, uv: np.ndarray) -> np.ndarray:
        """Film points (..., 2) → foot frame (..., 2)."""
        return uv @ self.transform[:2, :2].T + self.transform[:2, 2]


def register_2d(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float]:
    """Closed-form least-squares rigid registration in the plane (Kabsch/Söderkvist–Wedin in
    2D): R, t minimising Σ |R a_i + t − b_i|², as a (3, 3) homogeneous matrix, and the RMS
    residual (m). ``a``, ``b``: (k, 2), k ≥ 2."""
    am, bm = a.mean(axis=0), b.mean(axis=0)
    H = (a - am).T @ (b - bm)
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    R = Vt.T @ np.diag([1.0, d]) @ U.T
    t = bm - R @ am
    T = np.eye(3)
    T[:2, :2], T[:2, 2] = R, t
    res = float(np.sqrt(np.mean(np.sum((a @ R.T + t - b) ** 2, axis=1))))
    return T, res


def film_spots(values: np.ndarray, xy: np.ndarray, *, n_spots: int = 3, fraction: float = 0.5) -> np.ndarray:
    """Centroids (n_spots, 2), film coordinates, of the ``n_spots`` strongest pressure spots of a
    standing film: the regions of its mean frame at ``fraction`` of the maximum (the floor
    markers under the sole press far above the rest), pressure-weighted."""
    mean = np.asarray(values, float).mean(axis=0)
    lab, _ = regions(mean[None], fraction=fraction)
    lab = lab[0]
    if lab.max() < n_spots:
        raise ValueError(f"the calibration film shows {lab.max()} pressure spots, not {n_spots}")
    out = []
    for k in range(1, n_spots + 1):
        w = np.where(lab == k, mean, 0.0)
        out.append((xy * w[..., None]).sum(axis=(0, 1)) / w.sum())
    return np.array(out)


def three_point_calibration(values: np.ndarray, xy: np.ndarray, floor_foot: np.ndarray) -> FilmToFoot:
    """The film-to-foot transform from a trial standing on three floor markers (seed 003):
    the three spots' centroids (:func:`film_spots`) registered to the markers' positions in the
    foot frame ``floor_foot`` (3, 2) m. The spots are matched to the markers by the ordering
    with the smallest residual."""
    from itertools import permutations
    spots = film_spots(values, xy)
    best = None
    for perm in permutations(range(3)):
        T, res = register_2d(spots[list(perm)], floor_foot)
        if best is None or res < best[1]:
            best = (T, res, spots[list(perm)])
    return FilmToFoot(*best)


def film_calibration(trial, markers, poses) -> dict:
    """side → :class:`FilmToFoot` from a calibration trial: its films, the floor markers
    ``FLOOR_L1..3`` / ``FLOOR_R1..3`` (lab positions, digitised before the subject stood on
    them), and the foot frames of ``poses`` (:class:`gaitlab.body.ModelPoses`, the trial's;
    their median over the trial)."""
    out = {}
    for side, film in trial.pressure.items():
        S, sg = side[0].upper(), "_l" if side == "left" else "_r"
        names = [f"FLOOR_{S}{k}" for k in (1, 2, 3)]
        if not all(n in markers for n in names) or "foot" + sg not in poses.rotation:
            continue
        pts = np.array([np.nanmedian(markers[n], axis=0) for n in names])
        R = np.nanmedian(poses.rotation["foot" + sg], axis=0)
        U, _, Vt = np.linalg.svd(R)                 # the nearest rotation to the median
        R = U @ Vt
        o = np.nanmedian(poses.origin["foot" + sg], axis=0)
        floor_foot = (pts - o) @ R                  # rows: Rᵀ (p − o)
        xy = film_coordinates(film.shape, film.pitch)
        v = condition(film.values, film.mask, rate=film.rate, cutoff_hz=None)
        f = three_point_calibration(v, xy, floor_foot[:, :2])
        out[side] = FilmToFoot(f.transform, f.residual, f.spots, float(floor_foot[:, 2].mean()))
    return out


# ------------------------------------------------------------------ the stage

def _per_film(fn, items: list) -> list:
    """``fn`` over the films (usually the two feet), two at a time in threads: the heavy work
    (smoothing, filtering, labelling, k-means) runs in numpy, scipy and scikit-learn code that
    releases the GIL, so two cores do two feet at once."""
    if len(items) < 2:
        return [fn(it) for it in items]
    from concurrent.futures import ThreadPoolExecutor
    with ThreadPoolExecutor(max_workers=2) as ex:
        return list(ex.map(fn, items))


class _Times:
    """The two attributes :func:`gaitlab.forceplates.foot_wrenches` reads of a Markers object."""

    def __init__(self, time):
        self.time = np.asarray(time)
        self.rate = 1.0 / float(np.median(np.diff(self.time)))

@dataclass(frozen=True)
class FilmResult:
    side: str
    lag: float
    sync_r: float
    calibration_ratio: float
    regions: list
    elements: ContactElements
    total_error: float           # max |film total − Fz| / Fz where loaded
    elements_foot: np.ndarray | None = None   # (k, 2) m, element positions in the foot frame
    cop_error: float = float("nan")           # m, RMS film COP − plate COP (lab xy)
    peak: np.ndarray | None = None            # (rows, cols) Pa, each sensel's peak over the trial
    labels: np.ndarray | None = None          # (rows, cols) int, the trial region of each sensel (0: none)
    names: dict = field(default_factory=dict)  # region label → name
    xy: np.ndarray | None = None              # (rows, cols, 2) m, sensel centres (u, v)


@dataclass(frozen=True)
class ContactElementsResult:
    """Result of the ``contact_elements`` stage: per foot with a film."""
    time: np.ndarray
    films: dict = field(default_factory=dict)
    three_point: dict = field(default_factory=dict)   # side → m, residual (the calibration trial's)

    def metrics(self) -> list[dict]:
        rows = [dict(side=side, metric="three_point_residual", value=float(v), unit="m")
                for side, v in self.three_point.items()]
        for side, f in self.films.items():
            rows += [dict(side=side, metric="film_lag", value=f.lag, unit="s"),
                     dict(side=side, metric="film_sync_r", value=f.sync_r, unit="1"),
                     dict(side=side, metric="film_calibration_ratio", value=f.calibration_ratio, unit="1")]
            if np.isfinite(f.cop_error):
                rows.append(dict(side=side, metric="film_cop_error_rms", value=f.cop_error, unit="m"))
            for r in f.regions:
                rows += [dict(side=side, metric=f"contact_area_{r['name']}", value=r["contact_area_m2"], unit="m²"),
                         dict(side=side, metric=f"peak_pressure_{r['name']}", value=r["peak_pressure_pa"], unit="Pa")]
        return rows

    def info(self) -> dict:
        return {side: {"lag_s": f.lag, "sync_r": f.sync_r, "regions": f.regions,
                       "elements": [dict(region=r, u_m=float(p[0]), v_m=float(p[1]),
                                         **({} if f.elements_foot is None else
                                            {"foot_x_m": float(f.elements_foot[i, 0]),
                                             "foot_y_m": float(f.elements_foot[i, 1])}))
                                    for i, (r, p) in enumerate(zip(f.elements.region, f.elements.positions))]}
                for side, f in self.films.items()}

    def timeseries(self) -> dict:
        if not self.films:
            return {}
        cols = {"time_s": self.time}
        for side, f in self.films.items():
            for e, name in enumerate(f.elements.region):
                cols[f"{side}_element{e + 1}_{name}_N"] = f.elements.force[:, e]
        out = {"contact_elements": cols}
        for side, f in self.films.items():      # one row per sensel: the peak-pressure map
            if f.peak is None:
                continue
            lab = f.labels.ravel()
            out[f"film_{side}"] = {
                "row": np.repeat(np.arange(f.peak.shape[0]), f.peak.shape[1]),
                "col": np.tile(np.arange(f.peak.shape[1]), f.peak.shape[0]),
                "u_m": f.xy[..., 0].ravel(), "v_m": f.xy[..., 1].ravel(),
                "peak_pressure_pa": f.peak.ravel(),
                "region": np.array([f.names.get(int(k), "") if k else "" for k in lab]),
                "element": f.elements.sensel_element.ravel() + 1}
        return out


def contact_elements(trial, wrenches, calibration=None, joint_centres=None, *, spatial_sigma: float = 0.5,
                     cutoff_hz: float = 10.0,
                     noise_floor_pa: float = 1000.0, max_lag_s: float = 0.5,
                     threshold_n: float = 20.0) -> ContactElementsResult:
    """Stage: each foot's film conditioned and resampled to the marker times, synchronised to
    that foot's plate force, calibrated to it, cut into regions and contact elements.

    The lag is found on the film at its own rate against the plate force resampled to it;
    ``film_lag`` (s) is the capture time of the film clock's zero (positive: the film started
    later); ``film_sync_r`` the correlation of the aligned film total with the plate force over
    the frames the plate measured. The film is then resampled onto the marker frames. Frames where the foot stood on
    a plate are calibrated to its force; the others are divided by the median film/plate ratio.
    With the session's film-to-foot transform (``calibration.film_to_foot``, from
    :func:`film_calibration`) the elements are placed in the foot frame and, with the trial's
    foot poses (``joint_centres``), the film's COP is compared with the plate's
    (``film_cop_error_rms``, m, frames where the foot carries over half its peak force). Feet without a film, or
    whose foot never stood on a plate, are skipped (said in ``info``)."""
    time = wrenches.time

    def one(item):
        side, film = item
        fz_m = wrenches.force[side][:, 2]
        if not (wrenches.measured[side].any()):
            return None
        area = float(np.prod(film.pitch))
        # the linear part of the conditioning once: floored at the film rate for the lag,
        # resampled onto the marker frames and floored for everything after (as `condition`)
        lin = _smooth_filter(film.values, film.mask, rate=film.rate, spatial_sigma=spatial_sigma,
                             cutoff_hz=cutoff_hz)
        raw = _floored(lin, noise_floor_pa)
        # the plate force at the film rate, from the capture start, for the lag search
        grid = time[0] + np.arange(int((time[-1] - time[0]) * film.rate) + 1) / film.rate
        fz_f = np.interp(grid, time, fz_m)
        tot = raw.sum(axis=(1, 2)) * area
        n = min(len(grid), len(tot))
        # the film's clock starts at the capture's start plus the lag: compare from there
        found, r = film_lag(tot[:n], fz_f[:n], rate=film.rate, max_lag=max_lag_s)
        t_end = film.start_time + (film.n_frames - 1) / film.rate
        offset = time[0] - film.start_time - found          # capture time = film time + offset
        # resample onto the marker frames: capture time t ↔ film time t − offset
        vals = _floored(_resampled(lin, rate=film.rate, new_rate=1.0 / np.median(np.diff(time)),
                                   t0=film.start_time, new_t0=time[0] - offset, n_out=len(time)), noise_floor_pa)
        del lin, raw
        measured = wrenches.measured[side]
        # calibrate to the plate's own (unfiltered) force: the film is filtered on its own
        from .forceplates import foot_wrenches
        fz_raw = foot_wrenches(trial.force_plates, _Times(time), cutoff_hz=None,
                               contacts=wrenches.contacts).force[side][:, 2]
        covered = (time >= film.start_time + offset) & (time <= t_end + offset)
        tot_m = vals.sum(axis=(1, 2)) * area         # aligned: the correlation where a plate measured
        if (measured & covered).sum() > 2:
            r = float(np.corrcoef(tot_m[measured & covered], fz_raw[measured & covered])[0, 1])
        cal, ratio = calibrate(vals, np.where(measured, fz_raw, 0.0), area=area, threshold=threshold_n)
        if np.isfinite(ratio):          # off the plates: the film's own reading, over its gain
            cal = np.where(measured[:, None, None], cal, vals / ratio)
        xy = film_coordinates(film.shape, film.pitch)
        labels = trial_regions(cal)
        names = name_regions(labels, xy, side=side)
        table = region_table(cal, labels, names, area=area)
        el = contact_elements_of(cal, labels, names, xy, area=area)
        el = ContactElements(el.positions, el.region, np.where(covered[:, None], el.force, np.nan), el.sensel_element)
        ok = measured & covered & (fz_raw >= threshold_n) & (cal.sum(axis=(1, 2)) > 0)
        err = float(np.max(np.abs(cal.sum(axis=(1, 2))[ok] * area - fz_raw[ok]) / fz_raw[ok])) if ok.any() else np.nan
        f2f = (calibration.film_to_foot.get(side) if calibration is not None
               and getattr(calibration, "film_to_foot", None) else None)
        foot_xy, cop_err = None, np.nan
        if f2f is not None:
            foot_xy = f2f.apply(el.positions)
            sg = "_l" if side == "left" else "_r"
            P = joint_centres.poses if joint_centres is not None else None
            if P is not None and "foot" + sg in P.rotation:
                tot = cal.sum(axis=(1, 2))
                with np.errstate(invalid="ignore", divide="ignore"):
                    uv = (cal[..., None] * xy).sum(axis=(1, 2)) / tot[:, None]
                local = np.column_stack([f2f.apply(uv), np.full(len(uv), f2f.plane_z)])
                lab = P.origin["foot" + sg] + np.einsum("nij,nj->ni", P.rotation["foot" + sg], local)
                heavy = measured & (fz_m > 0.5 * np.nanmax(fz_m)) & (tot > 0)
                if heavy.any():
                    d = lab[heavy, :2] - wrenches.cop[side][heavy, :2]
                    cop_err = float(np.sqrt(np.nanmean(np.sum(d ** 2, axis=1))))
        peak = np.where(film.mask, np.nanmax(np.where(covered[:, None, None], cal, 0.0), axis=0), np.nan)
        return FilmResult(side, float(offset), float(r), ratio, table, el, err, foot_xy, cop_err,
                          peak, labels, dict(names), xy)
    out = {r.side: r for r in _per_film(one, list(trial.pressure.items())) if r is not None}
    three = {}
    if trial.kind == "calibration" and calibration is not None and getattr(calibration, "film_to_foot", None):
        three = {side: f.residual for side, f in calibration.film_to_foot.items()}
    return ContactElementsResult(time, out, three)
