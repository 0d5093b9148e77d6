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
