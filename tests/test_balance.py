"""Balance: whole-body angular momentum and the momentum balance against the walker's exact
states; the balance_metrics stage (WBAM ranges, RCOF, placement limits, margin of stability,
recovery, slips) against the synthetic truth with default noise; RCOF and margins on real files."""
from __future__ import annotations

import csv
import json
from dataclasses import replace

import numpy as np
import pytest

import gaitlab
from gaitlab.balance import (angular_momentum, balance_metrics, momentum_balance, placement_limit_frontal,
                             placement_limit_sagittal, rcof, rcof_peaks, recovery_band_floor, recovery_cycles,
                             rolling_radius)
from gaitlab.dynamics import SegmentState, joint_loads
from gaitlab.events import gait_events
from gaitlab.forceplates import wrenches
from gaitlab.joints import joint_angles, joint_centres
from gaitlab.signal import filtered_markers
from gaitlab.synth import LabConfig, write_session
from gaitlab.synth.walker import SEGMENTS
from gaitlab.tracking import segment_poses


#: markers and plates low-passed at this cut-off for the body's dynamics in the default-noise
#: tests (``[joint_loads] cutoff_hz``): over seeds 3–8 (36 cycles per plane) the WBAM ranges
#: come out sagittal −1.8…+1.1 %, transverse −4.1…+2.5 % and frontal −1.5…+3.8 % of the
#: truth's, every cycle within #7's 5 %. At 10 Hz (the cut-off until stop 32) the frontal ones
#: are −0.4…+6.7 % (4 beyond 5 %: noise on a person-sized range errs it upwards), at 6 Hz the
#: transverse ones −6.0…−0.3 % (5 beyond: the filter takes 3.5–3.7 % noise-free)
BODY_CUTOFF_HZ = 8.0


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    """A whole synthetic session (walk, perturbation, slip) with the lab's default noise."""
    return write_session(tmp_path_factory.mktemp("bal"), seed=3, lab=LabConfig(n_walks=1))


@pytest.fixture(scope="module")
def noisy_walk(session):
    """The balance stage on the default-noise session's walk01, body dynamics at
    :data:`BODY_CUTOFF_HZ`: (balance, metric rows, gait events, joint loads, filtered markers)."""
    return _run(session, "walk01", "walk", cutoff_hz=BODY_CUTOFF_HZ)


def _wbam_range_errors(z, meta, rows, g) -> dict:
    """plane → relative errors of the per-cycle ``wbam_range_{plane}`` rows against the range of
    the truth's H over the same cycle (between the detected foot strikes)."""
    m, h = meta["subject"]["mass_kg"], meta["subject"]["height_m"]
    tt = z["time"]
    Ht = z["H"] / (m * h * np.sqrt(9.81 * h))
    errs = {}
    for (side, c, metric), v in rows.items():
        if metric.startswith("wbam_range_"):
            plane = metric.rsplit("_", 1)[1]
            fs = g.events.of("foot_strike", side)
            sel = (tt >= fs[c - 1]) & (tt <= fs[c])
            true = np.ptp(Ht[sel, {"frontal": 0, "sagittal": 1, "transverse": 2}[plane]])
            errs.setdefault(plane, []).append(v / true - 1)
    return errs


def _truth(session, name):
    return np.load(session / "truth" / f"{name}.npz"), json.loads((session / "truth" / "truth.json").read_text())


def _states(z, meta):
    out = {}
    for i, seg in enumerate(SEGMENTS):
        sp = meta["segment_parameters"][seg]
        out[seg] = SegmentState(sp["mass"], np.array(sp["inertia"]), z["R"][:, i], z["seg_com"][:, i],
                                z["seg_com_acc"][:, i], z["omega"][:, i], z["alpha"][:, i], z["origin"][:, i],
                                z["seg_com_vel"][:, i])
    return out


def _ground(z):
    out = {}
    for side in ("left", "right"):
        free = np.zeros_like(z[f"foot_force_{side}"])
        free[:, 2] = z[f"foot_free_moment_{side}"]
        out[side] = (z[f"foot_force_{side}"], free, z[f"foot_cop_{side}"])
    return out


def test_angular_momentum_and_momentum_balance_on_exact_states(session):
    """Exact states: H from gaitlab.balance equals the walker's within 1e-6 of its range (issue),
    and so does each segment's contribution; the ground's moment about the COM,
    Σ (COP − COM) × F + T, equals the exact dH/dt to rounding (the momentum balance), and the
    spline derivative of H used on measured data agrees with it to 0.5 % of its range (RMS)."""
    z, meta = _truth(session, "walk01")
    am = angular_momentum(_states(z, meta))
    rng = np.ptp(z["H"], axis=0)
    assert (np.abs(am.H - z["H"]).max(axis=0) < 1e-6 * rng).all()
    for i, seg in enumerate(SEGMENTS):
        assert np.abs(am.contributions[seg] - z["H_seg"][:, i]).max() < 1e-6 * rng.max()
    assert np.abs(am.com - z["com"]).max() < 1e-12
    dH, tau = momentum_balance(am.H, am.com, _ground(z), rate=1 / np.diff(z["time"]).mean())
    drange = np.ptp(z["dH"], axis=0)
    rms = np.sqrt(np.mean((dH - z["dH"])[5:-5] ** 2, axis=0)) / drange
    print("momentum balance on exact data: max |tau - dH| / range", (np.abs(tau - z["dH"]).max(axis=0) / drange),
          "spline dH: max", (np.abs(dH - z["dH"])[5:-5].max(axis=0) / drange), "rms", rms)
    assert (np.abs(tau - z["dH"]).max(axis=0) < 1e-9 * drange).all()
    # the spline derivative of H sampled at 100 Hz: the walker's dH/dt has sharp features at
    # heel strike (measured: max error 0.7–1.4 % of the range, RMS 0.1–0.3 %)
    assert (rms < 0.005).all()


def _run(session, name, kind, cutoff_hz=None, marker_cutoff_hz=6.0):
    meta = json.loads((session / "truth" / "truth.json").read_text())
    t = gaitlab.read_trial(session / f"{name}.c3d", kind=kind)
    s = meta["subject"]
    t = replace(t, subject=replace(t.subject, mass=s["mass_kg"], height=s["height_m"], sex=s["sex"]))
    fm = filtered_markers(t, cutoff_hz=marker_cutoff_hz)
    w = wrenches(t, fm)
    g = gait_events(t, fm, w)
    jc = joint_centres(t, fm, segment_poses(t, fm))
    jl = joint_loads(t, fm, jc, w, g, cutoff_hz=cutoff_hz)
    b = balance_metrics(t, fm, w, g, jl, joint_angles(t, jc, g))
    rows = {(r.get("side", ""), r.get("cycle", ""), r["metric"]): r["value"] for r in b.metrics()}
    return b, rows, g, jl, fm


@pytest.fixture(scope="module")
def quiet(tmp_path_factory):
    """One walk in a noise-free lab (no marker or plate noise, no gaps)."""
    return write_session(tmp_path_factory.mktemp("quiet"), seed=5, special_trials=False,
                         lab=LabConfig(n_walks=1, marker_noise=0.0, plate_noise=0.0, gap_markers=0))


def test_rcof_peaks_skip_a_wiggle_on_the_falling_transient():
    """The loading peak is counted on the RCOF's rise after its trough, not on the falling
    transient just after the threshold, even where plate noise puts a local minimum on that
    transient (a wiggle of 1e-4, as a 200 Hz record of the lab's perturbation trial showed:
    the transient was then counted, 68 % over the true peak). Mirrored for push-off. A curve
    with no rise of :data:`~gaitlab.balance.RCOF_MIN_RISE` has no peak (NaN)."""
    from gaitlab.balance import RCOF_MIN_RISE
    t = np.linspace(0.0, 1.0, 201)                                  # one stance, 200 Hz
    u = t / 0.25                                                    # loading window: 0 → 1
    # as the perturbation trial's: falling from 0.15 to a trough of 0.045, rising to 0.088
    load = np.interp(u, [0.0, 0.45, 0.8, 1.0], [0.15, 0.045, 0.088, 0.08])
    r = np.where(t <= 0.25, load, 0.05)
    r[2] = r[1] + 1e-4                                             # the wiggle on the transient
    r[-60:] = 0.05 + 0.15 * np.exp(-((np.arange(60) - 45) / 8.0) ** 2)     # push-off, peak 0.2
    lp, pp = rcof_peaks(r, t, 0.0, 1.0)
    assert lp == pytest.approx(0.088)                               # the rise's peak, not 0.15
    assert pp == pytest.approx(0.2, abs=1e-3)
    flat = np.full(t.size, 0.1)
    flat[::2] += 0.5 * RCOF_MIN_RISE                                # wiggles under the least rise
    assert np.isnan(rcof_peaks(flat, t, 0.0, 1.0)[0])


def test_rcof_push_off_peak_of_a_rise_to_toe_off():
    """The push-off peak is the maximum of the last 40 % of stance. A curve that rises all the
    way to toe off with a shoulder where the other foot strikes (the synthetic walker's shape:
    0.253 at 83 % of stance, a dip, 0.297 at the threshold) has its peak at its last sample
    above the threshold, however deep the shoulder's dip, and a noise trough near that end
    moves it by no more than the noise. Until stop 32 the rule was the loading one mirrored (the
    maximum before the last trough of at least :data:`~gaitlab.balance.RCOF_MIN_RISE`): with a
    dip of 0.006 it gave NaN, with one of 0.015 the shoulder (0.253), with the noise trough the
    end, so noise decided between three answers 0.04 apart."""
    from gaitlab.balance import rcof_pushoff_at_toe_off
    t = np.linspace(0.0, 1.0, 201)
    for dip in (0.006, 0.015):
        r = np.interp(t, [0.0, 0.6, 0.83, 0.86, 0.96, 1.0], [0.08, 0.05, 0.253, 0.253 - dip, 0.297, 0.297])
        r[t > 0.96] = np.nan                                       # under the threshold
        assert rcof_peaks(r, t, 0.0, 1.0)[1] == pytest.approx(0.297)
        assert rcof_pushoff_at_toe_off(r, t, 0.0, 1.0)
        noisy = r.copy()
        noisy[np.flatnonzero(np.isfinite(noisy))[-3]] -= 0.012     # a noise trough near the end
        assert rcof_peaks(noisy, t, 0.0, 1.0)[1] == pytest.approx(0.297)
    peaked = np.interp(t, [0.0, 0.6, 0.77, 1.0], [0.08, 0.05, 0.2, 0.05])  # main's walker's shape
    assert rcof_peaks(peaked, t, 0.0, 1.0)[1] == pytest.approx(0.2, abs=1e-3)
    assert not rcof_pushoff_at_toe_off(peaked, t, 0.0, 1.0)


def test_rcof_noise_free_equals_truth_metrics(quiet):
    """Noise-free lab: every loading and push-off RCOF peak the stage reports (plates read
    from the file, assigned to the feet, peaks in the stance windows of the detected events)
    equals the row of ``truth_metrics.csv`` (exact foot loads, exact events) within 0.5 % (issue),
    same side and cycle numbering."""
    import csv
    folder = quiet
    truth = {(r["side"], int(r["cycle"]), r["metric"]): float(r["value"])
             for r in csv.DictReader(open(folder / "truth" / "truth_metrics.csv"))
             if r["trial"] == "walk01" and r["metric"].startswith("peak_rcof")}
    _, rows, _, _, _ = _run(folder, "walk01", "walk")
    got = {k: v for k, v in rows.items() if k[2].startswith("peak_rcof") and np.isfinite(v)}
    err = {k: v / truth[k] - 1 for k, v in got.items()}
    print("RCOF vs truth_metrics (%):", {f"{s} {c} {m[10:]}": round(100 * e, 4) for (s, c, m), e in err.items()})
    assert len(err) >= 4 and max(abs(e) for e in err.values()) < 0.005


def test_limits_and_margins_noise_free_equal_truth_metrics(quiet):
    """Noise-free lab, markers and body dynamics at 20 Hz (no noise to filter): every
    foot-placement limit and margin of stability the stage reports equals its row of
    ``truth_metrics.csv`` (the same definitions applied to the walker's exact COM, H, foot loads,
    COPs, markers and events) within 0.5 % (issue): the sagittal limit and placement as % of
    stride, the frontal limit as % of step width, the AP and ML margins of stability (measured
    within 0.004 %, 0.21 %, 0.15 %, 0.11 % and 0.007 %; the walker before stop 32's within
    0.2–0.33 % for the limits and placements); the sagittal placement margin, a difference of
    two near-equal positions, within 0.5 % of stride (measured 0.9 and 1.4 mm). The walker's segments are
    placed by the body model's own rules, so what is left is measurement: joint centres,
    tracking, differentiation, event detection. At the 6 Hz marker default the filtered heel is
    3 mm off at heel strike, where it stops sharply (MoS AP 1.5 % off)."""
    import csv
    z, meta = _truth(quiet, "walk01")
    truth = {(r["side"], int(r["cycle"]), r["metric"]): float(r["value"])
             for r in csv.DictReader(open(quiet / "truth" / "truth_metrics.csv"))
             if r["trial"] == "walk01" and r["cycle"]}
    b, rows, g, jl, fm = _run(quiet, "walk01", "walk", cutoff_hz=20.0, marker_cutoff_hz=20.0)
    relative = ("placement_limit_sagittal_pct_stride", "placement_sagittal_pct_stride",
                "placement_limit_frontal_pct_step_width", "mos_ap", "mos_ml")
    err = {k: v / truth[k] - 1 for k, v in rows.items() if k[2] in relative}
    print("limits and margins vs truth_metrics (%):", {f"{s} {c} {m}": round(100 * e, 3) for (s, c, m), e in err.items()})
    assert {k[2] for k in err} == set(relative)
    assert max(abs(e) for e in err.values()) < 0.005
    stride = np.mean([r["value"] for r in g.spatiotemporal if r["metric"] == "stride_length"])
    margins = [(v - truth[k]) / stride for k, v in rows.items() if k[2] == "placement_margin_sagittal"]
    print("sagittal placement margin errors (mm):", [round(float(1e3 * e * stride), 2) for e in margins])
    assert margins and max(abs(e) for e in margins) < 0.005


def test_walk_against_truth_with_default_noise(session, noisy_walk):
    """Default noise, markers and plates low-passed at :data:`BODY_CUTOFF_HZ` for the body's
    dynamics: per-cycle sagittal and transverse WBAM ranges within 5 % of the truth's (issue;
    measured on this seed −1.6…+0.7 % and −4.8…0.0 %; over seeds 3–8, 36 cycles, −1.8…+1.1 %
    and −4.1…+2.5 %; noise-free −1.4…−1.1 % and −1.8…−1.5 %: the filter and the de Leva model;
    at 10 Hz, on this seed, −0.8…+1.4 % and −3.4…+1.6 %; the walker before stop 32's, whose
    ranges were 2.95 and 1.6–1.8 times a person's, −1.0…+0.3 % and −3.8…+2.7 % over seeds 3–8
    at 10 Hz). Before the trunk, pelvis and foot frames were carried by
    their clusters (:func:`gaitlab.body.cluster_carried`), the limbs' lateral axes likewise
    (:func:`gaitlab.body.cluster_direction`) and the head's origin by the head
    (:func:`gaitlab.body.carried_point`), the noise of the whole-body H (seed 3, against the same
    walk noise-free, on that walker) was 0.072/0.067/0.030 kg·m²/s RMS frontal/sagittal/
    transverse, 0.18 at worst in transverse; after, 0.048/0.045/0.022, 0.11 at worst (the frontal
    ranges in the test below); loading and push-off RCOF peaks within 0.01 (issue) of the same
    definition applied to the exact foot loads (measured within 0.001 and 0.005; loading 0.186–0.187,
    in people's 0.17–0.25); the sagittal placement limit within 1 % of stride (issue) and the
    frontal one within 5 % of step width of the limits computed from the exact H, COM and COPs;
    the MoS as close as the body model's COM and velocity allow. At the pipeline's default 6 Hz
    the filter takes 2.6–2.8 % of the sagittal WBAM ranges, 0.9–1.0 % of the frontal and
    3.5–3.7 % of the transverse ones (noise-free)."""
    z, meta = _truth(session, "walk01")
    b, rows, g, jl, fm = noisy_walk
    m = meta["subject"]["mass_kg"]
    tt = z["time"]
    errs = _wbam_range_errors(z, meta, rows, g)
    print("WBAM range errors (%):", {k: np.round(100 * np.array(v), 1) for k, v in errs.items()})
    assert len(errs["sagittal"]) >= 4 and len(errs["transverse"]) >= 4
    assert np.abs(errs["sagittal"]).max() < 0.05 and np.abs(errs["transverse"]).max() < 0.05
    # RCOF
    thr = 0.1 * m * 9.81
    n_r = 0
    for side in ("left", "right"):
        r_true = rcof(np.nan_to_num(z[f"foot_force_{side}"]), threshold=thr)
        for (s, c, metric), v in rows.items():
            if s == side and metric == "peak_rcof_loading":
                t0 = g.events.of("foot_strike", side)[c - 1]
                off = g.events.of("foot_off", side)
                off = off[off > t0][0]
                lp, pp = rcof_peaks(r_true, tt, t0, off)
                print(f"RCOF {side} {c}: loading {v:.4f} / {lp:.4f}, push-off {rows[(s, c, 'peak_rcof_pushoff')]:.4f} / {pp:.4f}")
                assert abs(v - lp) < 0.01 and abs(rows[(s, c, "peak_rcof_pushoff")] - pp) < 0.01
                n_r += 1
    assert n_r == 3
    # placement limits from the exact quantities, over the same double support
    lims = _limit_errors(z, meta, rows, g)
    assert lims
    for side, c, d_sag, d_fr, measured in lims:
        if measured:
            assert abs(d_sag) < 1.0
        if d_fr is not None:
            assert abs(d_fr) < 5.0
    # the margin is the filtered heel marker less the XcoM from the body model's COM and its
    # velocity (de Leva placements differ from the walker's by millimetres): at each foot
    # strike its error stays within the sum of those three errors there (+0.2 mm: the exact
    # quantities are interpolated between 1 kHz samples, the stage's between 100 Hz frames)
    mos_err, bound, _ = _mos_errors(z, b, rows, g, jl, fm)
    assert len(mos_err) >= 6
    assert (np.abs(mos_err) <= bound + 0.0002).all()


def test_frontal_wbam_range_at_default_noise(session, noisy_walk):
    """The issue's 5 % for the per-cycle frontal WBAM ranges at default noise (the sagittal and
    transverse ones in the test above); measured on this seed −0.8…+0.6 %, noise-free
    −0.4…−0.3 %, over seeds 3–8 (36 cycles) −1.5…+3.8 %. At 10 Hz it does not hold everywhere:
    −0.4…+6.7 % over seeds 3–8, 4 cycles beyond 5 %, on a small frontal range (0.019 of M·V·h_COM
    at the Qualisys subject's speed, 0.35 of that subject's; test_synth): noise lifts a range's
    top and drops its bottom, so it errs upwards (mean +3 %). The walker before stop 32's, whose frontal range was 0.050 of
    M·V·h_COM, gave −0.5…+0.4 % on this seed and −3.2…+3.0 % over seeds 3–8. Before the head's
    origin was carried by the head (:func:`gaitlab.body.carried_point`; the head, 0.7 m above the
    body's COM, then carried 0.051 of the frontal H's 0.069 kg·m²/s RMS of noise) they were
    −2.9…+5.3 % over seeds 3–8, and with an earlier walker's frontal range of 0.0057 of
    M·h·√(g·h), about 0.6 of a person's, up to +9.0 %."""
    z, meta = _truth(session, "walk01")
    b, rows, g, jl, fm = noisy_walk
    errs = _wbam_range_errors(z, meta, rows, g)
    print("frontal WBAM range errors (%):", np.round(100 * np.array(errs["frontal"]), 1))
    assert len(errs["frontal"]) >= 4 and np.abs(errs["frontal"]).max() < 0.05


def _limit_errors(z, meta, rows, g):
    """Per step with a sagittal limit: (side, cycle, its error in % of stride against the limit
    from the exact H, COM and COPs over the same double support, the frontal limit's error in %
    of step width (or None), whether the weight shift was measured)."""
    m = meta["subject"]["mass_kg"]
    tt = z["time"]
    out = []
    for side, c in [(s, c) for (s, c, k) in rows if k == "placement_limit_sagittal"]:
        other = "right" if side == "left" else "left"
        t0 = g.events.of("foot_strike", side)[c - 1]
        c_off = g.events.of("foot_off", other)
        c_off = c_off[c_off > t0][0]
        F1 = np.array([np.interp(t0, tt, z[f"foot_cop_{other}"][:, k]) for k in range(3)])
        fl, ft = np.nan_to_num(z[f"foot_force_{side}"][:, 2]), np.nan_to_num(z[f"foot_force_{other}"][:, 2])
        with np.errstate(invalid="ignore"):
            G = np.nan_to_num(fl / (fl + ft))
        lim = placement_limit_sagittal(tt, mass=m, com=z["com"], com_acc=z["com_acc"], H=z["H"],
                                       cop_trailing_hs=F1, weight_shift=G, strike=t0, toe_off=c_off)
        stride = np.mean([r["value"] for r in g.spatiotemporal if r["metric"] == "stride_length" and r["side"] == side])
        d_sag = 100 * (rows[(side, c, "placement_limit_sagittal")] - lim) / stride
        print(f"placement {side} {c}: limit {rows.get((side, c, 'placement_limit_sagittal_pct_stride'), np.nan):.2f} % "
              f"of stride (error {d_sag:+.2f} % of stride), placement "
              f"{rows.get((side, c, 'placement_sagittal_pct_stride'), np.nan):.2f} %, "
              f"weight shift measured: {rows[(side, c, 'placement_weight_shift_measured')]:.0f}")
        d_fr = None
        if (side, c, "placement_limit_frontal") in rows:
            t_next = g.events.of("foot_strike", other)
            t_next = t_next[t_next > c_off][0]
            limy = placement_limit_frontal(tt, mass=m, com=z["com"], com_acc=z["com_acc"], H=z["H"],
                                           toe_off=c_off, mid_swing=0.5 * (c_off + t_next))
            F2 = np.array([np.interp(c_off, tt, z[f"foot_cop_{side}"][:, k]) for k in range(3)])
            d_fr = 100 * (rows[(side, c, "placement_limit_frontal")] - limy) / abs(F2[1] - F1[1])
            print(f"   frontal limit {rows[(side, c, 'placement_limit_frontal_pct_step_width')]:.1f} % of step "
                  f"width (error {d_fr:+.2f} % of step width)")
        out.append((side, c, d_sag, d_fr, bool(rows[(side, c, "placement_weight_shift_measured")])))
    return out


def _mos_errors(z, b, rows, g, jl, fm):
    """AP and ML margins of stability at each foot strike against heel − XcoM and lateral
    marker − XcoM from the exact COM and markers (the stage's own leg length and ω₀): the AP
    errors, what the filtered heel marker's error plus the body model's COM and velocity-term
    errors at each of those foot strikes add up to, and the ML errors (m)."""
    tt = z["time"]
    leg = float(b.notes["leg_length"].split(":")[1].split("m")[0])
    w0 = np.sqrt(9.81 / (1.2 * leg))
    clean = {str(label): z["markers_clean"][:, i] for i, label in enumerate(z["marker_labels"])}
    from gaitlab.balance import angular_momentum as am_of
    body = am_of(jl.states)
    from gaitlab.forceplates import foot_marker
    mos_err, bound, ml_err = [], [], []
    xi = z["com"] + z["com_vel"] / w0
    for (side, c, metric), v in rows.items():
        if metric not in ("mos_ap", "mos_ml"):
            continue
        t0 = g.events.of("foot_strike", side)[c - 1]
        if metric == "mos_ap":
            name = foot_marker(clean, side[0].upper(), "heel")
            heel = clean[name][:, 0]
            mos_err.append(v - np.interp(t0, tt, heel - xi[:, 0]))
            e_heel = np.interp(t0, fm.markers.time, fm.markers[name][:, 0]) - np.interp(t0, tt, heel)
            e_com = np.interp(t0, jl.time, body.com[:, 0]) - np.interp(t0, tt, z["com"][:, 0])
            e_vel = (np.interp(t0, jl.time, body.com_vel[:, 0]) - np.interp(t0, tt, z["com_vel"][:, 0])) / w0
            bound.append(abs(e_heel) + abs(e_com) + abs(e_vel))
        else:
            lat = clean[foot_marker(clean, side[0].upper(), "lateral")][:, 1]
            d = lat - xi[:, 1] if side == "left" else xi[:, 1] - lat
            ml_err.append(v - np.interp(t0, tt, d))
    print(f"MoS AP errors (mm): {np.round(1e3 * np.array(mos_err), 1)} (heel, COM and velocity-term errors "
          f"there add up to {np.round(1e3 * np.array(bound), 1)}), ML: {np.round(1e3 * np.array(ml_err), 1)}")
    return np.array(mos_err), np.array(bound), np.array(ml_err)


def test_treadmill_margins_and_placements_on_the_belt(tmp_path):
    """On the split-belt treadmill (default noise) the margin of stability takes the COM's
    velocity relative to the belt and the placements are taken on the belt: AP margins within
    5 mm of truth_metrics.csv (the same definition on the walker's exact states; measured
    ≤ 0.8 mm), placement limits and placements within 1 % of stride (issue; measured ≤ 0.35
    %), and those truths are the overground walk's (the treadmill walk is the overground walk
    seen from the belt: test_synth). In the lab's frame the AP margin would be off by the
    belt speed over ω₀ (~0.37 m) and the placements by a stride. Over seeds 3–8, on the walker
    before stop 32's, the sagittal limit's errors were −1.15…+0.76 % of stride (36 steps, SD 0.37; one beyond 1 %, seed 5),
    overground −0.75…+0.64 (12 steps, SD 0.35): the limit's own noise (H at heel strike, the
    plates' weight shift), the same on both; noise-free the treadmill's are −0.39…0."""
    d = write_session(tmp_path, seed=3, treadmill=True, special_trials=False, lab=LabConfig(n_walks=1))
    b, rows, g, jl, fm = _run(d, "walk01", "walk", cutoff_hz=BODY_CUTOFF_HZ)
    assert g.ground_velocity == pytest.approx(-1.25, rel=0.005) and "ground" in b.notes
    truth = {(r["side"], int(r["cycle"]), r["metric"]): float(r["value"])
             for r in csv.DictReader(open(d / "truth" / "truth_metrics.csv")) if r["trial"] == "walk01" and r["cycle"]}
    mos = [rows[k] - truth[k] for k in rows if k[2] == "mos_ap" and k in truth]
    pct = [rows[k] - truth[k] for k in rows if k in truth and k[2] in
           ("placement_limit_sagittal_pct_stride", "placement_sagittal_pct_stride")]
    print("treadmill MoS AP errors (mm):", np.round(1e3 * np.array(mos), 1),
          "placement errors (% of stride):", np.round(pct, 2))
    assert len(mos) >= 6 and np.abs(mos).max() < 0.005
    assert len(pct) >= 8 and np.abs(pct).max() < 1.0


def test_perturbation_recovery_and_slip(session):
    """Perturbation trial (a 44.5 N forward pull on the trunk): the sagittal recovery cycle
    count equals that of the exact H (same band rule); in the frontal and transverse planes the
    pull's effect on H is of the size of the noise (the counts are printed, not compared). Slip trial: one slip, on the left in its fourth stance, distance and peak
    velocity within 5 % of the truth (0.25 m, 1.875 m/s; the heel marker rotates with the
    flattening foot, about 1 cm)."""
    z, meta = _truth(session, "perturbation")
    b, rows, g, jl, _ = _run(session, "perturbation", "perturbation")
    m, h = meta["subject"]["mass_kg"], meta["subject"]["height_m"]
    Ht = z["H"] / (m * h * np.sqrt(9.81 * h))
    for side in ("left", "right"):
        fs = g.events.of("foot_strike", side)
        for k, plane in ((0, "frontal"), (1, "sagittal"), (2, "transverse")):
            cycles = [(a, e) for a, e in zip(fs[:-1], fs[1:]) if a >= z["time"][0] and e <= z["time"][-1]]
            cur = np.array([np.interp(a + (e - a) * np.linspace(0, 1, 101), z["time"], Ht[:, k]) for a, e in cycles])
            dt = float(np.median(np.diff(z["time"])))          # one sample of event timing
            floor = recovery_band_floor(cur[:2], sample_fraction=dt / np.mean([e - a for a, e in cycles[:2]]))
            n, _ = recovery_cycles(cur, baseline=2, min_halfwidth=floor)
            got = rows[(side, "", f"recovery_cycles_{plane}")]
            print(f"recovery {side} {plane}: {got} (truth {n})")
            if plane == "sagittal":       # the plane of the forward pull
                assert got == n
    assert rows[("left", "", "recovery_cycles_sagittal")] >= 1      # the pull is seen
    b, rows, g, jl, _ = _run(session, "slip", "slip")
    slips = {(s, c): v for (s, c, k), v in rows.items() if k == "slip_distance"}
    assert list(slips) == [("left", 4)]
    assert abs(slips[("left", 4)] / 0.25 - 1) < 0.05
    assert abs(rows[("left", 4, "peak_slip_velocity")] / 1.875 - 1) < 0.05
    # slip phases: the left heel slides from 0.03 s after its strike for 0.25 s (truth): double
    # stance with a slip (S4) until the right foot leaves, then single stance with a slip (S3).
    # Expected from the truth's own events and slip interval; the detected slip starts at the
    # heel's speed minimum and ends where its speed falls below 0.1 m/s, so its ends are within
    # 0.06 s of the truth's (the tolerance below); the S4 → S3 switch is the right foot's
    # toe off, an event timed within one sample.
    z, meta = _truth(session, "slip")
    sp = meta["films"]["slip"]
    t_on = float(sp["onset_time_s"])
    t_end = t_on + float(sp["slip"]["duration"])
    r_off = z["event_right_foot_off"]
    t_switch = float(r_off[(r_off > t_on)][0])
    from gaitlab.balance import phase_runs
    runs = phase_runs(b.series["time_s"], b.series["slip_phase"].astype(int))
    names = [n for n, _, _ in runs]
    print("slip phases:", b.notes["slip_phases"], "| truth: S4", round(t_on, 3), "S3", round(t_switch, 3),
          "S1", round(t_end, 3))
    k = names.index("S4")
    # the truth's 30 ms of S2 between the strike and the slip's onset is within the onset's
    # tolerance: the run before S4 is S2 or, with the onset at the strike, S1 (seed 000's own
    # recovery sequence S1 → S4 → S3 → S1)
    assert names[k - 1] in ("S1", "S2") and names[k + 1:k + 3] == ["S3", "S1"]
    assert abs(runs[k][1] - t_on) < 0.06 and abs(runs[k + 1][1] - t_switch) < 0.011
    assert abs(runs[k + 2][1] - t_end) < 0.06
    assert rows[("", "", "slip_phase_s3_duration")] > 0 and rows[("", "", "slip_phase_s4_duration")] > 0


def test_recovery_band_allows_one_sample_of_event_timing():
    """Cycles of one steep curve (a sharp peak, 4 % of the cycle wide) cut one sample of event
    timing early or late (1 % of the cycle: 10 ms in a 1 s cycle at 100 Hz) are unperturbed:
    with :func:`recovery_band_floor` no cycle leaves the band (0), while a band of 2 % of the
    range alone calls the shifted cycles perturbed and never recovered (None). A cycle raised by
    10 % of the range leaves both bands, and the cycles after it, back on the curve, count 1."""
    phase = np.linspace(0, 1, 101)

    def curve(shift):
        return np.exp(-0.5 * ((phase - 0.3 - shift) / 0.02) ** 2)
    cycles = np.array([curve(0.0), curve(0.0), curve(0.01), curve(-0.01), curve(0.01)])
    floor = recovery_band_floor(cycles[:2], sample_fraction=0.01)
    assert recovery_cycles(cycles, baseline=2, min_halfwidth=floor)[0] == 0
    assert recovery_cycles(cycles, baseline=2, min_halfwidth=0.02)[0] is None
    bumped = cycles.copy()
    bumped[2] = curve(0.0) + 0.1
    assert recovery_cycles(bumped, baseline=2, min_halfwidth=floor)[0] == 1


def test_rolling_radius_of_a_circle():
    """The circle fit returns the radius of points on an arc, exactly without noise."""
    a = np.linspace(-0.6, 0.6, 30)
    r, res = rolling_radius(np.column_stack([0.1 + 0.3 * np.sin(a), -0.2 + 0.3 * np.cos(a)]))
    assert abs(r - 0.3) < 1e-12 and res < 1e-12


#: the synthetic lab's markers under IOR full-body names (Qualisys' naming), for the ``ior`` model
_AS_IOR = {"L_IAS": "LASI", "R_IAS": "RASI", "L_IPS": "LPSI", "R_IPS": "RPSI", "CV7": "C7", "TV8": "T10",
           "SNJ": "CLAV", "SXS": "STRN", "R_SCAP": "RBAK"}
for _S in "LR":
    _AS_IOR.update({f"{_S}_{a}": f"{_S}{b}" for a, b in (
        ("SAJ", "SHO"), ("HDF", "FHD"), ("HDB", "BHD"), ("FTC", "TH1"), ("WAND1", "TH2"), ("FLE", "KNE"),
        ("FME", "KNM"), ("FAX", "SK1"), ("TTC", "SK2"), ("WAND2", "SK3"), ("FAL", "ANK"), ("TAM", "ANM"),
        ("FCC", "HEE"), ("FM1", "MT1"), ("FM5", "MT5"), ("WAND3", "UA1"), ("HLE", "ELB"), ("HME", "ELM"),
        ("WAND4", "FA1"), ("RSP", "WRA"), ("UHE", "WRB"), ("HM2", "FIN"), ("HM5", "FIN"))})


def test_ior_marker_set_on_the_synthetic_walk(session):
    """The synthetic walk relabelled with the IOR full-body names (and only those: no sacrum,
    toe or hand-end marker, which the model builds as midpoints) is tracked by the ``ior``
    model without a session calibration; its whole-body H gives per-cycle sagittal and
    transverse WBAM ranges within 5 % of the truth's (the issue's figure for default noise;
    measured within 2.1 % and 4.1 %) and frontal ones within 2 % of those from the lab's own
    marker set (measured within 0.8 %: the IOR trunk's acromions are not in its cluster, so
    its frame is not carried by it), kinetics at :data:`BODY_CUTOFF_HZ` as in the test above, and the
    momentum balance holds as well as with the lab's own marker set (within 0.1 N·m/kg RMS of
    it)."""
    from gaitlab.trial import Markers
    z, meta = _truth(session, "walk01")
    t = gaitlab.read_trial(session / "walk01.c3d", kind="walk")
    s = meta["subject"]
    t = replace(t, subject=replace(t.subject, mass=s["mass_kg"], height=s["height_m"], sex=s["sex"]))
    mk = t.markers
    ior = Markers(tuple(_AS_IOR), np.stack([mk[v] for v in _AS_IOR.values()], axis=1), mk.rate, mk.first_frame)
    rows = {}
    for name, trial in (("cluster13", t), ("ior", replace(t, markers=ior))):
        fm = filtered_markers(trial)
        w = wrenches(trial, fm)
        g = gait_events(trial, fm, w)
        jc = joint_centres(trial, fm, segment_poses(trial, fm))
        assert jc.model == name
        jl = joint_loads(trial, fm, jc, w, g, cutoff_hz=BODY_CUTOFF_HZ)
        b = balance_metrics(trial, fm, w, g, jl, joint_angles(trial, jc, g))
        rows[name] = ({(r.get("side", ""), r.get("cycle", ""), r["metric"]): r["value"] for r in b.metrics()}, g)
    errs = {name: _wbam_range_errors(z, meta, *rows[name]) for name in rows}
    mb = {n: r[0][("", "", "momentum_balance_rms")] for n, r in rows.items()}
    print("WBAM range errors (%)", {n: {k: np.round(100 * np.array(v), 1) for k, v in e.items()}
                                    for n, e in errs.items()}, "momentum balance RMS", mb)
    e = errs["ior"]
    assert len(e["sagittal"]) >= 4 and len(e["transverse"]) >= 4
    assert np.abs(e["sagittal"]).max() < 0.05 and np.abs(e["transverse"]).max() < 0.05
    diff = np.array(e["frontal"]) - np.array(errs["cluster13"]["frontal"])
    assert len(diff) >= 4 and np.abs(diff).max() < 0.02
    assert mb["ior"] < mb["cluster13"] + 0.1


@pytest.mark.shared_data
def test_real_files_rcof_and_margins(data):
    """gait-raw.c3d and the Qualisys file: loading RCOF peaks between 0.1 and 0.35 (issue), a
    push-off peak for every stance (measured 0.341 and 0.49; 0.52 and 0.41: on one stance of each
    walk the RCOF rises all the way to toe off, so its peak is the value at the threshold, and the
    stage notes which stance; before stop 32 those two had none) and margins of stability at
    every foot strike. gait-raw's Plug-in Gait lower-body model has no
    trunk or arms (the file labels shoulder, elbow and wrist markers but never sees them), so it
    gets no whole-body H or placement limits, and the stage says so. The Qualisys file carries
    the IOR full-body set: whole-body H over its one cycle per side, the momentum balance against
    its two plates, and the placement limits of its one step with both feet on plates (figures
    in the note; its body mass is estimated from the plates)."""
    for path, whole in ((data / "c3d" / "plugin_gait" / "gait-raw.c3d", False),
                        (data / "c3d" / "other" / "Qualisys.c3d", True)):
        t = gaitlab.read_trial(path)
        fm = filtered_markers(t)
        w = wrenches(t, fm)
        g = gait_events(t, fm, w)
        jc = joint_centres(t, fm, segment_poses(t, fm))
        assert jc.model == ("ior" if whole else "pig_lower")
        b = balance_metrics(t, fm, w, g, joint_loads(t, fm, jc, w, g))
        rows = b.metrics()
        load = [r["value"] for r in rows if r["metric"] == "peak_rcof_loading"]
        push = [r["value"] for r in rows if r["metric"] == "peak_rcof_pushoff"]
        print(path.name, "loading RCOF", np.round(load, 3), "push-off", np.round(push, 3), b.notes)
        assert len(load) == 2 and all(0.1 <= v <= 0.35 for v in load)
        assert len(push) == 2 and all(np.isfinite(push))
        assert "rises all the way to toe off" in b.notes["rcof_pushoff"]           # one stance each
        mos = [r["value"] for r in rows if r["metric"] in ("mos_ap", "mos_ml")]
        assert len(mos) >= 4 and all(np.isfinite(mos))
        if not whole:
            assert "no whole-body H" in b.notes["com"]
            continue
        got = {(r.get("side", ""), r["metric"]): r["value"] for r in rows}
        print({k: round(v, 4) for k, v in got.items() if "wbam_range_" in k[1] or "placement" in k[1]
               or "momentum" in k[1] or "mos" in k[1]})
        for side in ("left", "right"):             # normalised ranges of the order of seed 003's
            for plane in ("sagittal", "frontal", "transverse"):
                assert 0.005 < got[(side, f"wbam_range_{plane}")] < 0.2
        assert np.isfinite(got[("", "momentum_balance_rms")])
        assert 20 < got[("right", "placement_limit_sagittal_pct_stride")] < 100
        assert np.isfinite(got[("right", "placement_limit_frontal_pct_step_width")])


def test_quasi_stiffness_against_truth_moments(session):
    """Quasi-stiffness of the ankle (controlled dorsiflexion), knee (loading) and hip (stance
    extension), default noise, kinetics at 10 Hz: each slope against the slope of the walker's
    exact joint moments (from the truth, expressed in the same joint coordinate system) over the
    same stance samples and the same measured angles — so the test checks the moments' part and
    the phase windows, not the angles'. Tolerance 10 % or 0.1 N·m/kg/rad, whichever is larger:
    the moments are within a few per cent of the band-limited truth at their peaks (test_kinetics),
    and a slope over a short window magnifies that."""
    from gaitlab.balance import STIFFNESS_PHASES, quasi_stiffness
    from gaitlab.dynamics import jcs_moment
    z, meta = _truth(session, "walk01")
    s = meta["subject"]
    t = gaitlab.read_trial(session / "walk01.c3d", kind="walk")
    t = replace(t, subject=replace(t.subject, mass=s["mass_kg"], height=s["height_m"], sex=s["sex"]))
    fm = filtered_markers(t)
    w = wrenches(t, fm)
    g = gait_events(t, fm, w)
    jc = joint_centres(t, fm, segment_poses(t, fm))
    ja = joint_angles(t, jc, g)
    jl = joint_loads(t, fm, jc, w, g, cutoff_hz=10.0)
    b = balance_metrics(t, fm, w, g, jl, ja)
    rows = {(r.get("side"), r.get("cycle"), r["metric"]): r["value"] for r in b.metrics()}
    time = w.time
    prox = {"hip": "pelvis", "knee": "thigh", "ankle": "shank"}
    dist = {"hip": "thigh", "knee": "shank", "ankle": "foot"}
    n_checked = 0
    for (joint, phase), window in STIFFNESS_PHASES.items():
        for side in ("left", "right"):
            sg = "_l" if side == "left" else "_r"
            p = "pelvis" if joint == "hip" else prox[joint] + sg
            Mt = jcs_moment(z[f"joint_moment_{joint}{sg}"], z["R"][:, SEGMENTS.index(p)],
                            z["R"][:, SEGMENTS.index(dist[joint] + sg)], joint=joint, side=side) / s["mass_kg"]
            Mt = np.interp(time, z["time"], Mt[:, 0])
            fs, fo = g.events.of("foot_strike", side), g.events.of("foot_off", side)
            for c, t0 in enumerate(fs, start=1):
                key = (side, c, f"quasi_stiffness_{joint}_{phase}")
                if key not in rows:
                    continue
                off = fo[fo > t0][0]
                st = (time >= t0) & (time <= off)
                ang = ja.angles[(joint, side)][st, 0]
                i_a, i_b = window(ang)
                k_true, _ = quasi_stiffness(ang[i_a:i_b + 1], Mt[st][i_a:i_b + 1])
                print(f"{joint} {phase} {side} {c}: {rows[key]:.3f} vs {k_true:.3f} N·m/kg/rad "
                      f"(R² {rows[key[:2] + (key[2] + '_r2',)]:.3f})")
                assert abs(rows[key] - k_true) < max(0.1 * abs(k_true), 0.1)
                n_checked += 1
    assert n_checked >= 6
