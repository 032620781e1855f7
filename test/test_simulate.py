"""Simulator (srms_core.sim.simulator, srms_core.sim.scenarios): conservation laws, the energy
balance with the work of the drives, damping, the analytic Jacobian, signs,
brakes, drives, time-varying inputs, statics, reports, bad inputs.  The
comparison with the independent flexible-multibody reference is in
test_dynamics_reference.py; no timing here (bench/bench_simulate.py)."""
import json
import math
import warnings

import numpy as np
import pytest
import scipy.integrate
import scipy.linalg
import scipy.optimize

import srms_core
import srms_core.sim.scenarios
from srms_core.sim.backend import NUMPY
from srms_core.sim.simulator import IntegrationError, Simulator
from srms_core.reduced.profiles import Ramp, SmoothBangBang, StepBangBang, Table, read_command_file
from srms_core.reduced.joints import DriveParams, saturate
from srms_core.api.simulation import parse_bang_bang, parse_rate, series_to_csv, simulate_report
from srms_core.sim.scenarios import bang_bang_slew, rate_slew, residual_vibration, smooth_bang_bang_slew

ARM = srms_core.default_model()
LOAD = (20.0, 20.0)          # N at the payload centre: about 1 cm of static deflection


def _arm(locked=(True, True, True), base="fixed"):
    return ARM.with_configuration(locked=locked, base=base)


# -- conservation --------------------------------------------------------------------------
@pytest.mark.parametrize("base", ["fixed", "free"])
def test_energy_conserved_over_1000_s_of_free_vibration(base):
    sim = Simulator(_arm(base=base))                          # the defaults
    sim.set_static_load(LOAD)
    s0 = sim.state()
    assert np.linalg.norm(s0.tip_deflection) > 0.01
    out = []
    for _ in range(100):                                       # states at step ends (no interpolation)
        sim.advance(10.0)
        out.append(sim.state())
    E = np.array([s.energy for s in out])
    # achieved: fixed 2.1e-7, free 6.5e-7 (generalised-alpha, rho_inf 0.98, rtol 1e-6)
    assert np.max(np.abs(E - s0.energy)) <= 1e-6 * s0.energy
    # samples: a step lands on a lone sample; denser ones are interpolated (quintic Hermite)
    Ei = np.array([s.energy for s in sim.advance(20.0, np.linspace(1000.5, 1020.0, 40))])
    assert np.max(np.abs(Ei - s0.energy)) <= 1e-6 * s0.energy
    tip = np.array([np.linalg.norm(s.tip_deflection) for s in out])
    assert tip[-30:].max() > 0.5 * tip[:30].max()             # undamped: keeps vibrating
    if base == "free":
        P = np.array([s.linear_momentum for s in out])
        H = np.array([s.angular_momentum for s in out])
        scale = ARM.Ms * np.max(np.abs([s.shuttle_velocity[:2] for s in out]))
        # achieved 9.9e-13 and 5.5e-14 of the scales
        assert np.max(np.abs(P)) <= 1e-11 * scale and np.max(np.abs(H)) <= 1e-11 * scale * ARM.dy


@pytest.mark.parametrize("base", ["fixed", "free"])
def test_cli_conserves_energy_and_momentum_over_1000_s_of_free_vibration(base):
    """Issue 19: the CLI's path (simulate_report, its defaults: samples every 0.5 s, each
    inside a step) over 1000 s from a static load.  The lone samples are side steps from the
    step start; clipping the steps to land on them cost about 1e-9 of the energy per sample
    (1.6e-6 fixed, 4.2e-6 free over the 2000 samples) and 9e-10 of the momentum scale."""
    rep = simulate_report(_arm(base=base), 1000.0, initial_static_load=LOAD)
    assert rep["inputs"]["sample_dt_s"] == 0.5 and rep["summary"]["steps"] > 20000   # samples sparser than steps
    E = np.array(rep["energy"])
    # achieved: fixed 1.6e-7, free 4.2e-7 (the same as the states at step ends)
    assert np.max(np.abs(E - E[0])) <= 6e-7 * E[0]
    assert abs(rep["summary"]["energy_final_J"] - rep["summary"]["energy_initial_J"]) <= 6e-7 * E[0]
    if base == "free":
        t, pose = np.array(rep["t"]), np.array(rep["shuttle_pose"])
        scale = ARM.Ms * np.max(np.abs(np.gradient(pose[:, :2], t, axis=0)))
        assert scale > 1.0
        # achieved 6.2e-11 and 3.3e-12 of the scales
        assert np.max(np.abs(rep["linear_momentum"])) <= 2e-10 * scale
        assert np.max(np.abs(rep["angular_momentum"])) <= 2e-11 * scale * ARM.dy


@pytest.mark.parametrize("profile", [SmoothBangBang(3000.0, 10.0), StepBangBang(3000.0, 5.0)])
def test_momentum_exact_on_the_free_base_during_a_slew(profile):
    """Joint torques are internal: the free-floating system keeps P = 0 and H = 0."""
    sim = Simulator(_arm(locked=(False, True, True), base="free"))
    sim.set_profile(0, "effort", profile)
    out = sim.advance(25.0, np.arange(0.5, 25.01, 0.5))
    v = np.array([s.shuttle_velocity for s in out])
    scale_P = ARM.Ms * np.max(np.abs(v[:, :2]))
    scale_H = ARM.Is * np.max(np.abs(v[:, 2])) + scale_P * ARM.dy
    assert scale_P > 0 and np.max(np.abs([s.theta[0] - ARM.theta[0] for s in out])) > 1e-3   # it slewed
    # achieved: P 1.8e-12 (smooth) and 1.1e-10 (step), H 1.3e-13 and 1.1e-12 of the scales
    assert np.max(np.abs([s.linear_momentum for s in out])) <= 5e-10 * scale_P
    assert np.max(np.abs([s.angular_momentum for s in out])) <= 1e-11 * scale_H


def test_interpolated_samples_keep_the_momenta_on_the_free_base():
    """Samples denser than the steps come from the Hermite interpolant, with the Shuttle
    velocity corrected so that the conserved momenta hold there too (Equations.project)."""
    sim = Simulator(_arm(locked=(False, True, True), base="free"))
    sim.set_profile(0, "effort", SmoothBangBang(200.0, 5.0))
    sim.advance(10.0)                                        # the slew; then coasting, sampled
    n0 = sim.n_steps
    out = sim.advance(20.0, np.arange(10.01, 30.0001, 0.01))
    assert sim.n_steps - n0 < len(out) / 2                  # most samples lie inside steps (681 steps, 2000 samples)
    v = np.array([s.shuttle_velocity for s in out])
    scale_P = ARM.Ms * np.max(np.abs(v[:, :2]))
    scale_H = ARM.Is * np.max(np.abs(v[:, 2])) + scale_P * ARM.dy
    # achieved: P 4.1e-15, H 9.2e-15 of the scales
    assert np.max(np.abs([s.linear_momentum for s in out])) <= 1e-13 * scale_P
    assert np.max(np.abs([s.angular_momentum for s in out])) <= 1e-13 * scale_H


def test_projection_restores_the_momenta_summed_body_by_body():
    """Equations.project (the velocity correction of interpolated samples on the free
    base) changes only the Shuttle's velocity and restores the conserved momenta, summed
    body by body (ReducedModel.momentum: not the mass matrix's charge rows it solves
    with), from a velocity perturbed far beyond the interpolation error."""
    sim = Simulator(_arm(locked=(False, True, True), base="free"))
    sim.set_profile(0, "effort", SmoothBangBang(200.0, 5.0))
    sim.advance(7.0)
    m, q, qd = sim.model, sim.current.q, sim.current.v
    P0, H0 = m.momentum(q, qd)
    bad = qd + 1e-3 * np.random.default_rng(2).standard_normal(len(qd))
    P_bad, H_bad = m.momentum(q, bad)
    fixed = sim.current.eq.project(q, bad)
    P, H = m.momentum(q, fixed)
    scale_P, scale_H = ARM.Ms * 1e-3, ARM.Is * 1e-3 + ARM.Ms * 1e-3 * ARM.dy
    assert np.max(np.abs(P_bad - P0)) > scale_P and abs(H_bad - H0) > scale_H     # 7.7 and 5.0 scales off
    assert np.array_equal(fixed[3:], bad[3:])
    # achieved: 5.6e-14 and 7.3e-15 of the scales
    assert np.max(np.abs(P - P0)) <= 3e-13 * scale_P and abs(H - H0) <= 3e-13 * scale_H


def test_damped_newton_fallback_is_counted_and_solves_the_same_step(monkeypatch):
    """A step whose chord iteration fails is taken by the damped Newton method: counted in
    statistics()['damped_newton_steps'], and the same solution of the step's equations
    (the run goes on as without the failure)."""
    from srms_core.sim.integrators import NewtonFailure
    runs = []
    for fail in (False, True):
        sim = Simulator(_arm(locked=(False, True, True)))
        sim.set_profile(0, "effort", SmoothBangBang(200.0, 5.0))
        sim.advance(1.0)
        if fail:
            step, calls = sim.integrator.step, []

            def failing(*args, **kwargs):
                if not calls:
                    calls.append(1)
                    raise NewtonFailure("planted")
                return step(*args, **kwargs)
            monkeypatch.setattr(sim.integrator, "step", failing)
        sim.advance(1.0)
        runs.append(sim)
    plain, damped = runs
    assert plain.statistics()["damped_newton_steps"] == 0 and damped.statistics()["damped_newton_steps"] == 1
    assert damped.statistics()["steps"] == plain.statistics()["steps"]
    a, b = plain.state(), damped.state()
    # achieved 8.2e-13 rad and 5.3e-9 of the elastic coordinates (the Newton tolerance)
    assert np.max(np.abs(a.theta - b.theta)) <= 1e-11
    assert np.max(np.abs(a.modal - b.modal)) <= 5e-8 * np.max(np.abs(a.modal))


def test_dense_samples_leave_the_step_to_the_error_control():
    """Samples denser than the steps are interpolated and leave the step to the error
    control: an elbow rate-servo slew sampled every 10 ms (a node publishing at 100 Hz)
    takes at most 10 % more steps than the unsampled run and ends in the same state
    (landing on every sample had held the step near the sample spacing: 2306 steps)."""
    ends = []
    for te in (None, 0.01 * np.arange(1, 2001)):
        sim = Simulator(_arm(locked=(True, False, True)), damping_ratio=0.05)
        sim.set_command(1, "velocity", 0.01)                # the start: small steps, growing
        out = sim.advance(20.0, te)
        ends.append((sim.n_steps, sim.state()))
    (n_plain, plain), (n_sampled, sampled) = ends
    assert n_sampled <= 1.1 * n_plain and len(out) == 2000      # achieved 811 and 758
    # the same motion (achieved 3.3e-8 rad; 2.9e-7 m of 0.077 m)
    assert np.max(np.abs(sampled.theta - plain.theta)) <= 1e-7
    assert np.max(np.abs(sampled.tip_deflection - plain.tip_deflection)) <= 1e-5 * np.max(np.abs(plain.tip_deflection))


def test_energy_balance_with_the_work_of_the_joint_torque():
    """E(t) - E(0) = integral of tau theta' dt for a driven slew (tau from the reported
    effort, which also carries the residual spring of the released joint)."""
    arm = _arm(locked=(False, True, True))
    sim = Simulator(arm)
    sim.set_profile(0, "effort", SmoothBangBang(200.0, 50.0))
    ts = np.arange(0.0, 150.01, 0.25)
    out = [sim.state()] + sim.advance(150.0, ts[1:])
    E = np.array([s.energy for s in out])
    th = np.array([s.theta[0] for s in out])
    tau = np.array([s.effort[0] for s in out]) + arm.values["joints.unlocked_stiffness"][0] * (th - arm.theta[0])
    W = scipy.integrate.cumulative_simpson(tau * np.array([s.theta_dot[0] for s in out]), x=ts, initial=0.0)
    assert E.max() > 1.0                                       # the slew put about 1.3 J in
    assert np.max(np.abs(E - W)) <= 2e-5 * E.max()             # achieved 5.6e-6 (Simpson on 0.25 s samples)


def test_damping_ratio_is_the_parameter():
    """Free decay from a static load with damping_ratio 0.02: a fit of two damped
    sinusoids to the payload deflection gives each mode's damping ratio."""
    zeta = 0.02
    sim = Simulator(_arm(), damping_ratio=zeta)
    sim.set_static_load(LOAD)
    ts = np.arange(0.1, 120.01, 0.1)
    x = np.array([s.tip_deflection[0] for s in sim.advance(120.0, ts)])

    def model(p):
        out = np.zeros_like(ts)
        for w, z, a, b in p.reshape(2, 4):
            wd = w * math.sqrt(1.0 - z * z)
            out += np.exp(-z * w * ts) * (a * np.cos(wd * ts) + b * np.sin(wd * ts))
        return out - x

    w1, w2 = srms_core.frequencies(_arm(), 2).omega                    # starting values
    lo = [0.5 * w1, 0.0, -1, -1, 0.5 * w2, 0.0, -1, -1]
    hi = [2.0 * w1, 0.5, 1, 1, 2.0 * w2, 0.5, 1, 1]
    p = scipy.optimize.least_squares(model, [w1, 0.01, x[0], 0.0, w2, 0.01, 0.0, 0.0], bounds=(lo, hi),
                                     x_scale=[0.01, 1e-3, 1e-2, 1e-2, 0.01, 1e-3, 1e-3, 1e-3]).x
    assert np.max(np.abs(model(p))) < 3e-4 * np.max(np.abs(x))           # achieved 1.2e-4
    assert p[1] == pytest.approx(zeta, rel=1e-3) and p[5] == pytest.approx(zeta, rel=1e-3)   # achieved 2e-4


# -- equations and integrator ------------------------------------------------------------------
@pytest.mark.parametrize("base,mode", [("fixed", "velocity"), ("free", "velocity"), ("free", "position"),
                                       ("fixed", "effort")])
def test_jacobian_equals_finite_differences(base, mode):
    sim = Simulator(_arm(locked=(False, True, True), base=base), damping_ratio=0.03)
    value = {"velocity": 1e-3, "position": 1.58, "effort": 500.0}[mode]
    sim.set_command(0, mode, value)
    sim.advance(3.0)
    eq, t = sim.current.eq, sim.time
    q, v, a = sim.current.q, sim.current.v, sim.current.qdd
    Kq, Cq, Mq = eq.jacobian(t, q, v, a)
    n, eps = len(q), 1e-7

    def fd(arg):
        cols = []
        for k in range(n):
            e = np.zeros(n)
            e[k] = eps * max(1.0, abs((q, v, a)[arg][k]))
            xs = [q, v, a]
            lo, hi = [x.copy() for x in xs], [x.copy() for x in xs]
            lo[arg] -= e
            hi[arg] += e
            cols.append((eq.residual(t, *hi) - eq.residual(t, *lo)) / (2 * e[k]))
        return np.array(cols).T

    for A, arg in ((Kq, 0), (Cq, 1), (Mq, 2)):
        B = fd(arg)
        # achieved 6.8e-9 (dR/dq, free base, rate servo; central differences of step 1e-7)
        assert np.max(np.abs(A - B)) <= 5e-8 * np.max(np.abs(B)), (arg, np.max(np.abs(A - B)))


def test_fixed_step_converges_at_second_order_to_the_adaptive_solution():
    arm = _arm(locked=(False, True, True))
    ref = Simulator(arm, rtol=1e-10)
    ref.set_profile(0, "effort", SmoothBangBang(200.0, 5.0))
    target = ref.advance(12.0, [12.0])[0].tip_deflection
    errs = []
    ys = []
    for h in (0.005, 0.0025, 0.00125, 0.000625):
        sim = Simulator(arm, step=h)
        sim.set_profile(0, "effort", SmoothBangBang(200.0, 5.0))
        ys.append(sim.advance(12.0, [12.0])[0].tip_deflection)
    errs = [np.linalg.norm(a - b) for a, b in zip(ys[:-1], ys[1:])]
    order = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(order > 1.8), (errs, order)                  # achieved 1.9, 2.0
    # and the fixed steps converge to the error-controlled solution (its own error: achieved 7e-7 m)
    assert np.linalg.norm(ys[-1] - target) <= 2e-6


def test_saturation_is_smooth_and_bounded():
    lim = 1e4
    for x in (0.0, 5e3, 8.99e3, 9.01e3, 1e4, 3e4, -2e4, 1e9):
        tau, slope = saturate(x, lim)
        assert abs(tau) <= lim and math.copysign(1.0, tau) == math.copysign(1.0, x)
        eps = 1e-3
        assert slope == pytest.approx((saturate(x + eps, lim)[0] - saturate(x - eps, lim)[0]) / (2 * eps), abs=1e-6)
    assert saturate(5e3, lim) == (5e3, 1.0)                    # linear below the knee


# -- signs ----------------------------------------------------------------------------------------
def test_reported_effort_and_motion_follow_the_command_sign():
    arm = _arm(locked=(False, True, True))
    for torque in (500.0, -500.0):
        sim = Simulator(arm)
        sim.set_command(0, "effort", torque)
        st = sim.advance(5.0, [5.0])[0]
        assert math.copysign(1.0, st.theta_dot[0]) == math.copysign(1.0, torque)
        assert st.effort[0] == pytest.approx(torque - 1e-3 * (st.theta[0] - arm.theta[0]), rel=1e-12)
    sim = Simulator(arm)
    sim.set_command(0, "velocity", 1e-3)                       # a positive rate needs a positive torque
    assert sim.advance(1.0, [1.0])[0].effort[0] > 0.0


def test_elastic_coordinates_have_their_documented_sense():
    """link1.tip_deflection = +1 cm moves the payload 1 cm along the link-1 normal
    (theta1 = 90 deg: -x of the Shuttle frame); the tip rotation of link 1 turns
    everything beyond it counter-clockwise."""
    sim = Simulator(_arm())
    k = sim.modal_labels.index("link1.tip_deflection")
    vals = np.zeros(len(sim.modal_labels))
    vals[k] = 0.01
    sim.set_modal(vals)
    # along the link, the tip foreshortens by 1/2 q^T D q (D = int phi' phi'^T dx; here
    # 6/5 q^2 / L1 for the cubic Hermite shape, 1.9e-5 m) towards the shoulder
    short = 0.6 * 0.01 ** 2 / ARM.L1
    assert sim.current.model.i1.D[k, k] == pytest.approx(1.2 / ARM.L1, rel=1e-12)
    assert sim.state().tip_deflection[:2] == pytest.approx([-0.01, -short], rel=1e-9, abs=1e-12)
    vals[k] = 0.0
    vals[sim.modal_labels.index("link1.tip_rotation")] = 1e-3
    sim.set_modal(vals)
    d = sim.state().tip_deflection
    lever = ARM.L2 + ARM.L3 + ARM.a
    assert d[0] == pytest.approx(-1e-3 * lever, rel=1e-6)             # achieved 1.7e-7: (1e-3)^2 / 6


@pytest.mark.parametrize("locked", [(True, True, True), (False, True, True)])
def test_excited_modes_are_the_exact_modes_with_their_sign(locked):
    """excite_mode(+a, k) displaces the payload centre by a times the exact mode's
    payload motion (srms_core.modes.shapes: mass-normalised, G along +n3), sign included."""
    arm = _arm(locked=locked)
    exact = srms_core.compute_modes(arm, 3)
    a = 1e-4                                          # small: the rigid shift is nonlinear in theta
    for k in range(2):
        sim = Simulator(arm, foreshortening=False)    # linear kinematics: the shape itself
        sim.excite_mode(a, k)
        st = sim.state()
        uG = st.tip_deflection[:2] + _rigid_shift(st)
        ref = a * exact.payload_motion(k)[:2]
        n3 = np.array([-math.sin(arm.theta.sum()), math.cos(arm.theta.sum())])
        assert ref @ n3 > 0.0
        assert np.linalg.norm(uG - ref) <= 1e-3 * np.linalg.norm(ref), (k, uG, ref)   # achieved 2e-8..4.9e-4


# -- brakes, drives --------------------------------------------------------------------------------
@pytest.mark.parametrize("base", ["fixed", "free"])
def test_brake_switch_keeps_the_state_exactly(base):
    sim = Simulator(_arm(locked=(True, False, True), base=base))
    sim.set_command(1, "effort", 3000.0)
    sim.advance(5.0)
    a = sim.state()
    sim.set_command(1, "none")
    sim.set_locked(1, True)
    b = sim.state()
    assert b.locked == (True, True, True)
    assert np.array_equal(a.theta, b.theta) and np.array_equal(a.modal, b.modal)
    assert np.array_equal(a.theta_dot, b.theta_dot) and np.array_equal(a.tip_deflection, b.tip_deflection)
    # the gear inertia of the released elbow leaves with the brake: 1/2 Ig theta'^2
    # (achieved 3e-13)
    assert a.kinetic_energy - b.kinetic_energy == pytest.approx(0.5 * 556.0 * a.theta_dot[1] ** 2, rel=1e-11)
    # the brake holds the present angle: the residual spring's 1/2 lambda_u (theta - theta_held)^2
    # leaves (achieved 4e-10: rounding of the total), and the elbow, driven by 3000 N m
    # before, transmits no torque
    d = a.theta[1] - ARM.theta[1]
    assert abs(d) > 1e-3                                               # the elbow had slewed
    assert a.potential_energy - b.potential_energy == pytest.approx(0.5 * 1e-3 * d * d, rel=1e-8)
    assert b.effort[1] == 0.0 and a.effort[1] == pytest.approx(3000.0 - 1e-3 * d, rel=1e-12)
    if base == "free":
        assert np.allclose(a.linear_momentum, b.linear_momentum, rtol=0, atol=1e-12)
        assert abs(a.angular_momentum - b.angular_momentum) <= 1e-9


def test_brake_release_keeps_the_state_and_the_arm_then_moves_released():
    """Releasing the elbow brake (1-1-1 -> 1-0-1): (1) at a vibrating, loaded state the
    configuration is unchanged, the gear train joins at rest (a plastic impact: the
    generalised momentum is kept, the kinetic energy falls) and the potential energy
    changes by what the parameters say (the locked spring's energy about the held angle
    becomes the residual spring's); (2) from a deflected rest state, the motion after the release is that of an arm
    built released in that state; (3) a mode excited after the release vibrates at the
    exact 1-0-1 frequency (srms_core.frequencies), not at the locked arm's."""
    lk, lu, Ig = (float(ARM.values[k][1]) for k in ("joints.locked_stiffness", "joints.unlocked_stiffness",
                                                     "joints.gear_inertia"))
    released = _arm(locked=(True, False, True))
    sim = Simulator(_arm())
    sim.set_static_load(LOAD)
    sim.advance(3.0)
    a, Ma, va = sim.state(), sim.model.mass_matrix(sim.current.q), sim.current.v.copy()
    sim.set_locked(1, False)
    b, Mb, vb = sim.state(), sim.model.mass_matrix(sim.current.q), sim.current.v
    assert b.locked == (True, False, True)
    for k in ("theta", "modal", "tip_deflection"):
        assert np.array_equal(getattr(a, k), getattr(b, k)), k
    d, w = a.theta[1] - ARM.theta[1], a.theta_dot[1]
    assert abs(d) > 1e-4 and abs(w) > 1e-6                              # loaded and moving
    # the released gear train (at rest under the brake) joins the elbow: M_b v_b = M_a v_a
    # (achieved 1e-16 of the momenta), and loses 1/2 (v_a - v_b)^T M_a v_a (never gains
    # the 1/2 Ig theta'^2 that keeping the rates would create)
    assert np.max(np.abs(Mb @ vb - Ma @ va)) <= 1e-12 * np.max(np.abs(Ma @ va))
    loss = 0.5 * (va - vb) @ Ma @ va
    assert loss > 0.0 and a.kinetic_energy - b.kinetic_energy == pytest.approx(loss, rel=1e-9)
    assert abs(b.theta_dot[1]) < abs(w)
    assert b.potential_energy - a.potential_energy == pytest.approx(-0.5 * (lk - lu) * d * d, rel=1e-12)
    assert a.effort[1] == pytest.approx(-lk * d, rel=1e-12) and b.effort[1] == pytest.approx(-lu * d, rel=1e-12)
    # after it the energy only falls, by the high-mode damping of the release's transient
    # (achieved 2.6e-3 of it in 20 s)
    E = np.array([s.energy for s in sim.advance(20.0, np.arange(3.5, 23.01, 0.5))])
    assert np.all(E <= b.energy * (1 + 1e-7)) and np.min(E) >= (1 - 5e-3) * b.energy
    # (2) released at rest in a deflected state, against an arm built released in it: identical
    rest = Simulator(_arm())
    rest.set_static_load(LOAD)
    v = rest.state().modal
    sim, ref = Simulator(_arm()), Simulator(released)
    sim.set_modal(v)
    sim.set_locked(1, False)
    ref.set_modal(v)
    ts = np.arange(0.5, 10.01, 0.5)
    for x, y in zip(sim.advance(10.0, ts), ref.advance(10.0, ts)):
        assert np.array_equal(x.theta, y.theta) and np.array_equal(x.modal, y.modal) and x.energy == y.energy
    assert sim.statistics() == ref.statistics()
    # (3) the released arm's fundamental, fitted to 30 s of the payload's motion
    w_free, w_locked = srms_core.frequencies(released, 1).omega[0], srms_core.frequencies(_arm(), 1).omega[0]
    sim = Simulator(_arm())
    sim.set_locked(1, False)
    sim.excite_mode(1e-2, 0)
    ts = np.arange(0.1, 30.01, 0.1)
    x = np.array([s.tip_deflection[0] for s in sim.advance(30.0, ts)])
    fit = scipy.optimize.least_squares(lambda p: p[1] * np.cos(p[0] * ts) + p[2] * np.sin(p[0] * ts) + p[3] - x,
                                       [1.01 * w_free, x[0], 0.0, 0.0], x_scale=[0.1, 1e-2, 1e-2, 1e-3])
    assert np.max(np.abs(fit.fun)) <= 2e-4 * np.max(np.abs(x))          # one sinusoid: achieved 3.6e-5
    # achieved -6.2e-5: the method's period error (omega h)^2 / 12 at its 22 ms steps
    assert fit.x[0] == pytest.approx(w_free, rel=2e-4) and abs(w_free / w_locked - 1.0) > 1.0


def test_slow_rate_slew_ends_at_commanded_angle_and_its_residual_vibration():
    rate, t_slew, t_brake = 1e-3, 200.0, 220.0
    ser = rate_slew(_arm(), 1, rate, t_slew, 300.0, t_brake=t_brake, sample_dt=0.5)
    theta2 = ser["theta"][:, 1]
    after = ser.t > t_brake
    # a rate servo without integral action falls short by the drive's angular impulse
    # over its gain (achieved: 0.7 % short, the arm still vibrating at the brake)
    assert abs(np.mean(theta2[after]) - ARM.theta[1] - rate * t_slew) < 0.01 * rate * t_slew
    # braked and undamped: conserved once the brake's transient of the modes above the
    # cut-off has died out (high_mode_damping; achieved 4e-4 lost at the brake, then 6e-7)
    E = ser["energy"]
    E_b = E[ser.t > t_brake][0]                          # just after: the gear's 1/2 Ig theta'^2 has left
    settled = E[ser.t > t_brake + 10.0]
    assert 0.0 <= E_b - settled[0] <= 1e-3 * E_b
    assert np.max(np.abs(settled - settled[0])) <= 2e-6 * settled[0]
    assert np.max(np.abs(ser["theta_dot"][ser.t > t_brake + 5.0, 1])) < 1e-3
    rv = residual_vibration(ser, t_brake)
    assert rv["peak_m"] > 1e-4 and rv["decay_ratio"] > 0.9              # undamped: persists


def test_position_servo_reaches_its_target_and_saturates():
    sim = Simulator(_arm(locked=(True, True, False)))
    sim.set_command(2, "velocity", 0.05)
    assert sim.state().effort[2] == pytest.approx(saturate(5e5 * 0.05, 1e4)[0])
    target = float(sim.state().theta[2]) + 0.2
    sim.set_command(2, "position", target)
    assert sim.state().effort[2] == pytest.approx(9.0e3 * 0.2)
    sim.advance(200.0)
    st = sim.state()
    assert abs(st.theta[2] - target) < 1e-4 and abs(st.theta_dot[2]) < 1e-5


def test_locked_joint_holds_its_angle_and_drive_is_idle():
    sim = Simulator(_arm())
    sim.set_command(0, "effort", 5000.0)                               # joint 1 locked: no effect
    sim.advance(5.0)
    st = sim.state()
    assert np.allclose(st.theta, ARM.theta, atol=1e-12) and np.allclose(st.modal, 0.0, atol=1e-12)


def test_commands_are_all_or_nothing_and_ramps_are_continuous():
    sim = Simulator(_arm(locked=(False, True, True)))
    with pytest.raises(ValueError, match="joint 3"):
        sim.set_commands([(0, "effort", 100.0), (2, "velocity", 9.0)])
    assert sim.drives.mode == ["none", "none", "none"]
    sim.set_commands([(0, "effort", 100.0)])
    sim.set_commands([(0, "effort", 300.0)], ramp=0.5)                  # first-order hold
    assert sim.drives.profile[0](sim.time + 0.25) == pytest.approx(200.0)
    steps = sim.n_steps
    sim.set_commands([(0, "effort", 300.0)], ramp=0.5)                  # unchanged: nothing happens
    assert sim.n_steps == steps and sim.drives.profile[0](sim.time + 1.0) == 300.0


def test_profile_sets_are_all_or_nothing_and_equal_to_one_at_a_time():
    """set_profiles checks every profile before applying any (a rejected set changes
    nothing) and then acts as the same profiles given one by one; the drives' modes,
    targets and torques are readable without the Drives object."""
    arm = _arm(locked=(False, True, False))
    th1 = float(arm.theta[0])
    to_angle = Table([0.0, 5.0], [th1, th1 + 0.01])
    rate = Table([0.0, 2.0, 2.0], [0.001, 0.001, 0.0])
    sim = Simulator(arm)
    with pytest.raises(ValueError, match="position command for joint 3"):
        sim.set_profiles([(0, "position", to_angle), (2, "position", Table([0.0, 1.0], [0.0, 7.0]))])
    with pytest.raises(ValueError, match="profile"):
        sim.set_profiles([(0, "position", to_angle), (2, "velocity", 0.001)])
    for bad in ("abc", [(0, "position")], None, [(0, "position", to_angle, 1)]):
        with pytest.raises(ValueError, match=r"^profiles must be a list of \(joint, mode, profile\) triples"):
            sim.set_profiles(bad)
    assert sim.drive_modes == ("none", "none", "none") and sim.time == 0.0
    sim.set_profiles([(0, "position", to_angle), (2, "velocity", rate)])
    assert sim.drive_modes == ("position", "none", "velocity")
    assert list(sim.drive_setpoints) == [th1 + 0.01, 0.0, 0.0]
    # at rest: the rate servo's torque is its gain times the rate error (5e5 N m s/rad x 1e-3 rad/s,
    # below the saturation knee), the position servo's is zero (on target at t = 0)
    assert list(sim.drive_torques()) == [0.0, 0.0, 500.0]
    one = Simulator(arm)
    one.set_profile(0, "position", to_angle)
    one.set_profile(2, "velocity", rate)
    a, b = one.advance(5.0, [2.5, 5.0]), sim.advance(5.0, [2.5, 5.0])
    for x, y in zip(a, b):
        assert np.array_equal(x.theta, y.theta) and np.array_equal(x.modal_dot, y.modal_dot)
    assert sim.statistics() == one.statistics()
    sim.set_locked(0, True)
    assert sim.drive_modes[0] == "position" and sim.drive_torques()[0] == 0.0     # idle while locked


# -- time-varying inputs and statics ---------------------------------------------------------------
def test_command_file_is_linear_between_rows(tmp_path):
    f = tmp_path / "cmd.csv"
    f.write_text("t,shoulder_pitch.effort,3.velocity\n0,0,0\n10,400,0.001\n10,0,0.001\n30,0,0\n")
    cmds = read_command_file(f, ("shoulder_pitch", "elbow_pitch", "wrist_pitch"))
    iface, tab = cmds[0]
    assert iface == "effort" and tab(5.0) == 200.0 and tab(10.0) == 0.0 and tab(9.999) == pytest.approx(399.96)
    assert cmds[2][0] == "velocity" and cmds[2][1](20.0) == pytest.approx(0.0005)
    assert tab.jumps == (10.0,)
    # the run equals the same profile given directly
    rep = simulate_report(_arm(), 30.0, command_file=f, sample_dt=1.0)
    sim = Simulator(_arm(locked=(False, True, False)))
    sim.set_profile(0, "effort", Table([0, 10, 10, 30], [0, 400, 0, 0]))
    sim.set_profile(2, "velocity", Table([0, 10, 10, 30], [0, 0.001, 0.001, 0]))
    out = [sim.advance(1.0, [float(t)])[0] for t in range(1, 31)]   # run()'s chunks: 1 s here
    assert np.allclose(rep["tip_deflection"][1:], [s.tip_deflection for s in out], rtol=0, atol=1e-12)
    assert rep["inputs"]["joints_during_run"] == "0-1-0"


@pytest.mark.parametrize("text,match", [
    ("x,shoulder_pitch.effort\n0,1\n", "no 't' column"), ("t,hand.effort\n0,1\n", "joint must be one of"),
    ("t,1.torque\n0,1\n", "interface"), ("t,1.effort,1.velocity\n0,1,2\n", "two columns"),
    ("t,1.effort\n0,1\n1,abc\n", "row 3.*not a number"), ("t,1.effort\n0,1\n1,nan\n", "row 3.*finite"),
    ("t,1.effort\n5,1\n1,2\n", "row 3.*before"), ("t,1.effort\n0,1,2\n", "row 2 has 3 fields"),
    ("t,1.effort\n", "at least one row"), ("t\n0\n", "no joint columns"),
])
def test_bad_command_files(tmp_path, text, match):
    f = tmp_path / "bad.csv"
    f.write_text(text)
    with pytest.raises(ValueError, match=match):
        read_command_file(f, ("shoulder_pitch", "elbow_pitch", "wrist_pitch"))
    g = tmp_path / "binary.csv"
    g.write_bytes(b"\xff\xfe\x00\x01")
    with pytest.raises(ValueError, match="UTF-8"):
        read_command_file(g, ("a", "b", "c"))


def test_profiles_are_what_they_say():
    s = SmoothBangBang(100.0, 10.0)
    assert s(5.0) == pytest.approx(100.0) and s(15.0) == pytest.approx(-100.0) and s(20.0) == 0.0
    assert s(2.5) == pytest.approx(50.0) and s.breaks == (0.0, 10.0, 20.0) and s.jumps == ()
    b = StepBangBang(100.0, 10.0)
    assert b(9.99) == 100.0 and b(10.0) == -100.0 and b(20.0) == 0.0 and b.jumps == (0.0, 10.0, 20.0)
    r = Ramp(1.0, 3.0, 2.0, 4.0)
    assert r(0.0) == 1.0 and r(3.0) == 2.0 and r(9.0) == 3.0


def test_static_load_is_the_equilibrium_of_the_reduced_model():
    sim = Simulator(_arm())
    sim.set_static_load(LOAD)
    st = sim.state()
    assert st.theta_dot == pytest.approx([0, 0, 0], abs=0) and st.kinetic_energy == 0.0
    # work of the load = twice the stored energy (linear: 1/2 F.u = V); the joint springs
    # deflect with the load's moment
    assert st.potential_energy == pytest.approx(0.5 * np.dot(LOAD, st.tip_deflection[:2] +
                                                             _rigid_shift(st)), rel=2e-3)
    with pytest.raises(ValueError, match="joint"):
        Simulator(_arm(locked=(False, True, True))).set_static_load(LOAD)
    with pytest.raises(ValueError, match="static load"):
        sim.set_static_load([1.0, float("nan")])


def _rigid_shift(st):
    """Displacement of G due to the spring deflection of the locked joints (rigid arm)."""
    a = ARM
    th0, th = a.theta, st.theta
    def g(t):
        al = np.cumsum(t)
        return a.L1 * np.array([math.cos(al[0]), math.sin(al[0])]) + a.L2 * np.array([math.cos(al[1]), math.sin(al[1])]) \
            + (a.L3 + a.a) * np.array([math.cos(al[2]), math.sin(al[2])])
    return g(th) - g(th0)


# -- API, reports -------------------------------------------------------------------------------------
def test_state_fields_and_reset():
    sim = Simulator(_arm(base="free"))
    st = sim.state()
    k = len(sim.modal_labels)
    assert k == 8 and sim.modal_labels[:2] == ["link1.tip_deflection", "link1.tip_rotation"]
    assert st.t == 0.0 and st.theta.shape == (3,) and st.effort.shape == (3,) and st.modal.shape == (k,)
    assert np.allclose(st.shuttle_pose, [ARM.dy, 0, 0]) and st.linear_momentum.shape == (2,)
    sim.excite_mode(1e-2)
    sim.advance(0.5)
    assert sim.time == 0.5 and sim.state().t == 0.5
    sim.reset()
    st = sim.state()
    assert sim.time == 0.0 and np.allclose(st.modal, 0.0) and st.energy == 0.0


def test_simulate_report_is_json_ready():
    rep = simulate_report(_arm(base="free"), 20.0, smooth_bang_bang="2:2000:5", sample_dt=1.0)
    json.dumps(rep)
    assert rep["schema"] == "srms.simulate/1" and len(rep["t"]) == 21
    for k in ("theta", "theta_dot", "modal", "tip_deflection", "energy", "linear_momentum", "angular_momentum"):
        assert len(rep[k]) == 21
    assert rep["inputs"]["joints_during_run"] == "1-0-1" and rep["inputs"]["smooth_bang_bang"] == [2, 2000.0, 5.0]
    assert rep["inputs"]["basis"] == "craig-bampton" and rep["inputs"]["foreshortening"] is True
    # achieved 7.4e-9: the released joint's residual spring
    assert rep["effort"][1][1] == pytest.approx(1000.0 * (1.0 - math.cos(2.0 * math.pi / 5.0)), rel=5e-8)
    rep2 = simulate_report(_arm(), 10.0, rate="3:0.001:5", sample_dt=1.0)
    assert "linear_momentum" not in rep2 and rep2["inputs"]["rate"] == [3, 0.001, 5.0, None]
    lines = series_to_csv(rep2).splitlines()
    assert lines[0].startswith("t,theta_1,theta_2,theta_3,") and len(lines) == 12
    calls = []
    simulate_report(_arm(), 2.0, sample_dt=0.5, progress=calls.append)
    assert calls and calls[-1] == pytest.approx(1.0)
    rep3 = simulate_report(_arm(), 5.0, initial_static_load=LOAD, sample_dt=1.0)
    assert rep3["tip_deflection"][0][0] > 0.005


def test_energy_growth_of_a_run_without_inputs_is_flagged(monkeypatch):
    """A free vibration cannot gain energy.  From a link-2 constraint-shape start (1 cm at
    the tip) with high_mode_damping 0 the steps pump energy into the unresolved modes
    above the cut-off (+1.9 % in 0.3 s; +1350x in 10 s without foreshortening).  The energy
    ledger removes it (srms_core.sim.energy_ledger) and the report says so in one warning;
    without the ledger's projection the growth itself is flagged.  With the default
    high-mode damping the energy decays (3.58 -> 0.54 J) and there is none."""
    from srms_core.sim import energy_ledger
    start = [0, 0, 0, 0, 0.01, 0, 0, 0]
    bad = simulate_report(_arm(), 0.3, initial_modal=start, high_mode_damping=0.0, sample_dt=0.01)
    assert max(bad["energy"]) <= bad["energy"][0] * (1.0 + 1e-9)
    assert len(bad["warnings"]) == 1 and bad["warnings"][0].startswith("the steps created ")
    removed = float(bad["warnings"][0].split()[3])
    monkeypatch.setattr(energy_ledger, "SLACK", math.inf)
    raw = simulate_report(_arm(), 0.3, initial_modal=start, high_mode_damping=0.0, sample_dt=0.01)
    growth = max(raw["energy"]) / raw["energy"][0] - 1.0
    assert growth > 0.01
    assert len(raw["warnings"]) == 2 and "grew from 3.58061 J" in raw["warnings"][0]
    assert "exceeded its start plus the drives' work by" in raw["warnings"][1]
    monkeypatch.undo()
    # the removed energy is what the steps would have added (achieved 0.018 against 0.019)
    assert 0.5 * growth < removed < 2.0 * growth
    good = simulate_report(_arm(), 0.3, initial_modal=start, sample_dt=0.01)
    assert max(good["energy"]) == good["energy"][0] and good["warnings"] == []


def test_a_violent_start_gives_finite_states_or_an_integration_error():
    """Without foreshortening, 1 cm at link 2's tip in its constraint shape made the
    compiled Newton iteration report convergence on a NaN state (a NaN correction passed
    its max-norm test), and the step control accepted it (a NaN error estimate is not
    > 1): the states were NaN from the first step on.  Now the compiled iteration's
    convergence test fails on a NaN (a failed step: smaller steps, at the end
    IntegrationError); this test fails without it."""
    sim = Simulator(_arm(), foreshortening=False)
    sim.set_modal([0, 0, 0, 0, 0.01, 0, 0, 0])
    E0 = sim.state().energy
    out = []
    for _ in range(10):                                         # a first step of 5 ms
        sim.advance(0.005)
        out.append(sim.state())
    assert all(np.all(np.isfinite(s.modal)) and np.isfinite(s.energy) for s in out)
    assert out[-1].energy <= E0                                 # damped (high_mode_damping 0.01)


def test_scenario_helpers():
    a = bang_bang_slew(_arm(), 0, 1000.0, 2.0, 5.0, sample_dt=1.0)
    b = smooth_bang_bang_slew(_arm(), 0, 1000.0, 2.0, 5.0, sample_dt=1.0)
    # achieved 2.4e-9: the released joint's residual spring
    assert a["effort"][1, 0] == pytest.approx(1000.0, rel=2e-8) and abs(b["effort"][1, 0]) < 1000.0
    assert parse_bang_bang("1:500:30") == (1, 500.0, 30.0)
    assert parse_rate("2:-0.001:100") == (2, -0.001, 100.0, None)
    assert parse_rate((3, 0.001, 10, 20)) == (3, 0.001, 10.0, 20.0)


def test_drive_params_are_validated():
    with pytest.raises(ValueError, match="torque_limit"):
        DriveParams(torque_limit=[1.0, 2.0])
    with pytest.raises(ValueError, match="rate_gain"):
        DriveParams(rate_gain=[1.0, -2.0, 3.0])


# -- bad inputs ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("call,match", [
    (lambda s: s.advance(-1.0), "dt"), (lambda s: s.advance(float("nan")), "dt"),
    (lambda s: s.advance("1"), "dt"), (lambda s: s.advance(1.0, [2.0]), "sample_times"),
    (lambda s: s.set_locked(3, True), "joint index"), (lambda s: s.set_locked(0, "yes"), "locked"),
    (lambda s: s.set_command(-1, "effort", 1.0), "joint index"),
    (lambda s: s.set_command(0, "torque", 1.0), "drive mode"),
    (lambda s: s.set_command(0, "effort", 2e4), "torque_limit"),
    (lambda s: s.set_command(0, "effort", float("nan")), "finite"),
    (lambda s: s.set_command(1, "velocity", 0.5), "rate_limit"),
    (lambda s: s.set_command(2, "position", 10.0), "position command"),
    (lambda s: s.set_command(0, "effort", 1.0, ramp=-1.0), "ramp"),
    (lambda s: s.set_profile(0, "effort", 3.0), "profile"),
    (lambda s: s.set_profile(0, "effort", Table([0, 1], [0, 2e4])), "torque_limit"),
    (lambda s: s.set_modal([1.0]), "modal values"), (lambda s: s.set_modal([1.0] * 7 + [float("inf")]), "modal values"),
    (lambda s: s.excite_mode(1.0, mode=99), "mode"),
    # not numbers at all, and huge arrays: named, and answered with a short excerpt
    (lambda s: s.advance(1.0, ["a", "b"]), "sample_times"), (lambda s: s.advance(1.0, [[0.5]]), "sample_times"),
    (lambda s: s.set_modal(["x"] * 8), "modal values"), (lambda s: s.set_modal([0.0] * 8, [None] * 8), "modal rates"),
    (lambda s: s.set_static_load(["a", "b"]), "static load"),
    (lambda s: s.set_static_load([0.0] * 10**6), r"static load.*\(1000000 items\)"),
])
def test_simulator_bad_inputs(call, match):
    sim = Simulator(_arm())
    with pytest.raises(ValueError, match=match):
        call(sim)
    assert sim.time == 0.0


@pytest.mark.parametrize("kwargs,match", [
    ({"modes_per_link": 0}, "modes_per_link"), ({"damping_ratio": 1.0}, "damping_ratio"),
    ({"damping_ratio": -0.1}, "damping_ratio"), ({"rtol": 0.0}, "rtol"), ({"atol": float("nan")}, "atol"),
    ({"method": "Euler"}, "method"), ({"max_frequency": -1.0}, "max_frequency"), ({"basis": "fem"}, "basis"),
    ({"modes_at_deg": (0, 0)}, "modes_at_deg"), ({"mode_set": "exact"}, "mode_set"), ({"step": 0.0}, "step"),
    ({"rho_inf": 1.5}, "rho_inf"), ({"foreshortening": "yes"}, "foreshortening"), ({"max_step": -1}, "max_step"),
])
def test_simulator_bad_construction(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Simulator(_arm(), **kwargs)
    with pytest.raises(ValueError, match="arm"):
        Simulator({"link1": {}})


@pytest.mark.parametrize("kwargs,match", [
    ({"duration": -1.0}, "duration"), ({"duration": float("nan")}, "duration"), ({"duration": 1e308}, "duration"),
    ({"bang_bang": "4:100:10"}, "JOINT"), ({"bang_bang": "1:abc:10"}, "bang_bang"),
    ({"bang_bang": "1:100:0"}, "T_HALF_S"), ({"bang_bang": "1:1e6:10"}, "torque_limit"),
    ({"smooth_bang_bang": "1:1e6:10"}, "torque_limit"), ({"smooth_bang_bang": "1:100"}, "smooth_bang_bang"),
    ({"rate": "1:0.001"}, "rate"), ({"rate": "2:0.001:10:5"}, "T_BRAKE_S"), ({"rate": "2:1.0:10"}, "rate_limit"),
    ({"initial_modal": [1.0, 2.0, 3.0]}, "modal values"), ({"bang_bang": "2:10:1", "rate": "2:0.001:1"}, "same joint"),
    ({"initial_static_load": (1.0, 1.0), "bang_bang": "1:10:1"}, "initial_static_load"),
])
def test_simulate_report_bad_inputs(kwargs, match):
    kw = {"duration": 10.0, **kwargs}
    with pytest.raises(ValueError, match=match):
        simulate_report(_arm(), kw.pop("duration"), **kw)


@pytest.mark.parametrize("step", [0.01, None])
def test_an_integration_failure_is_an_integration_error_and_keeps_the_state(step):
    sim = Simulator(_arm(), step=step)
    sim.set_static_load(LOAD)
    before = sim.state()
    eq = sim.current.eq
    eq.use_backend(NUMPY)
    eq.residual = lambda t, q, qd, qdd: np.full(len(q), np.nan)     # equations that no step can solve
    with pytest.raises(IntegrationError, match="converge"):
        sim.advance(0.01)
    assert sim.time == 0.0 and np.array_equal(sim.state().tip_deflection, before.tip_deflection)


def test_a_diverging_reference_solver_is_an_integration_error_and_keeps_the_state(monkeypatch):
    """DOP853 on the stiff loaded arm: its first trial step used to reach a state whose mass
    matrix is singular (scipy's first-step guess ignores the stiffness); now it starts within
    its stability limit and agrees with the generalised-alpha method (test_reference_method.py).
    A solver that cannot go on (here every trial state's M(q) made singular) is an
    IntegrationError, and the simulator keeps its state."""
    sim, ga = Simulator(_arm(), method="DOP853"), Simulator(_arm())
    for s in (sim, ga):
        s.set_static_load(LOAD)
    before = sim.state()
    sim.advance(0.02)
    ga.advance(0.02)
    # achieved 3.5e-6 of the deflection (the generalised-alpha method's own error)
    assert np.max(np.abs(sim.state().tip_deflection - ga.state().tip_deflection)) <= 2e-5 * np.max(
        np.abs(before.tip_deflection))
    sim = Simulator(_arm(), method="DOP853")
    sim.set_static_load(LOAD)
    before = sim.state()

    def singular(t, q, qd):
        raise np.linalg.LinAlgError("planted: singular")
    monkeypatch.setattr(sim.current.eq, "acceleration", singular)
    with warnings.catch_warnings(), pytest.raises(IntegrationError, match=r"integration failed at t = 0 s"):
        warnings.simplefilter("ignore", RuntimeWarning)
        sim.advance(1.0)
    assert sim.time == 0.0 and np.array_equal(sim.state().tip_deflection, before.tip_deflection)
