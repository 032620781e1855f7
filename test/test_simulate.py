"""Simulator (srms_core.simulate): conservation laws, brakes, drives, slews, reports,
bad inputs. No timing here (see bench/bench_simulate.py)."""
import json
import math

import numpy as np
import pytest

import srms_core
from srms_core.joints import DriveParams
from srms_core.simulate import (Simulator, bang_bang_slew, parse_bang_bang, parse_rate, rate_slew,
                                residual_vibration, series_to_csv, simulate_report)

ARM = srms_core.default_model()
FAST = dict(max_frequency=10.0)            # truncated elastic subspace (fixed-interface modes < 10 rad/s)


def _arm(locked=(True, True, True), base="fixed"):
    return ARM.with_configuration(locked=locked, base=base)


# -- conservation ------------------------------------------------------------------------
@pytest.mark.parametrize("base", ["fixed", "free"])
def test_energy_and_momentum_conserved_over_1000_s_of_free_vibration(base):
    arm = _arm(base=base)
    sim = Simulator(arm, **FAST)                               # DOP853, rtol 1e-9, atol 1e-12
    sim.set_modal([50.0, 50.0])                                # initial modal displacement
    s0 = sim.state()
    assert np.linalg.norm(s0.tip_deflection) > 0.05           # 7 cm at the payload
    out = sim.advance(1000.0, np.linspace(10.0, 1000.0, 100))
    E = np.array([s.energy for s in out])
    assert np.max(np.abs(E - s0.energy)) <= 1e-6 * s0.energy
    tip = np.array([np.linalg.norm(s.tip_deflection) for s in out])
    assert tip[-30:].max() > 0.5 * tip[:30].max()             # undamped: keeps vibrating
    if base == "free":
        # the scale: momentum of the payload swinging at the tip-deflection rate
        P = np.array([s.linear_momentum for s in out])
        H = np.array([s.angular_momentum for s in out])
        v_scale = ARM.Mp * np.max(tip) * 0.3                   # Mp * amplitude * omega_1
        assert np.max(np.abs(P - s0.linear_momentum)) <= 1e-9 * v_scale
        assert np.max(np.abs(H - s0.angular_momentum)) <= 1e-9 * v_scale * 17.0   # lever arm ~ 17 m


def test_full_model_conserves_energy_too():
    """Without truncation the stiff modes (up to 759 rad/s) are resolved: 4 s here; the
    drift rate bound, 1e-9 per s, is <= 1e-6 over 1000 s."""
    sim = Simulator(_arm(base="free"), rtol=1e-10, atol=1e-13)
    sim.set_modal([20.0, 20.0])
    s0 = sim.state()
    out = sim.advance(4.0, [1.0, 2.0, 3.0, 4.0])
    E = np.array([s.energy for s in out])
    assert np.max(np.abs(E - s0.energy)) <= 4e-9 * s0.energy
    assert np.max(np.abs([s.linear_momentum for s in out])) <= 1e-9 * ARM.Mp * 0.03 * 1.0


@pytest.mark.parametrize("fast,duration", [(True, 120.0), (False, 4.0)])
def test_momentum_conserved_during_a_torque_slew(fast, duration):
    """Joint torques are internal: the free-floating system keeps P = 0 and H = 0."""
    kw = FAST if fast else {}
    ser = bang_bang_slew(_arm(base="free"), 1, 3000.0, duration / 4, duration, sample_dt=duration / 40, **kw)
    v = ser["shuttle_pose"]
    moved = np.max(np.abs(v[:, :2] - v[0, :2]))
    assert moved > 1e-5                                        # the Shuttle reacts
    # scale: the Shuttle's own momentum, Ms times its largest velocity (from its displacement)
    t = ser.t
    vS = np.max(np.abs(np.gradient(v[:, :2], t, axis=0)))
    scale_P = ARM.Ms * vS
    wS = np.max(np.abs(np.gradient(v[:, 2], t)))
    scale_H = ARM.Is * wS + ARM.Ms * vS * ARM.dy
    assert np.max(np.abs(ser["linear_momentum"])) <= 1e-9 * scale_P
    assert np.max(np.abs(ser["angular_momentum"])) <= 1e-9 * scale_H
    assert np.max(np.abs(ser["theta"][:, 1] - ser["theta"][0, 1])) > 1e-3   # the joint slewed


# -- slews and damping ---------------------------------------------------------------------
@pytest.mark.parametrize("zeta", [0.0, 0.05])
def test_slow_rate_slew_ends_at_commanded_angle_and_residual_vibration(zeta):
    rate, t_slew, t_brake = 5e-4, 400.0, 440.0
    ser = rate_slew(_arm(), 1, rate, t_slew, 800.0, t_brake=t_brake, sample_dt=0.5, damping_ratio=zeta,
                    method="LSODA", rtol=1e-8, atol=1e-11, **FAST)
    theta2 = ser["theta"][:, 1]
    after = ser.t > t_brake
    assert abs(np.mean(theta2[after]) - rate * t_slew) < 2e-4          # 0.2 rad commanded
    assert np.max(np.abs(ser["theta_dot"][after, 1])) < 1e-3
    rv = residual_vibration(ser, t_brake)
    assert rv["peak_m"] > 1e-3                                          # the stop excites the arm
    E = ser["energy"][after]
    if zeta == 0.0:
        assert rv["decay_ratio"] > 0.95                                 # persists
        assert (E.max() - E.min()) <= 1e-6 * E[0]
    else:
        assert rv["decay_ratio"] < 0.3                                  # decays
        assert E[-1] < 0.01 * E[0]


def test_position_servo_reaches_its_target_and_clamps_torque():
    sim = Simulator(_arm(locked=(True, True, False)), method="LSODA", rtol=1e-8, atol=1e-11, **FAST)
    sim.set_command(2, "velocity", 0.05)
    assert sim.state().effort[2] == pytest.approx(1.0e4)              # Kv * 0.05 > limit: clamped
    target = float(sim.state().theta[2]) + 0.2
    sim.set_command(2, "position", target)
    assert sim.state().effort[2] == pytest.approx(9.0e3 * 0.2)
    sim.advance(200.0)
    st = sim.state()
    assert abs(st.theta[2] - target) < 1e-4 and abs(st.theta_dot[2]) < 1e-5


# -- brakes ------------------------------------------------------------------------------------
def test_brake_switch_keeps_the_state_continuous():
    sim = Simulator(_arm(locked=(True, False, True)), method="LSODA", rtol=1e-9, atol=1e-12)
    sim.set_command(1, "velocity", 2e-3)
    sim.advance(10.0)
    a = sim.state()
    sim.set_locked(1, True)
    b = sim.state()
    assert b.locked == (True, True, True)
    assert np.allclose(a.theta, b.theta, rtol=1e-13, atol=0) and np.allclose(a.theta_dot, b.theta_dot, rtol=1e-9)
    assert np.allclose(a.tip_deflection, b.tip_deflection, rtol=0, atol=0.02 * np.linalg.norm(a.tip_deflection))
    assert b.effort[1] == 0.0                                          # brake spring at zero deflection
    assert math.isclose(a.kinetic_energy, b.kinetic_energy, rel_tol=0.02)
    # same configuration again: the carry-over is the identity
    sim.set_locked(1, False)
    c = sim.state()
    sim.set_locked(1, False)
    assert np.allclose(c.modal, sim.state().modal, rtol=1e-12)


def test_brake_switch_conserves_momentum_on_the_free_base():
    sim = Simulator(_arm(locked=(True, False, True), base="free"), **FAST)
    sim.set_command(1, "effort", 3000.0)
    sim.advance(5.0)
    a = sim.state()
    sim.set_locked(1, True)
    sim.set_locked(0, False)
    b = sim.state()
    scale = ARM.Ms * np.linalg.norm(a.shuttle_velocity[:2])
    assert np.allclose(a.linear_momentum, b.linear_momentum, rtol=0, atol=1e-9 * scale)
    assert abs(a.angular_momentum - b.angular_momentum) <= 1e-9 * scale * ARM.dy


def test_servo_selects_the_held_mode_set():
    sim = Simulator(_arm(locked=(True, False, True)), method="LSODA", rtol=1e-9, atol=1e-12)
    assert sim.mode_set_locked == (True, False, True)
    sim.set_command(1, "velocity", 1e-3)                              # servo holds joint 2
    assert sim.mode_set_locked == (True, True, True) and sim.locked == (True, False, True)
    sim.advance(2.0)
    a = sim.state()
    sim.set_command(1, "effort", 0.0)                                 # back-driven again
    b = sim.state()
    assert sim.mode_set_locked == (True, False, True)
    assert np.allclose(a.theta, b.theta, rtol=1e-12) and np.allclose(a.theta_dot, b.theta_dot, rtol=1e-6)
    assert np.allclose(a.tip_deflection, b.tip_deflection, atol=0.05 * np.linalg.norm(a.tip_deflection))
    other = Simulator(_arm(locked=(True, False, True)), mode_set="brakes", **FAST)
    other.set_command(1, "velocity", 1e-3)
    assert other.mode_set_locked == (True, False, True)


def test_locked_joint_holds_its_angle_and_drive_is_idle():
    sim = Simulator(_arm(), **FAST)
    sim.set_command(0, "effort", 5000.0)                               # joint 1 locked: no effect
    sim.advance(5.0)
    st = sim.state()
    assert np.allclose(st.theta, ARM.theta, atol=1e-12) and np.allclose(st.modal, 0.0, atol=1e-12)


# -- API, reports -------------------------------------------------------------------------------
def test_state_fields_and_reset():
    sim = Simulator(_arm(base="free"))
    st = sim.state()
    assert st.t == 0.0 and st.theta.shape == (3,) and st.effort.shape == (3,)
    assert st.modal.shape == (2,) and st.modal_labels == ["link1.mode1", "link2.mode1"]
    assert st.tip_deflection.shape == (3,) and st.ee_tip_deflection.shape == (3,)
    assert np.allclose(st.shuttle_pose, [ARM.dy, 0, 0]) and st.linear_momentum.shape == (2,)
    sim.set_modal([10.0, 10.0])
    sim.advance(0.5)
    assert sim.time == 0.5 and sim.state().t == 0.5
    sim.reset()
    st = sim.state()
    assert sim.time == 0.0 and np.allclose(st.modal, 0.0) and st.energy == 0.0


def test_simulate_report_is_json_ready():
    rep = simulate_report(_arm(base="free"), 20.0, bang_bang="2:2000:5", sample_dt=1.0, **FAST)
    json.dumps(rep)
    assert rep["schema"] == "srms.simulate/1" and len(rep["t"]) == 21
    for k in ("theta", "theta_dot", "modal", "tip_deflection", "energy", "linear_momentum", "angular_momentum"):
        assert len(rep[k]) == 21
    assert rep["inputs"]["joints_during_run"] == "1-0-1" and rep["inputs"]["bang_bang"] == [2, 2000.0, 5.0]
    assert rep["effort"][2][1] == pytest.approx(2000.0, rel=1e-6)   # +torque in the first half
    rep2 = simulate_report(_arm(), 10.0, rate="3:0.001:5", initial_modal=[1.0, 2.0], sample_dt=1.0,
                           method="LSODA", rtol=1e-6, atol=1e-9, **FAST)
    assert "linear_momentum" not in rep2 and rep2["inputs"]["rate"] == [3, 0.001, 5.0, None]
    lines = series_to_csv(rep2).splitlines()
    assert lines[0].startswith("t,theta_1,theta_2,theta_3,") and len(lines) == 12
    calls = []
    simulate_report(_arm(), 2.0, sample_dt=0.5, progress=calls.append, **FAST)
    assert calls and calls[-1] == pytest.approx(1.0)


def test_drive_params_are_validated():
    with pytest.raises(ValueError, match="torque_limit"):
        DriveParams(torque_limit=[1.0, 2.0])
    with pytest.raises(ValueError, match="rate_gain"):
        DriveParams(rate_gain=[1.0, -2.0, 3.0])


def test_parsers():
    assert parse_bang_bang("1:500:30") == (1, 500.0, 30.0)
    assert parse_rate("2:-0.001:100") == (2, -0.001, 100.0, None)
    assert parse_rate((3, 0.001, 10, 20)) == (3, 0.001, 10.0, 20.0)


# -- bad inputs ----------------------------------------------------------------------------------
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
    (lambda s: s.set_modal([1.0]), "modal values"), (lambda s: s.set_modal([1.0, float("inf")]), "modal values"),
    (lambda s: s.excite_mode(1.0, mode=99), "mode"),
])
def test_simulator_bad_inputs(call, match):
    sim = Simulator(_arm(), **FAST)
    with pytest.raises(ValueError, match=match):
        call(sim)
    assert sim.time == 0.0


@pytest.mark.parametrize("kwargs,match", [
    ({"modes_per_link": 0}, "modes_per_link"), ({"damping_ratio": 1.0}, "damping_ratio"),
    ({"damping_ratio": -0.1}, "damping_ratio"), ({"rtol": 0.0}, "rtol"), ({"atol": float("nan")}, "atol"),
    ({"method": "Euler"}, "method"), ({"max_frequency": -1.0}, "max_frequency"),
    ({"modes_at_deg": (0, 0)}, "modes_at_deg"), ({"mode_set": "exact"}, "mode_set"),
])
def test_simulator_bad_construction(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Simulator(_arm(), **kwargs)
    with pytest.raises(ValueError, match="arm"):
        Simulator({"link1": {}})


@pytest.mark.parametrize("kwargs,match", [
    ({"duration": -1.0}, "duration"), ({"duration": float("nan")}, "duration"),
    ({"bang_bang": "4:100:10"}, "JOINT"), ({"bang_bang": "1:abc:10"}, "bang_bang"),
    ({"bang_bang": "1:100:0"}, "T_HALF_S"), ({"bang_bang": "1:1e6:10"}, "torque_limit"),
    ({"rate": "1:0.001"}, "rate"), ({"rate": "2:0.001:10:5"}, "T_BRAKE_S"), ({"rate": "2:1.0:10"}, "rate_limit"),
    ({"initial_modal": [1.0, 2.0, 3.0]}, "modal values"), ({"bang_bang": "2:10:1", "rate": "2:0.001:1"}, "same joint"),
])
def test_simulate_report_bad_inputs(kwargs, match):
    kw = {"duration": 10.0, **kwargs}
    with pytest.raises(ValueError, match=match):
        simulate_report(_arm(), kw.pop("duration"), **kw, **FAST)
