import numpy as np
import pytest

from gaitlab.errors import PressureFileError
from gaitlab.io.tekscan import inspect_pressure, read_asf, read_pressure, write_asf, write_npz
from gaitlab.trial import PressureFrames


@pytest.mark.shared_data
def test_real_tekscan_file(data):
    f = read_asf(data / "pressure" / "tekscan_FrasP01L.asf", side="left")
    assert f.values.shape == (205, 60, 21) and f.values.dtype == np.float32
    assert np.allclose(f.pitch, 5.08e-3) and abs(f.rate - 1 / 0.032) < 1e-9
    assert f.side == "left"
    # 'B' cells: outside the insole, masked and zero in every frame
    assert 0 < f.mask.sum() < 60 * 21 and not f.mask[0, 0]
    assert (f.values[:, ~f.mask] == 0).all()
    # kPa → Pa: plausible in-shoe peak pressures, a few hundred kPa
    assert 1e5 < f.values.max() < 1.6e6


def _film(rng, n=5):
    v = rng.uniform(0, 3e5, (n, 6, 4)).astype(np.float32)
    mask = np.ones((6, 4), bool)
    mask[0, 0] = mask[5, 3] = False
    v[:, ~mask] = 0
    return PressureFrames(v, pitch=(0.00508, 0.00508), rate=100.0, side="right", mask=mask)


def test_asf_round_trip(tmp_path):
    f = _film(np.random.default_rng(0))
    g = read_asf(write_asf(f, tmp_path / "x.asf"))
    # written with 4 decimals in kPa (0.05 Pa), read into float32 (spacing 0.031 Pa at 3e5 Pa)
    assert np.abs(g.values - f.values).max() <= 0.05 + np.spacing(np.float32(3e5))
    assert np.array_equal(g.mask, f.mask) and g.rate == f.rate and np.allclose(g.pitch, f.pitch)


def test_asf_values_written_as_printf_would(tmp_path):
    """The writer's text of each value is exactly ``"%.4f" % value`` (Python's correctly
    rounded formatting, an independent truth), including ties at the fifth decimal, negative
    values and large integer parts; cells outside the mask are ``B``, unloaded ones ``0``."""
    rng = np.random.default_rng(3)
    ties = (rng.integers(0, 2 * 10 ** 6, 200) * 2 + 1) / 2e4            # x.xxxx5 in kPa
    vals = np.concatenate([ties, rng.uniform(0, 900, 200), [-3.25, -0.00004, 1.5e6, 0.00005]])
    v = np.zeros((4, 6, 4 * 5), np.float32)
    v[:, 1:5, :].flat[:vals.size] = vals
    mask = np.ones((6, 20), bool)
    mask[0, :3] = False
    f = PressureFrames(v * np.float32(1e3), pitch=(0.00508, 0.00508), rate=100.0, mask=mask)
    text = write_asf(f, tmp_path / "x.asf").read_text().split("ASCII_DATA @@\n\n", 1)[1]
    frames = text.split("\n\n")
    assert frames[-1] == "@@\n" and len(frames) == 5
    kpa = f.values / np.float32(1e3)                   # what the writer formats: float32 kPa
    for k, block in enumerate(frames[:-1]):
        head, *rows = block.split("\n")
        assert head == f"Frame {k + 1}" and len(rows) == 6
        want = [["B" if not mask[i, j] else ("0" if kpa[k, i, j] == 0 else "%.4f" % kpa[k, i, j])
                 for j in range(20)] for i in range(6)]
        assert [r.split(",") for r in rows] == want


def test_npz_round_trip(tmp_path):
    f = _film(np.random.default_rng(1))
    g = read_pressure(write_npz(f, tmp_path / "x.npz"))
    assert np.array_equal(g.values, f.values) and g.side == "right" and np.array_equal(g.mask, f.mask)


def test_malformed_frame_is_named(tmp_path):
    f = _film(np.random.default_rng(2))
    p = write_asf(f, tmp_path / "bad.asf")
    text = p.read_text().splitlines()
    i = text.index("Frame 3")
    text[i + 2] = text[i + 2] + ",1.0"                  # a row with one value too many
    p.write_text("\n".join(text))
    with pytest.raises(PressureFileError, match=r"bad\.asf.*Frame 3"):
        read_asf(p)
    assert inspect_pressure(p)["problems"][0]["code"] == "unreadable"
    with pytest.raises(PressureFileError, match="unknown pressure format"):
        read_pressure(tmp_path / "x.csv")
