"""The contact model: its fitting recovers a known Hunt–Crossley law and known friction
coefficients (truths built here from the law itself, not from the code under test), and the
stage on a synthetic session reports all six components."""
from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from gaitlab.contact import COMPONENTS, fit_element, fit_friction, hunt_crossley
from gaitlab.synth import LabConfig, write_session


def _stance(n_frames=300, rate=200.0, depth=0.004, h=0.012):
    """An element's lab height over one stance: it comes down to h, sinks ``depth`` below it with
    a smooth, asymmetric profile and rises again; analytic rate."""
    t = np.arange(n_frames) / rate
    T = t[-1]
    u = t / T
    # penetration x(u) = depth · sin²(π u^0.8) (loading faster than unloading), beyond small gaps
    w = np.clip((u - 0.1) / 0.8, 0, 1)
    x = depth * np.sin(np.pi * w ** 0.8) ** 2
    dw = np.where((u > 0.1) & (u < 0.9), 1 / (0.8 * T), 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        dx = np.where(w > 0, depth * 2 * np.sin(np.pi * w ** 0.8) * np.cos(np.pi * w ** 0.8)
                      * np.pi * 0.8 * w ** -0.2 * dw, 0.0)
    dx = np.nan_to_num(dx)
    return t, h - x, -dx, x, dx


def test_hunt_crossley_law():
    """Zero without penetration, never negative, c xⁿ at rest."""
    x = np.array([-0.001, 0.0, 0.002, 0.004])
    f = hunt_crossley(x, np.zeros(4), c=1e5, b=2.0, n=1.5)
    assert f[0] == 0 and f[1] == 0 and np.allclose(f[2:], 1e5 * x[2:] ** 1.5, rtol=1e-12)
    assert hunt_crossley(np.array([0.003]), np.array([-10.0]), c=1e5, b=2.0, n=1.5)[0] == 0


@pytest.mark.parametrize("n_true", [1.0, 1.5, 2.3])
def test_fit_element_recovers_a_known_law(n_true):
    """Forces made by c xⁿ (1 + b ẋ) from a known penetration give back c, b and n, and the
    contact height (it lies between the 0.5 mm grid points: the refinement finds it). Tolerance
    1e-3 relative on c and b, 1e-5 m on the height: the optimiser's, not the model's."""
    t, z, zdot, x, dx = _stance()
    c, b = 600.0 / 0.004 ** n_true, 1.8          # about 600 N at full penetration
    f = hunt_crossley(x, dx, c=c, b=b, n=n_true)
    fit = fit_element(z, zdot, f)
    print(fit)
    assert fit.n == pytest.approx(n_true, abs=1e-9)
    assert fit.c == pytest.approx(c, rel=1e-3) and fit.b == pytest.approx(b, rel=1e-3)
    assert fit.height == pytest.approx(0.012, abs=1e-5)
    assert fit.rms < 1e-3 * f.max()


def test_fit_friction_recovers_known_coefficients():
    """Horizontal forces and a vertical moment made by the friction law with known, direction-
    dependent coefficients (a treadmill: μ_x ≠ μ_y) are fitted back to 1e-8 relative — the
    problem is linear in them and noise-free."""
    rng = np.random.default_rng(0)
    n, k = 400, 6
    normal = np.abs(rng.normal(100, 30, (n, k)))
    vel = rng.normal(0, 0.05, (n, k, 2))
    omega = rng.normal(0, 0.5, n)
    arm = rng.normal(0, 0.05, (n, k, 2))
    mu_c, mu_v, th_c, th_v = (0.3, 0.6), (0.8, 0.2), 0.004, 0.01
    eps_v, eps_w = 0.01, 0.05
    sp = np.sqrt(vel[..., 0] ** 2 + vel[..., 1] ** 2 + eps_v ** 2)
    f = np.stack([-normal * (mu_c[i] * vel[..., i] / sp + mu_v[i] * vel[..., i]) for i in range(2)], axis=-1)
    fxy = f.sum(axis=1)
    mz = np.sum(arm[..., 0] * f[..., 1] - arm[..., 1] * f[..., 0], axis=1) \
        - normal.sum(axis=1) * (th_v * omega + th_c * omega / np.sqrt(omega ** 2 + eps_w ** 2))
    r = fit_friction(normal, vel, omega, fxy, mz, arm)
    assert np.allclose(r["mu_c"], mu_c, rtol=1e-8) and np.allclose(r["mu_v"], mu_v, rtol=1e-8)
    assert r["theta_c"] == pytest.approx(th_c, rel=1e-8) and r["theta_v"] == pytest.approx(th_v, rel=1e-8)


@pytest.fixture(scope="module")
def run_out(tmp_path_factory):
    from gaitlab.pipeline import run
    folder = write_session(tmp_path_factory.mktemp("cm"), seed=5, lab=LabConfig(n_walks=1), special_trials=False)
    out = tmp_path_factory.mktemp("cmout")
    run(folder, out)
    [manifest] = list(out.rglob("manifest.json"))
    return manifest.parent


def test_contact_model_stage_on_a_synthetic_session(run_out):
    """Each foot of the walk gets a law per element, friction, and the six components' fit;
    the per-frame model and measured components are written beside the other results. No accuracy is asserted on the synthetic lab: its feet
    are rigid on a rigid floor, so the elements' penetrations are marker noise (< 1 mm, seed
    003's finding with real markers) — the figures are recorded, not claimed."""
    rows = [r for r in csv.DictReader(open(run_out / "metrics.csv")) if r["trial"] == "walk01"]
    got = {(r["side"], r["metric"]): float(r["value"]) for r in rows}
    for side in ("left", "right"):
        for comp in COMPONENTS:
            assert np.isfinite(got[(side, f"contact_fit_rms_{comp}")])
        assert np.isfinite(got[(side, "element_fit_rms_bw")])
        print(side, {m: round(v, 4) for (s, m), v in got.items() if s == side and m.startswith(("contact_", "element", "friction"))})
    info = [t for t in json.loads((run_out / "manifest.json").read_text())["trials"] if t["name"] == "walk01"][0]["info"]
    cm = info["contact_model"]
    assert len(cm["left"]["elements"]) == 10
    assert all(1.0 <= e["n"] <= 3.0 and e["c"] >= 0 and e["b"] >= 0 for e in cm["left"]["elements"])
    assert "toes cluster" in cm["notes"]["left_toes"]
    ts = list(csv.DictReader(open(run_out / "trials" / "walk01" / "contact_model.csv")))
    grf = list(csv.DictReader(open(run_out / "trials" / "walk01" / "grf.csv")))
    assert len(ts) == len(grf)


def test_treadmill_friction_slides_on_the_belt(tmp_path):
    """Friction acts against sliding on the ground, so on a treadmill the contact model takes the
    elements' velocities relative to the belt (``gait_events.ground_velocity``). The treadmill
    walk is the overground walk seen from the belt (test_synth), so the friction fit of the
    same walker, noise-free, fits the horizontal force as well on both: the fore–aft fit RMS
    within 4 % of the overground one (the sessions differ only where the lab does: the plates,
    and the filter on travelling against standing markers; measured −1.0 / +0.4 % left/right).
    With the lab's velocities (the stance foot moving at the belt's 1.25 m/s) it was 7–9 % worse."""
    from gaitlab.pipeline import run
    lab = LabConfig(n_walks=1, marker_noise=0.0, plate_noise=0.0, gap_markers=0)
    fx = {}
    for tm in (False, True):
        folder = write_session(tmp_path / f"s{int(tm)}", seed=2, treadmill=tm, lab=lab, special_trials=False)
        [res] = run(folder, tmp_path / f"o{int(tm)}")
        assert not res.failed
        fx[tm] = {r["side"]: float(r["value"]) for r in csv.DictReader(open(res.out / "metrics.csv"))
                  if r["trial"] == "walk01" and r["metric"] == "contact_fit_rms_fx_bw"}
    rel = {s: fx[True][s] / fx[False][s] - 1 for s in ("left", "right")}
    print("treadmill against overground fore-aft contact fit RMS (%):", {s: round(100 * v, 1) for s, v in rel.items()})
    assert max(abs(v) for v in rel.values()) < 0.04
