"""WBAM ranges of the solved gait at the Qualisys subject's speed, cadence, height and step
width (tests/test_synth.py's wbam_person_and_walker fixture prints them: 1.451 m/s, 124.7
steps/min, 1.587 m, ankles 0.132 m apart), low-passed at 6 Hz as the person tests do, against
the subject's (0.0547 / 0.0497 / 0.0181–0.0199)."""
import os
import sys

import numpy as np

sys.path[:0] = [os.path.dirname(__file__)]
import solved_gait as SG  # noqa: E402
from gaitlab.signal import lowpass  # noqa: E402
from gaitlab.synth import walker as W  # noqa: E402

p = W.WalkerParams(speed=1.451, cadence=124.7, height=1.587, step_width=0.123)
T = p.stride_time
times = np.arange(0, T, 0.002)
g = SG.Gait(p, mtp_frac=0.45, w_cop=300.0, cop_mtp_at=0.85, w_smooth=50.0)
g.solve()
SG.lateral_solve(g)
wk = SG.walk_from_y(g, times)
mass = sum(s.mass for s in wk.inertia.values())
norm = mass * p.speed * wk.dyn.com.v[:, 2].mean()
n = len(times)
H = lowpass(np.tile(wk.dyn.H / norm, (5, 1)), rate=500.0, cutoff=6.0)[2 * n:3 * n]
r = np.ptp(H, axis=0)
person = np.array([[0.0548, 0.0497, 0.0181], [0.0546, 0.0497, 0.0199]])
print("WBAM range F/S/T (6 Hz)", np.round(r, 4), "walker / subject", np.round(r / person, 2))
