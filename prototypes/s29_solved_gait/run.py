"""Solve, build the walker on the solution, measure what tests/test_synth.py measures.

    GAITLAB_SHARED_DATA=../shared/data .venv/bin/python prototypes/s29_solved_gait/run.py '{"params": {"speed": 1.2}}'

The JSON holds :class:`solved_gait.Gait` options and ``params`` (WalkerParams fields). The
defaults are the chosen ones (README)."""
import json
import os
import sys
import time

import numpy as np

sys.path[:0] = [os.path.dirname(__file__)]
import solved_gait as SG  # noqa: E402
from measure import cop_inside, curves, measure  # noqa: E402
from gaitlab.synth import walker as W  # noqa: E402

CHOSEN = dict(mtp_frac=0.45, w_cop=300.0, cop_mtp_at=0.85, w_smooth=50.0)
kw = dict(CHOSEN, **(json.loads(sys.argv[1]) if len(sys.argv) > 1 else {}))
p = W.WalkerParams(**kw.pop("params", {}))
g = SG.Gait(p, **kw)
t0 = time.time()
res = g.solve()
print(f"solve {time.time() - t0:.2f} s, {res.nfev} evaluations, {g.n_par} unknowns")
g.report()
SG.lateral_solve(g)
T = p.stride_time
times = np.arange(0, 3 * T, 0.002)
wk = SG.walk_from_y(g, times)
print("longest hip–ankle distance", round(wk.kin.reach_max, 4), "of", round(g.geo.lengths["thigh"] + g.geo.lengths["shank"], 4))
z, _ = measure(wk, "solved gait")
print("COP inside the stance foot (single support):", cop_inside(wk))
curves(z, g.mass)
