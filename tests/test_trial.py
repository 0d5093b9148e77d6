import numpy as np
import pytest

from gaitlab.trial import Events, Markers, PressureFrames


def test_arrays_are_read_only_copies():
    pos = np.zeros((4, 2, 3))
    m = Markers(("A", "B"), pos, 100.0)
    pos[0, 0, 0] = 5.0                      # the caller's array is not kept
    assert m.positions[0, 0, 0] == 0.0
    with pytest.raises(ValueError):
        m.positions[0, 0, 0] = 1.0
    assert m["B"].shape == (4, 3)
    assert np.allclose(Markers(("A",), np.zeros((3, 1, 3)), 50, first_frame=11).time, [0.2, 0.22, 0.24])


def test_markers_validate():
    with pytest.raises(ValueError, match="unique"):
        Markers(("A", "A"), np.zeros((1, 2, 3)), 100)
    with pytest.raises(ValueError, match="shape"):
        Markers(("A",), np.zeros((1, 2, 3)), 100)


def test_events_sorted_and_selected():
    e = Events([1.0, 0.5, 2.0], ("foot_off", "foot_strike", "foot_strike"), ("left", "left", "right"))
    assert list(e.times) == [0.5, 1.0, 2.0]
    assert list(e.of("foot_strike")) == [0.5, 2.0]
    assert list(e.of("foot_strike", "right")) == [2.0]
    with pytest.raises(ValueError, match="unknown event kinds"):
        Events([0.0], ("heel",), ("left",))


def test_pressure_frames():
    v = np.ones((2, 3, 4))
    f = PressureFrames(v, pitch=0.005, rate=100, side="left")
    assert f.values.dtype == np.float32 and f.mask.all()
    assert np.allclose(f.total_force(), 12 * 0.005 ** 2)
    with pytest.raises(ValueError, match="side"):
        PressureFrames(v, pitch=0.005, rate=100, side="middle")
