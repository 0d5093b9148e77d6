"""The synthetic lab's own physics, checked on the files it wrote, read back independently
(ezc3d directly for C3D, the Tekscan reader for films) against the truth it stored."""
from __future__ import annotations

import csv
import hashlib
import json

import numpy as np
import pytest

from conftest import truth_joint_moment
from gaitlab.synth import LabConfig, write_session
from gaitlab.synth.walker import SEGMENTS

NOISE_FREE = LabConfig(marker_noise=0.0, plate_noise=0.0, gap_markers=0)
G = 9.81


@pytest.fixture(scope="module")
def overground(tmp_path_factory):
    return write_session(tmp_path_factory.mktemp("og"), seed=1, lab=NOISE_FREE)


@pytest.fixture(scope="module")
def treadmill(tmp_path_factory):
    return write_session(tmp_path_factory.mktemp("tm"), seed=2, treadmill=True,
                         lab=LabConfig(marker_noise=0.0, plate_noise=0.0, gap_markers=0, n_walks=1))


def _truth(folder, trial):
    return np.load(folder / "truth" / f"{trial}.npz")


def _meta(folder):
    return json.loads((folder / "truth" / "truth.json").read_text())


def _ezc3d_plates(path):
    import ezc3d
    c = ezc3d.c3d(str(path), extract_forceplat_data=True)
    out = []
    for pf in c["data"]["platform"]:
        f = pf["force"].T
        cop = pf["center_of_pressure"].T * 1e-3
        tz = pf["Tz"].T * 1e-3
        out.append((f, cop, tz))
    return out


@pytest.mark.parametrize("knobs, says", [
    (dict(point_rate=400.0), "analog_rate = 1000.0: must be a whole multiple of point_rate (400 Hz)"),
    (dict(analog_rate=50.0), "whole multiple of point_rate"),
    (dict(point_rate=0.0), "point_rate = 0.0: must be positive"),
    (dict(marker_noise=-1e-3), "marker_noise = -0.001: must not be negative"),
    (dict(n_walks=0), "n_walks = 0: must be a whole number, 1 or more"),
    (dict(gap_markers=1.5), "gap_markers = 1.5"),
    (dict(soft_tissue=(0.01, -0.01)), "soft_tissue"),
])
def test_lab_knobs_are_checked_before_anything_is_generated(tmp_path, knobs, says):
    """A lab that cannot be written is refused when it is made, with the knob and the reason
    (before this check, a 400 Hz capture over 1000 Hz plates failed only when the first C3D was
    written, naming static.c3d), and nothing is written."""
    with pytest.raises(ValueError) as e:
        write_session(tmp_path / "s", seed=1, lab=LabConfig(**knobs))
    assert says in str(e.value) and str(e.value).startswith("LabConfig.")
    assert not (tmp_path / "s").exists()
    LabConfig(point_rate=200.0, analog_rate=2000.0, soft_tissue=(0.02, 0.0))   # these are fine


def test_deterministic(tmp_path):
    """Same seed, byte-identical files (every file of the session and its truth), whether the
    walking trials' exact states are computed in worker processes or not."""
    small = LabConfig(n_walks=2)
    a = write_session(tmp_path / "a", seed=7, lab=small, special_trials=False, jobs=2)
    b = write_session(tmp_path / "b", seed=7, lab=small, special_trials=False, jobs=1)
    files = sorted(p.relative_to(a) for p in a.rglob("*") if p.is_file())
    assert len(files) > 15
    for f in files:
        ha = hashlib.sha256((a / f).read_bytes()).hexdigest()
        hb = hashlib.sha256((b / f).read_bytes()).hexdigest()
        assert ha == hb, f


def test_treadmill_walk_is_the_overground_walk_seen_from_the_belt(treadmill, tmp_path):
    """The treadmill walk is the overground walk of the same walker in a frame moving with the
    belt (a Galilean change of frame: the same accelerations, forces and H about the COM), so
    every truth metric that does not name a place in the lab (all but the sagittal placement
    limit, a lab x, and the plates' peak forces, other plates) equals the overground session's
    to 1e-9 (measured ≤ 2e-10): lengths and the speed taken on the belt (a stride is its travel
    under the foot, 1.29 m, not the heel's ~0 in the lab), the margin of stability from the
    COM's velocity relative to the belt."""
    lab = LabConfig(marker_noise=0.0, plate_noise=0.0, gap_markers=0, n_walks=1)
    og = write_session(tmp_path / "og", seed=2, lab=lab, special_trials=False)

    def rows(folder):
        return {(r["side"], r["cycle"], r["metric"]): float(r["value"])
                for r in csv.DictReader(open(folder / "truth" / "truth_metrics.csv")) if r["trial"] == "walk01"}
    a, b = rows(og), rows(treadmill)
    common = [k for k in set(a) & set(b)
              if k[2] != "placement_limit_sagittal" and not k[2].startswith("peak_vertical_force")]
    assert len(common) >= 120 and {"walking_speed", "stride_length", "mos_ap",
                                   "placement_limit_sagittal_pct_stride"} <= {k[2] for k in common}
    worst = max(abs(a[k] - b[k]) / max(abs(a[k]), 1e-12) for k in common)
    print(f"treadmill against overground truth metrics: {len(common)} rows, worst {worst:.1e}")
    assert worst < 1e-9
    assert min(b[k] for k in b if k[2] == "walking_speed") > 1.0


def test_treadmill_plates_carry_body_weight_over_strides(treadmill):
    """Σ plate Fz averaged over whole strides equals m·g within 0.5 % (issue); read with ezc3d."""
    meta = _meta(treadmill)
    z = _truth(treadmill, "walk01")
    strikes = z["event_left_foot_strike"]
    plates = _ezc3d_plates(treadmill / "walk01.c3d")
    fz = sum(np.nan_to_num(f[:, 2]) for f, _, _ in plates)
    t = np.arange(len(fz)) / 1000.0
    sel = (t >= strikes[0]) & (t < strikes[-1])
    assert len(strikes) >= 3
    assert abs(fz[sel].mean() / (meta["subject"]["mass_kg"] * G) - 1) < 0.005


def test_static_trial_weight_and_cop(overground):
    meta = _meta(overground)
    (f, cop, _), = [p for p in _ezc3d_plates(overground / "static.c3d") if np.nanmax(p[0][:, 2]) > 100]
    z = _truth(overground, "static")
    assert abs(f[:, 2].mean() / (meta["subject"]["mass_kg"] * G) - 1) < 1e-5      # float32 file
    com = z["com"][0]
    assert np.abs(cop[:, :2] - com[:2]).max() < 1e-5                                 # COP under the COM


def test_momentum_balance_from_plates(treadmill):
    """dH/dt = Σ (COP − COM) × F + free moments: the plates (ezc3d) against the truth's H.
    Within float32 file precision: 1e-5 of the range of dH/dt."""
    z = _truth(treadmill, "walk01")
    plates = _ezc3d_plates(treadmill / "walk01.c3d")
    lab = _meta(treadmill)["lab"]
    ratio = int(round(lab["analog_rate"] / lab["point_rate"]))     # analog samples per frame
    com = z["com"]
    total = np.zeros_like(com)
    transition = np.zeros(len(com), bool)
    for f, cop, tz in plates:
        f, cop, tz = f[::ratio], cop[::ratio], tz[::ratio]
        loaded = f[:, 2] > 1e-3                         # float32 zero of an unloaded plate
        # ezc3d's COP of a barely loaded plate (heel strike, toe off) is ill-conditioned:
        # those samples are left out of the comparison, not from the sum
        transition |= loaded & (f[:, 2] < 20.0)
        m = np.cross(np.nan_to_num(cop) - com, f) + tz
        total += np.where(loaded[:, None], m, 0.0)
    keep = ~transition
    assert keep.mean() > 0.9
    err = np.abs(total[keep] - z["dH"][keep]).max(axis=0)
    assert (err < 1e-5 * np.ptp(z["dH"], axis=0)).all(), err


def test_overground_plates_carry_the_feet_on_them(overground):
    """Every walking trial's plates (ezc3d) at the marker frames carry exactly the feet whose
    exact COP (the marker-rate truth, evaluated apart from the analog rate) lies on them, and
    nothing else: no footfall on a plate is missed, none off a plate is added. ezc3d keeps the
    amplifier offsets: its mean over the ZERO frames (1–5, no foot on a plate) is taken off.
    Within float32 file precision through the calibration matrix: 1e-5 of body weight."""
    meta = _meta(overground)
    bw = meta["subject"]["mass_kg"] * G
    ratio = int(round(meta["lab"]["analog_rate"] / meta["lab"]["point_rate"]))   # analog samples per frame
    for trial in ("walk01", "walk02", "walk03", "perturbation", "slip"):
        z = _truth(overground, trial)
        plates = _ezc3d_plates(overground / f"{trial}.c3d")
        n = len(z["time"])
        loaded = 0
        for (f, _, _), pl in zip(plates, meta["plates"]):
            lo, hi = np.min(pl["corners"], axis=0), np.max(pl["corners"], axis=0)
            want = np.zeros((n, 3))
            for side in ("left", "right"):
                c = z[f"foot_cop_{side}"]
                on = (c[:, 0] >= lo[0]) & (c[:, 0] <= hi[0]) & (c[:, 1] >= lo[1]) & (c[:, 1] <= hi[1])
                want += np.where(on[:, None], z[f"foot_force_{side}"], 0.0)
            f = f - f[:5 * ratio].mean(axis=0)             # frames 1–5, before any foot lands
            got = f[::ratio]
            assert np.abs(got - want).max() < 1e-5 * bw, (trial, np.abs(got - want).max())
            on = f[:, 2] > 1e-5 * bw
            edges = np.flatnonzero(np.diff(np.concatenate([[0], on.astype(np.int8), [0]])))
            ends = np.concatenate([f[edges[::2], 2], f[edges[1::2] - 1, 2]])
            assert len(edges) >= 2 and ends.max() < 5.0, (trial, ends)
            loaded += int((want[:, 2] > 0).sum())
        assert loaded > 50, trial


def test_walks_strike_the_plates_cleanly(overground):
    """Every plate contact of every overground walking trial is a clean strike, as a lab keeps a
    trial only when the whole foot lands on a plate: while a foot loads a plate, its heel and
    hallux markers (the foot's back and front, the truth's exact positions) lie over
    that plate, at least 5 cm inside its ends (the foot's outline lies a few centimetres
    beyond the markers: the toe tip ~2 cm ahead of the hallux marker). The walks run at the
    subject's speed ± 0.05 m/s from start lines moved so that their heels land on the middle
    plate as at the layout's stride. From one start for all (before stop 27) a marker of walk01
    and of walk03 lay 5–8 mm beyond a plate's end while that foot loaded it (walk03's COP came
    within 15 mm of the end). Measured (seed 1): the markers stay at least 75 mm inside (69 mm
    with the walker before stop 32's)."""
    meta = _meta(overground)
    worst = np.inf
    for trial in ("walk01", "walk02", "walk03", "perturbation", "slip"):
        z = _truth(overground, trial)
        labels = list(z["marker_labels"])
        for side in ("left", "right"):
            pts = [z["markers_clean"][:, labels.index(f"{side[0].upper()}{m}")] for m in ("HEE", "HLX")]
            c, fz = z[f"foot_cop_{side}"], z[f"foot_force_{side}"][:, 2]
            for pl in meta["plates"]:
                lo, hi = np.min(pl["corners"], axis=0), np.max(pl["corners"], axis=0)
                on = (fz > 0) & (c[:, 0] >= lo[0]) & (c[:, 0] <= hi[0]) & (c[:, 1] >= lo[1]) & (c[:, 1] <= hi[1])
                if not on.any():
                    continue
                for q in pts:
                    inside = np.minimum(q[on, 0] - lo[0], hi[0] - q[on, 0])
                    assert (q[on, 1] > lo[1]).all() and (q[on, 1] < hi[1]).all(), (trial, side)
                    worst = min(worst, float(inside.min()))
                    assert inside.min() > 0.05, (trial, side, pl["centre"] if "centre" in pl else lo, inside.min())
    print("least distance of a loading foot's heel or hallux marker to its plate's end (m):", round(worst, 3))


def test_momentum_balance_is_exact_in_the_truth(overground):
    """The generator's own identity, at the analog rate of every walking trial: exact."""
    for trial in ("walk01", "perturbation", "slip"):
        z = _truth(overground, trial)
        total = np.zeros_like(z["com"])
        for side in ("left", "right"):
            f = z[f"foot_force_{side}"]
            c = np.nan_to_num(z[f"foot_cop_{side}"])
            total += np.cross(c - z["com"], f)
            total[:, 2] += z[f"foot_free_moment_{side}"]
        ext = np.zeros_like(total)
        if trial == "perturbation":     # the pull's moment about the COM is not the ground's
            ext = z["dH"] - total
            on = np.abs(z["ext_force"]).sum(axis=1) > 0
            assert (np.abs(ext[~on]) < 1e-9 * np.ptp(z["dH"])).all()
            continue
        assert np.abs(total - z["dH"]).max() < 1e-9 * np.ptp(z["dH"])
        # and the total force: Σ F = m (a_G + g) with no external force
        m = _meta(overground)["subject"]["mass_kg"]
        F = z["foot_force_left"] + z["foot_force_right"]
        assert np.abs(F - m * (z["com_acc"] + [0, 0, G])).max() < 1e-9 * m * G


def test_cop_under_the_stance_foot(overground):
    """The COP lies within the foot's outline in ≥ 95 % of loaded frames (issue), per trial."""
    meta = _meta(overground)
    jc = meta["joint_centres"]
    heel_x = -0.20 * 0.152 * 1.75 - 0.012
    toe_x = jc["mtp_l"]["in_proximal"][0] + 0.035 * 1.75
    for trial in ("walk01", "walk02", "walk03", "perturbation", "slip"):
        z = _truth(overground, trial)
        for side, k in (("left", SEGMENTS.index("foot_l")), ("right", SEGMENTS.index("foot_r"))):
            cop = z[f"foot_cop_{side}"]
            ok = ~np.isnan(cop[:, 0])
            R, A = z["R"][ok, k], z["origin"][ok, k]
            loc = np.einsum("nji,nj->ni", R, cop[ok] - A)
            inside = (loc[:, 0] >= heel_x) & (loc[:, 0] <= toe_x) & (np.abs(loc[:, 1]) <= 0.06)
            assert inside.mean() >= 0.95, (trial, side, inside.mean())


def test_film_totals_match_foot_force_after_lag(overground):
    from gaitlab.io.tekscan import read_asf
    meta = _meta(overground)
    z = _truth(overground, "walk01")
    lag, gain = meta["films"]["walk01"]["lag_s"], meta["films"]["walk01"]["gain"]
    assert np.allclose(z["film_time"][0], lag)
    for side in ("left", "right"):
        film = read_asf(overground / f"walk01_{side[0].upper()}.asf")
        total = film.total_force()
        fz = z[f"film_fz_{side}"]
        # above 5 N some sensels exceed the film's 0.1 kPa noise threshold and the film's sum is
        # gain·Fz (4-decimal kPa values in the file: < 1e-3 N over the film); below, a film
        # may read nothing at all, as real films do at heel strike and toe off
        loaded = fz > 5.0
        assert loaded.sum() > 100
        assert np.abs(total[loaded] - gain * fz[loaded]).max() < 1e-3
        assert (total[~loaded] <= gain * fz[~loaded] + 1e-3).all()


def test_joint_centres_fixed_in_both_segments(overground):
    """Each joint centre (the distal segment's origin) is fixed in the proximal segment frame
    to machine precision, in walking (IK legs) and functional trials."""
    meta = _meta(overground)
    for trial in ("walk01", "slip", "func_hip", "func_shoulder", "static"):
        z = _truth(overground, trial)
        for j, d in meta["joint_centres"].items():
            ip, idist = SEGMENTS.index(d["proximal"]), SEGMENTS.index(d["distal"])
            local = np.einsum("nji,nj->ni", z["R"][:, ip], z["origin"][:, idist] - z["origin"][:, ip])
            assert np.abs(local - d["in_proximal"]).max() < 1e-12, (trial, j)


def test_markers_in_files_match_truth(overground):
    import ezc3d
    meta = _meta(overground)
    c = ezc3d.c3d(str(overground / "walk01.c3d"))
    labels = list(c["parameters"]["POINT"]["LABELS"]["value"])
    z = _truth(overground, "walk01")
    pos = np.transpose(c["data"]["points"][:3], (2, 1, 0)) * 1e-3
    assert set(labels) == set(meta["markers"])
    assert np.abs(pos - z["markers_clean"][:, :len(labels)]).max() < 1e-6     # float32 mm
    # rigid clusters: ≥ 3 markers on every segment
    per_seg = {}
    for k, v in meta["markers"].items():
        per_seg.setdefault(v["segment"], []).append(k)
    assert set(per_seg) == set(SEGMENTS) and min(len(v) for v in per_seg.values()) >= 3


def _strikes(z, side: str):
    """The truth's foot strikes of ``side`` within the record, and their sample indices."""
    t = z["time"]
    s = z[f"event_{side}_foot_strike"]
    s = s[(s >= t[0]) & (s <= t[-1])]
    return s, np.searchsorted(t, s)


def test_walker_looks_like_walking(overground):
    """Speed 1.2–1.4 m/s, cadence 100–120 steps/min, step width ~0.1 m, arm swing, the phases of
    pelvic rotation, obliquity and arm swing, peak Fz."""
    meta = _meta(overground)
    z = _truth(overground, "walk01")
    strikes_l = z["event_left_foot_strike"]
    t = z["time"]
    sel = (t >= strikes_l[0]) & (t < strikes_l[-1])
    speed = z["com_vel"][sel, 0].mean()
    assert 1.2 <= speed <= 1.4
    cadence = 120.0 / np.diff(strikes_l).mean()
    assert 100 <= cadence <= 120
    labels = list(z["marker_labels"])
    heels = {s: z["markers_clean"][:, labels.index(f"{s}HEE")] for s in "LR"}
    width = np.abs(np.median(heels["L"][:, 1]) - np.median(heels["R"][:, 1]))
    assert 0.08 <= width <= 0.14
    ua, tr = SEGMENTS.index("upper_arm_l"), SEGMENTS.index("trunk")
    rel = np.einsum("nji,njk->nik", z["R"][:, tr], z["R"][:, ua])
    swing = np.degrees(np.ptp(np.arctan2(rel[:, 0, 2], rel[:, 2, 2])))
    assert swing > 20
    # phases as in people (Perry & Burnfield; the Schwartz 2008 pelvis norms): at each heel
    # strike the leading side of the pelvis is forward and that side's arm is back; in loading
    # response the stance side of the pelvis is higher (the swing side drops): from 6 to 24 % of
    # the cycle, where the whole Schwartz band (mean ± 1 SD) of obliquity is above zero (the
    # mean crosses zero at 32 %; by 34–40 % the stance side is a little lower)
    o = {name: z["origin"][:, SEGMENTS.index(name)] for name in
         ("thigh_l", "thigh_r", "upper_arm_l", "upper_arm_r", "forearm_l", "forearm_r")}
    for side, other in (("l", "r"), ("r", "l")):
        strikes, i = _strikes(z, "left" if side == "l" else "right")
        assert len(i) >= 2
        assert (o[f"thigh_{side}"][i, 0] > o[f"thigh_{other}"][i, 0] + 0.005).all()
        assert (o[f"forearm_{side}"][i, 0] < o[f"upper_arm_{side}"][i, 0]).all()
        assert (o[f"forearm_{other}"][i, 0] > o[f"upper_arm_{other}"][i, 0]).all()
        for a, b in zip(strikes[:-1], strikes[1:]):
            ss = (t >= a + 0.06 * (b - a)) & (t <= a + 0.24 * (b - a))
            assert (o[f"thigh_{side}"][ss, 2] > o[f"thigh_{other}"][ss, 2]).mean() > 0.9
    bw = meta["subject"]["mass_kg"] * G
    peak = (z["foot_force_left"][:, 2].max()) / bw
    assert 1.0 < peak < 1.45          # 1.32 BW in walk01 (people: 1.1-1.3)


def _sagittal_angles(z, side: str):
    """Knee flexion and ankle dorsiflexion (deg, (n,)) of one side from the truth's segment
    rotations: the angle between the thigh's and shank's long axes, and the foot's forward axis
    against the shank's perpendicular, both in the shank's sagittal plane."""
    R = z["R"]
    th, sh, ft = (R[:, SEGMENTS.index(f"{s}_{side}")] for s in ("thigh", "shank", "foot"))
    # each in the shank frame: x anterior, z proximal
    zt = np.einsum("nji,nj->ni", sh, th[:, :, 2])
    xf = np.einsum("nji,nj->ni", sh, ft[:, :, 0])
    knee = np.degrees(np.arctan2(-zt[:, 0], zt[:, 2]))
    ankle = np.degrees(np.arctan2(xf[:, 2], xf[:, 0]))
    return knee, ankle


def test_walker_swing_ends_like_walking(overground):
    """Terminal swing as in people (:func:`_swing_ends_like_walking`). Measured: the knee lands
    at 4.8–5.9°, the ankle is at most 2.0–2.1° dorsiflexed late in swing (the walker before stop
    32's, with designed foot paths: 17.3–17.7° and ~17°)."""
    z = _truth(overground, "walk01")
    for side, name in (("l", "left"), ("r", "right")):
        knee, ankle = _sagittal_angles(z, side)
        _swing_ends_like_walking(z["time"], knee, ankle, z[f"event_{name}_foot_strike"],
                                 z[f"event_{name}_foot_off"], label=name)


def _swing_ends_like_walking(t, knee, ankle, strikes, offs, *, label: str) -> None:
    """Terminal swing as in people (Perry & Burnfield), asserted: knee flexion (deg, ``knee``
    (n,) at times ``t``) within 10° of extension at each foot strike, ankle dorsiflexion
    (``ankle``) under 15° through the last quarter of each swing (people: ~5° and 0–5°; the
    bounds leave room for the walker's own style). Real walkers meet it: gait-pig's Plug-in
    Gait angles (:func:`test_swing_end_criterion_holds_for_a_real_walker`); c3d.org's Qualisys
    subject through the pipeline's IOR model has 7.8°, 9.0°, 9.7° and 13.1° at its four strikes
    (one over) and 3.3–4.5° late in swing."""
    strikes = strikes[(strikes >= t[0]) & (strikes <= t[-1])]
    i = np.searchsorted(t, strikes)
    print(label, "knee at heel strike", np.round(knee[i], 1))
    assert len(i) >= 2 and (knee[i] < 10).all()
    late_max = []
    for a in strikes:
        before = offs[offs < a]
        if not len(before) or before[-1] < t[0]:
            continue
        late = (t >= a - 0.25 * (a - before[-1])) & (t <= a)
        late_max.append(float(ankle[late].max()))
    print(label, "late-swing ankle max", np.round(late_max, 1))
    assert late_max and max(late_max) < 15


def _gait_pig(data):
    """gait-pig.c3d as Vicon stored it, read with ezc3d: (time (n,) s, label → (n,) getter of a
    stored point's first component with its unset frames NaN, side → {"Foot Strike", "Foot Off"}
    → sorted event times)."""
    import ezc3d
    c = ezc3d.c3d(str(data / "c3d" / "plugin_gait" / "gait-pig.c3d"))
    labels = c["parameters"]["POINT"]["LABELS"]["value"]
    rate, first = c["header"]["points"]["frame_rate"], c["header"]["points"]["first_frame"]
    pts = c["data"]["points"]
    t = (first + np.arange(pts.shape[2])) / rate
    ev = c["parameters"]["EVENT"]
    times = np.asarray(ev["TIMES"]["value"], float)
    times = times[1] if times.ndim == 2 else times

    def first_component(label):
        a = pts[0, labels.index(label)]
        return np.where(np.isfinite(a) & (a != 0.0), a, np.nan)
    events = {side: {lab: np.sort(times[[cx == side and lb == lab for cx, lb in zip(ev["CONTEXTS"]["value"], ev["LABELS"]["value"])]])
                     for lab in ("Foot Strike", "Foot Off")} for side in ("Left", "Right")}
    return t, first_component, events


@pytest.mark.shared_data
def test_swing_end_criterion_holds_for_a_real_walker(data):
    """The swing-end criterion the walker is held to, applied to a person as Vicon measured
    them: gait-pig's stored Plug-in Gait knee and ankle angles (read with ezc3d) and its stored
    events, on the frames where both angles are stored (two strikes a side). Measured: knee
    −1.3…−3.2° at heel strike (a little hyperextended), ankle at most −3.7° (left) and −5.7°
    (right) late in swing."""
    t, angle, events = _gait_pig(data)
    for side in ("Left", "Right"):
        knee, ankle = angle(f"A22:{side[0]}KneeAngles"), angle(f"A22:{side[0]}AnkleAngles")
        of = events[side]
        ok = np.isfinite(knee) & np.isfinite(ankle)
        last = t[ok][-1]
        _swing_ends_like_walking(t[ok], knee[ok], ankle[ok], of["Foot Strike"][of["Foot Strike"] <= last],
                                 of["Foot Off"], label=side)


#: Plug-in Gait names of the Schwartz et al. (2008) angle curves of the joints
_PIG_ANGLE = {"hip": "HipAngles", "knee": "KneeAngles", "ankle": "AnkleAngles"}


def _cycle_mean(t, angle, strikes, percent=np.linspace(0.0, 100.0, 101)):
    """Mean, at ``percent`` of the cycle (default 0–100 in 101 points), over the whole cycles
    between consecutive ``strikes`` of ``angle`` (n,) at ``t`` (n,) (NaN where it is not stored
    throughout one), and how many cycles."""
    pct = np.asarray(percent, float)
    ok = np.isfinite(angle)
    cycles = [np.interp(a + pct / 100 * (b - a), t[ok], angle[ok]) for a, b in zip(strikes[:-1], strikes[1:])
              if a >= t[0] and b <= t[-1] and ok[(t >= a) & (t <= b)].all()]
    return (np.mean(cycles, axis=0) if cycles else np.full(pct.size, np.nan)), len(cycles)


def _angles_like_peoples(curves: dict, norms: dict) -> dict:
    """Share of the Schwartz et al. (2008) free-speed band's points (``norms``) at which each
    sagittal angle curve of ``curves`` ((joint, side) → (101,) deg over the cycle from heel
    strike) lies within the band widened by 5°, the curve's mean offset from the band's middle
    taken out first, and that offset (deg): (joint, side) → (share, offset)."""
    out = {}
    for (joint, side), m in curves.items():
        band = np.asarray(norms[_PIG_ANGLE[joint]]["X"], float)
        pct, lo, hi = band[:, 0], band[:, 1], band[:, 2]
        m = np.interp(pct, np.linspace(0.0, 100.0, len(m)), m)
        offset = float(np.mean(m - 0.5 * (lo + hi)))
        m = m - offset
        out[(joint, side)] = (float(np.mean((m >= lo - 5.0) & (m <= hi + 5.0))), offset)
    return out


@pytest.mark.shared_data
def test_walker_joint_angles_like_peoples(overground, schwartz_free):
    """The issue's "joint kinematics that look like normal walking", against people's: the
    walker's exact sagittal hip, knee and ankle angles (:func:`gaitlab.joints.joint_angles_of`
    of its segment rotations; mean over the cycles of walk01, each side) lie within the
    Schwartz et al. (2008) free-speed band widened by 5°, at 95 % or more of the band's 51
    points, once each curve's mean offset from the band's middle is taken out (what differs by
    model: Plug-in Gait's pelvic tilt and its ankle's static offset put gait-pig's own hip 10–12°
    and its ankle 3–5° below the band's middle). Real walkers meet it
    (:func:`test_joint_angle_criterion_holds_for_real_walkers`). Measured: 1.00 at every joint
    (offsets: hip −1.0°, knee +1.3°, ankle +3.5°). The walker before stop 32, whose feet followed
    designed paths, was at 0.86 (hip: 48° at 75 % of the cycle, 52° at 80 %, people 26° and
    32°), 1.00 (knee) and 0.75 (ankle: −26° at 75 %, people −4°)."""
    from gaitlab.joints import joint_angles_of
    z = _truth(overground, "walk01")
    t, R = z["time"], z["R"]
    curves = {}
    for joint, prox, dist in (("hip", "pelvis", "thigh"), ("knee", "thigh", "shank"), ("ankle", "shank", "foot")):
        for side in ("left", "right"):
            p = prox if prox == "pelvis" else f"{prox}_{side[0]}"
            a = joint_angles_of(R[:, SEGMENTS.index(p)], R[:, SEGMENTS.index(f"{dist}_{side[0]}")], joint=joint, side=side)
            curves[(joint, side)], n = _cycle_mean(t, np.degrees(a[:, 0]), z[f"event_{side}_foot_strike"])
            assert n >= 2
    got = _angles_like_peoples(curves, schwartz_free)
    print("share inside people's band (offset, deg):", {f"{j} {s}": (round(v, 2), round(o, 1)) for (j, s), (v, o) in got.items()})
    assert min(v for v, _ in got.values()) >= 0.95


@pytest.mark.shared_data
def test_joint_angle_criterion_holds_for_real_walkers(data, schwartz_free, qualisys_angles):
    """The criterion of :func:`test_walker_joint_angles_like_peoples` applied to two people:
    gait-pig's stored Plug-in Gait angles (the model of the norms; one whole cycle a side where
    all are stored, the left knee none) and c3d.org's Qualisys subject through the pipeline's
    IOR model and its JCS angles (one cycle a side). Measured: gait-pig 1.00 at every joint
    (offsets: hip −10.4/−11.7°, ankle −3.3/−5.4°, right knee −8.4°); Qualisys 1.00, but the right
    ankle 0.98 (+0.1° beyond at 54 %; offsets −4.9…+3.8°)."""
    t, angle, events = _gait_pig(data)
    curves = {}
    for joint in _PIG_ANGLE:
        for side in ("Left", "Right"):
            m, n = _cycle_mean(t, angle(f"A22:{side[0]}{_PIG_ANGLE[joint]}"), events[side]["Foot Strike"])
            if n:
                curves[(joint, side.lower())] = m
    assert len(curves) == 5                                   # the left knee has no whole cycle
    pig = _angles_like_peoples(curves, schwartz_free)
    ja, g = qualisys_angles
    curves = {}
    for joint in _PIG_ANGLE:
        for side in ("left", "right"):
            curves[(joint, side)], n = _cycle_mean(ja.time, np.degrees(ja.angles[(joint, side)][:, 0]),
                                                   g.events.of("foot_strike", side))
            assert n == 1
    qual = _angles_like_peoples(curves, schwartz_free)
    for name, got in (("gait-pig", pig), ("Qualisys", qual)):
        print(name, "share inside people's band (offset, deg):",
              {f"{j} {s}": (round(v, 2), round(o, 1)) for (j, s), (v, o) in got.items()})
        assert min(v for v, _ in got.values()) >= 0.95, name


def _zxy_angles(R: np.ndarray) -> np.ndarray:
    """(n, 3) deg: rotation, obliquity and tilt of lab_from_segment ``R`` (n, 3, 3) read as
    Rz(rotation) Rx(obliquity) Ry(tilt), the walker's Cardan sequence."""
    obl = np.arcsin(np.clip(R[:, 2, 1], -1, 1))
    return np.degrees(np.column_stack([np.arctan2(-R[:, 0, 1], R[:, 1, 1]), obl,
                                       np.arctan2(-R[:, 2, 0], R[:, 2, 2])]))


def _harmonics(phase: np.ndarray, y: np.ndarray, orders, trend: bool) -> dict:
    """Least-squares (cos, sin) coefficients of ``orders`` of ``y`` against ``phase`` (cycles),
    with a mean and, if ``trend``, a linear drift (the subject's slow turn) fitted alongside."""
    cols = [np.ones_like(phase)] + [f(2 * np.pi * k * phase) for k in orders for f in (np.cos, np.sin)]
    if trend:
        cols.append(phase - phase.mean())
    c, *_ = np.linalg.lstsq(np.column_stack(cols), y, rcond=None)
    return {k: (c[1 + 2 * i], c[2 + 2 * i]) for i, k in enumerate(orders)}


@pytest.fixture(scope="module")
def schwartz_free(data) -> dict:
    """The Schwartz et al. (2008) free-speed normative curves (``data/norms``), read once."""
    return json.loads((data / "norms" / "Schwartz2008.json").read_text())["Schwartz2008"]["Free"]


#: the kinematics' cut-off (Hz) the Qualisys subject is measured at (the pipeline's default);
#: the walker's exact angular momentum is low-passed at it too before the two are compared
PERSON_CUTOFF_HZ = 6.0


@pytest.fixture(scope="module")
def qualisys_body(data):
    """c3d.org's Qualisys sample through the pipeline to its IOR full-body model: (wrenches,
    gait events, joint loads with the segment states), shared by the tests that compare the
    walker with that subject."""
    import gaitlab
    from gaitlab.dynamics import joint_loads
    from gaitlab.events import gait_events
    from gaitlab.forceplates import wrenches
    from gaitlab.joints import joint_centres
    from gaitlab.signal import filtered_markers
    from gaitlab.tracking import segment_poses
    t = gaitlab.read_trial(data / "c3d" / "other" / "Qualisys.c3d")
    fm = filtered_markers(t, cutoff_hz=PERSON_CUTOFF_HZ)
    w = wrenches(t, fm)
    g = gait_events(t, fm, w)
    return w, g, joint_loads(t, fm, joint_centres(t, fm, segment_poses(t, fm)), w, g)


@pytest.fixture(scope="module")
def qualisys_angles(data):
    """c3d.org's Qualisys sample through the pipeline to its IOR model's joint angles, at the
    pipeline's default cut-off: (joint angles, gait events)."""
    import gaitlab
    from gaitlab.events import gait_events
    from gaitlab.forceplates import wrenches
    from gaitlab.joints import joint_angles, joint_centres
    from gaitlab.signal import filtered_markers
    from gaitlab.tracking import segment_poses
    t = gaitlab.read_trial(data / "c3d" / "other" / "Qualisys.c3d")
    fm = filtered_markers(t)
    g = gait_events(t, fm, wrenches(t, fm))
    return joint_angles(t, joint_centres(t, fm, segment_poses(t, fm)), g), g


@pytest.mark.shared_data
def test_upper_body_is_the_measured_one(schwartz_free, qualisys_body):
    """The walker's pelvis, trunk and head (:data:`gaitlab.synth.walker.UPPER_BODY`) are the
    harmonic fits they say they are, re-derived here from the files: the pelvis from the mean
    of the Schwartz et al. (2008) free-speed bands (PiG obliquity as is, PiG rotation negated:
    the walker's rotation is + turning left), the trunk and head from the IOR segments the
    pipeline tracks in c3d.org's Qualisys sample, over its 1.5 strides (left heel strike to the
    second right one; phase from the detected heel strikes, a linear drift removed). Each
    coefficient within 0.005° (half the table's rounding to 0.01°)."""
    from gaitlab.synth.walker import UPPER_BODY
    orders = {"yaw": (1, 3), "roll": (1, 3), "pitch": (2, 4)}
    got = {}
    pel = schwartz_free["PelvisAngles"]
    for comp, angle, sign in (("X", "pitch", 1.0), ("Y", "roll", 1.0), ("Z", "yaw", -1.0)):
        b = np.asarray(pel[comp], float)
        got[("pelvis", angle)] = _harmonics(b[:, 0] / 100, sign * (b[:, 1] + b[:, 2]) / 2, orders[angle], False)
    w, g, jl = qualisys_body
    lhs, rhs = g.events.of("foot_strike", "left"), g.events.of("foot_strike", "right")
    knots = np.sort(np.concatenate([lhs, rhs]))
    assert len(lhs) == 2 and len(rhs) == 2 and knots[0] == lhs[0]     # L R L R
    phase_at = 0.5 * np.arange(len(knots))
    sel = (w.time >= knots[0]) & (w.time <= knots[-1])
    phase = np.interp(w.time[sel], knots, phase_at)
    for seg in ("trunk", "head"):
        a = _zxy_angles(jl.states[seg].rotation[sel])
        for j, angle in enumerate(("yaw", "roll", "pitch")):
            got[(seg, angle)] = _harmonics(phase, a[:, j], orders[angle], True)
    worst = 0.0
    for (seg, angle), h in got.items():
        table = UPPER_BODY[seg][angle][1]
        assert set(table) == set(h), (seg, angle)
        for k, (a, b) in h.items():
            print(seg, angle, k, np.round((a, b), 3), table[k])
            worst = max(worst, abs(a - table[k][0]), abs(b - table[k][1]))
    assert worst <= 0.0051, worst


@pytest.mark.shared_data
def test_people_flexion_is_the_measured_one(schwartz_free):
    """The solved gait's reference (:data:`gaitlab.synth.gait.PEOPLE_FLEXION`) is the harmonic fit
    it says it is: the mean of each Schwartz et al. (2008) free-speed band of hip, knee and ankle
    flexion, harmonics 1–8 by least squares over the band's 50 cycle points, each coefficient
    within 0.005° (half the table's rounding), the fit within 0.6° of the means."""
    from gaitlab.synth.gait import PEOPLE_FLEXION
    worst = 0.0
    for joint, name in (("hip", "HipAngles"), ("knee", "KneeAngles"), ("ankle", "AnkleAngles")):
        b = np.asarray(schwartz_free[name]["X"], float)
        ph, y = b[:-1, 0] / 100, (b[:-1, 1] + b[:-1, 2]) / 2
        A = np.column_stack([np.ones_like(ph)] + [f(2 * np.pi * k * ph) for k in range(1, 9) for f in (np.cos, np.sin)])
        c, *_ = np.linalg.lstsq(A, y, rcond=None)
        assert np.abs(A @ c - y).max() < 0.6
        mean, harm = PEOPLE_FLEXION[joint]
        table = np.array([mean] + [v for k in range(1, 9) for v in harm[k]])
        worst = max(worst, float(np.abs(table - c).max()))
    assert worst <= 0.0051, worst


@pytest.fixture(scope="module")
def wbam_person_and_walker(qualisys_body):
    """Per-plane WBAM ranges (normalised by M·V·h_COM, Herr & Popovic 2008) of the subject of
    c3d.org's Qualisys sample, through the pipeline's IOR full-body model, one cycle a side
    (heel strike to heel strike), and of the walker at that subject's speed, cadence and step
    width (its ankle centres as far apart at heel strike as the subject's at successive strikes:
    0.132 m; the walker's default 0.10 m between heel centres puts them 0.109 m apart), scaled
    to the subject's mean COM height, over one stride; with the walker's H per segment group.
    The walker's H is low-passed as the subject's markers are (:data:`PERSON_CUTOFF_HZ`, over
    its periodic stride repeated), so that like is compared with like: the filter takes part of
    a person's range too (the subject's sagittal range is 0.0497 at 6 Hz, 0.0545 at 10 and 0.0600
    at 20 Hz, noise included), and 6 Hz takes next to nothing of the walker's (0.0617 → 0.0618;
    of the walker before stop 32's, 5 %: 0.154 → 0.147)."""
    from gaitlab.balance import angular_momentum
    from gaitlab.signal import lowpass
    from gaitlab.synth.walker import WalkerParams, generate_walk
    w, g, jl = qualisys_body
    am = angular_momentum(jl.states)
    person, cycle_s, speeds, com_z = [], [], [], []
    for side in ("left", "right"):
        fs = g.events.of("foot_strike", side)
        sel = (w.time >= fs[0]) & (w.time <= fs[1])
        V, hc = am.com_vel[sel, 0].mean(), am.com[sel, 2].mean()
        person.append(np.ptp(am.H[sel], axis=0) / (am.mass * V * hc))
        cycle_s.append(fs[1] - fs[0])
        speeds.append(V)
        com_z.append(hc)
    V, cadence, hc = float(np.mean(speeds)), 120.0 / float(np.mean(cycle_s)), float(np.mean(com_z))
    # the subject's step width: the lateral distance of its ankle centres at successive strikes
    strikes = sorted((x, s[0]) for s in ("left", "right") for x in g.events.of("foot_strike", s))
    ankle_y = {s: (lambda x, s=s: np.interp(x, w.time, jl.states[f"foot_{s}"].proximal[:, 1])) for s in "lr"}
    width = float(np.mean([abs(ankle_y[sb](b) - ankle_y[sa](a)) for (a, sa), (b, sb) in zip(strikes, strikes[1:])]))

    def walk(height, step_width):
        p = WalkerParams(speed=V, cadence=cadence, height=height, step_width=step_width)
        wk = generate_walk(p, duration=p.stride_time, rate=500.0)
        al, ar = (wk.kin.feet[s].ankle.v[0, 1] for s in ("left", "right"))
        return p, wk, wk.dyn.com.v[:, 2].mean(), al - ar
    _, _, h0, w0 = walk(1.75, 0.10)                  # its ankles are wider apart than its heels
    p, wk, hw, wa = walk(1.75 * hc / h0, width - (w0 - 0.10))
    norm = p.mass * p.speed * hw
    legs = ("thigh", "shank", "foot", "toes")
    groups = {"swing+stance legs": [k for k in wk.dyn.H_seg if k.split("_")[0] in legs],
              "trunk+head": ["trunk", "head"]}
    n = len(wk.t)

    def filtered(h):                          # the middle of five repeats of the periodic stride
        return lowpass(np.tile(h, (5, 1)), rate=500.0, cutoff=PERSON_CUTOFF_HZ)[2 * n:3 * n]
    parts = {g_: filtered(sum(wk.dyn.H_seg[k] for k in ks) / norm) for g_, ks in groups.items()}
    out = {"person": np.array(person), "walker": np.ptp(filtered(wk.dyn.H / norm), axis=0),
           "walker_exact": np.ptp(wk.dyn.H, axis=0) / norm,
           "walker_parts": {g_: np.ptp(v, axis=0) for g_, v in parts.items()},
           "speed": V, "cadence": cadence, "height": p.height, "ankle_width": (width, wa)}
    print({k: np.round(v, 4) if isinstance(v, np.ndarray) else v for k, v in out.items()})
    out.update(walk=wk, params=p, norm=norm, filtered=filtered)
    return out


def _assert_walker_like_a_person(r: dict, plane: int) -> None:
    """The walker's WBAM range in ``plane`` (0 frontal, 1 sagittal, 2 transverse) within a factor
    of 1.5 of each of the person's two (one a side), printed."""
    ratio = r["walker"][plane] / r["person"][:, plane]
    print(("frontal", "sagittal", "transverse")[plane], "walker / person", np.round(ratio, 2), r["walker_parts"])
    assert ((ratio > 1 / 1.5) & (ratio < 1.5)).all(), ratio


@pytest.mark.shared_data
@pytest.mark.xfail(strict=True, reason=(
    "the walker's frontal WBAM range is 0.35 of the subject's (0.019 against 0.055 of M·V·h_COM): "
    "its feet keep their lanes, and its legs move laterally relative to its COM far less than the "
    "subject's (their −(z − z_c)·v_y term 0.009 against 0.032). Whether the subject is the "
    "reference is open: its plates do not confirm its kinematic frontal H over its one step "
    "wholly on them, its stance feet move laterally at 0.08–0.10 m/s and its swing knees bend "
    "13–18° in the frontal plane (docs/walker_vs_people.md §5)"))
def test_walker_frontal_wbam_like_a_persons(wbam_person_and_walker):
    """The walker's frontal WBAM range within a factor of 1.5 of a person's: the subject of
    c3d.org's Qualisys sample (measured 0.055 M·V·h_COM both sides), the walker at that subject's
    1.45 m/s, 125 steps/min and 0.13 m step width, scaled to the subject's COM height (1.59 m
    tall), its H low-passed at the subject's 6 Hz (measured 0.019, 0.35 of the subject's; the
    walker before stop 32's, with designed foot paths, 0.050, 0.91, because its swing ankle swung
    4.6 cm outward at 70 % of the cycle, an artefact of its MTP path under a yawed, pitched foot).
    The factor allows for one subject and one stride a side, measured through the pipeline's own
    model, against one walker's style."""
    _assert_walker_like_a_person(wbam_person_and_walker, 0)


@pytest.mark.shared_data
def test_walker_transverse_wbam_like_a_persons(wbam_person_and_walker):
    """As the frontal test, for the transverse range (measured 1.02 and 0.93 of the subject's;
    before stop 32, with designed foot paths, 1.63–1.79)."""
    _assert_walker_like_a_person(wbam_person_and_walker, 2)


@pytest.mark.shared_data
def test_walker_sagittal_wbam_like_a_persons(wbam_person_and_walker):
    """As the frontal test, for the sagittal range (measured 1.24 of the subject's; before stop
    32, with designed foot paths, 2.95)."""
    _assert_walker_like_a_person(wbam_person_and_walker, 1)


@pytest.mark.shared_data
def test_walker_body_moved_as_people_has_a_persons_sagittal_wbam(wbam_person_and_walker, schwartz_free):
    """Where the sagittal test's gap lies. The walker of the person tests (its segments and their
    parameters, its pelvis, trunk, head and arms as they move) posed with people's mean hip, knee
    and ankle flexion instead of its own (Schwartz et al. 2008, free speed, the mean of each band
    fitted by eight harmonics, within 0.6°; the legs without ab/adduction or axial rotation) has a
    sagittal WBAM range within the person tests' factor of 1.5 of the Qualisys subject's
    (measured 0.035, 0.70 of the subject's 0.050, at the same 6 Hz: near the factor's low end,
    as a mean over many people is smoother than any one of them). H about the COM depends only on
    how the segments move relative to one another, not on the pelvis's path, so no ground is
    needed. Printed beside it, the same body with its own legs' flexion alone (0.059; the walker
    itself 0.062, 1.24 of the subject's, so the legs' other rotations barely count) and with
    people's flexion at one joint only (hip 0.043, knee 0.048, ankle 0.059). The walker's own
    flexion is people's mean corrected into a consistent gait (:mod:`gaitlab.synth.gait`); before
    stop 32 its designed foot paths gave 0.144 (2.95 of the subject's), its hip flexing to 52° at
    80 % of the cycle (people's 32°)."""
    from gaitlab.synth import jets as J
    from gaitlab.synth import walker as W
    r = wbam_person_and_walker
    wk, p = r["walk"], r["params"]
    t, T, t0 = J.time_jet(wk.t), p.stride_time, wk.pelvis_coeffs["t0"]
    zero = J.const(np.zeros(len(wk.t)))
    omega = 2 * np.pi / T

    def fourier(phase, y, n):       # least squares: J.fourier's coefficients of n harmonics, worst error
        A = np.column_stack([np.ones_like(phase)] + [f(2 * np.pi * k * phase) for k in range(1, n + 1)
                                                     for f in (np.cos, np.sin)])
        c, *_ = np.linalg.lstsq(A, y, rcond=None)
        return [c[0]] + [(c[2 * k - 1], c[2 * k]) for k in range(1, n + 1)], float(np.abs(A @ c - y).max())
    own_rel = {j: J.matmul(J.transpose(wk.kin.R[a]), wk.kin.R[b]) for j, (a, b) in W.JOINTS.items()}
    legs = (("hip", "HipAngles", True), ("knee", "KneeAngles", False), ("ankle", "AnkleAngles", True))
    angles = {}                     # (people | own, joint, side) → flexion (rad), a Jet in time
    for joint, name, _ in legs:
        band = np.asarray(schwartz_free[name]["X"], float)
        coeffs, err = fourier(band[:-1, 0] / 100, np.deg2rad((band[:-1, 1] + band[:-1, 2]) / 2), 8)
        assert err < np.deg2rad(0.6)
        for side, shift in (("l", 0.0), ("r", 0.5)):                  # 0 at that side's strike
            angles["people", joint, side] = J.fourier(t - (t0 + shift * T), omega, coeffs)
            R = own_rel[f"{joint}_{side}"].v
            a = np.arctan2(-R[:, 2, 0], R[:, 0, 0]) if joint == "ankle" else np.arctan2(R[:, 0, 2], R[:, 2, 2])
            coeffs_own, _ = fourier((wk.t - t0) / T, {"hip": -a, "knee": a, "ankle": -a}[joint], 20)
            angles["own", joint, side] = J.fourier(t - t0, omega, coeffs_own)

    def sagittal_range(from_people):
        rel = dict(own_rel)
        for side, sd in (("l", "left"), ("r", "right")):
            for joint, _, hanging in legs:
                angle = angles["people" if joint in from_people else "own", joint, side]
                rel[f"{joint}_{side}"] = W.joint_rotation(angle, zero, zero, side=sd, hanging=hanging)
            rel[f"mtp_{side}"] = W.joint_rotation(zero, zero, zero, side=sd)
        kin = W.pose_kinematics(t, p, wk.geo, pelvis_origin=wk.kin.origin["pelvis"],
                                pelvis_R=wk.kin.R["pelvis"], rel=rel)
        H = W.dynamics(kin, wk.inertia, sum(s.mass for s in wk.inertia.values()), np.zeros((len(wk.t), 3)), None).H
        return float(np.ptp(r["filtered"](H / r["norm"])[:, 1]))
    got = {joints: sagittal_range(joints) for joints in
           ((), ("hip",), ("knee",), ("ankle",), ("hip", "knee", "ankle"))}
    print("sagittal WBAM range (M·V·h_COM) with people's flexion at", {k or "none": round(v, 4) for k, v in got.items()},
          "the walker's own", round(float(r["walker"][1]), 4), "the subject's", r["person"][:, 1])
    ratio = got[("hip", "knee", "ankle")] / r["person"][:, 1]
    assert ((ratio > 1 / 1.5) & (ratio < 1.5)).all(), ratio


#: Plug-in Gait's names of the Schwartz et al. (2008) moment bands, per joint
_PIG_MOMENT = {"hip": "HipMoment", "knee": "KneeMoment", "ankle": "AnkleMoment"}


def _push_off_peaks(path) -> list[tuple[float, float]]:
    """Each push-off peak of the quasi-static ankle moment (COP − ankle centre) × F + T from the
    plates of the trial at ``path`` (mediolateral component, per kg of the body mass the joint
    loads use; in the last half of each stance wholly on the plates; markers at 15 Hz, so that
    the ankle centre barely smooths the lever) and the fraction a 6 Hz low-pass of the plates
    takes of it (< 0: adds): [(peak N·m/kg, fraction), ...]. The foot's inertia is negligible
    at push-off, so for a person this is a measured truth of the moment's shape."""
    import gaitlab
    from gaitlab.dynamics import joint_loads
    from gaitlab.events import gait_events
    from gaitlab.forceplates import foot_wrenches, wrenches
    from gaitlab.joints import joint_centres
    from gaitlab.signal import filtered_markers
    from gaitlab.tracking import segment_poses
    t = gaitlab.read_trial(path)
    fm = filtered_markers(t, cutoff_hz=15.0)
    w = wrenches(t, fm)
    jl = joint_loads(t, fm, joint_centres(t, fm, segment_poses(t, fm)), w, gait_events(t, fm, w))
    heading = np.gradient(jl.states["pelvis"].com, fm.markers.time, axis=0)[:, :2].mean(axis=0)
    ml = np.array([-heading[1], heading[0], 0.0]) / np.hypot(*heading)
    # the same plate contacts as the stage found, unfiltered and at 6 Hz
    raw, low = (foot_wrenches(t.force_plates, fm.markers, cutoff_hz=c, contacts=w.contacts) for c in (None, 6.0))
    out = []
    for side in ("left", "right"):
        ankle = jl.states[f"foot_{side[0]}"].proximal
        on = np.flatnonzero(raw.measured[side] & (raw.force[side][:, 2] > 50.0))
        for run in np.split(on, np.flatnonzero(np.diff(on) > 1) + 1):
            if len(run) < 20:
                continue
            late = run[len(run) // 2:]
            m = [(np.cross(np.nan_to_num(wr.cop[side][late]) - ankle[late], wr.force[side][late])
                  + wr.free_moment[side][late]) @ ml / jl.body_mass for wr in (raw, low)]
            sign = np.sign(m[0][np.argmax(np.abs(m[0]))])
            peak_raw, peak_low = ((sign * mm).max() for mm in m)
            out.append((float(peak_raw), float(1.0 - peak_low / peak_raw)))
    return out


@pytest.mark.shared_data
def test_walker_push_off_moment_is_as_smooth_as_a_persons(data, overground):
    """A 6 Hz low-pass of the plates changes the walker's push-off ankle moment peak (the
    quasi-static moment of :func:`_push_off_peaks`, noise-free walk01) by less than 1.5 %, as it
    does a person's: the Qualisys subject's two push-off peaks (2000 Hz plates) lose 0.1 and
    0.4 %. The 1.5 % allows for one subject; a peak with a corner (rising until the other foot's
    strike and then cut by the weight shift) loses 4.5–6.4 % (branch s29-solved-gait), and a
    kinetics test then measures the filter as much as the pipeline. Measured: the walker's peak
    (1.62 N·m/kg; the subject's 1.22–1.28) changes by 0.4–0.6 % (the walker before stop 32's,
    with designed foot paths: 2.5 N·m/kg, 0.5 %)."""
    person = _push_off_peaks(data / "c3d" / "other" / "Qualisys.c3d")
    walker = _push_off_peaks(overground / "walk01.c3d")
    print("push-off peak (N·m/kg) and what 6 Hz takes of it: person", np.round(person, 3),
          "walker", np.round(walker, 3))
    assert len(person) == 2 and len(walker) >= 2
    assert all(abs(f) < 0.015 for _, f in person)      # the reference holds as stated
    assert all(abs(f) < 0.015 for _, f in walker), walker


def _truth_moment_cycles(z, meta, joint: str, side: str, percent: np.ndarray) -> np.ndarray:
    """The walker's exact sagittal ``joint`` moment (N·m/kg, internal, in the JCS the pipeline
    reports: extensor and plantarflexor positive), averaged over its whole cycles in the record
    and sampled at ``percent`` of the cycle."""
    return _cycle_mean(z["time"], truth_joint_moment(z, meta, joint, side)[:, 0],
                       _strikes(z, side)[0], percent)[0]


def test_walker_moments_look_like_walking(overground, schwartz_free):
    """The walker's exact sagittal hip, knee and ankle moments, mean over its cycles per side,
    lie within the Schwartz et al. (2008) free-speed band (real, ``data/norms``) widened by
    0.2 N·m/kg at 80 % or more of the band's 51 points. The widening allows for what differs
    by model (Plug-in Gait's frames, segment parameters and foot) and for the walker's own
    style; the 80 % lets a few points of the band's steepest stretches go, where a couple of
    percent of timing moves a curve out. A real walker passes: gait-pig's Plug-in Gait moments
    (gait-raw's subject, 1–2 cycles a side) are inside at 0.82–1.00 of the points. The walker
    (seed 1) is at 0.92–0.94 (hip), 0.98 (knee) and 0.92 (ankle); before stop 32, with designed
    foot paths, at 0.25, 0.51 and 0.69–0.71, its hip moment swinging between ±1.2…1.6 N·m/kg
    three times a stride, swing included, and its ankle's reaching 2.5."""
    norms = schwartz_free
    z, meta = _truth(overground, "walk01"), _meta(overground)
    inside = {}
    for joint, name in _PIG_MOMENT.items():
        band = np.asarray(norms[name]["X"], float)
        pct, lo, hi = band[:, 0], band[:, 1] * 1e-3, band[:, 2] * 1e-3      # N·mm/kg → N·m/kg
        for side in ("left", "right"):
            m = _truth_moment_cycles(z, meta, joint, side, pct)
            inside[(joint, side)] = float(np.mean((m >= lo - 0.2) & (m <= hi + 0.2)))
    print("share of the band's points inside it (widened by 0.2 N·m/kg):",
          {f"{j} {s}": round(v, 2) for (j, s), v in inside.items()})
    assert min(inside.values()) >= 0.8


def test_perturbation_and_slip(overground):
    meta = _meta(overground)
    z = _truth(overground, "perturbation")
    on = np.abs(z["ext_force"][:, 0]) > 0
    assert np.isclose(z["ext_force"][on, 0], 44.5).all()
    rate = meta["lab"]["point_rate"]
    assert abs(on.sum() / rate - 0.5) <= 1.1 / rate                  # 0.5 s, to a frame
    t_on = z["time"][on][0]
    offs = z["event_right_foot_off"]
    assert 0 < t_on - offs[offs <= t_on].max() < 0.06                 # just after a toe off
    s = _truth(overground, "slip")
    spec = meta["films"]["slip"]["slip"]
    heel = s["markers_clean"][:, list(s["marker_labels"]).index("LHEE")]
    vel = np.gradient(heel[:, 0], 1.0 / rate)
    t0 = meta["films"]["slip"]["onset_time_s"]
    window = (s["time"] >= t0) & (s["time"] <= t0 + spec["duration"])
    disp = heel[window, 0].max() - heel[window, 0].min()
    assert abs(disp - spec["distance"]) < 0.01                        # foot flat while it slides
    assert abs(vel[window].max() - 1.875 * spec["distance"] / spec["duration"]) < 0.02
    rows = list(csv.DictReader(open(overground / "truth" / "truth_metrics.csv")))
    got = {r["metric"]: float(r["value"]) for r in rows if r["trial"] == "slip"}
    assert got["slip_distance"] == spec["distance"]


def test_truth_metrics_match_the_pipeline(overground, tmp_path):
    """The pipeline's data-quality metrics on the written files equal the truth's exact values
    (peak plate force within the float32 file precision, durations and gap fractions exactly)."""
    from gaitlab.pipeline import run
    [res] = run(overground, tmp_path / "out")
    assert not res.failed
    got = {(r["trial"], r["metric"]): float(r["value"])
           for r in csv.DictReader(open(res.out / "metrics.csv"))}
    truth = list(csv.DictReader(open(overground / "truth" / "truth_metrics.csv")))
    assert list(truth[0]) == ["subject", "session", "trial", "side", "cycle", "metric", "value", "unit"]
    checked = 0
    for r in truth:
        key = (r["trial"], r["metric"])
        if key in got and r["metric"].startswith(("peak_vertical_force", "trial_duration", "marker_gap")):
            assert abs(got[key] - float(r["value"])) <= 1e-3 + 1e-6 * abs(float(r["value"])), key
            checked += 1
    assert checked >= 30


@pytest.mark.parametrize("n", [103, 828, 101])
def test_pelvis_solve_matches_the_dense_system(n):
    """The walker's pelvis solve, (I − diag(β) D₂) x = b by preconditioned conjugate gradients,
    against the dense system built here from the definition of D₂ (the second derivative of the
    periodic trigonometric interpolant, Nyquist term dropped: D₂ applied to each unit vector in
    Fourier space). β varies as the walker's does (±40 %: the vertical force between 0.7 and
    1.4 body weights), and with β ≤ 0 at one point the dense fallback must give the same answer.
    Tolerance 1e-10 relative: a direct solve of these systems (condition number ~1e4 at n =
    828) is exact to about 1e-12."""
    from gaitlab.synth.walker import _solve_pelvis
    period = n / 100.0
    k = np.fft.fftfreq(n, d=1.0 / n)
    if n % 2 == 0:
        k[n // 2] = 0.0
    D2 = np.real(np.fft.ifft(-(2 * np.pi * k / period)[:, None] ** 2 * np.fft.fft(np.eye(n), axis=0), axis=0))
    rng = np.random.default_rng(n)
    beta = 0.095 * (1 + 0.4 * np.sin(np.linspace(0, 4 * np.pi * period, n)) + 0.05 * rng.random(n))
    b = np.cumsum(rng.normal(size=(n, 2)), axis=0) * 0.01
    for bt in (beta, np.where(np.arange(n) == n // 3, -0.01, beta)):
        x = _solve_pelvis(bt, b, period)
        exact = np.linalg.solve(np.eye(n) - bt[:, None] * D2, b)
        assert np.abs(x - exact).max() <= 1e-10 * np.abs(exact).max()
