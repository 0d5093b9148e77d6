"""A minimal plate fixture for reader tests: feet stepping over two force plates (one type 2,
one type 4 with a full calibration matrix, both with channel offsets, a ZERO baseline and
noise), the raw channels generated from known wrenches (:class:`PlateTruth`).

It is no body model (the markers are a few points moving forward): the synthetic walker with
whole-body dynamics is :mod:`gaitlab.synth.walker`. This fixture stays because it is small and
fast, and isolates the plate arithmetic.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..trial import Analogs, Events, ForcePlate, Markers, Subject, Trial

__all__ = ["PlateTruth", "demo_walk", "write_demo_session", "plate_channels"]

G = 9.81


@dataclass(frozen=True)
class PlateTruth:
    """The exact wrench of one plate, lab frame, at the analog rate."""
    force: np.ndarray        # (n, 3) N, on the body
    cop: np.ndarray          # (n, 3) m, NaN where unloaded
    free_moment: np.ndarray  # (n,) N·m about +z


def plate_channels(plate_type: int, force: np.ndarray, cop: np.ndarray, tz: np.ndarray, *,
                   corners: np.ndarray, origin: np.ndarray, cal_matrix: np.ndarray | None = None,
                   moment_unit_m: float = 1e-3) -> np.ndarray:
    """Analog channels (n, 6) a type 2 or 4 plate would record for a known lab-frame wrench
    given as force (N, on the body), COP (m; NaN → no load) and free moment ``tz`` (N·m about
    the vertical). See :func:`gaitlab.synth.session.wrench_channels`, which this wraps."""
    from .session import wrench_channels
    centre = corners.mean(axis=0)
    m = np.cross(np.nan_to_num(cop) - centre, force)
    m[:, 2] += tz
    return wrench_channels(plate_type, force, m, corners=corners, origin=origin,
                           cal_matrix=cal_matrix, moment_unit_m=moment_unit_m)


def _stance_force(s: np.ndarray, mass: float) -> np.ndarray:
    """Vertical GRF shape over stance fraction s in [0, 1]: two humps of ~1.1 BW (N)."""
    bw = mass * G
    sn = np.sin(np.pi * np.clip(s, 0.0, 1.0))
    hump = 1.1 * bw * sn ** 0.8
    dip = 0.3 * bw * sn ** 6
    out = hump - dip
    out[(s < 0) | (s > 1)] = 0.0
    return out


def demo_walk(*, seed: int = 0, mass: float = 70.0, height: float = 1.75, speed: float = 1.3,
              duration: float = 3.0, point_rate: float = 100.0, analog_rate: float = 1000.0,
              noise_m: float = 0.0005, plate_noise_n: float = 0.5) -> tuple[Trial, list[PlateTruth]]:
    """A short walk over two plates, as a Trial with raw plate channels, and the plate truth.

    Returns
    -------
    trial : Trial
        Markers (pelvis, heels, toes; m, lab frame), analog channels of two plates (plate 1
        type 2, plate 2 type 4), foot-strike/foot-off events, subject data.
    truth : list of PlateTruth
        Per plate, the wrench the channels were generated from (before offsets and noise).
    """
    rng = np.random.default_rng(seed)
    n = int(round(duration * point_rate))
    ratio = int(round(analog_rate / point_rate))
    t = np.arange(n) / point_rate
    ta = np.arange(n * ratio) / analog_rate
    stride_t = 1.1                                    # s; cadence 109 steps/min
    stride = speed * stride_t
    stance = 0.62                                     # stance fraction of the cycle
    foot_len, half_width = 0.25, 0.05
    # foot (heel) progression: piecewise: still during stance, moving during swing
    def heel_x(time, phase0):
        ph = ((time / stride_t) + phase0)
        k = np.floor(ph)
        f = ph - k
        swing = np.clip((f - stance) / (1 - stance), 0, 1)
        smooth = swing - np.sin(2 * np.pi * swing) / (2 * np.pi)
        return (k + smooth) * stride + 0.2
    x_l = heel_x(t, 0.0)
    x_r = heel_x(t, 0.5) - stride / 2
    pelvis_x = 0.2 + speed * t + 0.1
    markers = {}
    for side, x, y in (("L", x_l, half_width), ("R", x_r, -half_width)):
        markers[f"{side}HEE"] = np.column_stack([x, np.full(n, y), np.full(n, 0.05)])
        markers[f"{side}TOE"] = np.column_stack([x + foot_len, np.full(n, y), np.full(n, 0.03)])
    z_p = 0.55 * height + 0.01 * np.sin(4 * np.pi * t / stride_t)
    for lab, dy, dx in (("LASI", 0.12, 0.07), ("RASI", -0.12, 0.07), ("SACR", 0.0, -0.10)):
        markers[lab] = np.column_stack([pelvis_x + dx, np.full(n, dy), z_p])
    labels = tuple(markers)
    pos = np.stack([markers[k] for k in labels], axis=1)
    pos = pos + rng.normal(0.0, noise_m, pos.shape)

    # plates: 0.5 m long along x, 0.4 m wide, in the walkway
    plates_x = (1.10, 1.62)
    corners_all, truths, plates = [], [], []
    cal = np.eye(6) + rng.normal(0, 0.01, (6, 6))
    cal[:3] *= 1.5
    cal[3:] *= 700.0
    origin = np.array([0.001, -0.0008, -0.040])
    events = {"times": [], "kinds": [], "sides": []}
    for i, cx in enumerate(plates_x):
        c = np.array([[cx + 0.25, -0.2, 0], [cx - 0.25, -0.2, 0], [cx - 0.25, 0.2, 0], [cx + 0.25, 0.2, 0]])
        # plate x̂ = c1 − c2 = +x lab; ẑ = x̂ × (c1 − c4) = x × (−0.4 y) = −z: into the floor
        corners_all.append(c)
    fz_tot = [np.zeros(n * ratio) for _ in plates_x]
    fx_tot = [np.zeros(n * ratio) for _ in plates_x]
    cop_x = [np.full(n * ratio, np.nan) for _ in plates_x]
    cop_y = [np.full(n * ratio, np.nan) for _ in plates_x]
    for side, phase0, y in (("left", 0.0, half_width), ("right", 0.5, -half_width)):
        ph = ta / stride_t + phase0
        k = np.floor(ph)
        f = ph - k
        s = f / stance
        on = s <= 1.0
        x_heel = heel_x(ta, phase0) - (stride / 2 if side == "right" else 0.0)
        fz = np.where(on, _stance_force(s, mass), 0.0)
        fx = np.where(on, -0.2 * fz * np.cos(np.pi * s), 0.0)      # braking then propulsion
        cx_ = x_heel + foot_len * np.clip(s, 0, 1)
        # lateral at the heel to medial under the forefoot, about 18 mm (left foot: +y is lateral)
        lateral = (1 if side == "left" else -1) * 0.009 * np.cos(np.pi * np.clip(s, 0, 1))
        for i, px in enumerate(plates_x):
            inside = on & (np.abs(x_heel + foot_len / 2 - px) < 0.22)
            fz_tot[i] += np.where(inside, fz, 0.0)
            fx_tot[i] += np.where(inside, fx, 0.0)
            cop_x[i] = np.where(inside, cx_, cop_x[i])
            cop_y[i] = np.where(inside, y + lateral, cop_y[i])
        strikes = np.flatnonzero(np.diff(k) > 0) + 1
        for j in strikes:
            events["times"].append(ta[j]); events["kinds"].append("foot_strike"); events["sides"].append(side)
            off = ta[j] + stance * stride_t
            if off < ta[-1]:
                events["times"].append(off); events["kinds"].append("foot_off"); events["sides"].append(side)
    analog_values, labels_a, units_a = [], [], []
    for i, c in enumerate(corners_all):
        ptype = 2 if i == 0 else 4
        force = np.column_stack([fx_tot[i], np.zeros(n * ratio), fz_tot[i]])
        cop = np.column_stack([cop_x[i], cop_y[i], np.zeros(n * ratio)])
        tz = 0.002 * fz_tot[i] * np.sin(2 * np.pi * ta)
        truths.append(PlateTruth(force=force, cop=np.where(fz_tot[i][:, None] > 0, cop, np.nan),
                                 free_moment=tz))
        ch = plate_channels(ptype, force, cop, tz, corners=c, origin=origin,
                            cal_matrix=cal if ptype == 4 else None)
        # offsets and noise in wrench units (N, N·mm), then through the plate's own calibration
        scale_w = np.array([1, 1, 1, 30, 30, 10], float)
        disturb = rng.normal(0, 5.0, 6) * scale_w + rng.normal(0, plate_noise_n, ch.shape) * scale_w
        ch = ch + (disturb if ptype == 2 else disturb @ np.linalg.inv(cal).T)
        analog_values.append(ch)
        labels_a += [f"{a}{i + 1}" for a in ("Fx", "Fy", "Fz", "Mx", "My", "Mz")]
        units_a += (["N"] * 3 + ["Nmm"] * 3) if ptype == 2 else ["V"] * 6
        plates.append(ForcePlate(corners=c, force=force, moment=np.zeros_like(force), cop=cop,
                                 rate=analog_rate, plate_type=ptype, index=i,
                                 channels=tuple(range(6 * i, 6 * i + 6)), origin=origin,
                                 cal_matrix=cal if ptype == 4 else None, zero=(1, 10)))
    # the walker starts off the plates, so frames 1–10 hold only offsets: the ZERO baseline
    analogs = Analogs(tuple(labels_a), np.hstack(analog_values), tuple(units_a), analog_rate)
    ev = Events(np.array(events["times"]), tuple(events["kinds"]), tuple(events["sides"]))
    trial = Trial(markers=Markers(labels, pos, point_rate, 1), analogs=analogs,
                  force_plates=tuple(plates), events=ev,
                  subject=Subject(id="SYN01", mass=mass, height=height, sex="female"),
                  name="walk01", kind="walk")
    return trial, truths


def write_demo_session(folder: str | os.PathLike, *, seed: int = 0, n_walks: int = 2) -> Path:
    """Write a small synthetic session (session.toml and C3D files) into ``folder``."""
    from ..io.c3d import write_c3d

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    trials = []
    for k in range(n_walks):
        trial, _ = demo_walk(seed=seed + k, speed=1.25 + 0.05 * k)
        name = f"walk{k + 1:02d}"
        write_c3d(trial, folder / f"{name}.c3d")
        trials.append(name)
    toml = ['[subject]', 'id = "SYN01"', 'mass_kg = 70.0', 'height_m = 1.75', 'sex = "female"', '',
            '[session]', 'id = "demo"', 'body_model = "cluster13"', '']
    for name in trials:
        toml += ['[[trials]]', f'name = "{name}"', f'file = "{name}.c3d"', 'kind = "walk"', '']
    (folder / "session.toml").write_text("\n".join(toml))
    return folder
