import json
import subprocess
import sys


from gaitlab.cli import main


def test_inspect_json(demo_c3d, capsys):
    assert main(["inspect", str(demo_c3d), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert set(info) >= {"file", "markers", "point_rate", "analog_rate", "frames", "force_plates",
                         "events", "subject", "problems"}
    assert [p["type"] for p in info["force_plates"]] == [2, 4]


def test_inspect_text(demo_c3d, capsys):
    assert main(["inspect", str(demo_c3d)]) == 0
    out = capsys.readouterr().out
    assert "plate 2: type 4" in out and "problems" in out


def test_inspect_prints_the_subject_as_entered(demo_trial, tmp_path, capsys):
    """A C3D stores mass and height as float32: inspect prints 69.993 kg, not 69.99299621582031."""
    from dataclasses import replace

    from gaitlab.io.c3d import write_c3d
    t = demo_trial[0]
    path = write_c3d(replace(t, subject=replace(t.subject, mass=69.993, height=1.753)), tmp_path / "s.c3d")
    assert main(["inspect", str(path)]) == 0
    assert "mass 69.993 kg, height 1.753 m" in capsys.readouterr().out


def test_bad_input_no_traceback(tmp_path):
    bad = tmp_path / "bad.c3d"
    bad.write_bytes(b"garbage" * 100)
    for args in (["inspect", str(bad)], ["run", str(bad), "--out", str(tmp_path / "o")],
                 ["run", str(tmp_path / "missing"), "--out", str(tmp_path / "o")]):
        p = subprocess.run([sys.executable, "-m", "gaitlab.cli", *args], capture_output=True, text=True)
        assert "Traceback" not in p.stderr, p.stderr
        assert p.returncode in (1, 2)
        assert "bad.c3d" in p.stderr + p.stdout or "missing" in p.stderr


def test_run_exit_codes(tmp_path, capsys):
    from gaitlab.synth import write_demo_session
    s = write_demo_session(tmp_path / "s", n_walks=2)
    pipe = tmp_path / "quality.toml"            # the plate fixture has no body model
    pipe.write_text('stages = ["data_quality"]\n')
    assert main(["run", str(s), "--out", str(tmp_path / "o"), "--pipeline", str(pipe)]) == 0
    (s / "walk01.c3d").write_bytes(b"\0" * 100)
    assert main(["run", str(s), "--out", str(tmp_path / "o"), "--pipeline", str(pipe)]) == 1
    assert main(["run", str(s), "--out", str(tmp_path / "o"), "--pipeline", str(tmp_path / "nope.toml")]) == 2


def test_inspect_does_not_load_heavy_libraries(demo_c3d):
    """`gaitlab inspect` must answer in a fraction of a second: a whole inspect run loads
    none of the costly libraries (scipy ~1 s, pandas, matplotlib, scikit-learn); only numpy
    and ezc3d, which reading needs. Timing itself is measured in benchmarks/, not here."""
    code = ("import sys; from gaitlab.cli import main; main(['inspect', sys.argv[1]]);"
            "heavy = {'pandas', 'scipy', 'matplotlib', 'sklearn'};"
            "print('HEAVY', sorted(heavy & {m.split('.')[0] for m in sys.modules}))")
    p = subprocess.run([sys.executable, "-c", code, str(demo_c3d)], capture_output=True, text=True,
                       check=True)
    assert "HEAVY []" in p.stdout
