"""A released joint after a torque slew (issue 20, docs/shaping.md "released joint's angle").

The seeded fixed-base torque slews of test/test_shaping.py (2 x 10 s smooth bang-bang of
2000 N m, one joint released, the others braked) end, at the residual window's end, at an angle
other than ``planned_slew_deg``.  Checked here against a method that shares neither the planner's
code nor the simulator's integration: the linearised arm's modal superposition (K, M of
``ReducedModel.linearise`` at the start, scipy's eigh, the Duhamel integral of every mode, the
rigid mode's double integral included):

(a) the plan is the rigid mode's final angle (the modal superposition's zero-frequency part);
(b) the simulated shoulder follows the superposition over the whole run: the window-end angle is
    the plan plus the undamped 0.516 rad/s mode, not a drift;
(c) the wrist (8.4 deg of elastic swing in the joint, the 0.405 rad/s mode) leaves the linear
    superposition after the move, and so does the independent multibody reference
    (test/multibody_reference.py, rigid finite elements, geometrically exact; meshes 2 and 4
    Richardson-extrapolated): the drift of the released wrist is the large motion's, not the
    simulator's.
"""
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg

import srms_core
from srms_core.reduced.profiles import SmoothBangBang
from srms_core.shaping.design import planned_slew_deg
from srms_core.shaping.participation import reduced_model
from srms_core.sim.scenarios import run
from srms_core.sim.simulator import Simulator

sys.path.insert(0, str(Path(__file__).parent))
import multibody_reference as mr  # noqa: E402

ARM = srms_core.default_model()
PEAK, T_HALF = 2000.0, 10.0          # N m, s: test/test_shaping.py's operator's torque slew
SAMPLE = 0.25                        # s
#: (joint, base, theta_deg): test/test_shaping.py's seeded torque cases (numpy seed 20)
SHOULDER_FIXED = (0, "fixed", (69.6, -74.0, -5.8))
WRIST_FIXED = (2, "fixed", (114.3, 20.3, -5.9))
SHOULDER_FREE = (0, "free", (65.7, 75.3, -75.0))


def _arm(j, base, theta):
    locked = [True] * 3
    locked[j] = False
    return ARM.with_configuration(locked=locked, base=base, theta_deg=theta)


def _linear(arm, j, peak, ts):
    """(theta_j - theta_j0 (n,) [rad], its zero-frequency part (n,) [rad]) of the linearised arm
    M x'' + K x = e_j tau(t) from rest, tau the smooth bang-bang: x = V q with V the M-normalised
    eigenvectors of (K, M); each mode q'' + w^2 q = V_j tau, q = int_0^t g(t - s) tau(s) ds with
    g = sin(w u) / w (u for w ~ 0: the rigid and mechanism modes), by cumulative trapezoids on
    2e5 intervals of the move and exactly after it (tau = 0)."""
    model = reduced_model(arm)
    K, M = model.linearise(np.radians(arm.theta_deg))
    ij = int(model.layout.theta[j])
    lam, V = scipy.linalg.eigh(K, M)
    w = np.sqrt(np.clip(lam, 0.0, None))
    s = np.linspace(0.0, 2.0 * T_HALF, 200001)
    tau = np.where(s < T_HALF, 1.0, -1.0) * 0.5 * peak * (1.0 - np.cos(2.0 * np.pi * s / T_HALF))

    def cum(f):
        return np.interp(np.minimum(ts, 2.0 * T_HALF), s, scipy.integrate.cumulative_trapezoid(f, s, initial=0.0))

    q = np.empty((len(w), len(ts)))
    for i, wi in enumerate(w):
        if wi < 1e-4:        # zero frequency (the unlocked joint's 1e-3 N m/rad: w ~ 1e-5 rad/s)
            q[i] = ts * cum(tau) - cum(s * tau)
        else:
            q[i] = (np.sin(wi * ts) * cum(np.cos(wi * s) * tau) - np.cos(wi * ts) * cum(np.sin(wi * s) * tau)) / wi
    q *= V[ij][:, None]
    rigid = w < 1e-4
    return V[ij] @ q, V[ij, rigid] @ q[rigid]


@pytest.mark.parametrize("case", [SHOULDER_FIXED, WRIST_FIXED, SHOULDER_FREE])
def test_plan_is_the_rigid_mode_of_the_linearised_arm(case):
    """(a): 0.9101, 6.5109, 2.5895 deg; agreement 6e-9, 9e-8, 5e-9 relative achieved, asserted 2e-7."""
    j, base, theta = case
    arm = _arm(j, base, theta)
    ts = np.array([2.0 * T_HALF, 100.0])
    _, rigid = _linear(arm, j, PEAK, ts)
    plan = planned_slew_deg(arm, j, "effort", SmoothBangBang(PEAK, T_HALF), 2.0 * T_HALF)
    assert np.degrees(rigid) == pytest.approx([plan, plan], rel=2e-7)


def _simulated(arm, j, duration):
    """(t (n,), theta_j - theta_j0 (n,) [rad]) of the simulator, defaults, sampled every SAMPLE."""
    sim = Simulator(arm)
    sim.set_profile(j, "effort", SmoothBangBang(PEAK, T_HALF))
    ser = run(sim, duration, SAMPLE)
    return ser.t, ser["theta"][:, j] - ser["theta"][0, j]


def test_released_shoulder_follows_the_linear_superposition():
    """(b): the simulator against the superposition over the move and the residual window of
    test/test_shaping.py (ends at 20 + 7.79 + 2 x 12.18 s): 7.2e-3 deg achieved (0.8 % of the
    0.91 deg plan), asserted 1e-2; at the window end 0.45 deg, the plan minus 0.46 deg, mostly the
    0.516 rad/s mode (its amplitude in the joint 0.47 deg)."""
    j, base, theta = SHOULDER_FIXED
    arm = _arm(j, base, theta)
    t, got = _simulated(arm, j, 52.25)
    lin, rigid = _linear(arm, j, PEAK, t)
    print(f"\nSHOULDER window end {np.degrees(got[-1]):.4f} deg, linear {np.degrees(lin[-1]):.4f}, rigid part "
          f"{np.degrees(rigid[-1]):.4f}; max |sim - linear| {np.degrees(np.abs(got - lin).max()):.2e} deg")
    assert np.degrees(np.abs(got - lin).max()) < 1e-2


def test_released_wrist_drifts_as_in_the_multibody_reference():
    """(c): to the residual window's end (20 + 8.51 + 2 x 15.51 s, sample 59.5 s) the simulator
    against the reference: max 0.021 deg achieved over 0-59.5 s, asserted 0.03 (the meshes 2 -> 4
    differ by up to 0.19 deg; their extrapolation is that of 4 -> 8 at rtol 1e-9 to 3e-3 deg at 40
    and 60 s); at 59.5 s 15.48 / 15.49 deg where the linear superposition says 9.51 deg (asserted:
    the reference > 5 deg off it).  Planted: the simulator's velocity terms dropped (fast_step) ->
    2.76 deg off the reference."""
    j, base, theta = WRIST_FIXED
    arm = _arm(j, base, theta)
    t, got = _simulated(arm, j, 59.5)
    runs = [mr.simulate(arm, n, 59.5, SAMPLE, joint=j, torque=mr.smooth_bang_bang(PEAK, T_HALF),
                        method="radau", breaks=(T_HALF, 2.0 * T_HALF), rtol=1e-7, atol=1e-10) for n in (2, 4)]
    ref, err = mr.extrapolate([r.theta[:, j] - r.theta[0, j] for r in runs])
    lin, _ = _linear(arm, j, PEAK, t)
    print(f"\nWRIST at {t[-1]:.2f} s: srms {np.degrees(got[-1]):.3f} deg, reference {np.degrees(ref[-1]):.3f} "
          f"(mesh error {np.degrees(err.max()):.3f}), linear {np.degrees(lin[-1]):.3f}; max |srms - reference| "
          f"{np.degrees(np.abs(got - ref).max()):.3f} deg, max |srms - linear| "
          f"{np.degrees(np.abs(got - lin).max()):.3f}")
    assert np.allclose(runs[0].t, t)
    assert np.degrees(np.abs(got - ref).max()) < 0.03
    assert np.degrees(abs(ref[-1] - lin[-1])) > 5.0        # the reference drifts off the linear arm too
