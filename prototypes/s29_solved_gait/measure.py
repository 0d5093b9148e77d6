import sys, json, numpy as np
import os
ROOT = os.path.join(os.path.dirname(__file__), "..", "..")
sys.path[:0] = [ROOT, os.path.join(ROOT, "tests")]
import test_synth as TS
from gaitlab.synth.session import _walk_truth_arrays
NORMS = json.load(open(os.path.join(os.environ['GAITLAB_SHARED_DATA'], 'norms', 'Schwartz2008.json')))['Schwartz2008']['Free']

def measure(wk, label=""):
    z = _walk_truth_arrays(wk)
    for side, fp in wk.kin.feet.items():
        z[f"event_{side}_foot_strike"] = fp.strikes
        z[f"event_{side}_foot_off"] = fp.offs
    mass = sum(s.mass for s in wk.inertia.values())
    meta = {"subject": {"mass_kg": mass}}
    res = {}
    for side, name in (("l", "left"), ("r", "right")):
        knee, ankle = TS._sagittal_angles(z, side)
        st = z[f"event_{name}_foot_strike"]; st = st[(st >= z["time"][0]) & (st <= z["time"][-1])]
        res["knee_hs_" + side] = np.round(knee[np.searchsorted(z["time"], st)], 1)
        offs = z[f"event_{name}_foot_off"]
        lm = []
        for a in st:
            b = offs[offs < a]
            if not len(b) or b[-1] < z["time"][0]:
                continue
            late = (z["time"] >= a - 0.25 * (a - b[-1])) & (z["time"] <= a)
            lm.append(float(ankle[late].max()))
        res["late_ankle_" + side] = np.round(lm, 1)
    inside = {}
    for joint, nm in TS._PIG_MOMENT.items():
        band = np.asarray(NORMS[nm]["X"], float); pct, lo, hi = band[:, 0], band[:, 1]*1e-3, band[:, 2]*1e-3
        for side in ("left", "right"):
            m = TS._truth_moment_cycles(z, meta, joint, side, pct)
            inside[joint[0] + side[0]] = round(float(np.mean((m >= lo - 0.2) & (m <= hi + 0.2))), 2)
    res["bands"] = inside
    p = wk.params
    hcom = float(np.mean(wk.dyn.com.v[:, 2]))
    Hn = wk.dyn.H / (mass * p.speed * hcom)
    res["wbam_range_FST"] = np.round(np.ptp(Hn, axis=0)[[0, 1, 2]], 4)
    res["peak_Fz_BW"] = round(float(wk.dyn.F[:, 2].max() / (mass * 9.81)), 3)
    d = np.linalg.norm(wk.cop_correction[:, :2], axis=1)
    res["cop_shift_mm_p50_p95_max"] = np.round(1e3 * np.percentile(d, [50, 95, 100]), 1)
    print(label, res)
    return z, res

def curves(z, mass):
    meta = {"subject": {"mass_kg": mass}}
    for joint, nm in TS._PIG_MOMENT.items():
        band = np.asarray(NORMS[nm]["X"], float); pct, lo, hi = band[:, 0], band[:, 1]*1e-3, band[:, 2]*1e-3
        m = TS._truth_moment_cycles(z, meta, joint, "left", pct)
        i = np.arange(0, 51, 3)
        print(f"{joint:6s} walker", np.round(m[i], 2))
        print(f"{'':6s} band  ", np.round(((lo + hi) / 2)[i], 2), "±", np.round(((hi - lo) / 2)[i].mean() + 0.2, 2))


def cop_inside(wk, margin=0.0):
    """Share of single-support frames whose net COP lies inside the stance foot's outline
    (heel point − 2 cm … toe tip, ±4.5 cm about the foot's axis)."""
    F, M, com = wk.dyn.F, wk.dyn.M_req, wk.dyn.com.v
    fz = F[:, 2]
    dz = -com[:, 2]
    px = com[:, 0] + (dz * F[:, 0] - M[:, 1]) / fz
    py = com[:, 1] + (M[:, 0] + dz * F[:, 1]) / fz
    geo = wk.geo
    res = {}
    for side, fp in wk.kin.feet.items():
        other = [s for s in wk.kin.feet if s != side][0]
        ss = fp.in_stance & ~wk.kin.feet[other].in_stance
        A = fp.ankle.v[ss]
        R = fp.R.v[ss]
        d = np.column_stack([px[ss], py[ss], np.zeros(ss.sum())]) - A
        loc = np.einsum("nji,nj->ni", R, d)        # in the foot frame
        toe = geo.mtp[0] + geo.lengths["toes"]
        ok = (loc[:, 0] >= geo.heel[0] - 0.02 - margin) & (loc[:, 0] <= toe + margin) & (np.abs(loc[:, 1]) <= 0.045 + margin)
        res[side] = round(float(ok.mean()), 3)
        res[side + "_x_range_mm"] = np.round(1e3 * np.percentile(loc[:, 0], [0, 50, 100]), 0).tolist()
        res[side + "_y_range_mm"] = np.round(1e3 * np.percentile(loc[:, 1], [0, 50, 100]), 0).tolist()
    return res
