import csv
import json

import numpy as np
import pytest

import gaitlab
from gaitlab.errors import ConfigError, SessionError
from gaitlab.io.session import read_session, safe_name
from gaitlab.pipeline import load_pipeline, run
from gaitlab.signal import gap_lengths
from gaitlab.synth import write_demo_session


#: the plate fixture has a few markers and no body: only the data-quality stage applies
QUALITY_ONLY = 'stages = ["data_quality"]\n'


@pytest.fixture
def session(tmp_path):
    return write_demo_session(tmp_path / "sess", seed=5)


@pytest.fixture
def quality_pipeline(tmp_path):
    p = tmp_path / "quality.toml"
    p.write_text(QUALITY_ONLY)
    return p


def test_session_reads(session):
    s = read_session(session)
    assert s.subject.id == "SYN01" and s.subject.mass == 70.0 and s.id == "demo"
    assert [t.name for t in s.trials] == ["walk01", "walk02"]


def test_misspelt_session_key_suggests(session):
    p = session / "session.toml"
    p.write_text(p.read_text().replace("mass_kg", "mass_kgs"))
    with pytest.raises(SessionError, match=r"unknown key 'mass_kgs' in \[subject\]; did you mean 'mass_kg'"):
        read_session(session)


def test_session_missing_file_and_bad_kind(session):
    p = session / "session.toml"
    text = p.read_text()
    p.write_text(text.replace('file = "walk02.c3d"', 'file = "nope.c3d"'))
    with pytest.raises(SessionError, match="nope.c3d"):
        read_session(session)
    p.write_text(text.replace('kind = "walk"', 'kind = "wlak"', 1))
    with pytest.raises(SessionError, match="did you mean 'walk'"):
        read_session(session)


def test_pipeline_strict_keys():
    with pytest.raises(ConfigError, match="did you mean 'long_gap_s'"):
        load_pipeline(text='stages = ["data_quality"]\n[data_quality]\nlong_gap = 0.3\n')
    with pytest.raises(ConfigError, match="unknown stage 'data_qualty'.*'data_quality'"):
        load_pipeline(text='stages = ["data_qualty"]\n')
    with pytest.raises(ConfigError, match="must be float"):
        load_pipeline(text='stages = ["data_quality"]\n[data_quality]\nlong_gap_s = "x"\n')
    with pytest.raises(ConfigError, match=r"\[run\] on_error"):
        load_pipeline(text='stages = ["data_quality"]\n[run]\non_error = "ignore"\n')
    with pytest.raises(ConfigError, match="did you mean 'plate_threshold'"):
        load_pipeline(text='stages = ["data_quality"]\n[read]\nplate_treshold = 10.0\n')
    assert load_pipeline().stages == ("data_quality", "filtered_markers", "wrenches", "gait_events",
                                      "segment_poses", "joint_centres", "contact_elements", "joint_angles", "joint_loads",
                                      "contact_model", "balance_metrics")


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_run_writes_layout_and_skips_when_unchanged(session, tmp_path, quality_pipeline):
    out = tmp_path / "out"
    [r] = run(session, out, pipeline=quality_pipeline)
    folder = out / "SYN01" / "demo"
    assert r.out == folder and not r.failed
    m = json.loads((folder / "manifest.json").read_text())
    assert [t["status"] for t in m["trials"]] == ["ok", "ok"]
    assert len(m["inputs"]) == 3 and all(len(i["sha256"]) == 64 for i in m["inputs"])
    rows = _rows(folder / "metrics.csv")
    assert list(rows[0]) == ["subject", "session", "trial", "side", "cycle", "metric", "value", "unit"]
    peaks = {(r["trial"], r["metric"]): float(r["value"]) for r in rows}
    # the demo walker's vertical force peaks near 1.1 body weights on each plate (70 kg)
    for trial in ("walk01", "walk02"):
        assert 0.7 * 70 * 9.81 < peaks[(trial, "peak_vertical_force_plate1")] < 1.3 * 70 * 9.81
    assert _rows(out / "summary.csv") == rows
    assert _rows(folder / "cycles.csv") == []
    stamp = (folder / "metrics.csv").stat().st_mtime_ns
    [again] = run(session, out, pipeline=quality_pipeline)
    assert again.skipped and (folder / "metrics.csv").stat().st_mtime_ns == stamp


def test_a_change_of_the_code_recomputes(session, tmp_path, quality_pipeline, monkeypatch):
    """Results are reused only for the same inputs, pipeline and code: with gaitlab's code
    changed (its fingerprint, :func:`gaitlab.pipeline.code_fingerprint`; the version number
    alone would not change with a fix) the session is recomputed, and the manifest records
    the fingerprint it was computed with."""
    import gaitlab.pipeline as P
    out = tmp_path / "out"
    [r] = run(session, out, pipeline=quality_pipeline)
    m = json.loads((r.out / "manifest.json").read_text())
    assert m["versions"]["gaitlab_code"] == P.code_fingerprint()[:16]
    [again] = run(session, out, pipeline=quality_pipeline)
    assert again.skipped
    monkeypatch.setattr(P, "_CODE_HASH", "0" * 64)
    [changed] = run(session, out, pipeline=quality_pipeline)
    assert not changed.skipped
    assert json.loads((r.out / "manifest.json").read_text())["versions"]["gaitlab_code"] == "0" * 16


def test_bad_trial_does_not_stop_the_others(session, tmp_path, quality_pipeline):
    (session / "walk02.c3d").write_bytes(b"\0" * 2048)         # corrupt one trial
    [r] = run(session, tmp_path / "out", pipeline=quality_pipeline)
    status = {t.name: t.status for t in r.trials}
    assert status == {"walk01": "ok", "walk02": "failed"}
    err = r.failed[0].error
    assert "walk02.c3d" in err and "walk02" in err
    rows = _rows(r.out / "metrics.csv")
    assert {row["trial"] for row in rows} == {"walk01"}


def test_failed_stage_keeps_earlier_metrics(session, tmp_path):
    """The fixture fits no body model: the kinematic stages fail with a clear message, the
    trial is marked failed, and the data-quality metrics computed before are kept."""
    [r] = run(session, tmp_path / "out")
    o = r.trials[0]
    assert o.status == "failed" and "no body model fits these markers" in o.error
    assert "stage 'segment_poses' failed" in o.error and o.skipped == ["joint_centres", "joint_angles", "joint_loads", "contact_model"]
    assert "; nearest is " in o.error and ", which lacks " in o.error
    assert any(m["metric"] == "trial_duration" for m in o.metrics)


@pytest.mark.shared_data
def test_no_model_names_what_the_nearest_lacks(data):
    """gait-pig.c3d (Vicon's output of gait-raw) kept every Plug-in Gait lower-body marker but
    the heels: the error says so, so that the lab knows which markers to label."""
    from gaitlab.signal import filtered_markers
    from gaitlab.tracking import segment_poses
    t = gaitlab.read_trial(data / "c3d" / "plugin_gait" / "gait-pig.c3d")
    with pytest.raises(ValueError, match="nearest is the Plug-in Gait lower-body set, which lacks LHEE, RHEE$"):
        segment_poses(t, filtered_markers(t))


def test_batch_with_a_broken_session(tmp_path, quality_pipeline):
    root = tmp_path / "batch"
    write_demo_session(root / "a", seed=1, n_walks=1)
    write_demo_session(root / "b", seed=2, n_walks=1)
    (root / "b" / "session.toml").write_text("[subject]\nid = 'x'\nmas = 3\n")
    results = run(root, tmp_path / "out", pipeline=quality_pipeline)
    assert len(results) == 2
    assert not results[0].failed and results[1].failed
    assert "did you mean" in results[1].failed[0].error


def test_hostile_ids_stay_inside_out(session, tmp_path):
    p = session / "session.toml"
    p.write_text(p.read_text().replace('id = "SYN01"', 'id = "<script>alert(1)</script>/../../x"'))
    out = tmp_path / "out"
    [r] = run(session, out)
    assert r.out.resolve().is_relative_to(out.resolve())
    assert safe_name("../..") == "_.." and "/" not in safe_name("a/b")


def test_gap_lengths_matches_plain_loop():
    rng = np.random.default_rng(0)
    m = rng.random((300, 7)) < 0.3
    m[:, 3] = False
    m[:, 4] = True
    expect = []
    for j in range(m.shape[1]):
        best = run_ = 0
        for v in m[:, j]:
            run_ = run_ + 1 if v else 0
            best = max(best, run_)
        expect.append(best)
    assert list(gap_lengths(m)) == expect
