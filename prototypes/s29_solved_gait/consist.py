"""People's mean hip, knee and ankle flexion (Schwartz 2008, free) on the walker's segments in the
sagittal plane (pelvis tilt as Plug-in Gait's): foot pitch, the hip's height over each foot's lowest
point, the pelvis speed over a planted ankle (README, "Why the angles must be corrected")."""
import json, numpy as np
d = json.load(open(__import__('os').path.join(__import__('os').environ['GAITLAB_SHARED_DATA'], 'norms', 'Schwartz2008.json')))['Schwartz2008']['Free']
def mean(name, ax='X'):
    b = np.asarray(d[name][ax], float); return (b[:, 1] + b[:, 2]) / 2
pct = np.asarray(d['HipAngles']['X'], float)[:, 0]
def fit(y, n=8):
    ph = pct[:-1] / 100
    A = np.column_stack([np.ones_like(ph)] + [f(2*np.pi*k*ph) for k in range(1, n+1) for f in (np.cos, np.sin)])
    c, *_ = np.linalg.lstsq(A, y[:-1], rcond=None)
    def ev(u):
        u = np.asarray(u); B = np.column_stack([np.ones_like(u)] + [f(2*np.pi*k*u) for k in range(1, n+1) for f in (np.cos, np.sin)])
        return B @ c
    return ev
hip, knee, ank, tilt, prot = (fit(mean(n, a)) for n, a in (('HipAngles','X'),('KneeAngles','X'),('AnkleAngles','X'),('PelvisAngles','X'),('PelvisAngles','Z')))
h = 1.75
L1, L2 = 0.245*h, 0.246*h; Lf = 0.152*h; ah = 0.039*h
heel = np.array([-0.20*Lf, -ah]); mtp = np.array([0.60*Lf, -ah+0.012])
u = np.linspace(0, 1, 1001)[:-1]
def leg(u):
    r = np.deg2rad
    th = r(hip(u) - tilt(u)); sh = th - r(knee(u)); pu = r(ank(u)) + sh
    kx, kz = L1*np.sin(th), -L1*np.cos(th)
    ax, az = kx + L2*np.sin(sh), kz - L2*np.cos(sh)
    def pt(q):
        c, s = np.cos(pu), np.sin(pu)
        return np.column_stack([ax + c*q[0] - s*q[1], az + s*q[0] + c*q[1]])
    return dict(th=np.rad2deg(th), sh=np.rad2deg(sh), pitch=np.rad2deg(pu), ankle=np.column_stack([ax, az]), heel=pt(heel), mtp=pt(mtp))
Lg = leg(u); Rg = leg((u + 0.5) % 1)
# hip x offsets from pelvis rotation (left side forward when its rotation positive)
off = 0.05*h*np.sin(np.deg2rad(prot(u)))
for k in ('heel', 'mtp', 'ankle'):
    Lg[k][:, 0] += off; Rg[k][:, 0] -= off
np.set_printoptions(precision=3, suppress=True)
idx = lambda a: int(a*1000)
print("foot pitch (toes up, deg) of the left foot at 0..100% by 5:", Lg['pitch'][::50].round(1))
print("knee", knee(u[::50]).round(1))
print("heel z rel hip (mm)", (1e3*Lg['heel'][::50, 1]).round(0))
print("mtp z rel hip (mm)", (1e3*Lg['mtp'][::50, 1]).round(0))
# foot flat 12-45%: ankle planted -> hip velocity
dt = 1/1000
vx = -np.gradient(Lg['ankle'][:, 0], dt)  # per unit cycle
print("pelvis fwd speed (stride lengths / cycle, i.e. x/T), from planted left ankle 15..45%:", vx[150:451:30].round(3))
# contact: the lowest of heel and mtp for each foot; height of the hip above floor
zl = -np.minimum(Lg['heel'][:, 1], Lg['mtp'][:, 1]); zr = -np.minimum(Rg['heel'][:, 1], Rg['mtp'][:, 1])
print("hip height above floor from L / R lowest foot point (mm) 0..60 by 2.5%:")
for a in np.arange(0, 0.66, 0.025):
    i = idx(a); print(f"{100*a:5.1f}%  L {1e3*zl[i]:6.1f}  R {1e3*zr[i]:6.1f}  diff {1e3*(zl[i]-zr[i]):6.1f}")
