"""The compiled step loop (srms_core.sim.compiled_loop) against the Python loop it replaces
for the plain steps: the same simulation with and without it, on both bases, for every
profile form it compiles (constant, line, cosine, and shaped commands as sums of shifted
ones), dense samples (interpolated inside the
compiled loop) and sparse ones (the Python loop's side steps)."""
import numpy as np
import pytest

import srms_core
from srms_core.reduced.profiles import SmoothBangBang, StepBangBang, Table
from srms_core.shaping.profile import ShapedProfile
from srms_core.shaping.shapers import zv, zvd
from srms_core.sim import compiled_loop
from srms_core.sim.simulator import Simulator

needs_numba = pytest.mark.skipif(not compiled_loop.AVAILABLE, reason="numba not installed (the 'fast' extra)")

CASES = {
    # base, released joint, (mode, profile), duration [s], sample times
    "fixed_step_lone": ("fixed", 0, ("effort", StepBangBang(300.0, 1.5)), 6.0, np.arange(0.005, 6.0001, 0.005)),
    "fixed_rate_sparse": ("fixed", 1, ("velocity", Table([0.0, 1.0, 4.0, 5.0], [0.0, 0.01, 0.01, 0.0])), 8.0,
                          np.arange(0.37, 8.0, 0.37)),
    "fixed_smooth_dense": ("fixed", 0, ("effort", SmoothBangBang(200.0, 5.0)), 12.0, np.arange(0.001, 12.0001, 0.001)),
    # shaped commands: one term per impulse, each a shifted piece of the base profile
    "fixed_shaped_smooth": ("fixed", 0, ("effort", ShapedProfile(SmoothBangBang(200.0, 8.0), zv(0.99, 0.02))), 25.0,
                            np.arange(0.1, 25.0001, 0.1)),
    "free_shaped_rate": ("free", 1, ("velocity", ShapedProfile(Table([0.0, 6.0, 6.0], [0.01, 0.01, 0.0]),
                                                                zvd(1.0, 0.05))), 20.0, np.arange(0.2, 20.0001, 0.2)),
    "free_smooth_sparse": ("free", 0, ("effort", SmoothBangBang(400.0, 2.0)), 6.0, np.arange(0.25, 6.0001, 0.25)),
    "free_wrist_samples": ("free", 2, ("effort", SmoothBangBang(50.0, 1.0)), 3.0, np.arange(0.01, 3.0001, 0.01)),
}

#: the share of the steps the compiled loop must take (the rest: the Python loop's side steps
#: at lone samples, the last step before a break, fresh Jacobians, new error modes)
MIN_SHARE = {"fixed_step_lone": 0.99, "fixed_rate_sparse": 0.98, "fixed_smooth_dense": 0.93,
             "fixed_shaped_smooth": 0.92, "free_shaped_rate": 0.99, "free_smooth_sparse": 0.99,
             "free_wrist_samples": 0.95}


def _run(name, compiled):
    base, joint, (mode, profile), duration, ts = CASES[name]
    locked = [True, True, True]
    locked[joint] = False
    sim = Simulator(srms_core.default_model().with_configuration(locked=tuple(locked), base=base))
    if not compiled:
        sim.stepper.loop = None
    sim.set_profile(joint, mode, profile)
    out = sim.advance(duration, ts)
    d = np.array([s.tip_deflection[:2] for s in out])
    th = np.array([s.theta for s in out])
    vb = np.array([s.shuttle_velocity for s in out])     # free base: projected inside steps
    return d, th, vb, sim


@needs_numba
@pytest.mark.parametrize("name", sorted(CASES))
def test_compiled_loop_gives_the_python_loop_trajectory(name):
    d0, th0, vb0, sim0 = _run(name, compiled=False)
    d1, th1, vb1, sim1 = _run(name, compiled=True)
    reasons = sim1.stepper.loop.reasons
    steps = sim1.statistics()["steps"]
    peak = np.abs(d0).max()
    err_d = np.abs(d1 - d0).max() / peak
    err_th = np.abs(th1 - th0).max()
    share = sim1.stepper.loop.accepted / steps
    print(name, "steps", steps, sim0.statistics()["steps"], "compiled", share, "deflection", err_d, "angle", err_th,
          reasons)
    assert err_d <= 1e-9                          # achieved 2e-14 to 1.8e-10
    assert err_th <= 1e-12                        # achieved 7e-16 to 2e-14 rad
    if CASES[name][0] == "free":                   # achieved 1e-13 (smooth), 1.5e-9 (wrist)
        assert np.abs(vb1 - vb0).max() <= 5e-9 * np.abs(vb0).max()
    assert steps == sim0.statistics()["steps"]
    assert share >= MIN_SHARE[name]


@pytest.mark.parametrize("base", ["fixed", "free"])
def test_history_holds_the_states_of_advance(base):
    """Simulator.history (arrays) and Simulator.advance (SimStates) of the same run: the same
    numbers, energies and momenta included, and the rows' times."""
    arm = srms_core.default_model().with_configuration(locked=(True, False, True), base=base)
    ts = np.arange(0.02, 3.0001, 0.02)
    runs = []
    for history in (False, True):
        sim = Simulator(arm)
        sim.set_profile(1, "effort", SmoothBangBang(300.0, 1.0))
        runs.append(sim.history(3.0, ts) if history else sim.advance(3.0, ts))
    states, hist = runs
    assert len(hist) == len(states) == len(ts)
    np.testing.assert_array_equal(hist.t, ts)
    for name in ("theta", "theta_dot", "effort", "modal", "modal_dot", "tip_deflection", "ee_tip_deflection",
                 "shuttle_pose", "shuttle_velocity"):
        np.testing.assert_array_equal(getattr(hist, name), np.array([getattr(s, name) for s in states]), name)
    np.testing.assert_array_equal(hist.energy, [s.energy for s in states])
    assert hist.locked == states[0].locked and hist.modal_labels == states[0].modal_labels
    assert np.ptp(hist.energy) > 0                     # work done by the drive: the energies differ


@needs_numba
def test_compiled_setpoints_are_the_profiles_values():
    """The compiled loop's setpoints (Profile.terms -> compiled_loop.pieces -> _value) equal
    each profile's own __call__ bit for bit inside every interval between breaks: constant,
    table (lines and a jump), ramp, step and smooth bang-bang, and shaped versions of them."""
    from srms_core.reduced.profiles import Constant, Ramp
    rng = np.random.default_rng(3)
    base = [Constant(0.7), Ramp(-0.02, 0.04, 5.0, 25.0), Table([0, 10, 10, 20, 30], [0.01, 0.02, -0.01, 0.0, 0.03]),
            StepBangBang(120.0, 10.0, 3.0), SmoothBangBang(80.0, 15.0, 1.0)]
    profiles = base + [ShapedProfile(p, zvd(0.8, 0.03)) for p in base[1:]]
    checked = 0
    for p in profiles:
        breaks = sorted({0.0, 80.0, *p.breaks})
        for t0, t1 in zip(breaks[:-1], breaks[1:]):
            pc = compiled_loop.pieces([p, Constant(0.0), Constant(0.0)], t0, t1)
            assert pc is not None
            for t in rng.uniform(t0, t1, 7):
                assert compiled_loop.compiled_setpoint(pc, 0, float(t)) == p(float(t)), (type(p).__name__, t)
                checked += 1
    assert checked > 300
