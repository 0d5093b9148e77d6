"""Shared fixtures. Real files come from GAITLAB_SHARED_DATA (read in place, never copied);
a relative value is taken relative to the repository root, not the working directory."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]


def shared_data() -> Path | None:
    v = os.environ.get("GAITLAB_SHARED_DATA")
    if not v:
        return None
    p = Path(v)
    if not p.is_absolute():
        p = (REPO / p).resolve()
    return p if p.is_dir() else None


def truth_joint_moment(z, meta, joint: str, side: str):
    """The synthetic walker's exact ``joint`` moment of ``side`` (its truth ``.npz`` ``z`` and
    ``truth.json`` ``meta``) as the pipeline reports it: internal, in the JCS, per kg, (n, 3)
    N·m/kg, sagittal first (:func:`gaitlab.dynamics.jcs_moment`)."""
    from gaitlab.dynamics import LEG_JOINTS, jcs_moment
    from gaitlab.synth.walker import SEGMENTS
    sg = "_l" if side == "left" else "_r"
    prox, dist = next((p, d) for j, p, d in LEG_JOINTS if j == joint)
    p = prox if prox == "pelvis" else prox + sg
    return jcs_moment(z[f"joint_moment_{joint}{sg}"], z["R"][:, SEGMENTS.index(p)],
                      z["R"][:, SEGMENTS.index(dist + sg)], joint=joint, side=side) / meta["subject"]["mass_kg"]


def physics_residuals(trial, filtered, centres):
    """Two physics identities of ``trial`` through the pipeline's kinetics with the joint centres
    ``centres`` (a ``joint_centres`` result) and its ``filtered`` markers: the whole-body momentum
    balance against the plates and the left and right top-down against bottom-up hip moments,
    (3,) N·m/kg RMS. Lower is closer to physics."""
    import numpy as np

    from gaitlab.balance import balance_metrics
    from gaitlab.dynamics import joint_loads
    from gaitlab.events import gait_events
    from gaitlab.forceplates import wrenches
    w = wrenches(trial, filtered)
    g = gait_events(trial, filtered, w)
    jl = joint_loads(trial, filtered, centres, w, g)
    rows = {(r.get("side", ""), r["metric"]): r["value"] for r in jl.metrics()}
    rows.update({(r.get("side", ""), r["metric"]): r["value"] for r in balance_metrics(trial, filtered, w, g, jl).metrics()})
    return np.array([rows[("", "momentum_balance_rms")], rows[("left", "hip_moment_residual_rms")],
                     rows[("right", "hip_moment_residual_rms")]])


@pytest.fixture(scope="session")
def data() -> Path:
    p = shared_data()
    if p is None:
        pytest.skip("real files not available: set GAITLAB_SHARED_DATA to the shared data folder "
                    "(.ci/run sets it to ../shared/data)")
    return p


@pytest.fixture(scope="session")
def demo_trial():
    """A noise-free synthetic walk over a type-2 and a type-4 plate, and its plate truth."""
    from gaitlab.synth import demo_walk
    return demo_walk(seed=3, noise_m=0.0, plate_noise_n=0.0)


@pytest.fixture(scope="session")
def demo_c3d(tmp_path_factory, demo_trial):
    from gaitlab.io.c3d import write_c3d
    path = tmp_path_factory.mktemp("c3d") / "walk.c3d"
    write_c3d(demo_trial[0], path)
    return path
