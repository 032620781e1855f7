"""The optional compiled paths (numba: srms_core.reduced.kernels, srms_core.sim.fast_step)
against the plain numpy ones they replace: the inertia forces and their
derivatives, one integrator step, and a whole simulation with and without numba
(SRMS_NUMBA=0 in a subprocess)."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import srms_core
from srms_core.reduced import kernels
from srms_core.sim.simulator import Simulator
from srms_core.sim.backend import NUMPY
from srms_core.reduced.profiles import StepBangBang

needs_numba = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba not installed (the 'fast' extra)")


def _state(model, rng):
    nq = model.nq
    q = model.q_reference(np.radians(srms_core.default_model().theta_deg)) + 0.01 * rng.standard_normal(nq)
    return q, 0.01 * rng.standard_normal(nq), 0.01 * rng.standard_normal(nq)


@needs_numba
@pytest.mark.parametrize("base", ["fixed", "free"])
@pytest.mark.parametrize("foreshortening", [True, False])
def test_compiled_inertia_equals_the_numpy_expansion(base, foreshortening):
    arm = srms_core.default_model().with_configuration(locked=(False, True, False), base=base)
    model = Simulator(arm, foreshortening=foreshortening).model
    rng = np.random.default_rng(7)
    sparse = model._sparse
    for _ in range(5):
        q, qd, qdd = _state(model, rng)
        model._sparse = None                          # the numpy path (ExpansionView, chain rule)
        ref = model.inertial_residual(q, qd, qdd, tangent=True)
        model._sparse = sparse
        for compiled in (True, False):                # numba, and the same loop interpreted
            got = sparse.inertial_residual(q, qd, qdd, tangent=True, compiled=compiled)
            for a, b in zip(got, ref):
                assert np.max(np.abs(a - b)) <= 1e-13 * max(1.0, np.max(np.abs(b)))   # achieved 1.4e-14


@needs_numba
@pytest.mark.parametrize("base", ["fixed", "free"])
@pytest.mark.parametrize("foreshortening", [True, False])
def test_force_only_kernel_equals_the_numpy_expansion(base, foreshortening):
    """The residual's kernel (force_kernel: F = M q'' + h without M q'' as a product, and the
    Shuttle's rows M[0:3, :] that the free base's equations take) against the numpy
    expansion, at states with large velocities too (the q'^T M_t q' terms)."""
    from srms_core.reduced import force_kernel
    from srms_core.reduced.force_kernel import ForceLayout, mass_product
    arm = srms_core.default_model().with_configuration(locked=(False, True, False), base=base)
    model = Simulator(arm, foreshortening=foreshortening).model
    rng = np.random.default_rng(11)
    sparse = model._sparse
    layout = ForceLayout(sparse)
    for scale in (1.0, 100.0):
        for _ in range(5):
            q, qd, qdd = _state(model, rng)
            qd, qdd = scale * qd, scale * qdd
            model._sparse = None                          # the numpy path (ExpansionView, chain rule)
            M, F, _, _ = model.inertial_residual(q, qd, qdd, tangent=False)
            model._sparse = sparse
            for compiled in (True, False):
                for block in (True, False):
                    got, Mb = layout.residual(q, qd, qdd, block=block, compiled=compiled)
                    assert np.max(np.abs(got - F)) <= 1e-13 * np.max(np.abs(F))       # achieved 1.1e-15
                    assert (Mb is None) is (not block)
                    if block:
                        assert np.max(np.abs(Mb - M[:3])) <= 1e-13 * np.max(np.abs(M))   # achieved 4.6e-16
                    # M x from the mass matrix the call left behind (the compiled energy ledger's)
                    x = rng.standard_normal(len(q))
                    Mx = np.empty(len(q))
                    (mass_product if compiled else force_kernel._mass_product)(x, foreshortening, layout.work, Mx)
                    assert np.max(np.abs(Mx - M @ x)) <= 1e-13 * np.max(np.abs(M @ x))    # achieved 6.3e-16


@needs_numba
@pytest.mark.parametrize("base", ["fixed", "free"])
@pytest.mark.parametrize("mode", ["effort", "velocity", "position"])
def test_compiled_residual_equals_the_equations(base, mode):
    """fast_step's residual (force-only kernel, the free base's hand 3x3 solve of the Shuttle
    block, preallocated scratch) against Equations.residual, mid-slew, in every drive mode."""
    from srms_core.sim import fast_step
    from srms_core.sim.equations import Equations
    from srms_core.reduced.joints import SATURATION_KNEE
    from srms_core.reduced.profiles import Table
    arm = srms_core.default_model().with_configuration(locked=(False, True, True), base=base)
    sim = Simulator(arm)
    profile = StepBangBang(500.0, 1.0) if mode == "effort" else Table([0.0, 5.0], [2e-3, 2e-3])
    sim.set_profile(0, mode, profile)
    sim.advance(1.5)
    st = sim.current
    eq, comp = st.eq, st.eq.compiled
    assert isinstance(eq, Equations)
    rng = np.random.default_rng(5)
    t = 1.6
    d = eq.drives
    drive = (comp.th, comp.unlocked, comp.mode_codes(),
             np.array([p(t) for p in d.profile], dtype=float), comp.kv, comp.kp, comp.kd, comp.lim, SATURATION_KNEE)
    R, R2 = np.empty(len(st.q)), np.empty(len(st.q))
    for _ in range(5):
        q, qd, qdd = (x + 1e-3 * rng.standard_normal(len(x)) for x in (st.q, st.v, st.qdd))
        ref = eq.residual(t, q, qd, qdd)
        fast_step._eom(q, qd, qdd, comp.inertia, comp.springs, drive, comp.base, R)
        fast_step._eom(q, qd, qdd, comp.inertia, comp.springs, drive, comp.base, R2)
        assert np.array_equal(R, R2)                      # the scratch carries nothing over
        M = eq.m.inertial_residual(q, qd, qdd, tangent=False)[0]
        size = np.max(np.abs(M)) * np.max(np.abs(qdd)) + np.max(np.abs(ref))     # the terms' size (M ~ 1e5 kg)
        assert np.max(np.abs(R - ref)) <= 1e-14 * size      # achieved 9e-17


@needs_numba
@pytest.mark.parametrize("base", ["fixed", "free"])
def test_compiled_newton_gives_the_python_trajectory(base):
    arm = srms_core.default_model().with_configuration(locked=(False, True, True), base=base)
    runs = []
    for compiled in (True, False):
        sim = Simulator(arm, step=0.005)              # the same steps: only the Newton loops differ
        sim.set_profile(0, "effort", StepBangBang(500.0, 1.0))
        if not compiled:
            sim.current.eq.use_backend(NUMPY)             # GeneralizedAlpha's Python Newton loop, numpy norm
        out = sim.advance(3.0, [1.0, 2.0, 3.0])
        runs.append((np.array([s.tip_deflection for s in out]), sim.n_steps))
    (a, na), (b, nb) = runs
    assert na == nb
    assert np.max(np.abs(a - b)) <= 2e-10 * np.max(np.abs(a))      # achieved 1.7e-12 fixed, 3.2e-11 free


@needs_numba
@pytest.mark.parametrize("base", ["fixed", "free"])
def test_compiled_error_ratio_equals_the_numpy_form(base):
    """The step-size control's error measure, on the modal data of a slewing arm and
    errors spanning the floors of every branch (flexible, rigid, below the floor), with
    and without velocities that put the largest amplitude in a mode above the cut-off."""
    from srms_core.sim import simulator, fast_step
    arm = srms_core.default_model().with_configuration(locked=(False, True, True), base=base)
    sim = Simulator(arm)
    sim.set_profile(0, "effort", StepBangBang(500.0, 1.0))
    sim.advance(1.5)
    w, B, (nf, nr) = sim.current.modal[:3]
    assert nf > 0 and nr > 0 and len(w) > nf          # all three kinds of rows are exercised
    rng = np.random.default_rng(3)
    q, qd, q_ref = sim.current.q, sim.current.v, sim.current.q_ref()
    for scale in (1e-12, 1e-9, 1e-6, 1e-3):
        for resolve_max in (np.inf, float(np.median(w[nf:])), 0.0):     # every mode, half of them, none
            for _ in range(20):
                e = scale * rng.standard_normal(len(q))
                qd_k = qd * rng.uniform(0.0, 2.0) + rng.choice([0.0, 1e-4]) * rng.standard_normal(len(q))
                q_k = q + rng.choice([0.0, 1e-5, 1e-3]) * rng.standard_normal(len(q))
                got = fast_step.error_ratio(w, B, nf, nr, q_k, q_ref, qd_k, e, 1e-9, 1e-6, simulator.AMPLITUDE_FLOOR,
                                             simulator.RESOLVE_FRACTION, resolve_max)
                ref = simulator.error_ratio(w, B, nf, nr, q_k, q_ref, qd_k, e, 1e-9, 1e-6, simulator.AMPLITUDE_FLOOR,
                                             simulator.RESOLVE_FRACTION, resolve_max)
                assert abs(got - ref) <= 1e-13 * ref                # achieved 4e-15 fixed, 6e-15 free


def _polynomial(rng, nq, degree):
    """q(t) = sum_k C_k t^k (k <= degree) per component: (value, rate, acceleration) at t."""
    C = rng.standard_normal((degree + 1, nq))
    k = np.arange(degree + 1.0)
    return lambda t: (t ** k @ C, (k * t ** np.maximum(k - 1, 0)) @ C,
                      (k * (k - 1) * t ** np.maximum(k - 2, 0)) @ C)


@pytest.mark.parametrize("compiled", [False, pytest.param(True, marks=needs_numba)])
def test_sample_interpolant_is_exact_on_quintics_and_cubics(compiled):
    """readout.hermite (and its compiled form) reproduce a quintic from its values, rates
    and accelerations at both ends of a step, and a cubic from values and rates in the
    components of the ``cubic`` mask (whatever the accelerations there), s in [0, 1]."""
    from srms_core.sim.readout import hermite
    rng = np.random.default_rng(5)
    h, nq, s = 0.37, 7, np.linspace(0.0, 1.0, 9)
    quintic, cubic = _polynomial(rng, nq, 5), _polynomial(rng, nq, 3)
    mask = np.arange(nq) % 3 == 1
    ends = []
    for t in (0.0, h):
        (q5, v5, a5), (q3, v3, a3) = quintic(t), cubic(t)
        ends.append((np.where(mask, q3, q5), np.where(mask, v3, v5), np.where(mask, 1e3 * rng.standard_normal(nq), a5)))
    (q0, v0, a0), (q1, v1, a1) = ends
    Q, V = hermite(q0, v0, a0, q1, v1, a1, h, s, mask, compiled=compiled)
    for i, si in enumerate(s):
        (q5, v5, _), (q3, v3, _) = quintic(si * h), cubic(si * h)
        assert np.max(np.abs(Q[i] - np.where(mask, q3, q5))) <= 1e-13 * max(1.0, np.max(np.abs(q5)))
        assert np.max(np.abs(V[i] - np.where(mask, v3, v5))) <= 1e-12 * max(1.0, np.max(np.abs(v5)))
    if not compiled:                                             # a float s gives one sample
        q, v = hermite(q0, v0, a0, q1, v1, a1, h, float(s[3]), mask)
        assert q.shape == (nq,) and np.allclose(q, Q[3], rtol=1e-14, atol=0) and np.allclose(v, V[3], rtol=1e-14, atol=0)


_SCRIPT = """
import json, numpy as np, srms_core
from srms_core.sim.simulator import Simulator
from srms_core.reduced.profiles import SmoothBangBang
sim = Simulator(srms_core.default_model().with_configuration(locked=(False, True, True)))
sim.set_profile(0, "effort", SmoothBangBang(300.0, 2.0))
out = sim.advance(5.0, [1.0, 2.5, 5.0])
print(json.dumps({"numba": srms_core.reduced.kernels.AVAILABLE, "d": [s.tip_deflection.tolist() for s in out]}))
"""


def test_the_numpy_path_without_numba_gives_the_same_simulation():
    runs = {}
    for flag in ("0", "1"):
        env = dict(os.environ, SRMS_NUMBA=flag)
        out = subprocess.run([sys.executable, "-c", _SCRIPT], env=env, capture_output=True, text=True,
                             timeout=300, check=True)
        runs[flag] = json.loads(out.stdout.strip().splitlines()[-1])
    assert runs["0"]["numba"] is False and runs["1"]["numba"] is kernels.AVAILABLE
    a, b = np.array(runs["0"]["d"]), np.array(runs["1"]["d"])
    assert np.max(np.abs(a - b)) <= 1e-11 * np.max(np.abs(a))                  # achieved 3.9e-13


def test_vectorised_drive_torques_equal_the_per_sample_ones():
    """Drives.torques (the readout's, all samples at once) gives exactly Drives.torque at each
    sample: every profile kind, every servo mode, outputs in and beyond the saturation knee."""
    from srms_core.reduced.joints import Drives
    from srms_core.reduced.profiles import Constant, Ramp, SmoothBangBang, Table
    rng = np.random.default_rng(7)
    ts = np.concatenate([rng.uniform(-5.0, 70.0, 400), [0.0, 10.0, 20.0, 30.0, 40.0, 60.0]])
    TH, THD = 0.5 * rng.standard_normal((len(ts), 3)), 0.01 * rng.standard_normal((len(ts), 3))
    profiles = [Constant(0.003), Ramp(-0.02, 0.04, 5.0, 25.0), Table([0, 10, 10, 20, 30], [0.01, 0.02, -0.01, 0.0, 0.03]),
                StepBangBang(0.02, 10.0, 3.0), SmoothBangBang(0.04, 15.0, 1.0)]
    for mode in ("effort", "velocity", "position"):
        for p in profiles:
            d = Drives()
            for j in range(3):
                d.set_profile(j, mode, p)
            for unlocked in ((True, True, True), (False, True, False)):
                got = d.torques(ts, TH, THD, unlocked)
                want = np.array([d.torque(t, a, b, unlocked) for t, a, b in zip(ts, TH, THD)])
                assert np.array_equal(got, want), (mode, type(p).__name__)
    d = Drives()
    d.set_command(0, "velocity", 0.05)                          # 5e6 * 0.05 = 2.5e5 N m: saturated
    d.set_command(1, "position", 1.0)
    got = d.torques(ts, TH, THD, (True, True, True))
    assert np.array_equal(got, np.array([d.torque(t, a, b, (True,) * 3) for t, a, b in zip(ts, TH, THD)]))
    assert np.any(np.abs(got[:, 0]) > 9e3)
