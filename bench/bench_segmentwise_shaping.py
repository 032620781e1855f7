"""Impulses that vary along the path against the path band (issue 20): which is the better
design for large torque slews?  Measured, not a speed benchmark.

The time-varying design (a prototype, not in srms_core): each half of the smooth bang-bang
(the acceleration, then the deceleration) is convolved with the shaper designed for the part
of the planned path that half drives (its planned angles, ``design_shaper(..., slew_deg=)``
from the half's start), and the two shaped halves are added.  Each half keeps its own impulse
(the amplitudes sum to 1), so the torque's net impulse is zero as in the base command.  The
path-band design convolves the whole command with the shaper of the whole planned path.
Residual: RMS of |payload deflection| over two periods of the lowest mode (elbow: x 1.35, the end
configuration's) after the longest of the moves, the same window for every run, over the
unshaped run's.  Cases of docs/shaping.md: the large-angle elbow slew (1-0-1 fixed, 30 -> 70 deg,
2 x 30 s) and the large wrist torque slew (free base, 2000 N m, 2 x 10 s).  About 1 min.
Last, for the wrist's ZV: the same ratio from the *linear* time-varying model along the simulated
path, M(theta(t)) q'' + K(theta(t)) q = b tau(t) (the reduced model linearised about rest every
0.5 deg, ``ReducedModel.linearise``: no velocity terms), stepped exactly for tau held over 0.02 s,
frozen at the start or following the run's joint angle.
Run: ``python bench/bench_segmentwise_shaping.py``.
"""
import numpy as np
import scipy.linalg

import srms_core
from srms_core.reduced.profiles import Profile, SmoothBangBang
from srms_core.shaping.design import design_shaper, planned_slew_deg
from srms_core.shaping.participation import reduced_model
from srms_core.shaping.profile import ShapedProfile
from srms_core.sim.scenarios import run
from srms_core.sim.simulator import Simulator


class Piece(Profile):
    """``base`` on [a, b), zero elsewhere."""

    def __init__(self, base, a, b):
        self.base, self.a, self.b = base, a, b
        self.breaks, self.jumps = tuple(x for x in base.breaks if a <= x <= b), ()

    def __call__(self, t):
        return self.base(t) if self.a <= t < self.b else 0.0

    def extreme(self):
        return self.base.extreme()


class Halves(Profile):
    """The sum of the shaped acceleration and deceleration halves (opposite signs: |sum| <= max)."""

    def __init__(self, parts):
        self.parts = parts
        self.breaks, self.jumps = tuple(sorted({b for p in parts for b in p.breaks})), ()

    def __call__(self, t):
        return sum(p(t) for p in self.parts)

    def extreme(self):
        return max(p.extreme() for p in self.parts)


def residual(arm, j, profile, t0, window, history=False):
    sim = Simulator(arm)
    sim.set_profile(j, "effort", profile)
    ser = run(sim, t0 + window, 0.25)
    d = np.linalg.norm(ser["tip_deflection"], axis=1)
    sel = ser.t >= t0 - 1e-9
    rms = float(np.sqrt(np.mean(d[sel] ** 2)))
    return (rms, ser.t, ser["theta"][:, j]) if history else rms


def linear_time_varying(arm, j, profile, t, theta_j, t_end, frozen, dt=0.02):
    """(t, |payload deflection|) [s, m] of x' = A(theta_j) x + B tau, y = C x: the reduced model
    linearised every 0.5 deg of joint ``j``, at the run's angle ``theta_j(t)`` [rad] (``frozen``:
    the start's), tau = ``profile`` held over each step ``dt`` [s], stepped by the matrix exponential."""
    m = reduced_model(arm)
    n, tj = m.nq, m.layout.theta[j]
    idx = np.concatenate([m.layout.eta1, m.layout.eta2])
    lo, hi = np.degrees(theta_j.min()) - 1.0, np.degrees(theta_j.max()) + 1.0
    grid = np.arange(lo, hi + 0.5, 0.5)
    mats = []
    for a in grid:
        th = np.radians(arm.theta_deg)
        th[j] = np.radians(a)
        K, M = m.linearise(th)
        Mi = np.linalg.inv(M)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-Mi @ K, np.zeros((n, n))]])
        G = np.zeros((2 * n + 1, 2 * n + 1))
        G[:2 * n, :2 * n], G[n:2 * n, -1] = A, Mi[:, tj]
        C = np.zeros((2, 2 * n))
        C[:, idx] = m.point_jacobian(m.q_reference(th), "G")[:, idx]
        mats.append((G, C))
    x, ts, y = np.zeros(2 * n), np.arange(0.0, t_end + 1e-9, dt), []
    for tk in ts[:-1]:
        a = np.degrees(theta_j[0] if frozen else np.interp(tk + dt / 2, t, theta_j))
        i = int(np.clip(np.searchsorted(grid, a) - 1, 0, len(grid) - 2))
        w = (a - grid[i]) / (grid[i + 1] - grid[i])
        G = (1 - w) * mats[i][0] + w * mats[i + 1][0]
        E = scipy.linalg.expm(G * dt)
        x = E[:2 * n, :2 * n] @ x + E[:2 * n, -1] * profile(tk + dt / 2)
        y.append(np.linalg.norm(((1 - w) * mats[i][1] + w * mats[i + 1][1]) @ x))
    return ts[1:], np.array(y)


def compare(label, arm, j, profile, t_half, kinds, period_scale=1.0):
    slew = planned_slew_deg(arm, j, "effort", profile, 2 * t_half)
    mid = planned_slew_deg(arm, j, "effort", profile, t_half)
    rows = []
    for kind in kinds:
        band = design_shaper(arm, j, kind, "effort", 3, slew_deg=slew)
        parts, added = [], []
        for a, b, s0, s1 in ((0.0, t_half, 0.0, mid), (t_half, 2 * t_half, mid, slew)):
            th = list(arm.theta_deg)
            th[j] += s0
            d = design_shaper(arm.with_configuration(theta_deg=tuple(th)), j, kind, "effort", 3, slew_deg=s1 - s0)
            parts.append(ShapedProfile(Piece(profile, a, b), d.shaper))
            added.append(d.added_time)
        rows.append((kind, band, Halves(parts), max(added)))
    t0 = 2 * t_half + max(max(r[1].added_time, r[3]) for r in rows)
    window = 2.0 * rows[0][1].lowest_period * period_scale
    un = residual(arm, j, profile, t0, window)
    print(f"{label}: planned slew {slew:.2f} deg, unshaped residual {un:.3e} m (window from {t0:.1f} s)")
    for kind, band, halves, added in rows:
        rb = residual(arm, j, ShapedProfile(profile, band.shaper), t0, window) / un
        rh = residual(arm, j, halves, t0, window) / un
        print(f"  {kind:<4} path band {rb:.4f} (+{band.added_time:.2f} s)   per half {rh:.4f} (+{added:.2f} s)",
              flush=True)


def main():
    arm0 = srms_core.default_model()
    elbow = arm0.with_configuration(locked=[True, False, True], base="fixed", theta_deg=(90.0, 30.0, 0.0))
    torque = 2000.0 * 40.0 / planned_slew_deg(elbow, 1, "effort", SmoothBangBang(2000.0, 30.0), 60.0)
    compare("elbow 1-0-1 fixed 30 -> 70 deg", elbow, 1, SmoothBangBang(torque, 30.0), 30.0, ("zv", "ei"), 1.35)
    wrist = arm0.with_configuration(locked=[True, True, False], base="free", theta_deg=(103.9, 35.0, 36.7))
    profile = SmoothBangBang(2000.0, 10.0)
    compare("wrist free 2000 N m", wrist, 2, profile, 10.0, ("zv", "zvd", "ei"))
    d = design_shaper(wrist, 2, "zv", "effort", 3, slew_deg=planned_slew_deg(wrist, 2, "effort", profile, 20.0))
    t0, window = 20.0 + d.added_time, 2.0 * d.lowest_period
    runs = [residual(wrist, 2, p, t0, window, history=True) for p in (profile, ShapedProfile(profile, d.shaper))]
    line = f"  zv   its own window from {t0:.2f} s: simulator {runs[1][0] / runs[0][0]:.4f}"
    for frozen in (True, False):
        r = []
        for p, (_, t, th) in zip((profile, ShapedProfile(profile, d.shaper)), runs):
            ts, y = linear_time_varying(wrist, 2, p, t, th, t0 + window, frozen)
            r.append(np.sqrt(np.mean(y[ts >= t0 - 1e-9] ** 2)))
        line += f", linear {'frozen at the start' if frozen else 'along the path'} {r[1] / r[0]:.4f}"
    print(line)


if __name__ == "__main__":
    main()
