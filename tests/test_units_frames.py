import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from gaitlab import units
from gaitlab.frames import Transform, axis_name, axis_vector


def test_unit_table():
    assert units.factor("mm", "length") == 1e-3
    assert units.factor("Nmm", "moment") == 1e-3
    assert units.factor("KPa", "pressure") == 1e3
    assert units.to_si(2.0, "N·m") == 2.0
    assert units.si_unit("Nmm") == "N·m"
    with pytest.raises(ValueError, match="is a length"):
        units.factor("mm", "moment")
    with pytest.raises(KeyError):
        units.factor("furlong")


def _rot(a, b, c):
    ca, sa, cb, sb, cc, sc = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(c), np.sin(c)
    rz = np.array([[ca, -sa, 0], [sa, ca, 0], [0, 0, 1]])
    ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    rx = np.array([[1, 0, 0], [0, cc, -sc], [0, sc, cc]])
    return rz @ ry @ rx


angles = st.floats(-3.1, 3.1)


@settings(max_examples=30, deadline=None)
@given(angles, angles, angles, st.floats(-5, 5))
def test_transform_inverse_and_compose(a, b, c, t):
    # identity T⁻¹ ∘ T = I to 1e-12 (double-precision rotations)
    T = Transform.from_rotation(_rot(a, b, c), [t, -t, 2 * t], target="lab", source="plate")
    p = np.array([[0.1, 0.2, 0.3], [1.0, -2.0, 0.5]])
    assert np.allclose(T.inverse().apply(T.apply(p)), p, atol=1e-12)
    I = T.inverse() @ T
    assert I.source == "plate" and I.target == "plate"
    assert np.allclose(I.matrix, np.eye(4), atol=1e-12)


def test_compose_checks_frames():
    a = Transform.identity(target="lab", source="capture")
    b = Transform.identity(target="plate", source="foot")
    with pytest.raises(ValueError, match="cannot compose"):
        a @ b


def test_time_varying_apply():
    r = np.stack([_rot(x, 0, 0) for x in np.linspace(0, 1, 5)])
    T = Transform.from_rotation(r, np.zeros((5, 3)), target="lab", source="seg")
    p = np.ones((5, 3))
    expect = np.stack([r[i] @ p[i] for i in range(5)])
    assert np.allclose(T.apply(p), expect)
    assert T.apply(np.ones((5, 2, 3))).shape == (5, 2, 3)


def test_axis_names():
    assert axis_name(np.array([0.1, -0.9, 0.2])) == "-Y"
    assert np.array_equal(axis_vector("+z"), [0, 0, 1])
    with pytest.raises(ValueError):
        axis_vector("w")
