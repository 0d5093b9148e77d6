"""Gait events, plate-to-foot assignment and spatiotemporal metrics against the synthetic truth
and Vicon's ANALYSIS values."""
from __future__ import annotations

import csv

import numpy as np
import pytest

import gaitlab
from gaitlab.events import gait_events, plate_contacts
from gaitlab.signal import filtered_markers
from gaitlab.synth import LabConfig, write_session


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    return write_session(tmp_path_factory.mktemp("ev"), seed=6, special_trials=False,
                         lab=LabConfig(n_walks=1, marker_noise=0.0, plate_noise=0.0, gap_markers=0))


def test_plate_contacts_interpolate():
    rate = 1000.0
    t = np.arange(1000) / rate
    fz = np.clip(2000 * (t - 0.2), 0, None) * (t < 0.7)        # ramps from 0 N at 0.2 s
    [(on, off)] = plate_contacts(fz, rate=rate, extrapolate=False)
    assert abs(on - 0.21) < 1e-9 and abs(off - 0.6995) < 6e-4  # the 20 N crossings
    [(on, off)] = plate_contacts(fz, rate=rate)
    assert abs(on - 0.2) < 1e-9                                  # extrapolated to zero force
    assert plate_contacts(np.where((t > 0.1) & (t < 0.15), 500.0, 0.0), rate=rate, min_contact=0.1) == []


def test_plate_events_within_one_sample(clean):
    """Noise-free: strikes and offs from the plates lie within one marker sample (10 ms) of the
    true events; each contact goes to the right foot with confidence > 0.8."""
    t = gaitlab.read_trial(clean / "walk01.c3d")
    g = gait_events(t, filtered_markers(t), use_c3d_events=False)
    z = np.load(clean / "truth" / "walk01.npz")
    assert len(g.contacts) == 3 and not any(c["flagged"] for c in g.contacts)
    for c in g.contacts:
        assert c["confidence"] > 0.8
        strikes = z[f"event_{c['side']}_foot_strike"]
        offs = z[f"event_{c['side']}_foot_off"]
        assert np.abs(strikes - c["strike"]).min() < 0.01
        assert np.abs(offs - c["off"]).min() < 0.01


def test_detected_spatiotemporal_matches_truth(clean):
    """With the detected events (plates, and Zeni calibrated on them), walking speed, cadence,
    stride, step length and width equal truth_metrics.csv within 0.5 % (issue) in every cycle.
    Stance and double-support percentages do too in cycles whose events the plates timed; in
    cycles timed by Zeni's method they are within 2 percentage points (its foot-off bias left
    after the calibration, about one sample; the note gives the figure)."""
    t = gaitlab.read_trial(clean / "walk01.c3d")
    g = gait_events(t, filtered_markers(t), use_c3d_events=False)
    got = {(r["side"], r["cycle"], r["metric"]): r["value"] for r in g.spatiotemporal}
    truth = {(r["side"], int(r["cycle"]), r["metric"]): float(r["value"])
             for r in csv.DictReader(open(clean / "truth" / "truth_metrics.csv"))
             if r["trial"] == "walk01" and r["cycle"]}
    common = set(got) & set(truth)
    assert len(common) >= 28
    plate_times = [x for c in g.contacts for x in (c["strike"], c["off"])]
    strikes = {s: g.events.of("foot_strike", s) for s in ("left", "right")}
    for k in common:
        side, cycle, metric = k
        if metric.endswith("_percent"):
            t0, t1 = strikes[side][cycle - 1], strikes[side][cycle]
            inside = [e for e in g.events.times if t0 <= e <= t1]
            by_plates = all(np.abs(np.array(plate_times) - e).min() < 1e-9 for e in inside)
            if by_plates:
                assert abs(got[k] / truth[k] - 1) < 0.005, (k, got[k], truth[k])
            else:
                assert abs(got[k] - truth[k]) < 2.0, (k, got[k], truth[k])
        else:
            assert abs(got[k] / truth[k] - 1) < 0.005, (k, got[k], truth[k])


def test_treadmill_spatiotemporal_on_the_belt(tmp_path):
    """On the split-belt treadmill (default noise) the stance heels give the belt's speed
    (``treadmill_belt_speed`` within 0.5 % of the walker's 1.25 m/s; measured 0.03 %), and
    walking speed, stride and step length, taken on the belt, equal truth_metrics.csv within
    0.5 % (issue) in every cycle (measured ≤ 0.10 %): in the lab the heel barely moves from
    strike to strike, and those figures were ~0. Overground no belt speed is reported
    (the stance heels' speed there is a few mm/s of noise, under GROUND_STILL_M_S)."""
    from gaitlab.events import GROUND_STILL_M_S
    d = write_session(tmp_path / "tm", seed=6, treadmill=True, special_trials=False, lab=LabConfig(n_walks=1))
    t = gaitlab.read_trial(d / "walk01.c3d")
    g = gait_events(t, filtered_markers(t))
    rows = {r["metric"]: r["value"] for r in g.metrics() if "side" not in r}
    assert rows["treadmill_belt_speed"] == pytest.approx(1.25, rel=0.005)
    got = {(r["side"], r["cycle"], r["metric"]): r["value"] for r in g.spatiotemporal}
    truth = {(r["side"], int(r["cycle"]), r["metric"]): float(r["value"])
             for r in csv.DictReader(open(d / "truth" / "truth_metrics.csv"))
             if r["trial"] == "walk01" and r["cycle"]}
    keys = [k for k in set(got) & set(truth) if k[2] in ("walking_speed", "stride_length", "step_length")]
    assert len(keys) >= 12 and min(truth[k] for k in keys) > 0.5
    errs = {k: got[k] / truth[k] - 1 for k in keys}
    print("treadmill belt speed", round(rows["treadmill_belt_speed"], 4), "worst length/speed error (%)",
          round(100 * max(abs(e) for e in errs.values()), 3))
    assert max(abs(e) for e in errs.values()) < 0.005
    og = write_session(tmp_path / "og", seed=6, special_trials=False, lab=LabConfig(n_walks=1))
    t = gaitlab.read_trial(og / "walk01.c3d")
    g = gait_events(t, filtered_markers(t))
    assert g.ground_velocity == 0.0 and GROUND_STILL_M_S <= 0.1
    assert "treadmill_belt_speed" not in {r["metric"] for r in g.metrics()}


@pytest.mark.shared_data
def test_plugin_gait_spatiotemporal(data):
    """gait-raw.c3d (no events in the file): events from its two plates and Zeni's method
    calibrated on them; walking speed, stride length and cadence within 3 % of gait-pig's
    ANALYSIS values per side, and the right step length too. The left step length is 8.9 %
    short: Vicon's two step lengths add up to 1.34 m, more than either of its strides (1.31,
    1.27 m), so they are not measured on one cycle; no marker gives its 0.689 m (note)."""
    t = gaitlab.read_trial(data / "c3d" / "plugin_gait" / "gait-raw.c3d")
    g = gait_events(t, filtered_markers(t))
    assert g.source == "detected" and len(g.contacts) == 2
    mean = {}
    for r in g.spatiotemporal:
        mean.setdefault((r["side"], r["metric"]), []).append(r["value"])
    ref = {("left", "stride_length"): 1.30535, ("right", "stride_length"): 1.27143,
           ("left", "walking_speed"): 1.37405, ("right", "walking_speed"): 1.31926,
           ("left", "cadence"): 120 * 1.05263, ("right", "cadence"): 120 * 1.03761,   # Vicon: strides/s
           ("right", "step_length"): 0.65075}
    for k, v in ref.items():
        assert abs(np.mean(mean[k]) / v - 1) < 0.03, (k, np.mean(mean[k]), v)
    # Vicon marks plate events at a force threshold; gaitlab's threshold crossings (without the
    # extrapolation to zero force it uses by default) agree with the ones stored in gait-pig
    # within one sample (20 ms at 50 Hz; measured ≤ 6 ms)
    pig = gaitlab.read_trial(data / "c3d" / "plugin_gait" / "gait-pig.c3d")
    for c in g.contacts:
        fp = t.force_plates[c["plate"] - 1]
        [(on, off)] = plate_contacts(fp.force[:, 2], rate=fp.rate, t0=fp.first_sample_time, extrapolate=False)
        assert np.abs(pig.events.of("foot_strike", c["side"]) - on).min() < 0.01
        assert np.abs(pig.events.of("foot_off", c["side"]) - off).min() < 0.01
