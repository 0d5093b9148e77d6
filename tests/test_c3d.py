"""C3D reader and writer: synthetic truth, round trips, and the real files of ../shared/data."""
from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np
import pytest

from conftest import physics_residuals
from gaitlab.errors import C3DError, InputError
from gaitlab.forceplates import plate_axes
from gaitlab.io.c3d import inspect_c3d, read_trial, write_c3d
from gaitlab.trial import Analogs, ForcePlate, Markers, Trial

# Files are stored as 32-bit floats: a coordinate of a few metres written in mm keeps about
# 7 significant digits, i.e. ~4e-7 m; 1e-6 m bounds that with margin.
F32_M = 1e-6


# ------------------------------------------------------------------ synthetic: known answers

def test_plates_recover_known_wrench(demo_c3d, demo_trial):
    """Raw channels (type 2 and a full-matrix type 4, with offsets and a ZERO baseline) were
    generated from known wrenches; the reader must give them back. Tolerances: float32 storage
    of channels of ~600 N (1e-3 N), of COP (1e-3 mm) and free moment (1e-4 N·m)."""
    trial = read_trial(demo_c3d)
    _, truth = demo_trial
    assert [p.plate_type for p in trial.force_plates] == [2, 4]
    for fp, tru in zip(trial.force_plates, truth):
        loaded = tru.force[:, 2] > 100
        assert loaded.sum() > 200
        assert np.abs(fp.force[loaded] - tru.force[loaded]).max() < 1e-3
        assert np.abs(fp.cop[loaded] - tru.cop[loaded]).max() < 1e-6
        assert np.abs(fp.moment[loaded, 2] - tru.free_moment[loaded]).max() < 1e-4
        # unloaded: COP undefined, wrench zero
        off = tru.force[:, 2] == 0
        assert np.isnan(fp.cop[off]).all() and (fp.force[off] == 0).all()
    assert not [p for p in trial.problems if p.severity == "error"]


def test_written_plates_read_by_ezc3d(demo_c3d):
    """Interoperability: ezc3d's own plate helper reads the file gaitlab wrote (INT parameters,
    C3D corner order) and, without the baseline, agrees with gaitlab within 0.5 N and 1 mm."""
    import ezc3d
    c = ezc3d.c3d(str(demo_c3d), extract_forceplat_data=True)
    t = read_trial(demo_c3d, zero_baseline=False)
    for fp in t.force_plates:
        pf = c["data"]["platform"][fp.index]
        sel = fp.force[:, 2] > 100
        assert np.abs(fp.force[sel] - pf["force"].T[sel]).max() < 0.5
        assert np.abs(fp.cop[sel] - pf["center_of_pressure"].T[sel] * 1e-3).max() < 1e-3


def test_round_trip_reads_back_equal(demo_c3d, tmp_path):
    a = read_trial(demo_c3d)
    path = write_c3d(a, tmp_path / "again.c3d")
    b = read_trial(path)
    assert a.markers.labels == b.markers.labels and a.markers.rate == b.markers.rate
    assert a.markers.first_frame == b.markers.first_frame
    assert np.allclose(a.markers.positions, b.markers.positions, atol=F32_M, equal_nan=True)
    assert a.analogs.labels == b.analogs.labels and a.analogs.units == b.analogs.units
    assert np.allclose(a.analogs.values, b.analogs.values, rtol=1e-6, atol=1e-6)
    for p, q in zip(a.force_plates, b.force_plates):
        assert p.plate_type == q.plate_type and p.channels == q.channels and p.zero == q.zero
        assert np.allclose(p.corners, q.corners, atol=F32_M)
        assert np.allclose(p.force, q.force, atol=1e-3)          # float32 channels, ~600 N
        assert np.allclose(p.cop, q.cop, atol=F32_M, equal_nan=True)
    assert np.allclose(a.events.times, b.events.times, atol=1e-6)
    assert a.events.kinds == b.events.kinds and a.events.sides == b.events.sides
    assert a.subject == b.subject
    assert np.allclose(a.lab_from_capture.matrix, b.lab_from_capture.matrix)


def test_mm_and_m_storage_identical(demo_trial, tmp_path):
    """The unit the file is stored in must not change what is read (float32 precision)."""
    trial, _ = demo_trial
    a = read_trial(write_c3d(trial, tmp_path / "mm.c3d", point_unit="mm"))
    b = read_trial(write_c3d(trial, tmp_path / "m.c3d", point_unit="m"))
    assert np.allclose(a.markers.positions, b.markers.positions, atol=F32_M, equal_nan=True)
    for p, q in zip(a.force_plates, b.force_plates):
        assert np.allclose(p.force, q.force, atol=1e-3)
        assert np.allclose(p.cop, q.cop, atol=F32_M, equal_nan=True)


def test_capture_axes_rotated_into_lab(demo_trial, tmp_path):
    """A capture system with Y up and walking along −X: the reader must rotate back to the
    lab frame (+x walking, +z up) and give the same markers and forces."""
    from gaitlab.frames import Transform
    trial, truth = demo_trial
    # capture axes: capture X = −lab x, capture Y = lab z, capture Z = lab y  (right-handed)
    r = np.array([[-1.0, 0, 0], [0, 0, 1.0], [0, 1.0, 0]])          # rows: lab axes in capture
    lab = Transform.from_rotation(r, target="lab", source="capture")
    # write through an explicit, non-identity lab_from_capture, then drop the stored hint
    path = write_c3d(replace(trial, lab_from_capture=lab), tmp_path / "yup.c3d")
    import ezc3d
    c = ezc3d.c3d(str(path))
    del c["parameters"]["GAITLAB"]["LAB_FROM_CAPTURE"]
    c.write(str(path))
    t = read_trial(path)
    assert np.allclose(t.lab_from_capture.rotation, r)
    assert np.allclose(t.markers.positions, trial.markers.positions, atol=F32_M, equal_nan=True)
    loaded = truth[0].force[:, 2] > 100
    assert np.abs(t.force_plates[0].force[loaded] - truth[0].force[loaded]).max() < 1e-3


def test_type1_plate(tmp_path):
    """Type 1 (Fx Fy Fz COPx COPy Tz): no real type-1 file carries analog data (see
    test_real_type1_file), so one is synthesised: the COP must come back where it was put."""
    n, rate = 200, 1000.0
    corners = np.array([[0.25, -0.2, 0], [-0.25, -0.2, 0], [-0.25, 0.2, 0], [0.25, 0.2, 0]])
    s = np.linspace(0, 1, n)
    fz = 600 * np.sin(np.pi * s) + 1.0
    cop_lab = np.column_stack([-0.1 + 0.2 * s, 0.02 * s, np.zeros(n)])
    r = plate_axes(corners)
    cop_p = (cop_lab - corners.mean(0)) @ r
    f_p = np.column_stack([np.zeros(n), np.zeros(n), fz]) @ r
    tz_p = np.full(n, 0.5) * r[2, 2]
    ch = np.column_stack([f_p, cop_p[:, :2] * 1e3, tz_p * 1e3])     # COP in mm, Tz in N·mm
    analogs = Analogs(("Fx1", "Fy1", "Fz1", "Px1", "Py1", "Tz1"), ch, ("N", "N", "N", "mm", "mm", "Nmm"), rate)
    fp = ForcePlate(corners=corners, force=np.zeros((n, 3)), moment=np.zeros((n, 3)), cop=np.zeros((n, 3)),
                    rate=rate, plate_type=1, channels=tuple(range(6)))
    mk = Markers(("HEEL", "HEAD"), np.tile([[[0.0, 0.0, 0.05], [0.0, 0.0, 1.7]]], (20, 1, 1)), 100.0)
    path = write_c3d(Trial(markers=mk, analogs=analogs, force_plates=(fp,)), tmp_path / "t1.c3d")
    t = read_trial(path, forward="+X")
    got = t.force_plates[0]
    ok = fz > 20
    assert np.abs(got.cop[ok] - cop_lab[ok]).max() < F32_M
    assert np.abs(got.force[ok, 2] - fz[ok]).max() < 1e-3
    assert np.allclose(got.moment[ok, 2], 0.5, atol=1e-4)


def test_errors_name_the_file(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_trial(tmp_path / "missing.c3d")
    bad = tmp_path / "garbage.c3d"
    bad.write_bytes(b"not a c3d file at all" * 50)
    with pytest.raises(C3DError, match="garbage.c3d"):
        read_trial(bad)
    info = inspect_c3d(bad)
    assert info["problems"][0]["code"] == "unreadable"


def test_a_trial_walking_against_the_given_forward_faces_its_own_way(demo_c3d, tmp_path):
    """A session's ``forward`` names the walkway's axis; a trial walked the other way along it
    (the demo walk travels +X, the session says −X) faces its own walking direction, as Plug-in
    Gait takes the progression per trial, and says so (info ``walking_against_forward``): its
    lab frame, markers and plates are those of the automatic axes. A trial that does not
    travel (a static one) keeps the given axis."""
    auto = read_trial(demo_c3d)
    same = read_trial(demo_c3d, forward="+X")
    back = read_trial(demo_c3d, forward="-X")
    codes = lambda t: {p.code for p in t.problems}                          # noqa: E731
    assert "walking_against_forward" in codes(back) and "walking_against_forward" not in codes(same)
    for t in (same, back):
        assert np.array_equal(t.markers.positions, auto.markers.positions, equal_nan=True)
        assert np.allclose(t.force_plates[0].corners, auto.force_plates[0].corners)
    x = auto.markers.positions[:, :, 0]
    assert np.nanmean(x[-1]) - np.nanmean(x[0]) > 1.0                       # walking lab +x
    t = auto
    still = replace(t.markers, positions=np.repeat(t.markers.positions[:1], t.markers.n_frames, axis=0))
    path = write_c3d(replace(t, markers=still, force_plates=()), tmp_path / "still.c3d")
    st = read_trial(path, vertical="+Z", forward="-X", kind="static")
    assert "walking_against_forward" not in codes(st)
    assert np.allclose(st.markers.positions[0, :, 0], -t.markers.positions[0, :, 0])   # −X kept


def test_unsupported_plate_type_is_named(demo_trial, tmp_path):
    import ezc3d
    trial, _ = demo_trial
    path = write_c3d(trial, tmp_path / "t5.c3d")
    c = ezc3d.c3d(str(path))
    c.add_parameter("FORCE_PLATFORM", "TYPE", [2.0, 5.0])
    c.write(str(path))
    with pytest.raises(C3DError, match=r"plate 2 has TYPE 5.*types 1–4"):
        read_trial(path)
    t = read_trial(path, strict=False)                # lint mode keeps the good plate
    assert [p.index for p in t.force_plates] == [0]
    assert any(p.code == "unsupported_plate_type" for p in t.problems)


def test_many_labels_and_prefixes(tmp_path):
    """More than 255 points go to POINT:LABELS2; prefixes 'Subj:' are removed; duplicates are
    made unique with a warning."""
    n_m = 300
    labels = tuple(f"Subj:M{i:03d}" for i in range(n_m - 2)) + ("Subj:DUP", "Other:DUP")
    pos = np.random.default_rng(0).normal(0, 1, (5, n_m, 3))
    pos[..., 2] = np.abs(pos[..., 2]) + 0.1
    trial = Trial(markers=Markers(labels, pos, 100.0))
    path = write_c3d(trial, tmp_path / "many.c3d")
    with pytest.warns(UserWarning, match="duplicate marker labels"):
        t = read_trial(path, vertical="+Z", forward="+X")
    assert len(t.markers.labels) == n_m
    assert t.markers.labels[0] == "M000" and t.markers.labels[-2:] == ("DUP", "DUP_2")
    assert np.allclose(t.markers.positions, pos, atol=F32_M)


def test_negative_residual_is_nan(demo_trial, tmp_path):
    trial, _ = demo_trial
    pos = np.array(trial.markers.positions)
    pos[10:20, 0] = np.nan
    t = read_trial(write_c3d(replace(trial, markers=replace(trial.markers, positions=pos)),
                             tmp_path / "gap.c3d"))
    assert np.isnan(t.markers.positions[10:20, 0]).all()
    assert np.isfinite(t.markers.positions[:10, 0]).all()


# ------------------------------------------------------------------ real files

GOOD = ["plugin_gait/gait-raw.c3d", "plugin_gait/gait-pig.c3d", "other/Qualisys.c3d",
        "other/Eb015pi.c3d", "other/FP_Type3.c3d", "forceplate_types/TYPE-2.C3D",
        "forceplate_types/TYPE-4.C3D", "forceplate_types/TYPE-3.c3d"]


@pytest.mark.shared_data
@pytest.mark.parametrize("name", GOOD)
def test_plates_agree_with_ezc3d(data, name):
    """gaitlab computes the plates itself; ezc3d's helper is the cross-check. ezc3d does not
    subtract the ZERO baseline, so the comparison reads with zero_baseline=False; with it on,
    the difference must be exactly the baseline mean. Tolerances: 0.5 N and 1 mm (issue)."""
    import ezc3d
    path = data / "c3d" / name
    t = read_trial(path, zero_baseline=False, strict=False)
    c = ezc3d.c3d(str(path), extract_forceplat_data=True)
    lab = t.lab_from_capture
    assert t.force_plates
    for fp in t.force_plates:
        pf = c["data"]["platform"][fp.index]
        f_e = lab.rotate(pf["force"].T)
        cop_e = lab.apply(pf["center_of_pressure"].T * 1e-3)
        sel = fp.force[:, 2] > 100
        if not sel.any():
            continue
        assert np.abs(fp.force[sel] - f_e[sel]).max() < 0.5
        assert np.abs(fp.cop[sel] - cop_e[sel]).max() < 1e-3
    tz = read_trial(path, strict=False)               # with the baseline subtracted
    for fp, fz in zip(t.force_plates, tz.force_plates):
        z0, z1 = fp.zero
        sel = (fp.force[:, 2] > 100) & (fz.force[:, 2] > 100)
        if z0 < 1 or not sel.any():
            assert np.array_equal(fp.force, fz.force)
            continue
        d = fp.force[sel] - fz.force[sel]
        assert np.ptp(d, axis=0).max() < 1e-6       # a constant: the baseline, nothing else


@pytest.mark.shared_data
def test_type2_and_type4_samples(data):
    """c3d.org sample 10: the same raw counts stored as type 2 (diagonal sensitivities) and as
    type 4 (full calibration matrix). Peaks ~397.9 N and ~390.5 N (issue, ±0.5 N)."""
    d = data / "c3d" / "forceplate_types"
    t2 = read_trial(d / "TYPE-2.C3D", zero_baseline=False)
    t4 = read_trial(d / "TYPE-4.C3D", zero_baseline=False)
    assert abs(t2.force_plates[0].force[:, 2].max() - 397.9) < 0.5
    assert abs(t4.force_plates[0].force[:, 2].max() - 390.5) < 0.5
    # same raw ADC counts in both files (values / SCALE), to the count
    import ezc3d
    raw = [ezc3d.c3d(str(d / f))["data"]["analogs"][0] /
           np.asarray(ezc3d.c3d(str(d / f))["parameters"]["ANALOG"]["SCALE"]["value"])[:, None]
           for f in ("TYPE-2.C3D", "TYPE-4.C3D")]
    assert np.array_equal(raw[0], raw[1])


@pytest.mark.shared_data
def test_type4_diagonal_only_matches_channel_scaling(data, tmp_path):
    """TYPE-4 read with only its matrix's diagonal is a type-2 plate whose SCALE is
    SCALE·diag(CAL). It is NOT within 0.5 N of TYPE-2.C3D: that file's SCALEs differ from
    SCALE·diag(CAL) by −5.2 %, −5.6 %, +1.2 % (Fx, Fy, Fz) — a different calibration of the same
    plate, so the best agreement possible is ~1.2 % of Fz (the note records this)."""
    import ezc3d
    d = data / "c3d" / "forceplate_types"
    path = tmp_path / "t4diag.c3d"
    c = ezc3d.c3d(str(d / "TYPE-4.C3D"))
    cal = np.asarray(c["parameters"]["FORCE_PLATFORM"]["CAL_MATRIX"]["value"])
    c.add_parameter("FORCE_PLATFORM", "CAL_MATRIX", np.diag(np.diag(cal[:, :, 0]))[:, :, None])
    c.write(str(path))
    diag = read_trial(path, zero_baseline=False).force_plates[0]
    t4 = ezc3d.c3d(str(d / "TYPE-4.C3D"))
    sc = np.asarray(t4["parameters"]["ANALOG"]["SCALE"]["value"], float)
    raw = t4["data"]["analogs"][0] / sc[:, None]
    expect_fz_plate = raw[2] * sc[2] * cal[2, 2, 0]  # Fz along the plate's own ẑ
    sel = diag.force[:, 2] > 100
    fz_plate = diag.force[sel] @ plate_axes(diag.corners)[:, 2]   # the plate is tilted ~0.2°
    assert np.abs(fz_plate - expect_fz_plate[sel]).max() < 1e-6
    t2 = read_trial(d / "TYPE-2.C3D", zero_baseline=False).force_plates[0]
    rel = np.abs(diag.force[sel, 2] - t2.force[sel, 2]) / t2.force[sel, 2]
    assert rel.max() < 0.013                         # the two calibrations' 1.2 % Fz difference


@pytest.mark.shared_data
def test_type4_reference_vectors(data):
    """The c3d.org spreadsheet (type4_xls_reference_vectors.csv) maps ADC counts to forces and
    moments with the full calibration matrix. Its volts are twice TYPE-4.C3D's ANALOG:SCALE
    (the spreadsheet's gain; every dominant entry of its effective matrix is 2·CAL to 1e-4), and
    its entry (Mz, Fz) is −4.609 where the file stores +4.609. With that gain, gaitlab's type-4
    computation reproduces its forces within the rounding of the file's 3-decimal CAL_MATRIX
    (0.0005 per entry × Σ|v|, per vector) and its moments within 1 N·mm of ~183 N·m full scale
    (the spreadsheet's moment coefficients carry more digits), once the (Mz, Fz) term is counted
    with the spreadsheet's sign — so that discrepancy is exactly a sign, nothing else."""
    import ezc3d
    from gaitlab.forceplates import channels_to_wrench
    d = data / "c3d" / "forceplate_types"
    csv = np.loadtxt(d / "type4_xls_reference_vectors.csv", delimiter=",", skiprows=1)
    adc, ref_f, ref_m = csv[:, 1:7], csv[:, 7:10], csv[:, 10:13]
    c = ezc3d.c3d(str(d / "TYPE-4.C3D"))
    an = c["parameters"]["ANALOG"]
    scale = np.asarray(an["SCALE"]["value"], float)
    offset = np.asarray(an["OFFSET"]["value"], float)
    cal = np.asarray(c["parameters"]["FORCE_PLATFORM"]["CAL_MATRIX"]["value"])[:, :, 0]
    v = (adc - offset) * scale * 2.0                  # the spreadsheet's volts
    f, m = channels_to_wrench(4, v, origin=np.zeros(3), cal_matrix=cal)   # N and N·mm
    rounding = 0.0005 * np.abs(v).sum(axis=1, keepdims=True)
    assert (np.abs(f - ref_f) <= rounding).all()
    sign_term = 2 * cal[5, 2] * v[:, 2]               # the (Mz, Fz) term, counted with both signs
    assert np.abs(m[:, :2] - ref_m[:, :2]).max() < 1.0
    assert np.abs((m[:, 2] - sign_term) - ref_m[:, 2]).max() < 1.0
    assert np.abs(m[:, 2] - ref_m[:, 2]).max() > 500      # without it the spreadsheet disagrees


@pytest.mark.shared_data
def test_type3_cop_inside_plates(data):
    for name, plates in (("forceplate_types/TYPE-3.c3d", (0, 1)), ("other/FP_Type3.c3d", (0,))):
        t = read_trial(data / "c3d" / name)
        for i in plates:
            fp = t.force_plates[i]
            assert fp.plate_type == 3
            sel = fp.force[:, 2] > 100
            assert sel.any()
            r = plate_axes(fp.corners)
            local = (fp.cop[sel] - fp.centre) @ r
            half = np.abs((fp.corners - fp.centre) @ r).max(axis=0)
            assert (np.abs(local[:, :2]) <= half[:2] + 1e-9).all(), name


@pytest.mark.shared_data
def test_real_type1_file(data):
    """type1.C3D declares a type-1 plate but stores no analog samples (ANALOG:USED = 0):
    reading it must say so, never crash or invent forces."""
    path = data / "c3d" / "forceplate_types" / "type1.C3D"
    with pytest.raises(C3DError, match="no analog samples"):
        read_trial(path)
    t = read_trial(path, strict=False)
    assert t.force_plates == () and t.markers.n_frames == 296


@pytest.mark.shared_data
@pytest.mark.parametrize("name,code", [
    ("evart.c3d", "analog_rate_ratio"),
    ("evart.c3d", "plate_parameters"),
    ("2198928.c3d", "origin_z_positive"),
    ("sample14.c3d", "plate_offset"),
    ("sample21.c3d", "duplicate_labels"),
    ("analogfpscale04.c3d", "cop_path_degenerate"),
])
def test_broken_files_are_diagnosed(data, name, code):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        info = inspect_c3d(data / "c3d" / "broken" / name)
    assert code in {p["code"] for p in info["problems"]}, info["problems"]


@pytest.mark.shared_data
def test_evart_refused_by_reader(data):
    with pytest.raises(C3DError, match=r"evart\.c3d.*not an integer multiple"):
        read_trial(data / "c3d" / "broken" / "evart.c3d")


@pytest.mark.shared_data
def test_plugin_gait_file(data):
    """gait-pig: prefixes removed, model outputs moved to extras unscaled, events in seconds."""
    t = read_trial(data / "c3d" / "plugin_gait" / "gait-pig.c3d")
    raw = read_trial(data / "c3d" / "plugin_gait" / "gait-raw.c3d")
    assert "LKNE" in t.markers.labels and not any(":" in s for s in t.markers.labels)
    assert "LKneeAngles" in t.extras and t.extras["LKneeAngles"].unit == "deg"
    assert t.extras["LKneeMoment"].unit == "Nmm" and t.extras["LKneeMoment"].kind == "moment"
    # peak knee flexion of a normal walk: tens of degrees, i.e. not scaled to radians or metres
    assert 40 < np.nanmax(t.extras["LKneeAngles"].values[:, 0]) < 80
    assert len(t.events) == 9 and t.events.kinds[0] == "foot_strike" and t.events.sides[0] == "left"
    assert abs(t.events.times[0] - 0.57) < 1e-6
    assert t.subject.id == "A22"
    # same capture (gait-pig is gait-raw after Vicon's gap filling and filtering)
    assert t.markers.n_frames == raw.markers.n_frames and t.markers.rate == raw.markers.rate
    assert raw.lab_from_capture.name == "lab_from_capture"


@pytest.mark.shared_data
def test_qualisys_events_and_axes(data):
    t = read_trial(data / "c3d" / "other" / "Qualisys.c3d")
    assert t.events.kinds[:2] == ("foot_strike", "foot_off")
    assert t.events.sides[:2] == ("left", "right")
    # the subject walks along +x of the lab frame
    sacrum = np.nanmean(t.markers.positions, axis=1)
    ok = np.isfinite(sacrum[:, 0])
    assert sacrum[ok][-1, 0] - sacrum[ok][0, 0] > 0.5


@pytest.mark.shared_data
def test_plate_origin_convention_by_the_momentum_balance(data, monkeypatch):
    """c3d.org's Qualisys walk stores its plates' FORCE_PLATFORM:ORIGIN with z > 0 (34 and 36
    mm), which the reader negates (:func:`gaitlab.io.c3d.transducer_origin`, as ezc3d and
    Visual3D do). A physics identity decides between the two readings: the whole body's
    momentum balance against the plates, and the top-down against the bottom-up hip moments,
    are all closer with the negation than with the vector as stored (measured 0.315 against
    0.351 N·m/kg RMS; hips 0.308/0.315 against 0.344/0.347, per kg of the 66.8 kg the plates
    give since stop 27; 0.335 against 0.377 per kg of the 62.6 kg of the stride rule before)."""
    import gaitlab.io.c3d as c3d
    from gaitlab.joints import joint_centres
    from gaitlab.signal import filtered_markers
    from gaitlab.tracking import segment_poses

    def residuals():
        t = read_trial(data / "c3d" / "other" / "Qualisys.c3d")
        fm = filtered_markers(t)
        return t, physics_residuals(t, fm, joint_centres(t, fm, segment_poses(t, fm)))
    t, negated = residuals()
    assert [p.code for p in t.problems].count("origin_z_positive") == 2
    with monkeypatch.context() as m:
        m.setattr(c3d, "transducer_origin", lambda origin, plate_type: (origin, False))
        _, stored = residuals()
    print("momentum balance, hip residual left, right (N·m/kg RMS): negated", np.round(negated, 3),
          "as stored", np.round(stored, 3))
    assert (negated < stored).all()


@pytest.mark.shared_data
def test_every_file_inspects_without_crashing(data):
    files = sorted((data / "c3d").rglob("*.[cC]3[dD]"))
    assert len(files) >= 14
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        for f in files:
            info = inspect_c3d(f)
            assert set(info) >= {"file", "markers", "point_rate", "analog_rate", "frames",
                                 "force_plates", "events", "subject", "problems"}
            for p in info["problems"]:
                assert p["severity"] in ("error", "warning", "info") and p["message"]
