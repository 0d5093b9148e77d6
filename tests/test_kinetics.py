"""Kinetics: plates to feet, tree Newton–Euler against the synthetic lab's subtree truth, the
top-down/bottom-up identity, the joint_loads stage against the truth with default noise, and
against Plug-in Gait on gait-raw.c3d."""
from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

import gaitlab
from conftest import truth_joint_moment
from gaitlab.dynamics import SegmentState, joint_loads, leg_loads
from gaitlab.events import gait_events
from gaitlab.forceplates import assign_feet, wrenches
from gaitlab.joints import joint_centres
from gaitlab.signal import filtered_markers
from gaitlab.synth import LabConfig, write_session
from gaitlab.synth.walker import SEGMENTS
from gaitlab.tracking import segment_poses

LEG = (("hip", "pelvis", "thigh"), ("knee", "thigh", "shank"), ("ankle", "shank", "foot"))


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    """One synthetic walk with the lab's default marker and plate noise."""
    return write_session(tmp_path_factory.mktemp("kin"), seed=3, lab=LabConfig(n_walks=1), special_trials=False)


@pytest.fixture(scope="module")
def truth(session):
    return np.load(session / "truth" / "walk01.npz"), json.loads((session / "truth" / "truth.json").read_text())


def _states(z, meta):
    out = {}
    for i, seg in enumerate(SEGMENTS):
        sp = meta["segment_parameters"][seg]
        out[seg] = SegmentState(sp["mass"], np.array(sp["inertia"]), z["R"][:, i], z["seg_com"][:, i],
                                z["seg_com_acc"][:, i], z["omega"][:, i], z["alpha"][:, i], z["origin"][:, i])
    return out


def test_tree_newton_euler_equals_subtree_truth(truth):
    """Exact states and ground reactions: the leaves-to-root recursion gives the walker's joint
    reactions — computed independently, by each joint's distal-subtree momentum balance — within
    1e-6 N·m/kg (issue); and the pelvis, loaded by both legs bottom-up and by the trunk, head and
    arms top-down, balances: the top-down and bottom-up hip moments agree within 1e-6 N·m/kg."""
    z, meta = truth
    mass = meta["subject"]["mass_kg"]
    ground = {}
    for side in ("left", "right"):
        free = np.zeros_like(z[f"foot_force_{side}"])
        free[:, 2] = z[f"foot_free_moment_{side}"]
        ground[side] = (z[f"foot_force_{side}"], free, z[f"foot_cop_{side}"])
    loads = leg_loads(_states(z, meta), ground)
    worst_m, worst_f, peak = 0.0, 0.0, 0.0
    for sg in ("_l", "_r"):
        for joint, _, dist in LEG:
            F, M = loads.proximal[dist + sg]
            worst_m = max(worst_m, np.abs(M - z[f"joint_moment_{joint}{sg}"]).max() / mass)
            worst_f = max(worst_f, np.abs(F - z[f"joint_force_{joint}{sg}"]).max() / mass)
            peak = max(peak, np.abs(M).max() / mass)
    F_r, M_r = loads.root_residual
    print(f"tree vs subtree truth: moment {worst_m:.1e} N·m/kg, force {worst_f:.1e} N/kg; "
          f"pelvis residual {np.abs(M_r).max() / mass:.1e} N·m/kg; peak |M| {peak:.2f} N·m/kg")
    assert worst_m < 1e-6 and worst_f < 1e-6
    assert np.abs(M_r).max() / mass < 1e-6 and np.abs(F_r).max() / mass < 1e-6
    assert peak > 0.5                  # the loads are of walking size: the test is not vacuous


def _stages(path, *, cutoff_hz, mass=None, sex="female"):
    """The trial at ``path`` (or a Trial; its subject's mass and sex replaced) through the
    stages up to joint_loads: (joint loads, wrenches, gait events, the trial)."""
    t = path if isinstance(path, gaitlab.Trial) else gaitlab.read_trial(path)
    t = replace(t, subject=replace(t.subject, mass=mass, sex=sex))
    fm = filtered_markers(t)
    w = wrenches(t, fm)
    g = gait_events(t, fm, w)
    jc = joint_centres(t, fm, segment_poses(t, fm))
    return joint_loads(t, fm, jc, w, g, cutoff_hz=cutoff_hz), w, g, t


def _stance_moments(jl, z, meta, cutoff):
    """(joint, side, cycle) → (estimated, true, true low-passed at ``cutoff`` Hz) sagittal
    moment over each measured stance, N·m/kg (the truth filtered over the whole trial, as the
    pipeline filters its markers and plates)."""
    from gaitlab.signal import lowpass
    out = {}
    tt = z["time"]
    for side, c, t0, off, _ in jl.cycles_measured:
        sel = (tt >= t0) & (tt <= off)
        for joint, _, _ in LEG:
            true = truth_joint_moment(z, meta, joint, side)[:, 0]
            band = lowpass(true, rate=1 / np.diff(tt).mean(), cutoff=cutoff)
            est = np.interp(tt[sel], jl.time, jl.moments[(joint, side)][:, 0])
            out[(joint, side, c)] = (est, true[sel], band[sel])
    return out


@pytest.fixture(scope="module")
def quiet_session(tmp_path_factory):
    """The walk of :func:`session` (same seed, so the same walker and truth) in a noise-free
    lab: no marker or plate noise, no gaps."""
    return write_session(tmp_path_factory.mktemp("kinq"), seed=3, special_trials=False,
                         lab=LabConfig(n_walks=1, marker_noise=0.0, plate_noise=0.0, gap_markers=0))


def _peak_errors(moments):
    """(joint, side, cycle) → the estimated stance peak's relative error against the truth's,
    from :func:`_stance_moments` (the estimate's peak over the frames that have a moment)."""
    return {k: np.nanmax(est) / true.max() - 1 for k, (est, true, _) in moments.items()}


def test_peak_moments_with_default_noise(session, quiet_session, truth):
    """Default marker and plate noise, the pipeline's default kinetics cut-off (6 Hz, markers
    and plates alike): peak sagittal ankle, knee and hip moments over stance within 5 % of the
    truth (the issue's figure and criterion), and the same walk in the noise-free lab within
    5 % too, so that the filter's and the model's share and the noise's are each within it
    (measured on this seed: hip −1.5…+0.1 %, knee −0.4…+0.6 %, ankle +0.6…+0.8 %; noise-free
    −2.3…−1.8 %, −0.6…+0.2 %, +0.6…+0.9 %); the stance curves correlate with the truth
    low-passed alike at r > 0.99 (measured 0.993–1.000; with the raw truth 0.989–0.998).
    Over seeds 3–26 (216 peaks, 72 a joint), against the truth:

    ========  =============================  ==============  ==============
    cut-off   hip                            knee            ankle
    ========  =============================  ==============  ==============
    6 Hz      −4.5…+0.1 % (−2.0 ± 0.9)       −1.2…+1.0 %     +0.5…+1.1 %
    7.5 Hz    −4.8…+2.8 %                    −0.7…+2.8 %     +0.2…+0.7 %
    8 Hz      −4.7…+3.4 % (−0.8 ± 1.6)       −0.9…+3.1 %     +0.1…+0.6 %
    10 Hz     −6.6…+5.4 % (−0.2 ± 2.5; 3     −1.7…+3.9 %     −0.1…+0.5 %
              beyond 5 %)
    ========  =============================  ==============  ==============

    Noise-free, at 6 Hz: hip −2.3…−1.8 %, knee −0.6…+0.2 %, ankle +0.6…+0.9 %. Above 6–8 Hz
    marker noise rules the hip: it gives a person-sized hip peak (0.67 N·m/kg) an SD of 2.5 % at
    10 Hz (0.0197 N·m/kg RMS over the stance: the leg segments' accelerations through a 10 Hz
    filter carry 0.74–0.80 m/s² of it), which 8 Hz halves and 6 Hz brings to 0.9 %, while the
    filter takes 2 % of the peak at 6 Hz (docs/walker_vs_people.md §6). Winter's residual
    analysis of this walk's markers (:func:`gaitlab.signal.residual_cutoff`) gives 6.0 Hz (the
    median over coordinates; 7.5 Hz pooled).

    Until stop 32 the test ran at 10 Hz and also compared the peaks with the truth low-passed
    at the same cut-off. That comparison is no measure of the pipeline's own error where, as
    here, the hip moment is a small difference of large terms (the ground reaction's Fx times
    the hip's height less its Fz times the hip's distance from the COP): filtering those terms'
    inputs is not filtering their difference, and noise-free the pipeline's peaks lie +8.1…+8.7 %
    (hip) and +5.6…+6.5 % (knee) above the low-passed truth at 6 Hz, while within 2.3 % of the
    truth itself. The walker before (designed foot paths; hip peaks of 1.6 N·m/kg, twice a
    person's) met 5 % at 6, 8 and 10 Hz: hip −4.2…−2.8 %, −3.3…0.0 %, −3.0…+2.1 %."""
    z, meta = truth
    mass, sex = meta["subject"]["mass_kg"], meta["subject"]["sex"]
    jl, w, *_ = _stages(session / "walk01.c3d", cutoff_hz=None, mass=mass, sex=sex)
    jq, *_ = _stages(quiet_session / "walk01.c3d", cutoff_hz=None, mass=mass, sex=sex)
    cut = w.cutoff_hz
    assert cut == 6.0 and len(jl.cycles_measured) == 3            # the three plate contacts
    moments, quiet = _stance_moments(jl, z, meta, cut), _stance_moments(jq, z, meta, cut)
    assert set(moments) == set(quiet)
    raw, raw_quiet = _peak_errors(moments), _peak_errors(quiet)
    print(f"peak errors at {cut:g} Hz against the truth (%):", {f"{j} {s[0]}{c}": round(100 * e, 1) for (j, s, c), e in raw.items()},
          "noise-free:", {f"{j} {s[0]}{c}": round(100 * e, 1) for (j, s, c), e in raw_quiet.items()})
    for key in moments:
        assert abs(raw[key]) < 0.05 and abs(raw_quiet[key]) < 0.05, (key, raw[key], raw_quiet[key])
    # the stance curves follow the truth band-limited alike (r > 0.99)
    rs = {k: np.corrcoef(est, band)[0, 1] for k, (est, true, band) in moments.items()}
    rs_raw = {k: np.corrcoef(est, true)[0, 1] for k, (est, true, band) in moments.items()}
    print(f"r at {cut:g} Hz, band-limited:", {f"{j} {s[0]}{c}": round(r, 3) for (j, s, c), r in rs.items()},
          "raw:", {f"{j} {s[0]}{c}": round(r, 3) for (j, s, c), r in rs_raw.items()})
    assert min(rs.values()) > 0.99, rs
    # metrics: peaks and strength fractions per measured cycle, the hip residual per side
    rows = {(r.get("side", ""), r.get("cycle", ""), r["metric"]): r["value"] for r in jl.metrics()}
    assert rows[("", "", "body_mass")] == pytest.approx(mass) and rows[("", "", "body_mass_estimated")] == 0
    s, c = jl.cycles_measured[0][:2]
    assert rows[(s, c, "strength_fraction_ankle_plantarflexor")] == pytest.approx(
        rows[(s, c, "peak_ankle_plantarflexor_moment")] / 2.3)
    assert rows[(s, c, "peak_ankle_power")] > 1.0                  # A2, W/kg
    assert 0 < rows[("left", "", "hip_moment_residual_rms")] < 0.6  # model approximations, noise


def _with_gaps(trial, gaps, duration=0.15):
    """``trial`` with each (marker label, start time s) of ``gaps`` unseen for ``duration`` s."""
    pos = np.array(trial.markers.positions)
    tm = trial.markers.time
    for label, start in gaps:
        pos[(tm >= start) & (tm < start + duration), trial.markers.labels.index(label)] = np.nan
    return replace(trial, markers=replace(trial.markers, positions=pos))


def test_cluster_gaps_in_stance_leave_the_moments_as_they_were(session, truth):
    """Two 0.15 s gaps in the left leg's clusters within its first measured stance, LTH1 across
    the loading response (from 30 ms after the strike) and LSK2 in mid-stance, change its
    sagittal hip, knee and ankle moments by less than 0.01 N·m/kg (a fifth of the hip
    moment's own error against the truth at this noise, 0.034 N·m/kg RMS at 10 Hz; measured
    0.0011 / 0.0002 / 0.0000): the filtered_markers stage fills a cluster marker's gap from
    the rest of its cluster, meeting the measured path at both ends
    (:func:`gaitlab.tracking.fill_cluster_gaps`). Before that fill the gaps stayed NaN: the
    filter split the marker's signal there and the thigh's fit went from seven markers to six,
    a step in its pose that two derivatives make a spike: 0.025 N·m/kg at the hip here, and
    0.25 in a 200 Hz lab (a second difference grows with the square of the rate; there seed 8's
    own gap put a hip peak 13 % off)."""
    z, meta = truth
    mass, sex = meta["subject"]["mass_kg"], meta["subject"]["sex"]
    t = gaitlab.read_trial(session / "walk01.c3d")
    base, *_ = _stages(t, cutoff_hz=10.0, mass=mass, sex=sex)
    side, c, t0, off, _ = next(cy for cy in base.cycles_measured if cy[0] == "left")
    gapped = _with_gaps(t, (("LTH1", t0 + 0.03), ("LSK2", t0 + 0.25)))
    jl, *_ = _stages(gapped, cutoff_hz=10.0, mass=mass, sex=sex)
    tt = z["time"]
    sel = (tt >= t0) & (tt <= off)
    hip_err = np.interp(tt[sel], base.time, base.moments[("hip", "left")][:, 0]) \
        - truth_joint_moment(z, meta, "hip", "left")[sel, 0]
    moved = {}
    for joint, _, _ in LEG:
        a = np.interp(tt[sel], base.time, base.moments[(joint, "left")][:, 0])
        b = np.interp(tt[sel], jl.time, jl.moments[(joint, "left")][:, 0])
        moved[joint] = float(np.abs(b - a).max())
    print("moments moved by the gaps (N·m/kg):", {k: round(v, 4) for k, v in moved.items()},
          "hip error without them (RMS):", round(float(np.sqrt(np.mean(hip_err ** 2))), 4))
    assert max(moved.values()) < 0.01, moved
    rows = {r["metric"]: r["value"] for r in filtered_markers(gapped).metrics()}
    assert rows["marker_cluster_filled_fraction"] > rows["marker_gap_left_fraction"] == 0


@pytest.mark.filterwarnings("error::RuntimeWarning")
def test_dropped_frames_leave_the_kinetics_whole(tmp_path):
    """Four whole frames dropped from the walk (``LabConfig.dropped_frames``; seed 5 drops two
    in its first measured stance): the stages up to joint_loads run without a numerical
    warning, measure the same three cycles, and every peak sagittal moment stays within the
    issue's 5 % of the truth at 10 Hz (measured −2.2…+2.5 %; a dropped frame's moment is NaN
    and the peaks are taken over the frames that have one)."""
    d = write_session(tmp_path, seed=5, lab=LabConfig(n_walks=1, dropped_frames=4), special_trials=False)
    z = np.load(d / "truth" / "walk01.npz")
    meta = json.loads((d / "truth" / "truth.json").read_text())
    jl, w, g, t = _stages(d / "walk01.c3d", cutoff_hz=10.0, mass=meta["subject"]["mass_kg"],
                          sex=meta["subject"]["sex"])
    assert np.isnan(t.markers.positions).all(axis=(1, 2)).sum() == 4
    assert [(s, c) for s, c, *_ in jl.cycles_measured] == [("left", 2), ("left", 3), ("right", 2)]
    moments = _stance_moments(jl, z, meta, 10.0)
    assert any(np.isnan(est).any() for est, _, _ in moments.values())     # a dropped frame in stance
    errs = _peak_errors(moments)
    print("peak errors with dropped frames (%):", {f"{j} {s[0]}{c}": round(100 * e, 1) for (j, s, c), e in errs.items()})
    assert max(abs(e) for e in errs.values()) < 0.05


@pytest.mark.shared_data
def test_cluster_gaps_on_a_real_walk(data):
    """The same on c3d.org's Qualisys walk (200 Hz, the IOR set's clusters, real skin motion):
    0.15 s gaps in the left thigh's and shank's wands (L_WAND1 from 30 ms after the strike,
    L_WAND2 in mid-stance) change its stance moments by less than 0.02 N·m/kg (3 % of its hip
    peaks, 0.65–0.78; measured 0.001 / 0.011 / 0.0003 hip / knee / ankle): the fill meets the
    measured path at both ends, but in between the three markers left carry the cluster without
    the hidden one's skin motion. Left open, the gaps moved the hip moment by 0.059."""
    t = gaitlab.read_trial(data / "c3d" / "other" / "Qualisys.c3d")
    base, *_ = _stages(t, cutoff_hz=10.0, mass=None)
    side, c, t0, off, _ = next(cy for cy in base.cycles_measured if cy[0] == "left")
    jl, *_ = _stages(_with_gaps(t, (("L_WAND1", t0 + 0.03), ("L_WAND2", t0 + 0.25))), cutoff_hz=10.0, mass=None)
    sel = (base.time >= t0) & (base.time <= off)
    moved = {j: float(np.nanmax(np.abs(jl.moments[(j, "left")][sel, 0] - base.moments[(j, "left")][sel, 0])))
             for j, _, _ in LEG}
    print("Qualisys: stance moments moved by the gaps (N·m/kg):", {k: round(v, 4) for k, v in moved.items()})
    assert max(moved.values()) < 0.02, moved


def test_body_mass_estimated_on_treadmill(tmp_path):
    """Without a subject mass, joint_loads estimates it from the plates over whole strides
    (the split-belt treadmill carries every step) within 0.5 % and says so."""
    d = write_session(tmp_path, seed=4, treadmill=True, lab=LabConfig(n_walks=1), special_trials=False)
    meta = json.loads((d / "truth" / "truth.json").read_text())
    jl, w, *_ = _stages(d / "walk01.c3d", cutoff_hz=None)
    assert jl.mass_estimated and abs(jl.body_mass / meta["subject"]["mass_kg"] - 1) < 0.005
    rows = {r["metric"]: r["value"] for r in jl.metrics() if "side" not in r}
    assert rows["body_mass_estimated"] == 1.0
    whole = [c for c in w.contacts if np.isfinite(c.strike) and np.isfinite(c.off)]
    assert len(whole) >= 4 and not any(c.flagged for c in whole)    # those cut by the record's ends are
    assert len(jl.cycles_measured) >= 4          # treadmill: every stance on a belt


def test_two_feet_and_partly_off_are_flagged(tmp_path):
    """The static trial (both feet on one plate) is flagged two_feet; a walking plate moved
    15 cm forward (the heel lands behind it) is flagged partly_off; flagged contacts give no
    kinetics."""
    d = write_session(tmp_path, seed=5, lab=LabConfig(n_walks=1), special_trials=False)
    st = gaitlab.read_trial(d / "static.c3d")
    fm = filtered_markers(st)
    from gaitlab.events import plate_contacts
    [fp] = [p for p in st.force_plates if p.loaded.any()]
    [c] = assign_feet(fp, fm.markers, plate_contacts(fp.force[:, 2], rate=fp.rate, t0=fp.first_sample_time))
    assert c.two_feet and c.flagged
    t = gaitlab.read_trial(d / "walk01.c3d")
    fm = filtered_markers(t)
    good = wrenches(t, fm)
    assert not any(c.flagged for c in good.contacts)
    moved = replace(t.force_plates[0], corners=t.force_plates[0].corners + np.array([0.15, 0.0, 0.0]))
    t2 = replace(t, force_plates=(moved,) + tuple(t.force_plates[1:]))
    w = wrenches(t2, fm)
    c0 = [c for c in w.contacts if c.plate == 1][0]
    assert c0.partly_off and c0.flagged
    assert not w.measured[c0.side][(w.time > c0.strike) & (w.time < c0.off)].any()


def test_wrenches_match_truth_unfiltered(session, truth):
    """The per-foot ground reaction, unfiltered, equals the walker's foot loads within the plate
    noise (default 2 N RMS per channel: 3 N on a force component, 5 mm on the COP where the
    foot carries more than 200 N)."""
    from gaitlab.forceplates import foot_wrenches
    z, _ = truth
    t = gaitlab.read_trial(session / "walk01.c3d")
    w = foot_wrenches(t.force_plates, filtered_markers(t).markers, cutoff_hz=None)
    for side in ("left", "right"):
        on = w.measured[side]
        F_true = np.nan_to_num(z[f"foot_force_{side}"])
        assert np.sqrt(np.mean((w.force[side][on] - F_true[on]) ** 2)) < 3.0
        heavy = on & (F_true[:, 2] > 200)
        assert np.abs(w.cop[side][heavy, :2] - z[f"foot_cop_{side}"][heavy, :2]).max() < 0.005


def test_body_mass_estimated_overground_from_the_steps_on_the_plates(session, truth):
    """Overground, without a subject mass, joint_loads estimates it from the steps (foot strike
    to foot strike) that stood wholly on the plates, within 0.5 % of the truth (measured
    −0.02 %, two steps: right foot on plate 2 to left foot on plate 3 and on to the next right
    strike; the COM's vertical velocity at the strikes differs by the gait's asymmetry only),
    and says which. The stride from the left
    strike on plate 1 to the one on plate 3, which a rule of whole strides of one side would
    take, holds a double support whose trailing foot stands on the floor: from the plates alone
    it puts the mass more than 2 % low, four times the tolerance the steps meet (measured −4.9 %;
    −5.2 % on the walker before stop 32's, whose double support shared the load otherwise; on
    c3d.org's Qualisys walk −6.5 %)."""
    from gaitlab.forceplates import estimate_body_mass
    z, meta = truth
    m = meta["subject"]["mass_kg"]
    jl, w, g, t = _stages(session / "walk01.c3d", cutoff_hz=None)
    print("estimated", round(jl.body_mass, 2), "truth", m, jl.mass_source)
    assert jl.mass_estimated and abs(jl.body_mass / m - 1) < 0.005
    assert len(w.measured_steps(g.events)) == 2
    assert "2 step(s)" in jl.mass_source and jl.info()["body_mass_source"] == jl.mass_source
    plates = {c.plate: c for c in w.contacts if c.side == "left" and not c.flagged}
    stride = [plates[1].strike, plates[3].strike]
    low = estimate_body_mass(t.force_plates, strikes=stride)
    print("the stride from plate 1 to plate 3, plates alone:", round(low, 2), f"({100 * (low / m - 1):+.1f} %)")
    assert low / m - 1 < -0.02


@pytest.mark.shared_data
def test_body_mass_of_the_qualisys_walker_by_two_routes(data):
    """c3d.org's Qualisys walk stores no mass. Its one whole left stride on the plates begins
    with 95 ms of double support whose trailing right foot stands on the floor, so the mean
    vertical force over it gives 62.6 kg; the one step that stood wholly on the plates (right
    strike on plate 2 to the next left strike) gives 66.8 kg. A second route that shares no
    assumption with it, the linear momentum balance Σ Fz = M (a_z + g) over every frame whose
    ground contact was measured, with the COM's acceleration from the full-body model (its
    mass fractions, not its mass), gives 66.9 kg. The two agree within 1 % (measured 0.15 %;
    on the synthetic walks, where the truth is known, the routes are −0.1 % and +0.2 % off).
    Frame by frame the same balance, Fz/M − (a_z + g), is closer with the steps' mass: RMS
    0.32 m/s² against 0.73 with the stride's (its mean 0.01 against 0.65)."""
    from gaitlab.balance import angular_momentum
    from gaitlab.forceplates import estimate_body_mass
    path = data / "c3d" / "other" / "Qualisys.c3d"
    assert gaitlab.read_trial(path).subject.mass is None
    jl, w, g, t = _stages(path, cutoff_hz=None)
    steps = w.measured_steps(g.events)
    assert len(steps) == 1 and jl.mass_estimated
    am = angular_momentum(jl.states)
    valid = jl.valid["left"] & jl.valid["right"]
    fz = sum(np.nan_to_num(jl.ground[s][0][:, 2]) for s in ("left", "right"))
    az = am.com_acc[valid, 2] + 9.81
    momentum = fz[valid].sum() / az.sum()
    stride = estimate_body_mass(t.force_plates, strikes=g.events.of("foot_strike", "left"))
    print(f"steps {jl.body_mass:.2f} kg, momentum balance {momentum:.2f} kg, the left stride {stride:.2f} kg")
    assert abs(jl.body_mass / momentum - 1) < 0.01
    assert stride / momentum - 1 < -0.05
    rms = {m: float(np.sqrt(np.mean((fz[valid] / m - az) ** 2))) for m in (jl.body_mass, stride)}
    print("vertical momentum balance RMS (m/s²): steps", round(rms[jl.body_mass], 2), "stride", round(rms[stride], 2))
    assert rms[jl.body_mass] < 0.5 * rms[stride]


@pytest.mark.shared_data
def test_plugin_gait_moments_and_powers(data):
    """gait-raw.c3d (no mass: estimated from the one step that stood wholly on its two plates,
    61.5 kg) against the Plug-in Gait moments (per kg ×1000 under "Nmm") and powers (W/kg, z)
    in gait-pig.c3d over each plate-measured cycle: sagittal moments and powers correlate at
    r ≥ 0.9 at the ankle and ≥ 0.8 at knee and hip, per side (issue). The ankle's, which the
    ground reaction's lever about the ankle centre dominates, also agrees in size: our curve per
    kg is Plug-in Gait's times a least-squares scale within 8 % of 1 (the allowance for the two
    models' ankle centres and feet; measured 1.06/1.04 left/right). Per kg it carries the body
    mass: with the 58.4 kg the left stride gave (its right foot 120 ms off the plates) the
    scales were 1.12/1.10."""
    pig = gaitlab.read_trial(data / "c3d" / "plugin_gait" / "gait-pig.c3d")
    jl, *_ = _stages(data / "c3d" / "plugin_gait" / "gait-raw.c3d", cutoff_hz=None)
    assert jl.mass_estimated and 50 < jl.body_mass < 70
    assert {s for s, *_ in jl.cycles_measured} == {"left", "right"}
    tp = pig.markers.time
    for side, c, t0, off, t1 in jl.cycles_measured:
        sel = (jl.time >= t0) & (jl.time <= t1)
        S = side[0].upper()
        for joint in ("ankle", "knee", "hip"):
            need = 0.9 if joint == "ankle" else 0.8
            J = joint.capitalize()
            ref = np.interp(jl.time, tp, pig.extras[f"{S}{J}Moment"].values[:, 0] / 1000.0)
            ok = sel & np.isfinite(ref)
            r = np.corrcoef(jl.moments[(joint, side)][ok, 0], ref[ok])[0, 1]
            if joint == "ankle":
                m = jl.moments[(joint, side)][ok, 0]
                scale = float(np.sum(m * ref[ok]) / np.sum(ref[ok] ** 2))
                print(f"{side} ankle: ours = {scale:.3f} x Plug-in Gait's")
                assert abs(scale - 1) < 0.08, (side, scale)
            refp = np.interp(jl.time, tp, pig.extras[f"{S}{J}Power"].values[:, 2])
            okp = sel & np.isfinite(refp)
            rp = np.corrcoef(jl.powers[(joint, side)][okp], refp[okp])[0, 1]
            print(f"{side} {joint}: moment r={r:.3f}, power r={rp:.3f} ({okp.sum()} frames)")
            assert ok.sum() > 20 and okp.sum() > 15
            assert r >= need and rp >= need, (side, joint, r, rp)
