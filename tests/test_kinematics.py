"""Kinematics stages against the synthetic truth, physics-free invariances, and Plug-in Gait."""
from __future__ import annotations

import csv
import json
from dataclasses import replace

import numpy as np
import pytest

from conftest import physics_residuals
from gaitlab.joints import joint_angles, joint_angles_of, joint_centres
from gaitlab.signal import filtered_markers
from gaitlab.synth import LabConfig, write_session
from gaitlab.synth.walker import SEGMENTS
from gaitlab.tracking import segment_poses
from gaitlab.trial import Markers, Trial

PAIRS = (("hip", "pelvis", "thigh"), ("knee", "thigh", "shank"), ("ankle", "shank", "foot"))


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    return write_session(tmp_path_factory.mktemp("kin"), seed=5, lab=LabConfig(n_walks=2), special_trials=False)


def _truth(folder, trial):
    return np.load(folder / "truth" / f"{trial}.npz")


def _angles_from_markers(markers: Markers, events=None):
    t = Trial(markers=markers)
    fm = filtered_markers(t, cutoff_hz=6.0)
    unfiltered = replace(fm, markers=markers)          # noise-free checks skip the filter
    poses = segment_poses(t, unfiltered)
    jc = joint_centres(t, unfiltered, poses)
    return joint_angles(t, jc), jc


def _true_angles(z):
    from gaitlab.joints import segment_angles_of
    out = {}
    pairs = PAIRS + (("shoulder", "trunk", "upper_arm"), ("elbow", "upper_arm", "forearm"))
    for joint, prox, dist in pairs:
        for sg, side in (("_l", "left"), ("_r", "right")):
            pk = prox if prox in ("pelvis", "trunk") else prox + sg
            out[(joint, side)] = joint_angles_of(z["R"][:, SEGMENTS.index(pk)], z["R"][:, SEGMENTS.index(dist + sg)],
                                                 joint=joint, side=side)
    for sg, side in (("_l", "left"), ("_r", "right")):
        for seg, key in (("pelvis", "pelvis"), ("trunk", "trunk"), ("foot" + sg, "foot_progression")):
            out[(key, side)] = segment_angles_of(z["R"][:, SEGMENTS.index(seg)], segment=key, side=side)
    return out


def test_noise_free_angles_equal_truth(lab):
    """Noise-free markers: SCoRE hips, midpoint knees and ankles and landmark frames reproduce
    the walker's segment frames, so the angles equal the truth (1e-6 rad: SCoRE's solve)."""
    z = _truth(lab, "walk01")
    mk = Markers(tuple(z["marker_labels"]), z["markers_clean"], 100.0)
    ang, jc = _angles_from_markers(mk)
    assert jc.poses.methods["hip_l"] == "score"
    truth = _true_angles(z)
    for key, a in ang.angles.items():
        assert np.abs(a - truth[key]).max() < 1e-6, key


def test_clinical_signs(lab):
    """Knee and elbow flexion positive, hip abduction (generator: positive abduction) gives a
    negative adduction angle, hip flexion positive at heel strike."""
    z = _truth(lab, "func_knee")
    k = _true_angles(z)[("knee", "left")][:, 0]
    assert k.min() > -1e-9 and np.degrees(k.max()) > 70
    z = _truth(lab, "func_hip")
    a = _true_angles(z)[("hip", "left")]
    assert np.degrees(a[:, 1].min()) < -15 and a[:, 1].max() < 1e-9       # abduction only
    z = _truth(lab, "walk01")
    hs = z["event_left_foot_strike"][1]
    i = int(np.argmin(np.abs(z["time"] - hs)))
    assert np.degrees(_true_angles(z)[("hip", "left")][i, 0]) > 10           # thigh forward at contact


def test_rotating_the_lab_leaves_angles_unchanged(lab):
    """A rigidly moved and rotated lab (and mm instead of m) gives the same angles: 1e-9 rad
    for the moved arrays, float32 precision (1e-5 rad) through C3D files in m and in mm."""
    z = _truth(lab, "walk01")
    labels = tuple(z["marker_labels"])
    pos = z["markers_clean"]
    base, _ = _angles_from_markers(Markers(labels, pos, 100.0))
    rng = np.random.default_rng(3)
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    w, x, y, zq = q
    R = np.array([[1 - 2 * (y * y + zq * zq), 2 * (x * y - zq * w), 2 * (x * zq + y * w)],
                  [2 * (x * y + zq * w), 1 - 2 * (x * x + zq * zq), 2 * (y * zq - x * w)],
                  [2 * (x * zq - y * w), 2 * (y * zq + x * w), 1 - 2 * (x * x + y * y)]])
    moved, _ = _angles_from_markers(Markers(labels, pos @ R.T + [3.0, -7.0, 0.5], 100.0))
    # joint angles are relative, so invariant; pelvis, trunk and foot progression are angles
    # in the lab frame, which the reader re-establishes (walking +x, +z up) on every file
    relative = [k for k in base.angles if k[0] in ("hip", "knee", "ankle", "shoulder", "elbow")]
    assert len(relative) == 10
    for key in relative:
        assert np.abs(moved.angles[key] - base.angles[key]).max() < 1e-9, key


def test_mm_and_m_files_give_the_same_angles(lab, tmp_path):
    import gaitlab
    t = gaitlab.read_trial(lab / "walk01.c3d")
    a = gaitlab.read_trial(gaitlab.write_c3d(t, tmp_path / "m.c3d", point_unit="m"))
    b = gaitlab.read_trial(gaitlab.write_c3d(t, tmp_path / "mm.c3d", point_unit="mm"))
    ang = []
    for tr in (a, b):
        fm = filtered_markers(tr)
        ang.append(joint_angles(tr, joint_centres(tr, fm, segment_poses(tr, fm))).angles)
    for key in ang[0]:
        assert np.nanmax(np.abs(ang[0][key] - ang[1][key])) < 1e-5, key


def test_pipeline_segment_lengths_match_truth(lab, tmp_path):
    """Default lab (0.5 mm noise): segment_length in metrics.csv within 1 % of truth_metrics.csv
    for the walking and functional hip trials: thighs, shanks, upper arms, forearms, both sides."""
    from gaitlab.pipeline import run
    [res] = run(lab, tmp_path / "out")
    got = {}
    for r in csv.DictReader(open(res.out / "metrics.csv")):
        if r["metric"].startswith("segment_length") and r["trial"] in ("walk01", "walk02", "func_hip"):
            got[(r["trial"], r["side"], r["metric"])] = float(r["value"])
    truth = {(r["side"], r["metric"]): float(r["value"])
             for r in csv.DictReader(open(lab / "truth" / "truth_metrics.csv")) if r["metric"].startswith("segment_length")}
    assert len(got) == 24
    errs = {k: abs(v / truth[(k[1], k[2])] - 1) for k, v in got.items()}
    assert max(errs.values()) < 0.01, errs
    cyc = list(csv.DictReader(open(res.out / "cycles.csv")))
    knee = [r for r in cyc if r["trial"] == "walk01" and r["variable"] == "knee_angle_sagittal" and r["side"] == "left"]
    assert knee and len(knee) % 101 == 0 and knee[0]["unit"] == "deg"


@pytest.mark.shared_data
def test_plugin_gait_angles_from_the_pipeline(data, tmp_path):
    """`gaitlab run gait-raw.c3d`: hip, knee and ankle sagittal angles correlate with the
    Plug-in Gait angles stored in gait-pig.c3d at r ≥ 0.9 per joint and side (issue)."""
    import gaitlab
    from gaitlab.pipeline import run
    [res] = run(data / "c3d" / "plugin_gait" / "gait-raw.c3d", tmp_path / "out")
    rows = list(csv.DictReader(open(res.out / "trials" / "gait-raw" / "joint_angles.csv")))
    pig = gaitlab.read_trial(data / "c3d" / "plugin_gait" / "gait-pig.c3d")
    for joint in ("hip", "knee", "ankle"):
        for side, S in (("left", "L"), ("right", "R")):
            ours = np.array([float(r[f"{side}_{joint}_angle_sagittal_deg"] or "nan") for r in rows])
            ref = pig.extras[f"{S}{joint.capitalize()}Angles"].values[:, 0]
            ok = np.isfinite(ours) & np.isfinite(ref)
            assert ok.sum() > 100
            r = np.corrcoef(ours[ok], ref[ok])[0, 1]
            assert r >= 0.9, (joint, side, r)


@pytest.mark.shared_data
def test_walking_hip_centres_lie_medial_of_the_asis(data, monkeypatch):
    """c3d.org's Qualisys walk (IOR markers, no functional trial): the hip centres lie medial of
    their ASIS markers, as a hip does (Bell et al. 1990: by ~14 % of the ASIS width, 34 mm on
    this 241 mm pelvis), at least 15 mm in the pelvis frame. SCoRE over the walk, well
    conditioned (0.046) but driven along the poorly fixed flexion axis by soft-tissue artefact,
    puts them 12–15 mm lateral of the ASIS. The model takes the Harrington regression instead
    (:data:`gaitlab.body.HJC_SCORE_MAX_OFFSET`) and says so in its methods; the synthetic walk,
    whose SCoRE is exact, keeps SCoRE (``test_noise_free_angles_equal_truth``). Two physics
    identities agree that the regression's hips are the better ones: the momentum balance of
    the whole body against the plates, and the top-down against the bottom-up hip moments, are
    both closer with them than with SCoRE's (measured 0.315 against 0.333 N·m/kg RMS; 0.308 and
    0.315 against 0.330 and 0.338, per kg of the 66.8 kg the plates give since stop 27)."""
    import gaitlab
    import gaitlab.body
    t = gaitlab.read_trial(data / "c3d" / "other" / "Qualisys.c3d")
    fm = filtered_markers(t)
    jc = joint_centres(t, fm, segment_poses(t, fm))
    with monkeypatch.context() as m:
        m.setattr(gaitlab.body, "HJC_SCORE_MAX_OFFSET", np.inf)       # SCoRE over the walk, kept
        jc_score = joint_centres(t, fm, segment_poses(t, fm))
    assert jc_score.poses.methods["hip_l"] == "score"
    ours, theirs = physics_residuals(t, fm, jc), physics_residuals(t, fm, jc_score)
    print("momentum balance, hip residual left, right (N·m/kg RMS): regression", np.round(ours, 3),
          "SCoRE", np.round(theirs, 3))
    assert (ours < theirs).all()
    P = jc.poses
    R, o = P.rotation["pelvis"], P.origin["pelvis"]

    def lateral(x):                       # median |y| in the pelvis frame (m)
        return float(np.nanmedian(np.abs(np.einsum("nji,nj->ni", R, x - o)[:, 1])))
    for sg, S in (("_l", "L"), ("_r", "R")):
        hip, asis = lateral(P.joint_centres["hip" + sg]), lateral(fm.markers[f"{S}_IAS"])
        print(f"hip{sg}: {1e3 * hip:.0f} mm from the midline, ASIS {1e3 * asis:.0f} mm;", P.methods["hip" + sg])
        assert asis - hip >= 0.015
        assert P.methods["hip" + sg].startswith("harrington (SCoRE ")


def test_walking_score_under_soft_tissue_falls_back_to_the_regression(tmp_path):
    """The synthetic lab with soft-tissue artefact (``LabConfig.soft_tissue``: each thigh and
    shank cluster marker moves on its segment with the hip's and knee's flexion) reproduces what
    the Qualisys walk showed: SCoRE over a walk with no functional trial can put a hip far from
    its true centre, and the model then takes the Harrington regression (5 mm from the truth on
    this walker) wherever SCoRE lies more than 30 mm from it. The artefact is built to need
    both outcomes: 0.01 m/rad on the left, whose SCoRE stays near (11 mm from the truth, kept),
    0.04 on the right, whose SCoRE does not (108 mm; the model 5 mm). (At 0.02 on both sides,
    over seeds 1–8, on the walker before stop 32's, SCoRE was 16–69 mm off and the model
    5–29 mm; which hips fell back depended on the walker's gait: that walker gave 13 and 130 mm
    here.) The model is never farther from the
    truth than SCoRE is, and never more than 30 mm plus the regression's own error; with no soft
    tissue SCoRE is exact and kept (``test_noise_free_angles_equal_truth``)."""
    import gaitlab
    from gaitlab.joints import score
    folder = write_session(tmp_path / "sta", seed=5, lab=LabConfig(n_walks=1, soft_tissue=(0.01, 0.04)),
                           special_trials=False)
    z = _truth(folder, "walk01")
    assert np.abs(z["marker_soft_tissue"]).max() > 0.01
    t = gaitlab.read_trial(folder / "walk01.c3d")
    fm = filtered_markers(t)
    poses = segment_poses(t, fm)
    jc = joint_centres(t, fm, poses)

    def error(x, seg):                   # median distance (m) from the true hip centre
        return float(np.median(np.linalg.norm(x - z["origin"][:, SEGMENTS.index(seg)], axis=1)))
    fell_back = []
    for sg in ("_l", "_r"):
        a, b = poses.segments.index("pelvis"), poses.segments.index("thigh" + sg)
        c = score(poses.rotation[:, a], poses.origin[:, a], poses.rotation[:, b], poses.origin[:, b])
        e_score, e_model = error(c.trajectory, "thigh" + sg), error(jc.poses.joint_centres["hip" + sg], "thigh" + sg)
        method = jc.poses.methods["hip" + sg]
        print(f"hip{sg}: SCoRE over the walk {1e3 * e_score:.0f} mm from the truth (residual "
              f"{1e3 * c.residual:.1f} mm); the model's {1e3 * e_model:.0f} mm;", method)
        assert e_model <= e_score + 1e-9 and e_model < 0.035
        if method.startswith("harrington (SCoRE "):
            fell_back.append(sg)
            assert e_score > 0.04 and e_model < 0.01
        else:
            assert method == "score"
    assert fell_back == ["_r"]


def test_session_calibration_from_static_and_functional_trials(lab, tmp_path):
    """The pipeline calibrates once per session: cluster references from the static trial and
    hip and shoulder centres from the functional trials (SCoRE, residual < 2 mm at 0.5 mm
    noise), used by every trial, the static one included (its thigh length within 0.2 %)."""
    from gaitlab.pipeline import run
    [res] = run(lab, tmp_path / "out")
    m = json.loads((res.out / "manifest.json").read_text())
    cal = m["calibration"]
    assert cal["references_from_static"]
    assert cal["centres"]["hip_l"]["trial"] == "func_hip" and cal["centres"]["shoulder_r"]["trial"] == "func_shoulder"
    assert max(c["residual_m"] for c in cal["centres"].values()) < 0.002
    static = next(t for t in m["trials"] if t["name"] == "static")
    assert static["info"]["joint_centres"]["methods"]["hip_l"] == "score_functional"
    truth = {(r["side"], r["metric"]): float(r["value"])
             for r in csv.DictReader(open(lab / "truth" / "truth_metrics.csv")) if r["metric"].startswith("segment_length")}
    got = [r for r in csv.DictReader(open(res.out / "metrics.csv"))
           if r["trial"] == "static" and r["metric"] == "segment_length_thigh"]
    assert len(got) == 2
    for r in got:
        assert abs(float(r["value"]) / truth[(r["side"], r["metric"])] - 1) < 0.002


def test_sara_knee_axes_and_scaled_inertia(lab, tmp_path):
    """Functional knee axes by SARA (from func_knee) are used for the thigh frames; segment
    parameters scale with the measured lengths (de Leva: mass fractions, radii ∝ length)."""
    import gaitlab
    from gaitlab.body import segment_parameters
    from gaitlab.pipeline import run
    [res] = run(lab, tmp_path / "out")
    m = json.loads((res.out / "manifest.json").read_text())
    axes = m["calibration"]["axes"]
    assert axes["knee_l"]["trial"] == "func_knee"
    walk = next(t for t in m["trials"] if t["name"] == "walk01")
    assert walk["info"]["joint_centres"]["methods"]["knee_axis_l"] == "sara_functional"
    # the SARA axis (thigh cluster frame of the static) is the static's lab y axis: the synthetic
    # walker stands with every segment frame parallel to the lab, so the true axis is (0, ±1, 0)
    assert abs(abs(axes["knee_l"]["axis"][1]) - 1) < 1e-3           # within 2.6° at 0.5 mm noise
    t = gaitlab.read_trial(lab / "walk01.c3d")
    fm = filtered_markers(t)
    jc = joint_centres(t, fm, segment_poses(t, fm))
    sp = jc.segment_parameters(body_mass=70.0, sex="female")
    ref = segment_parameters("thigh_l", body_mass=70.0, length=1.0, sex="female")
    L = jc.segment_lengths()["thigh_l"]
    assert np.isclose(sp["thigh_l"].mass, ref.mass)
    assert np.allclose(sp["thigh_l"].inertia, ref.inertia * L ** 2)
    assert np.allclose(sp["thigh_l"].com, ref.com * L)


def _angle_errors(R, R_true):
    """RMS over frames of the small rotation R_trueᵀ R about each of its own axes (rad, (3,))."""
    D = np.swapaxes(R_true, 1, 2) @ R
    v = 0.5 * np.stack([D[:, 2, 1] - D[:, 1, 2], D[:, 0, 2] - D[:, 2, 0], D[:, 1, 0] - D[:, 0, 1]], axis=1)
    return np.sqrt(np.nanmean(v ** 2, axis=0))


def _noisy_markers(z, seed: int, sigma: float = 0.0005) -> Markers:
    """The truth's clean markers with white noise of ``sigma`` m per coordinate."""
    clean = z["markers_clean"]
    return Markers(tuple(z["marker_labels"]), clean + np.random.default_rng(seed).normal(0.0, sigma, clean.shape), 100.0)


def _landmark_frames(mk: Markers) -> dict:
    """The trunk, pelvis and foot frames as their landmarks give them in each frame (the
    model's definitions, written out here): trunk z from mid(T10, STRN) to mid(C7, CLAV), y
    along RSHO→LSHO; pelvis y RASI→LASI, x from SACR towards mid-ASIS orthogonal to y; foot x
    HEE→TOE, y along MT1→MT5 laterally."""
    from gaitlab.joints import _unit

    def frame(first, second, axes):      # ``first`` kept, ``second`` made orthogonal to it
        a = _unit(first)
        b = _unit(second - np.einsum("ni,ni->n", second, a)[:, None] * a)
        return np.stack({"xy": [a, b, np.cross(a, b)], "yx": [b, a, np.cross(b, a)],
                         "zy": [np.cross(b, a), b, a]}[axes], axis=2)
    top, bottom = 0.5 * (mk["C7"] + mk["CLAV"]), 0.5 * (mk["T10"] + mk["STRN"])
    out = {"trunk": frame(top - bottom, mk["LSHO"] - mk["RSHO"], "zy"),
           "pelvis": frame(mk["LASI"] - mk["RASI"], 0.5 * (mk["LASI"] + mk["RASI"]) - mk["SACR"], "yx")}
    for S, sg, lat in (("L", "_l", 1.0), ("R", "_r", -1.0)):
        out["foot" + sg] = frame(mk[f"{S}TOE"] - mk[f"{S}HEE"], lat * (mk[f"{S}MT5"] - mk[f"{S}MT1"]), "xy")
    return out


def test_trunk_frame_carried_by_its_cluster(lab):
    """The trunk frame (z from mid(T10, STRN) to mid(C7, CLAV), y along RSHO→LSHO) is carried
    by the seven-marker trunk cluster (:func:`gaitlab.body.cluster_carried`): noise-free it is
    the landmarks' frame, i.e. the walker's own (1e-9 rad: the average of identical poses); with
    0.5 mm white marker noise its orientation error is below 0.8 of that of the frame built from
    the landmarks in each frame, about every axis. Expected about the vertical: the cluster's
    least-squares yaw error σ/√Σr⊥² (Σr⊥² over the seven markers 0.13 m²) against the shoulder
    line's √2·σ/d (d = 0.37 m), a ratio of 0.72; measured 1.30/1.48/1.42 mrad about x/y/z
    against 2.37/2.39/2.00 (ratios 0.55/0.62/0.71), and alike for the angular velocities
    through the pipeline at 10 Hz (ω noise 0.026/0.032/0.026 rad/s against 0.049/0.047/0.038)."""
    z = _truth(lab, "walk01")
    R_true = z["R"][:, SEGMENTS.index("trunk")]
    _, jc = _angles_from_markers(Markers(tuple(z["marker_labels"]), z["markers_clean"], 100.0))
    assert _angle_errors(jc.poses.rotation["trunk"], R_true).max() < 1e-9
    mk = _noisy_markers(z, 11)
    _, jc = _angles_from_markers(mk)
    landmark = _landmark_frames(mk)["trunk"]
    e_carried, e_landmark = _angle_errors(jc.poses.rotation["trunk"], R_true), _angle_errors(landmark, R_true)
    print("trunk orientation error (mrad) carried", np.round(1e3 * e_carried, 2), "landmarks", np.round(1e3 * e_landmark, 2))
    assert (e_carried < 0.8 * e_landmark).all()


def test_a_frame_from_markers_outside_the_cluster_is_not_carried():
    """Where a frame's landmarks are not all in its cluster (the IOR trunk: acromions outside
    the C7/T10/CLAV/STRN/R_SCAP cluster) the frame is another definition, and is left as built."""
    from gaitlab.body import cluster_carried
    from gaitlab.tracking import SegmentPoses
    n = 5
    R = np.tile(np.eye(3), (n, 1, 1))
    poses = SegmentPoses(("trunk",), R[:, None].copy(), np.zeros((n, 1, 3)), np.zeros((n, 1)),
                         references={"trunk": {m: np.zeros(3) for m in ("C7", "T10", "CLAV", "STRN", "R_SCAP")}})
    rot = np.tile(np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]), (n, 1, 1))
    org = np.ones((n, 3))
    out = cluster_carried(poses, "trunk", rot, org, landmarks=("C7", "T10", "LSHO", "RSHO"))
    assert out[0] is rot and out[1] is org
    R2, O2 = cluster_carried(poses, "trunk", rot, org, landmarks=("C7", "T10", "CLAV", "STRN"))
    assert np.allclose(R2, rot) and np.allclose(O2, org)     # a still cluster carries it as it is


def test_head_com_is_its_markers_centroid(lab):
    """The head's COM is its four markers' centroid (:func:`gaitlab.body.inertial_model`), and
    the head's origin, the neck point mid(C7, CLAV), is carried by the head's own frame about
    that centroid, so the COM the dynamics rebuild from the pose (origin + R·c) is the centroid
    itself: noise-free to 1e-9 m, and with 0.5 mm white marker noise its error is the
    centroid's, σ/√4 = 0.25 mm per coordinate RMS (within 10 %: ~400 frames of a χ² estimate,
    whose relative spread is ~4 % a coordinate). With the neck point taken as measured in each
    frame, as before, the COM was off by 0.21/1.72/0.56 mm RMS (x/y/z, 2.3 mm at worst)
    noise-free, since that point is fixed in the trunk and the head turns on it, and by
    0.66/1.83/0.60 mm with noise. The head's rotation is unchanged (the angles test above)."""
    from gaitlab.body import inertial_model
    z = _truth(lab, "walk01")
    labels = tuple(z["marker_labels"])
    clean = z["markers_clean"]
    head = [labels.index(m) for m in ("LFHD", "RFHD", "LBHD", "RBHD")]
    true_centroid = clean[:, head].mean(axis=1)
    rng = np.random.default_rng(12)
    rms = {}
    for noise in (0.0, 0.0005):
        mk = Markers(labels, clean + rng.normal(0.0, noise, clean.shape), 100.0)
        _, jc = _angles_from_markers(mk)
        params, _ = inertial_model(jc.poses, mk, body_mass=70.0, sex="female")
        P = jc.poses
        com = P.origin["head"] + np.einsum("nij,j->ni", P.rotation["head"], params["head"].com)
        rms[noise] = np.sqrt(np.mean((com - true_centroid) ** 2, axis=0))
    print("head COM error RMS (mm)", {k: np.round(1e3 * v, 3) for k, v in rms.items()})
    assert rms[0.0].max() < 1e-9
    assert np.all(np.abs(rms[0.0005] / 0.00025 - 1) < 0.10)


def test_pelvis_and_foot_frames_carried_by_their_clusters(lab):
    """The pelvis frame (LASI, RASI, SACR) and the foot's rotation (HEE, TOE, MT1, MT5) are
    carried by their clusters, whose markers include those landmarks (the foot's origin, the
    ankle centre, comes from the shank's malleoli and stays as measured): with 0.5 mm white
    marker noise their orientation error is below 0.95 of the landmark frames' about every
    axis. Measured, x/y/z: pelvis 2.60/2.82/1.99 mrad against 2.83/3.57/2.99 (ratios 0.92,
    0.79, 0.67), left foot 6.34/2.60/2.75 against 9.87/3.22/3.34 (0.64, 0.81, 0.82); the
    pelvis, hip, ankle and foot-progression angles' noise 3–36 % lower by component (the ankle's
    0.16/0.38/0.53° RMS against 0.19/0.56/0.55°, three noise draws, before the shank's lateral
    axis was carried too, on the walker before stop 32's). The thigh and shank are not carried
    whole: there the long axis from centre to centre (hip to knee, knee to ankle) fixes flexion
    and abduction better than the cluster's spread does (thigh 1.17/1.49 against 1.61/2.32 mrad,
    on that walker); only their lateral direction is (the test below)."""
    z = _truth(lab, "walk01")
    mk = _noisy_markers(z, 11)
    _, jc = _angles_from_markers(mk)
    frames = _landmark_frames(mk)
    for seg in ("pelvis", "foot_l", "foot_r"):
        landmark = frames[seg]
        R_true = z["R"][:, SEGMENTS.index(seg)]
        e_carried, e_landmark = _angle_errors(jc.poses.rotation[seg], R_true), _angle_errors(landmark, R_true)
        print(seg, "orientation error (mrad) carried", np.round(1e3 * e_carried, 2), "landmarks", np.round(1e3 * e_landmark, 2))
        assert (e_carried < 0.95 * e_landmark).all(), seg


def test_limb_frames_take_their_lateral_axis_from_the_cluster(lab):
    """Thigh, shank, upper arm and forearm: the long axis from joint centre to joint centre,
    the lateral direction (KNE−KNM, ANK−ANM, ELB−ELM, WRA−WRB, each pair in its segment's
    cluster) carried by the cluster (:func:`gaitlab.body.cluster_direction`). With 0.5 mm white
    marker noise the rotation error about the long axis is below 0.8 of that of the same frame
    with the lateral direction measured in each frame, and about the other two axes within 1 %
    of it (the long axis is the same). Measured, left side, about the long axis: thigh 4.84
    against 7.20 mrad, shank 5.96 against 9.67, upper arm 7.87 against 10.84, forearm 8.96
    against 12.96; both sides 0.60–0.75, the upper arms' three-marker-and-epicondyles clusters
    the least; the hip, knee and ankle rotation angles' noise 0.30/0.41/0.35° RMS against
    0.44/0.65/0.55° (three noise draws, on the walker before stop 32's)."""
    from gaitlab.body import _frame
    z = _truth(lab, "walk01")
    mk = _noisy_markers(z, 11)
    _, jc = _angles_from_markers(mk)
    J = jc.poses.joint_centres
    for S, sg, lat in (("L", "_l", 1.0), ("R", "_r", -1.0)):
        for seg, prox, dist, latm, medm in (("thigh", "hip", "knee", "KNE", "KNM"), ("shank", "knee", "ankle", "ANK", "ANM"),
                                           ("upper_arm", "shoulder", "elbow", "ELB", "ELM"),
                                           ("forearm", "elbow", "wrist", "WRA", "WRB")):
            per_frame = _frame(J[prox + sg], J[dist + sg], lat * (mk[S + latm] - mk[S + medm]))
            R_true = z["R"][:, SEGMENTS.index(seg + sg)]
            e_model, e_frame = _angle_errors(jc.poses.rotation[seg + sg], R_true), _angle_errors(per_frame, R_true)
            print(seg + sg, "orientation error (mrad) model", np.round(1e3 * e_model, 2), "lateral per frame", np.round(1e3 * e_frame, 2))
            assert e_model[2] < 0.8 * e_frame[2], seg + sg
            assert np.all(np.abs(e_model[:2] / e_frame[:2] - 1) < 0.01), seg + sg


def test_carried_frame_ignores_a_landmark_the_tracking_dropped(lab):
    """A landmark that jumps (a swap, a reflection) for 0.2 s is dropped from its cluster's fit
    by the tracking (deviation > 10 mm), and the carried frame leaves those frames out of its
    average: noise-free (CLAV 30 mm forward for 20 frames), the trunk frame stays within 1e-9
    rad of the walker's in every frame, the jump's included, where the frame built from the
    landmarks is off by 68 mrad (3.9°) about y. Averaged in, those frames would have tilted
    the carried frame by 3.3 mrad about y in every other frame (asserted > 2 mrad, to show the
    drop matters). The cluster's shape, taken from the trial itself, is a median over frames
    (:func:`gaitlab.body.cluster_shape`); with a mean the jump bent it by 1.4 mm and the
    carried frame by 0.14 mrad RMS."""
    from dataclasses import replace as dc_replace
    from gaitlab.body import cluster_carried
    z = _truth(lab, "walk01")
    labels = tuple(z["marker_labels"])
    pos = np.array(z["markers_clean"])
    jump = slice(200, 220)
    pos[jump, labels.index("CLAV"), 0] += 0.03
    mk = Markers(labels, pos, 100.0)
    t = Trial(markers=mk)
    fm = replace(filtered_markers(t, cutoff_hz=6.0), markers=mk)
    sp = segment_poses(t, fm)
    jc = joint_centres(t, fm, sp)
    R_true = z["R"][:, SEGMENTS.index("trunk")]
    assert sp.dropped["trunk"][jump, list(sp.references["trunk"]).index("CLAV")].all()
    assert _angle_errors(jc.poses.rotation["trunk"], R_true).max() < 1e-9
    # the frame the landmarks give, and the carried one without the tracking's drops
    landmark = _landmark_frames(mk)["trunk"]
    undropped = dc_replace(sp, dropped={})
    R_all, _ = cluster_carried(undropped, "trunk", landmark, 0.5 * (mk["T10"] + mk["STRN"]),
                               landmarks=("C7", "CLAV", "T10", "STRN", "LSHO", "RSHO"))
    rest = np.ones(len(pos), bool)
    rest[jump] = False
    print("trunk error (mrad): landmarks in the jump", np.round(1e3 * _angle_errors(landmark[jump], R_true[jump]), 2),
          "carried with the jump averaged in, elsewhere", np.round(1e3 * _angle_errors(R_all[rest], R_true[rest]), 2))
    assert _angle_errors(landmark[jump], R_true[jump]).max() > 0.05
    assert _angle_errors(R_all[rest], R_true[rest]).max() > 0.002
