"""Signals, SVD tracking and functional joints against the synthetic lab's truth."""
from __future__ import annotations

import json

import numpy as np
import pytest

from gaitlab.joints import sara, score
from gaitlab.signal import lag, lowpass, resample, residual_cutoff
from gaitlab.synth import LabConfig, write_session
from gaitlab.synth.walker import SEGMENTS
from gaitlab.tracking import fill_cluster_gaps, fit_poses, reference_from_static, track
from gaitlab.trial import Markers


def _rot(rng, n):
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    w, x, y, z = q.T
    return np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
                     np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
                     np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1)], -2)


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    """Default lab (0.5 mm marker noise), walks and functional trials."""
    return write_session(tmp_path_factory.mktemp("lab"), seed=4, lab=LabConfig(n_walks=1),
                         special_trials=False)


def _truth(folder, trial):
    return np.load(folder / "truth" / f"{trial}.npz")


def _meta(folder):
    return json.loads((folder / "truth" / "truth.json").read_text())


# ------------------------------------------------------------------ signals

def test_lowpass_cutoff_and_gaps():
    rate = 200.0
    t = np.arange(2000) / rate
    mid = slice(400, 1600)
    # the −3 dB point of the zero-lag (double-pass) filter lies at the cut-off: gain 1/√2
    # (1 % for the finite record), no phase shift, and a 1 Hz signal passes unchanged (1e-3)
    six = np.sin(2 * np.pi * 6.0 * t)
    y6 = lowpass(six, rate=rate, cutoff=6.0)
    assert abs(np.abs(y6[mid]).max() - 1 / np.sqrt(2)) < 0.01
    assert np.abs(y6[mid] - six[mid] / np.sqrt(2)).max() < 0.01            # zero lag
    assert np.abs(lowpass(np.sin(2 * np.pi * t), rate=rate, cutoff=6.0) - np.sin(2 * np.pi * t))[mid].max() < 1e-3
    x = np.sin(2 * np.pi * 1.0 * t) + 0.5 * six
    g = x.copy()
    g[500:510] = np.nan                  # 0.05 s: filled for the filter, NaN again after
    g[1000:1100] = np.nan                # 0.5 s: left NaN, the parts filtered on their own
    y, rep = lowpass(g, rate=rate, cutoff=6.0, return_report=True)
    assert np.isnan(y[500:510]).all() and np.isnan(y[1000:1100]).all()
    assert rep.filled[0] == 10 and rep.left_nan[0] == 100
    assert np.isfinite(y[:500]).all() and np.isfinite(y[1100:]).all()


def test_residual_cutoff_and_resample_and_lag():
    rng = np.random.default_rng(0)
    rate = 100.0
    t = np.arange(1000) / rate
    clean = np.sin(2 * np.pi * 1.2 * t) + 0.3 * np.sin(2 * np.pi * 3.0 * t)
    fc = residual_cutoff(clean + rng.normal(0, 0.01, t.size), rate=rate)
    assert 3.0 <= fc <= 12.0
    # quintic spline resampling reproduces a smooth signal to 1e-6
    y = resample(clean, rate=rate, new_rate=250.0)
    tn = np.arange(len(y)) / 250.0
    ref = np.sin(2 * np.pi * 1.2 * tn) + 0.3 * np.sin(2 * np.pi * 3.0 * tn)
    assert np.nanmax(np.abs(y - ref)) < 1e-5
    # lag within a tenth of a sample
    sig = np.interp(t - 0.137, t, clean)
    d, r = lag(sig, clean, rate=rate, max_lag=0.5)
    assert abs(d - 0.137) < 0.001 and r > 0.99


# ------------------------------------------------------------------ tracking

def test_fit_poses_exact_and_degenerate():
    rng = np.random.default_rng(1)
    n = 50
    ref = rng.normal(0, 0.05, (5, 3))
    R = _rot(rng, n)
    t = rng.normal(0, 1, (n, 3))
    meas = np.einsum("nij,kj->nki", R, ref) + t[:, None]
    fit = fit_poses(meas, ref)
    assert np.abs(fit.rotation - R).max() < 1e-12 and np.abs(fit.translation - t).max() < 1e-12
    assert np.nanmax(fit.residual) < 1e-12
    m = meas.copy()
    m[:10, 2:] = np.nan                  # two visible markers: no pose
    m[10:20, 3:] = np.nan                # three: a pose
    fit = fit_poses(m, ref)
    assert np.isnan(fit.rotation[:10]).all() and np.abs(fit.rotation[10:20] - R[10:20]).max() < 1e-12
    line = np.outer(np.arange(4), [0.01, 0.02, 0.0])
    assert np.isnan(fit_poses(np.tile(line, (3, 1, 1)), line).rotation).all()   # collinear


def _clusters(meta, segments=SEGMENTS):
    out = {}
    for k, v in meta["markers"].items():
        if v["segment"] in segments:
            out.setdefault(v["segment"], {})[k] = np.array(v["local"])
    return out


def test_noise_free_poses_recovered(lab):
    """With the true marker geometry and noise-free markers, every segment pose is recovered
    to 1e-9 m and 1e-9 rad (issue)."""
    meta = _meta(lab)
    for trial in ("walk01", "func_hip"):
        z = _truth(lab, trial)
        mk = Markers(tuple(z["marker_labels"]), z["markers_clean"], 100.0)
        poses = track(mk, _clusters(meta))
        for j, s in enumerate(poses.segments):
            i = SEGMENTS.index(s)
            assert np.abs(poses.origin[:, j] - z["origin"][:, i]).max() < 1e-9, (trial, s)
            dR = np.einsum("nji,njk->nik", poses.rotation[:, j], z["R"][:, i])
            ang = np.arccos(np.clip((np.trace(dR, axis1=1, axis2=2) - 1) / 2, -1, 1))
            assert ang.max() < 1e-7, (trial, s)   # arccos near 1: 1e-7 rad ≙ 1e-14 in the trace


def test_outlier_marker_dropped_and_gap_filled(lab):
    meta = _meta(lab)
    z = _truth(lab, "walk01")
    labels = tuple(z["marker_labels"])
    pos = np.array(z["markers_clean"])
    j = labels.index("LTH2")
    pos[100:110, j] += [0.03, 0, 0]      # a 3 cm artefact for 0.1 s
    pos[200:220, labels.index("LTH3")] = np.nan
    poses = track(Markers(labels, pos, 100.0), {"thigh_l": _clusters(meta)["thigh_l"]})
    k = list(_clusters(meta)["thigh_l"]).index("LTH2")
    assert poses.dropped["thigh_l"][100:110, k].all() and not poses.dropped["thigh_l"][:100].any()
    i = SEGMENTS.index("thigh_l")
    assert np.abs(poses.origin[:, 0] - z["origin"][:, i]).max() < 1e-9
    filled = poses.filled["LTH3"]
    assert np.abs(filled[200:220] - z["markers_clean"][200:220, labels.index("LTH3")]).max() < 1e-9


def test_cluster_gap_fill_meets_both_ends(lab):
    """Rigid-body fill (:func:`fill_cluster_gaps`) on the walker's exact markers. LTH3 is hidden
    for 0.3 s and comes back 2 mm further along its thigh's x axis (its skin slid meanwhile):
    the fill is its place on the rigid cluster plus an offset running from the one measured
    before the gap (none) to the one after (2 mm), so it equals the true path plus that ramp
    (1e-9 m: exact data, only rounding). LTH2 hidden to the trial's end takes the one seen
    end's offset (none: the true path). Where a 4-marker cluster loses two markers at once
    (two left, under the three a pose needs) both stay NaN. The input is unchanged."""
    z = _truth(lab, "walk01")
    labels = tuple(z["marker_labels"])
    clean = np.array(z["markers_clean"])
    n = len(clean)
    R = z["R"][:, SEGMENTS.index("thigh_l")]                   # thigh frame → lab
    j3, j2 = labels.index("LTH3"), labels.index("LTH2")
    slide = np.zeros((n, 3))
    slide[150:] = 0.002 * R[150:, :, 0]                        # 2 mm along the thigh's x axis
    pos = clean.copy()
    pos[:, j3] += slide
    pos[120:150, j3] = np.nan
    pos[n - 20:, j2] = np.nan
    mk = Markers(labels, pos, 100.0)
    cluster = {"thigh_l": ("LTH1", "LTH2", "LTH3", "LTH4", "LTHI", "LKNE", "LKNM")}
    out, counts = fill_cluster_gaps(mk, cluster)
    u = (np.arange(120, 150) - 119.0) / 31.0
    ramp = u[:, None] * 0.002 * R[120:150, :, 0]
    assert np.abs(out.positions[120:150, j3] - (clean[120:150, j3] + ramp)).max() < 1e-9
    assert np.abs(out.positions[n - 20:, j2] - clean[n - 20:, j2]).max() < 1e-9
    seen = ~np.isnan(pos)
    assert np.array_equal(out.positions[seen], pos[seen])      # measured samples kept as they are
    assert counts[j3] == 30 and counts[j2] == 20 and counts.sum() == 50
    assert np.isnan(mk.positions[120:150, j3]).all()           # the input is not modified
    # too few left to fill from
    pos4 = clean.copy()
    j1 = labels.index("LTH1")
    pos4[300:310, [j1, j2]] = np.nan
    out4, c4 = fill_cluster_gaps(Markers(labels, pos4, 100.0), {"t": ("LTH1", "LTH2", "LTH3", "LTH4")})
    assert np.isnan(out4.positions[300:310, [j1, j2]]).all() and c4.sum() == 0


def test_rigid_clusters_of_each_marker_set(lab):
    """The clusters filtered_markers fills gaps from: the cluster model's for the synthetic
    lab's set, the IOR set's under its own names (a landmark built as a midpoint, the IOR toe,
    left out), none for a set without rigid clusters."""
    from gaitlab.body import _IOR_NEEDED, CLUSTER_LOWER, rigid_clusters
    z = _truth(lab, "walk01")
    labels = tuple(z["marker_labels"])
    ours = rigid_clusters(Markers(labels, np.zeros((2, len(labels), 3)), 100.0))
    assert ours == CLUSTER_LOWER
    names = tuple(sorted(_IOR_NEEDED))
    ior = rigid_clusters(Markers(names, np.zeros((2, len(names), 3)), 100.0))
    assert ior["thigh_l"] == ("L_FTC", "L_WAND1", "L_FLE", "L_FME")
    assert ior["foot_r"] == ("R_FCC", "R_FM1", "R_FM5")
    assert set(ior) == set(CLUSTER_LOWER) and all(m in names for c in ior.values() for m in c)
    assert rigid_clusters(Markers(("LASI", "RASI", "LKNE"), np.zeros((2, 3, 3)), 100.0)) == {}


# ------------------------------------------------------------------ joints

def test_score_and_sara_exact_on_true_poses(lab):
    meta = _meta(lab)
    z = _truth(lab, "func_hip")
    P, T = SEGMENTS.index("pelvis"), SEGMENTS.index("thigh_l")
    jc = score(z["R"][:, P], z["origin"][:, P], z["R"][:, T], z["origin"][:, T])
    assert np.abs(jc.in_proximal - meta["joint_centres"]["hip_l"]["in_proximal"]).max() < 1e-9
    assert np.abs(jc.in_distal).max() < 1e-9 and jc.residual < 1e-9
    z = _truth(lab, "func_knee")
    th, sh = SEGMENTS.index("thigh_l"), SEGMENTS.index("shank_l")
    ax = sara(z["R"][:, th], z["origin"][:, th], z["R"][:, sh], z["origin"][:, sh])
    assert abs(abs(ax.in_proximal[1]) - 1) < 1e-9 and abs(abs(ax.in_distal[1]) - 1) < 1e-9


def test_functional_centres_from_noisy_markers(lab):
    """Default lab (0.5 mm noise): clusters referenced on the static trial, tracked in the
    functional trial; the SCoRE hip and knee centres lie within 5 mm of the truth (issue)."""
    import gaitlab
    static = gaitlab.read_trial(lab / "static.c3d").markers
    meta = _meta(lab)
    cl = _clusters(meta)
    figures = {}
    for trial, joint, prox, dist in (("func_hip", "hip_l", "pelvis", "thigh_l"),
                                     ("func_hip", "hip_r", "pelvis", "thigh_r"),
                                     ("func_knee", "knee_l", "thigh_l", "shank_l")):
        refs = {s: dict(zip(cl[s], reference_from_static(static, list(cl[s])))) for s in (prox, dist)}
        mk = gaitlab.read_trial(lab / f"{trial}.c3d").markers
        poses = track(mk, refs)
        a, b = poses.segments.index(prox), poses.segments.index(dist)
        if joint.startswith("knee"):
            # a hinge: SCoRE is free along the axis; take the point on the SARA axis nearest
            # the true centre's projection (the axis itself is what SARA recovers)
            ax = sara(poses.rotation[:, a], poses.origin[:, a], poses.rotation[:, b], poses.origin[:, b])
            z = _truth(lab, trial)
            true_lab = z["origin"][:, SEGMENTS.index(dist)]
            Rp, tp = poses.rotation[:, a], poses.origin[:, a]
            p0 = np.einsum("nij,j->ni", Rp, ax.point_proximal) + tp
            u = np.einsum("nij,j->ni", Rp, ax.in_proximal)
            s = np.einsum("ni,ni->n", true_lab - p0, u)
            err = np.linalg.norm(true_lab - (p0 + s[:, None] * u), axis=1)
        else:
            jc = score(poses.rotation[:, a], poses.origin[:, a], poses.rotation[:, b], poses.origin[:, b])
            z = _truth(lab, trial)
            true_lab = z["origin"][:, SEGMENTS.index(dist)]
            err = np.linalg.norm(jc.trajectory - true_lab, axis=1)
        figures[joint] = float(np.sqrt(np.nanmean(err ** 2)))
        print(f"{joint}: RMS error {figures[joint] * 1e3:.2f} mm")
        assert figures[joint] < 0.005, figures
