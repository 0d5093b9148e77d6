"""Signals: numpy in, numpy out, time on axis 0 unless an ``axis`` says otherwise.

- :func:`gap_lengths`: the longest run of missing samples per channel;
- :func:`lowpass`: zero-lag Butterworth low-pass that is NaN-aware (short gaps are filled by
  a cubic spline before filtering and put back as NaN after; longer ones stay NaN and are
  reported);
- :func:`residual_cutoff`: Winter's residual analysis to choose a cut-off;
- :func:`resample`: to another rate (cubic or quintic spline);
- :func:`lag`: the delay of one signal against another by cross-correlation (bounded search,
  sub-sample parabolic peak).

scipy.signal is imported inside the functions that use it (importing it costs about a
second), never at module level.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["gap_lengths", "lowpass", "FilterReport", "residual_cutoff", "resample", "lag", "derivative"]


def gap_lengths(missing: np.ndarray, axis: int = 0) -> np.ndarray:
    """Longest run of True along ``axis`` for each column of a boolean array.

    Parameters
    ----------
    missing : ndarray of bool, shape (n_frames, ...)
    axis : int
        The time axis.

    Returns
    -------
    ndarray of int, shape of ``missing`` without ``axis``
    """
    m = np.moveaxis(np.asarray(missing, bool), axis, 0)
    n = m.shape[0]
    if n == 0:
        return np.zeros(m.shape[1:], int)
    # run length ending at each sample: cumulative count reset at every False (vectorised)
    idx = np.arange(1, n + 1).reshape((n,) + (1,) * (m.ndim - 1)) * np.ones(m.shape[1:], int)
    last_false = np.maximum.accumulate(np.where(~m, idx, 0), axis=0)
    return (idx - last_false).max(axis=0)


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of each run of True in a 1-D mask."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def derivative(x: np.ndarray, *, rate: float, order: int | tuple = 1, axis: int = 0):
    """Time derivatives of a smooth (already filtered) signal from an interpolating quintic
    spline, run by run between NaN gaps.

    Parameters
    ----------
    x : ndarray, time along ``axis`` (any trailing shape, e.g. (n, 3) or (n, 3, 3))
    rate : float, Hz
    order : int 1–4, or a tuple of them (one spline fit serves them all)
    axis : int

    Returns
    -------
    ndarray like ``x`` (a tuple of them for a tuple ``order``), units of x per s**order; NaN
    where x is NaN and in runs shorter than 6 samples. Columns with the same gaps are fitted
    together. A spline rather than finite differences: for 6 Hz content at 100 Hz, central
    second differences err by (ωh)²/12 ≈ 1 % where the spline's error is negligible.
    """
    from scipy.interpolate import make_interp_spline
    orders = (order,) if isinstance(order, int) else tuple(order)
    x = np.moveaxis(np.asarray(x, float), axis, 0)
    n = x.shape[0]
    flat = x.reshape(n, -1)
    outs = [np.full(flat.shape, np.nan) for _ in orders]
    t = np.arange(n) / rate
    finite = np.isfinite(flat)
    groups: dict = {}
    for j in range(flat.shape[1]):
        groups.setdefault(finite[:, j].tobytes(), []).append(j)
    for key, cols in groups.items():
        ok = finite[:, cols[0]]
        for a, b in _runs(ok):
            if b - a < 6:
                continue
            spl = make_interp_spline(t[a:b], flat[a:b][:, cols], k=5)
            for o, out in zip(orders, outs):
                out[a:b, cols] = spl.derivative(o)(t[a:b])
    res = tuple(np.moveaxis(o.reshape(x.shape), 0, axis) for o in outs)
    return res[0] if isinstance(order, int) else res


@dataclass(frozen=True)
class FilterReport:
    """What :func:`lowpass` did: gaps filled (samples) and gaps left NaN, per channel."""
    filled: np.ndarray      # (channels,) samples filled by spline before filtering
    left_nan: np.ndarray    # (channels,) samples that stay NaN (gaps longer than the limit)


def lowpass(x: np.ndarray, *, rate: float, cutoff: float, order: int = 2, axis: int = 0,
            max_gap: float = 0.1, return_report: bool = False):
    """Zero-lag Butterworth low-pass filter (forward–backward), NaN-aware.

    Parameters
    ----------
    x : ndarray
        Signals, time along ``axis`` (e.g. markers (n_frames, n_markers, 3) in m).
    rate : float
        Sampling rate in Hz.
    cutoff : float
        Cut-off in Hz of the zero-lag filter. The forward–backward pass doubles the order, and
        the design cut-off is corrected so the −3 dB point of the combined filter lies at
        ``cutoff`` (Winter 2009).
    order : int
        Order of the single-pass Butterworth design (2: Winter's 4th-order zero-lag filter).
    max_gap : float
        Gaps up to this long (s) are filled by cubic spline before filtering and restored as
        NaN afterwards; longer gaps split the signal, and each part is filtered on its own.
    return_report : bool
        Also return a :class:`FilterReport`.

    Returns
    -------
    ndarray (same shape as ``x``), and the report if asked.
    """
    from scipy.interpolate import CubicSpline
    from scipy.signal import butter, sosfiltfilt

    x = np.asarray(x)
    if x.dtype != np.float32:          # float32 stays float32 (pressure films: half the memory)
        x = np.asarray(x, float)       # no copy when it is float64 already
    if not 0 < cutoff < rate / 2:
        raise ValueError(f"cutoff {cutoff} Hz must lie between 0 and the Nyquist frequency {rate / 2} Hz")
    # correction for the double pass (Winter 2009): each pass of an order-n Butterworth has
    # |H|² = 1/(1 + (ω/ω_d)^2n), so two passes give |H| = 1/(1 + (ω/ω_d)^2n); −3 dB at the
    # cut-off needs ω_d = ω_c / (√2 − 1)^(1/2n)
    c = (2 ** 0.5 - 1) ** (1 / (2 * order))
    wc = np.tan(np.pi * cutoff / rate) / c
    fc = np.arctan(wc) * rate / np.pi
    sos = butter(order, fc / (rate / 2), output="sos")
    moved = np.moveaxis(x, axis, 0)
    flat = moved.reshape(moved.shape[0], -1)
    filled = np.zeros(flat.shape[1], int)
    left = np.zeros(flat.shape[1], int)
    padlen = 3 * (2 * order + 1)
    nan_cols = np.isnan(flat).any(axis=0)
    limit = int(round(max_gap * rate))
    t = np.arange(flat.shape[0])
    # columns without gaps: one vectorised call (on the data as laid out when every column is
    # whole, without the gathering copies)
    full = ~nan_cols
    if full.all() and flat.shape[0] > padlen:
        out = sosfiltfilt(sos, flat, axis=0).astype(flat.dtype, copy=False)
    else:
        out = np.full_like(flat, np.nan)
        if full.any() and flat.shape[0] > padlen:
            out[:, full] = sosfiltfilt(sos, flat[:, full], axis=0)
    for j in np.flatnonzero(nan_cols):
        col = flat[:, j]
        bad = np.isnan(col)
        if bad.all():
            continue
        work = col.copy()
        keep_nan = np.zeros_like(bad)
        for a, b in _runs(bad):
            inner = a > 0 and b < len(col)
            if inner and b - a <= limit:
                continue
            keep_nan[a:b] = True
        fill = bad & ~keep_nan
        if fill.any():
            ok = ~bad
            work[fill] = CubicSpline(t[ok], col[ok])(t[fill])
            filled[j] = int(fill.sum())
        left[j] = int(keep_nan.sum())
        for a, b in _runs(~keep_nan):
            seg = work[a:b]
            if len(seg) > padlen:
                out[a:b, j] = sosfiltfilt(sos, seg)
            else:
                out[a:b, j] = seg                      # too short to filter: kept as measured
        out[bad & ~keep_nan, j] = np.nan               # gaps filled only for the filter
    res = np.moveaxis(out.reshape(moved.shape), 0, axis)
    if return_report:
        return res, FilterReport(filled=filled, left_nan=left)
    return res


def residual_cutoff(x: np.ndarray, *, rate: float, cutoffs=None, axis: int = 0) -> float:
    """Winter's residual analysis: the cut-off where the residual meets the noise line.

    The RMS residual between raw and filtered signals is computed over a range of cut-offs;
    a line fitted to its high-frequency (noise-dominated) part is extrapolated to 0 Hz, and
    the chosen cut-off is the lowest one whose residual falls to that intercept.

    Parameters
    ----------
    x : ndarray, time along ``axis`` (no NaN).
    rate : float, Hz.
    cutoffs : array-like of Hz, optional (default 1 Hz to 0.4 × Nyquist, in 0.5 Hz steps).
    """
    x = np.moveaxis(np.asarray(x, float), axis, 0).reshape(len(x), -1)
    if np.isnan(x).any():
        raise ValueError("residual_cutoff needs gap-free signals")
    fc = np.arange(1.0, 0.4 * rate / 2, 0.5) if cutoffs is None else np.asarray(cutoffs, float)
    res = np.array([np.sqrt(np.mean((x - lowpass(x, rate=rate, cutoff=f)) ** 2)) for f in fc])
    tail = fc >= fc[int(0.6 * len(fc))]
    slope, intercept = np.polyfit(fc[tail], res[tail], 1)
    below = np.flatnonzero(res <= intercept)
    return float(fc[below[0]] if below.size else fc[-1])


def resample(x: np.ndarray, *, rate: float, new_rate: float, axis: int = 0, t0: float = 0.0,
             new_t0: float | None = None, n_out: int | None = None, order: int = 5) -> np.ndarray:
    """Resample signals with a spline of ``order`` (3 or 5: quintic, as the pressure stage uses).

    Samples are at ``t0 + i / rate``; the output at ``new_t0 + k / new_rate`` (default: the
    same start, as many samples as fit). Outside the input range the output is NaN.
    """
    from scipy.interpolate import make_interp_spline

    x = np.moveaxis(np.asarray(x, float), axis, 0)
    n = x.shape[0]
    t = t0 + np.arange(n) / rate
    start = t0 if new_t0 is None else new_t0
    if n_out is None:
        n_out = int(np.floor((t[-1] - start) * new_rate + 1e-9)) + 1
    tn = start + np.arange(n_out) / new_rate
    spl = make_interp_spline(t, x, k=order, axis=0)
    y = spl(tn)
    y[(tn < t[0] - 1e-12) | (tn > t[-1] + 1e-12)] = np.nan
    return np.moveaxis(y, 0, axis)


def lag(signal: np.ndarray, reference: np.ndarray, *, rate: float, max_lag: float) -> tuple[float, float]:
    """Delay (s) of ``signal`` against ``reference`` by cross-correlation.

    Both are 1-D, same rate. A positive lag means ``signal`` happens later: ``signal(t) ≈
    reference(t − lag)``. The search is bounded to ±``max_lag`` and the peak refined by a
    parabola through its neighbours.

    Returns
    -------
    lag : float, s
    r : float
        Pearson correlation at the integer peak (overlapping parts).
    """
    a = np.nan_to_num(np.asarray(signal, float))
    b = np.nan_to_num(np.asarray(reference, float))
    k = int(np.ceil(max_lag * rate))
    corr = []
    for s in range(-k, k + 1):
        if s >= 0:
            x, y = a[s:], b[:len(a) - s] if len(b) >= len(a) - s else b
        else:
            x, y = a[:s], b[-s:]
        m = min(len(x), len(y))
        x, y = x[:m], y[:m]
        den = np.sqrt(((x - x.mean()) ** 2).sum() * ((y - y.mean()) ** 2).sum())
        corr.append(((x - x.mean()) * (y - y.mean())).sum() / den if den > 0 else 0.0)
    corr = np.array(corr)
    i = int(np.argmax(corr))
    shift = float(i - k)
    if 0 < i < len(corr) - 1:
        y0, y1, y2 = corr[i - 1], corr[i], corr[i + 1]
        d = y0 - 2 * y1 + y2
        if d < 0:
            shift += 0.5 * (y0 - y2) / d
    return shift / rate, float(corr[i])


# ------------------------------------------------------------------ stage

@dataclass(frozen=True)
class FilteredMarkers:
    """Result of the ``filtered_markers`` stage: the trial's markers low-passed."""
    markers: object          # gaitlab.trial.Markers
    cutoff_hz: float
    report: FilterReport
    max_gap_s: float = 0.1
    #: frames of each measured marker filled from its rigid cluster before the filter
    #: (:func:`gaitlab.tracking.fill_cluster_gaps`), (n_markers,); None: no cluster fill
    cluster_filled: np.ndarray | None = None

    def metrics(self) -> list[dict]:
        """``marker_filled_fraction``: marker samples bridged by spline for the filter;
        ``marker_gap_left_fraction``: samples in gaps longer than the limit, left NaN;
        ``marker_cluster_filled_fraction``: marker samples filled from their rigid cluster."""
        # over the measured markers' coordinates (the report's channels; landmarks derived
        # from them, e.g. for the IOR set, are not counted)
        n = self.markers.positions.shape[0] * len(self.report.filled)
        frac = lambda a: float(a.sum() / n) if n else 0.0  # noqa: E731
        rows = [dict(metric="marker_filled_fraction", unit="1", value=frac(self.report.filled)),
                dict(metric="marker_gap_left_fraction", unit="1", value=frac(self.report.left_nan))]
        if self.cluster_filled is not None:
            rows.append(dict(metric="marker_cluster_filled_fraction", unit="1",
                             value=frac(np.repeat(self.cluster_filled, 3))))
        return rows


def filtered_markers(trial, *, cutoff_hz: float = 6.0, max_gap_s: float = 0.1,
                     fill_clusters: bool = True) -> FilteredMarkers:
    """Stage: zero-lag low-pass of every marker.

    With ``fill_clusters`` (default), a gap of a marker in a rigid cluster of the trial's body
    model (:func:`gaitlab.body.rigid_clusters`) is first filled from the cluster's other
    markers, meeting the measured trajectory at both ends (:func:`gaitlab.tracking.fill_cluster_gaps`);
    the fill stays in the result, as it would after a rigid-body fill in the capture software.
    Any other gap up to ``max_gap_s`` is bridged by spline for the filter only and NaN again
    after it; longer ones stay NaN and split the signal. An IOR full-body marker set also gets
    the cluster model's landmark names (:func:`gaitlab.body.ior_landmarks`), which every later
    stage uses."""
    from dataclasses import replace
    from .body import ior_landmarks, rigid_clusters
    m = trial.markers
    counts = None
    if fill_clusters:
        from .tracking import fill_cluster_gaps
        m, counts = fill_cluster_gaps(m, rigid_clusters(m))
    pos, rep = lowpass(m.positions, rate=m.rate, cutoff=cutoff_hz, max_gap=max_gap_s, return_report=True)
    return FilteredMarkers(ior_landmarks(replace(m, positions=pos)), cutoff_hz, rep, max_gap_s, counts)
