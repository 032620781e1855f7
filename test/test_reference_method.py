"""The reference method (scipy's solvers) on released-elbow slews (issue 19, item 4).

DOP853 failed with "the mass matrix is singular at a trial state" at a restart: scipy's
first-step guess ignores the stiffness (h omega_max about 250), its trial stages went to
modal amplitudes of 1e4 m where M(q) is singular; Radau failed at t = 0 on the free base:
its Jacobian took the momentum-row form, whose dR/dq'' is singular."""
import numpy as np
import pytest

import srms_core
from srms_core.reduced.profiles import SmoothBangBang, StepBangBang
from srms_core.sim.simulator import Simulator

ARM = srms_core.default_model()


def test_dop853_restarts_on_a_released_elbow_slew():
    """The CLI's failing case (smooth 200 N m elbow slew, 1-0-1): a solver restarted at
    0.4 s (a new stop) takes a first step within the stability limit."""
    arm = ARM.with_configuration(locked=(True, False, True))
    sim, ga = Simulator(arm, method="reference"), Simulator(arm)
    for s in (sim, ga):
        s.set_profile(1, "effort", SmoothBangBang(200.0, 5.0))
        s.advance(0.4)
    sim.advance(0.04)                           # before: IntegrationError, M singular at a trial state
    ga.advance(0.04)
    a, b = sim.state(), ga.state()
    assert np.all(np.isfinite(a.modal)) and np.max(np.abs(a.modal)) < 1e-3
    # the elbow's rate against the generalised-alpha method (achieved 2.0e-4)
    assert a.theta_dot[1] == pytest.approx(b.theta_dot[1], rel=1e-3)


def test_radau_runs_the_free_base_elbow_step_slew():
    arm = ARM.with_configuration(locked=(True, False, True), base="free")
    sim, ga = Simulator(arm, method="Radau"), Simulator(arm)
    for s in (sim, ga):
        s.set_profile(1, "effort", StepBangBang(200.0, 1.0))
        s.advance(0.02)                             # before: IntegrationError at t = 0
    a, b = sim.state(), ga.state()
    # the elbow's rate (achieved 2.9e-5; the locked joints' spring vibration differs by the
    # generalised-alpha method's damping of the modes above the cut-off)
    assert a.theta_dot[1] == pytest.approx(b.theta_dot[1], rel=1e-3)


def test_reference_jacobian_is_that_of_eq_27_on_the_free_base():
    sim = Simulator(ARM.with_configuration(locked=(True, False, True), base="free"))
    eq, q, v = sim.current.eq, sim.current.q, sim.current.v + 1e-3
    qdd = eq.acceleration(0.0, q, v)
    Kc, Cc, Mc = eq.jacobian(0.0, q, v, qdd)
    K, C, M = eq.jacobian(0.0, q, v, qdd, conserved=False)
    assert np.linalg.matrix_rank(Mc) < sim.model.nq                  # momentum rows: algebraic
    assert np.array_equal(M, sim.model.mass_matrix(q))               # Eq. 27: dR/dq'' = M
    # d q''/d q and d q''/d q' against central differences of the accelerations (achieved 3e-8, 2e-9)
    d, eye = 1e-6, np.eye(len(q))
    fq = np.array([(eq.acceleration(0.0, q + d * e, v) - eq.acceleration(0.0, q - d * e, v)) / (2 * d) for e in eye]).T
    fv = np.array([(eq.acceleration(0.0, q, v + d * e) - eq.acceleration(0.0, q, v - d * e)) / (2 * d) for e in eye]).T
    assert np.max(np.abs(-np.linalg.solve(M, K) - fq)) <= 1e-6 * np.max(np.abs(fq))
    assert np.max(np.abs(-np.linalg.solve(M, C) - fv)) <= 1e-6 * np.max(np.abs(fv))
