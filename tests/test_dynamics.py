"""Newton–Euler inverse dynamics against the synthetic lab's exact states: the legs bottom-up
from the ground reactions and the head, arms and trunk top-down must leave the pelvis in
balance (the top-down / bottom-up identity at the hips), in single and double support."""
from __future__ import annotations

import json

import numpy as np
import pytest

from gaitlab.dynamics import GRAVITY, SegmentState, combine, newton_euler_chain, newton_euler_step
from gaitlab.synth import LabConfig, write_session
from gaitlab.synth.walker import SEGMENTS


@pytest.fixture(scope="module")
def truth(tmp_path_factory):
    d = write_session(tmp_path_factory.mktemp("dyn"), seed=8, lab=LabConfig(n_walks=1), special_trials=False)
    return np.load(d / "truth" / "walk01.npz"), json.loads((d / "truth" / "truth.json").read_text())


def _state(z, meta, seg):
    i = SEGMENTS.index(seg)
    sp = meta["segment_parameters"][seg]
    return SegmentState(sp["mass"], np.array(sp["inertia"]), z["R"][:, i], z["seg_com"][:, i],
                        z["seg_com_acc"][:, i], z["omega"][:, i], z["alpha"][:, i], z["origin"][:, i])


def test_pelvis_balances_top_down_and_bottom_up(truth):
    z, meta = truth
    mass = meta["subject"]["mass_kg"]
    on_pelvis = []
    hip_moments = {}
    for side, sg in (("left", "_l"), ("right", "_r")):
        toes = _state(z, meta, "toes" + sg)
        foot = _state(z, meta, "foot" + sg)
        [(F_t, M_t)] = newton_euler_chain([toes])                  # free toes, loaded at the MTP
        cop = z[f"foot_cop_{side}"]
        grf = np.nan_to_num(z[f"foot_force_{side}"])
        free = np.zeros_like(grf)
        free[:, 2] = z[f"foot_free_moment_{side}"]
        point = np.where(np.isnan(cop), foot.com, cop)
        F_D, M_D = combine([(grf, free, point), (-F_t, -M_t, toes.proximal)], point)
        F_f, M_f = newton_euler_step(foot, F_D, M_D, point)
        (F_s, M_s), (F_h, M_h) = newton_euler_chain([_state(z, meta, "shank" + sg), _state(z, meta, "thigh" + sg)],
                                                    force=-F_f, moment=-M_f, point=foot.proximal)
        thigh = _state(z, meta, "thigh" + sg)
        on_pelvis.append((-F_h, -M_h, thigh.proximal))
        hip_moments[side] = M_h
    # top-down: head and arms free, then the trunk
    [(F_n, M_n)] = newton_euler_chain([_state(z, meta, "head")])
    trunk_loads = [(-F_n, -M_n, _state(z, meta, "head").proximal)]
    for sg in ("_l", "_r"):
        (_, _), (F_sh, M_sh) = newton_euler_chain([_state(z, meta, "forearm" + sg), _state(z, meta, "upper_arm" + sg)])
        trunk_loads.append((-F_sh, -M_sh, _state(z, meta, "upper_arm" + sg).proximal))
    trunk = _state(z, meta, "trunk")
    F_D, M_D = combine(trunk_loads, trunk.com)
    F_l, M_l = newton_euler_step(trunk, F_D, M_D, trunk.com)
    on_pelvis.append((-F_l, -M_l, trunk.proximal))
    pelvis = _state(z, meta, "pelvis")
    F, M = combine(on_pelvis, pelvis.com)
    I = pelvis.rotation @ pelvis.inertia_local @ np.swapaxes(pelvis.rotation, 1, 2)
    need_F = pelvis.mass * (pelvis.com_acc - GRAVITY)
    need_M = np.einsum("nij,nj->ni", I, pelvis.alpha) + np.cross(pelvis.omega, np.einsum("nij,nj->ni", I, pelvis.omega))
    # the identity holds to rounding: 1e-6 N·m/kg (issue) is far above it
    print(f"pelvis balance residual: force {np.abs(F - need_F).max() / mass:.2e} N/kg, moment {np.abs(M - need_M).max() / mass:.2e} N·m/kg; peak hip moment {np.abs(hip_moments['left']).max():.1f} N·m")
    assert np.abs(F - need_F).max() / mass < 1e-9
    assert np.abs(M - need_M).max() / mass < 1e-6
    # and the hip moments are of walking size (tens of N·m), i.e. the test is not vacuous
    assert 20 < np.abs(hip_moments["left"]).max() < 300


def test_quiet_standing_and_mass_estimate(tmp_path):
    """Quiet standing (synthetic static trial, read by gaitlab): F = m·g within 0.5 % and the
    COP under the COM within 5 mm (issue); the body mass estimated from the plates over whole
    strides on a treadmill within 0.5 %, refused overground where steps miss the plates."""
    import gaitlab
    from gaitlab.events import gait_events
    from gaitlab.forceplates import estimate_body_mass
    from gaitlab.signal import filtered_markers
    d = write_session(tmp_path / "og", seed=9, lab=LabConfig(n_walks=1), special_trials=False)
    meta = json.loads((d / "truth" / "truth.json").read_text())
    m = meta["subject"]["mass_kg"]
    st = gaitlab.read_trial(d / "static.c3d")
    fz = sum(p.force[:, 2] for p in st.force_plates)
    assert np.abs(fz / (m * 9.81) - 1).max() < 0.005
    loaded = [p for p in st.force_plates if p.loaded.any()]
    assert len(loaded) == 1
    com = np.load(d / "truth" / "static.npz")["com"][0]
    assert np.nanmax(np.abs(loaded[0].cop[:, :2] - com[:2])) < 0.005
    assert abs(estimate_body_mass(st.force_plates) / m - 1) < 0.005
    walk = gaitlab.read_trial(d / "walk01.c3d")
    assert estimate_body_mass(walk.force_plates) is None
    tm = write_session(tmp_path / "tm", seed=9, treadmill=True, lab=LabConfig(n_walks=1))
    t = gaitlab.read_trial(tm / "walk01.c3d")
    ev = gait_events(t, filtered_markers(t))
    est = estimate_body_mass(t.force_plates, strikes=ev.events.of("foot_strike", "left"))
    assert abs(est / m - 1) < 0.005
