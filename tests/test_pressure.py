"""Pressure films: conditioning, synchronisation and calibration against the synthetic lab's
known lag and gain, regions (whole-trial labelling against the plain breadth-first search),
contact elements, and the real Tekscan file."""
from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

import gaitlab
from gaitlab.forceplates import wrenches
from gaitlab.io.session import read_session
from gaitlab.io.tekscan import inspect_pressure, read_pressure
from gaitlab.pressure import (bfs_regions, condition, contact_elements, film_coordinates, name_regions, regions,
                              trial_regions)
from gaitlab.signal import filtered_markers
from gaitlab.synth import LabConfig, write_session


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    return write_session(tmp_path_factory.mktemp("pr"), seed=3, lab=LabConfig(n_walks=1), special_trials=False)


@pytest.fixture(scope="module")
def walk(folder):
    d = folder
    spec = [t for t in read_session(d).trials if t.name == "walk01"][0]
    t = gaitlab.read_trial(spec.file)
    t = replace(t, pressure={side: read_pressure(p, side=side) for side, p in spec.pressure.items()})
    return t, json.loads((d / "truth" / "truth.json").read_text())


def test_regions_equal_plain_bfs(walk):
    """The whole-trial labelling (one scipy.ndimage call) gives, frame by frame, exactly the
    regions — same sensels, same order — of the plain breadth-first search."""
    t, _ = walk
    f = t.pressure["left"]
    v = condition(f.values, f.mask, rate=f.rate)
    lab, count = regions(v)
    assert count.max() >= 3
    for k in range(v.shape[0]):
        assert np.array_equal(lab[k], bfs_regions(v[k])), k
    rng = np.random.default_rng(1)                     # and on noise, where regions are many
    noisy = rng.gamma(0.3, 1e4, (5, 30, 12))
    lab2, _ = regions(noisy)
    for k in range(5):
        assert np.array_equal(lab2[k], bfs_regions(noisy[k]))


def _plain_trial_regions(values, min_share=0.01):
    """Reference for `trial_regions`: each frame's plain BFS regions, joined across frames
    wherever two share a sensel (a plain union–find), small ones dropped, by decreasing load."""
    n, R, C = values.shape
    parent = list(range(R * C))

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a
    used = np.zeros(R * C, bool)
    for k in range(n):
        lab = bfs_regions(values[k]).ravel()
        for j in range(1, lab.max() + 1):
            cells = np.flatnonzero(lab == j)
            used[cells] = True
            for c in cells[1:]:
                parent[find(c)] = find(cells[0])
    root = np.array([find(c) if used[c] else -1 for c in range(R * C)])
    load = values.sum(axis=0).ravel()
    total = load[root >= 0].sum()
    groups = [g for g in set(root) - {-1} if load[root == g].sum() >= min_share * total]
    out = np.zeros(R * C, int)
    for k, g in enumerate(sorted(groups, key=lambda g: -load[root == g].sum()), start=1):
        out[root == g] = k
    return out.reshape(R, C)


def test_trial_regions_equal_frame_bfs_joined(walk):
    """The whole-trial regions (one labelling, one graph) equal each frame's plain BFS regions
    joined across frames by shared sensels — on the synthetic film and on gamma noise."""
    t, _ = walk
    f = t.pressure["left"]
    v = condition(f.values, f.mask, rate=f.rate)
    assert np.array_equal(trial_regions(v), _plain_trial_regions(v))
    noisy = np.random.default_rng(2).gamma(0.3, 1e4, (8, 30, 12))
    noisy[3] = 0.0                                       # an unloaded frame
    assert np.array_equal(trial_regions(noisy), _plain_trial_regions(noisy))


def test_spatial_smoothing_equals_ndimage():
    """The separable matrix form of the smoothing equals scipy.ndimage's Gaussian (σ 0.5
    sensel, zero padding) normalised by the smoothed mask, to float32 rounding (1e-6 of the
    range); sensels outside the mask stay 0."""
    from scipy.ndimage import gaussian_filter
    rng = np.random.default_rng(4)
    mask = np.zeros((60, 20), bool)
    mask[3:57, 2:18] = True
    mask[40:50, 2:6] = False                              # a notch, as an insole's outline has
    vals = rng.gamma(1.0, 5e4, (40, 60, 20))
    x = np.where(mask, vals, 0.0)
    w = gaussian_filter(mask.astype(float), 0.5, mode="constant")
    ref = np.where(mask, gaussian_filter(x, (0, 0.5, 0.5), mode="constant") / np.where(mask, w, 1.0), 0.0)
    got = condition(vals, mask, rate=100.0, cutoff_hz=None, noise_floor=-np.inf)
    assert np.abs(got - ref).max() < 1e-6 * ref.max()
    assert np.all(got[:, ~mask] == 0)


def test_film_synchronised_calibrated_and_cut(walk, folder):
    """Default noise: the film's lag within one motion-capture frame of the truth (issue); the
    median raw/plate ratio within 1 % of the film's gain; calibrated totals equal the foot's
    plate force to 1e-9 where it stood on a plate (issue); the four true regions found and named;
    ten contact elements (4 heel, 4 forefoot, 1 hallux, 1 toes); the vertical force rebuilt from
    them within 5 % body weight RMS of the truth over the whole walk (issue)."""
    t, meta = walk
    w = wrenches(t, filtered_markers(t))
    ce = contact_elements(t, w)
    truth = meta["films"]["walk01"]
    assert set(ce.films) == {"left", "right"}
    for side, f in ce.films.items():
        print(f"{side}: lag {f.lag:.4f} s (truth {truth['lag_s']}), r {f.sync_r:.4f}, ratio {f.calibration_ratio:.4f} "
              f"(gain {truth['gain']}), total error {f.total_error:.1e}; regions {[r['name'] for r in f.regions]}")
        assert abs(f.lag - truth["lag_s"]) < 0.01
        assert f.sync_r > 0.98
        assert abs(f.calibration_ratio / truth["gain"] - 1) < 0.01
        assert f.total_error < 1e-9
        assert sorted(r["name"] for r in f.regions) == ["forefoot", "hallux", "heel", "toes"]
        assert sorted(f.elements.region) == sorted(["heel"] * 4 + ["forefoot"] * 4 + ["hallux", "toes"])
        assert f.elements.force.shape == (len(w.time), 10)
    rows = {(r["side"], r["metric"]) for r in ce.metrics()}
    assert ("left", "film_lag") in rows and ("right", "contact_area_heel") in rows
    # the vertical force rebuilt from the elements over the whole walk, steps off the plates
    # included (there the film's reading over its median gain), against the exact foot force
    z = np.load(folder / "truth" / "walk01.npz")
    bw = meta["subject"]["mass_kg"] * 9.81
    for side, f in ce.films.items():
        true = np.nan_to_num(z[f"foot_force_{side}"][:, 2])
        est = f.elements.force.sum(axis=1)
        covered = np.isfinite(est)                        # the film starts 0.137 s late
        assert covered.mean() > 0.9
        rms = np.sqrt(np.mean((est[covered] - true[covered]) ** 2)) / bw
        print(f"{side}: element-sum Fz RMS error {100 * rms:.2f} % BW")
        assert rms < 0.05


def test_region_names_follow_the_synthetic_layout(walk):
    """Region centroids map onto the synthetic layout's region centres (film → foot transform
    of the truth) within 1 cm."""
    t, meta = walk
    f = t.pressure["left"]
    v = condition(f.values, f.mask, rate=f.rate)
    xy = film_coordinates(f.shape, f.pitch)
    labels = trial_regions(v)
    names = name_regions(labels, xy, side="left")
    T = np.array(meta["film_layout"]["left"]["film_to_foot"])
    for k, name in names.items():
        load = v.sum(axis=0) * (labels == k)
        c = (xy * load[..., None]).sum(axis=(0, 1)) / load.sum()
        foot = T[:2, :2] @ c + T[:2, 2]
        true = np.array(meta["film_layout"]["left"]["regions"][name])
        assert np.linalg.norm(foot - true) < 0.01, (name, foot, true)


@pytest.mark.shared_data
def test_real_tekscan_regions(data):
    """The real F-Scan film: `inspect --json` reports regions with areas and peak pressures.
    Heel and forefoot show apart in loaded frames (heel strike, push-off); in mid-stance the
    foot is one connected region (named by its centroid, midfoot); the toes stay joined to the
    forefoot at 1 % of the maximum in all but a frame (figures in the note)."""
    info = inspect_pressure(data / "pressure" / "tekscan_FrasP01L.asf")
    reg = {r["name"]: r for r in info["regions"]}
    print(info["regions"])
    assert {"heel", "forefoot"} <= set(reg)
    for r in reg.values():
        assert 0 < r["contact_area_m2"] < 0.02 and 0 < r["peak_pressure_pa"] <= info["peak_pressure_pa"]
    assert reg["heel"]["frames_loaded"] > 10 and reg["forefoot"]["frames_loaded"] > 10


def test_register_2d_recovers_a_known_placement():
    """Closed-form planar registration: exact for noise-free points, proper rotation."""
    from gaitlab.pressure import register_2d
    a = np.array([[0.03, 0.0], [0.17, 0.025], [0.17, -0.025]])
    th = np.radians(-4.0)
    R = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    T, res = register_2d(a, a @ R.T + [0.01, -0.004])
    assert np.allclose(T[:2, :2], R, atol=1e-12) and np.allclose(T[:2, 2], [0.01, -0.004], atol=1e-12) and res < 1e-12


def test_three_point_calibration_and_film_cop(folder, tmp_path):
    """The pipeline's session calibration registers the calibration films' three spots to the
    floor markers: the film-to-foot transform within 2 mm (over the insole) and 1° of the truth
    at default marker noise (issue); in the walks, the film's COP, carried through that
    transform and the tracked foot, follows the plate's COP (RMS under 1 cm)."""
    import csv
    from gaitlab.pipeline import run
    run(folder, tmp_path / "out")
    [manifest] = list((tmp_path / "out").rglob("manifest.json"))
    cal = json.loads(manifest.read_text())["calibration"]["film_to_foot"]
    truth = json.loads((folder / "truth" / "truth.json").read_text())["film_layout"]
    uv = np.array([[0.02, 0.0], [0.15, 0.03], [0.28, -0.03], [0.28, 0.03]])     # over the insole
    for side in ("left", "right"):
        T, Tt = np.array(cal[side]["transform"]), np.array(truth[side]["film_to_foot"])
        d = (uv @ T[:2, :2].T + T[:2, 2]) - (uv @ Tt[:2, :2].T + Tt[:2, 2])
        ang = np.degrees(np.arctan2(T[1, 0], T[0, 0]) - np.arctan2(Tt[1, 0], Tt[0, 0]))
        print(f"{side}: residual {cal[side]['residual_m'] * 1e3:.2f} mm, point errors "
              f"{np.round(1e3 * np.linalg.norm(d, axis=1), 2)} mm, angle {ang:+.3f} deg")
        assert np.linalg.norm(d, axis=1).max() < 0.002 and abs(ang) < 1.0
    rows = [r for r in csv.DictReader(open(manifest.parent / "metrics.csv")) if r["metric"] == "film_cop_error_rms"]
    assert len(rows) == 2 and all(float(r["value"]) < 0.01 for r in rows)
