"""In-process tests of the srms_sim node (fresh context per test; deterministic via ~/step)."""
import json
import threading

import numpy as np
import pytest
import scipy.integrate
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Vector3Stamped
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger

from .ros_helpers import DEADLINE, call, scaled, spin_until, trigger

from srms_core.reduced.joints import DriveParams
from srms_modal_ros.sim_node import SimNode, _default_factory  # noqa: E402

JOINTS = ["shoulder_pitch", "elbow_pitch", "wrist_pitch"]
LIGHT = ["payload.mass:=1000.0", "payload.inertia:=10000.0"]  # a 1 t payload: joints respond within ~1 s


def _ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class Rig:
    """A paused sim node and a client in one executor, with recorders."""

    def __init__(self, context, executor, client_node, extra=(), factory=_default_factory):
        args = ["--ros-args", "-p", "start_paused:=true"] + [a for kv in extra for a in ("-p", kv)]
        self.node = SimNode(simulator_factory=factory, context=context, cli_args=args)
        executor.add_node(self.node)
        self.ex, self.c = executor, client_node
        self.states, self.tips, self.modal, self.clock, self.diags = [], [], [], [], []
        c = client_node
        c.create_subscription(JointState, "/joint_states", self.states.append, 100)
        c.create_subscription(Vector3Stamped, "/tip_deflection", self.tips.append, 100)
        c.create_subscription(Float64MultiArray, "/srms_sim/modal_state", self.modal.append, 100)
        c.create_subscription(Clock, "/clock", self.clock.append, 100)
        c.create_subscription(DiagnosticArray, "/diagnostics", self.diags.append, 10)
        self.cmd = c.create_publisher(JointState, "/joint_commands", 10)
        self.arr = c.create_publisher(Float64MultiArray, "/srms_sim/commands", 10)
        self.step_cli = c.create_client(Trigger, "/srms_sim/step")
        self.reset_cli = c.create_client(Trigger, "/srms_sim/reset")
        self.pause_cli = c.create_client(SetBool, "/srms_sim/pause")
        self.param_cli = c.create_client(SetParameters, "/srms_sim/set_parameters")
        spin_until(executor, lambda: self.cmd.get_subscription_count() and self.arr.get_subscription_count() and
                   self.step_cli.service_is_ready(), what="sim node matched")

    def step(self, n=1):
        for _ in range(n):
            res = trigger(self.ex, self.step_cli)
            assert res.success, res.message
        return json.loads(res.message)

    def settle(self, t_ns):
        """Wait for joint_states and tip_deflection stamped ``t_ns``."""
        spin_until(self.ex, lambda: self.states and _ns(self.states[-1].header.stamp) == t_ns and
                   self.tips and _ns(self.tips[-1].header.stamp) == t_ns, what=f"messages stamped {t_ns} ns")

    def run(self, n):
        """n steps, then wait for their messages; returns the sim time [ns]."""
        t = self.step(n)["sim_time_ns"]
        self.settle(t)
        return t

    def set(self, name, value):
        req = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
        return call(self.ex, self.param_cli, req).results[0]

    def deliver(self, publish, counter="commands_received"):
        """Publish until the node has taken the message (counted), with a deadline."""
        before = self.node.diag.stats[counter]
        publish()
        spin_until(self.ex, lambda: self.node.diag.stats[counter] > before, what=f"{counter} to increase")


@pytest.fixture
def rig(context, executor, client_node):
    r = Rig(context, executor, client_node, extra=LIGHT + ["configuration.locked:=[false,true,false]",
                                                            "damping_ratio:=0.05"])
    yield r
    executor.remove_node(r.node)
    r.node.destroy_node()


def test_step_advances_exactly_one_period_and_refuses_while_running(rig):
    t0 = rig.run(1)
    out = rig.step()
    assert out["sim_time_ns"] == t0 + 10_000_000
    rig.settle(out["sim_time_ns"])
    assert [_ns(m.header.stamp) for m in rig.states][-2:] == [t0, t0 + 10_000_000]
    spin_until(rig.ex, lambda: rig.clock and _ns(rig.clock[-1].clock) == out["sim_time_ns"], what="/clock")
    assert rig.states[-1].name == JOINTS and len(rig.states[-1].effort) == 3
    res = call(rig.ex, rig.pause_cli, SetBool.Request(data=False))
    assert res.success and res.message == "running"
    res = trigger(rig.ex, rig.step_cli)
    assert not res.success and "not paused" in res.message
    assert call(rig.ex, rig.pause_cli, SetBool.Request(data=True)).message == "paused"


def test_velocity_command_moves_joint_and_bends_the_arm(context, executor, client_node):
    """A rate command by name (elbow 0, shoulder 0.02 rad/s): every published value is what
    the core simulator gives for the same command, the shoulder's rate obeys the rate servo
    with its documented gain, its angle lags by the servo's integral, the braked elbow holds."""
    seen = {}

    def factory(arm, values):
        seen["arm"], seen["values"] = arm, dict(values)
        return _default_factory(arm, values)
    rig = Rig(context, executor, client_node, factory=factory,
              extra=LIGHT + ["configuration.locked:=[false,true,false]", "damping_ratio:=0.05"])
    try:
        rig.deliver(lambda: rig.cmd.publish(JointState(name=["elbow_pitch", "shoulder_pitch"],
                                                       velocity=[0.0, 0.02])))
        rig.run(100)  # 1 s
        last = rig.states[-1]
        m = rig.modal[-1]
        tips = [(t.vector.x, t.vector.y) for t in rig.tips]
    finally:
        executor.remove_node(rig.node)
        rig.node.destroy_node()
    sim = _default_factory(seen["arm"], seen["values"])
    sim.set_commands([(1, "velocity", 0.0), (0, "velocity", 0.02)], ramp=0.01)
    core = [sim.state()]
    for _ in range(100):
        sim.advance(0.01)
        core.append(sim.state())
    st = core[-1]
    got = np.array(last.position + last.velocity + last.effort)
    ref = np.concatenate([st.theta, st.theta_dot, st.effort])
    assert np.max(np.abs(got - ref) / np.maximum(np.abs(ref), 1e-9)) <= 1e-12
    # the published rate obeys the rate servo, tau = Kv (0.02 - theta'), with the documented gain
    # and the effort less the released joint's residual spring (achieved: to rounding)
    kv, lam_u = DriveParams().rate_gain[0], seen["arm"].values["joints.unlocked_stiffness"][0]
    drive = last.effort[0] + lam_u * (last.position[0] - seen["arm"].theta[0])
    assert abs(drive) < 0.9 * DriveParams().torque_limit[0]          # within the linear range
    assert last.velocity[0] == pytest.approx(0.02 - drive / kv, rel=1e-12, abs=1e-15)
    # the angle lags 0.02 rad/s x 1 s by the servo's integral of tau / Kv (trapezoid on the
    # 10 ms states; achieved 7.4e-4), about 3 % (the torque-limited start, the elastic arm)
    taus = [s.effort[0] + lam_u * (s.theta[0] - seen["arm"].theta[0]) for s in core]
    theta0 = seen["arm"].theta                                        # the angles at t = 0
    moved = last.position[0] - theta0[0]
    assert moved == pytest.approx(0.02 - scipy.integrate.trapezoid(taus, dx=0.01) / kv, rel=3e-3)
    assert 0.01 * 0.02 < 0.02 - moved < 0.05 * 0.02                   # the lag: achieved 2.9 %
    assert abs(last.position[1] - theta0[1]) < 0.03 * moved           # elbow braked (achieved 1.3e-2)
    assert max(abs(x) + abs(y) for x, y in tips) > 0.0
    k = m.layout.dim[1].size
    assert m.layout.dim[0].label == "eta,eta_dot" and len(m.data) == 2 * k
    assert len(m.layout.dim[1].label.split(",")) == k


def test_array_commands_in_joints_order(rig):
    rig.deliver(lambda: rig.arr.publish(Float64MultiArray(data=[0.0, 0.0, -0.03])))
    rig.run(50)
    assert rig.states[-1].position[2] < rig.states[0].position[2] - 0.003


def test_bad_commands_rejected_node_keeps_running(rig):
    from rcl_interfaces.msg import Log
    logs = []
    rig.c.create_subscription(Log, "/rosout", lambda m: logs.append(m) if m.name == "srms_sim" else None, 100)
    bad_joint_states = [
        JointState(name=["shoulder_pitch"], velocity=[float("nan")]),
        JointState(name=["shoulder_pitch"], velocity=[float("inf")]),
        JointState(name=["shoulder_pitch", "elbow_pitch"], velocity=[0.1]),
        JointState(name=["shoulder_pitch"], effort=[5.0]),  # velocity interface: no velocity field
        JointState(name=["no_such_joint"], velocity=[0.1]),
        JointState(name=["shoulder_pitch", "shoulder_pitch"], velocity=[0.01, 0.02]),
        JointState(name=["shoulder_pitch", "wrist_pitch"], velocity=[0.01, 1.0]),  # beyond the rate limit
        JointState(name=["elbow_pitch", "not_ours"], velocity=[0.02, float("nan")]),  # non-finite anywhere
    ]
    for msg in bad_joint_states:
        rig.deliver(lambda m=msg: rig.cmd.publish(m), counter="commands_rejected")
    for data in ([0.1, 0.2], [0.1, 0.2, 0.3, 0.4], [float("nan"), 0.0, 0.0], []):
        rig.deliver(lambda d=data: rig.arr.publish(Float64MultiArray(data=d)), counter="commands_rejected")
    assert rig.node.diag.stats["commands_received"] == 0
    assert rig.node.diag.stats["commands_rejected"] == 12
    spin_until(rig.ex, lambda: any("command rejected" in m.msg for m in logs), what="a warning on /rosout")
    warnings = [m for m in logs if "command rejected" in m.msg]
    assert warnings[0].level == Log.WARN and len(warnings) <= 3  # throttled: at most one a second
    rig.run(5)
    assert rig.states[-1].position == pytest.approx(rig.states[0].position, abs=1e-9)
    # a mixed message: ours is applied, a foreign joint is ignored
    rig.deliver(lambda: rig.cmd.publish(JointState(name=["gripper", "wrist_pitch"], velocity=[1.0, 0.01])))
    assert rig.node.sim.drive_modes[0] == "none"  # all or nothing: the rejected messages changed nothing
    assert rig.node.sim.drive_setpoints[2] == 0.01


def test_invalid_parameters_rejected_and_brakes_act_at_once(rig):
    for name, value, word in [("publish_rate", 300.0, "whole number"), ("joints", ["a", "b"], "joints"),
                              ("real_time_factor", -1.0, "real_time_factor"), ("command_interface", "torque", "one of"),
                              ("integration_step", 0.003, "whole number"), ("payload.mass", 0.0, "payload.mass"),
                              ("configuration.locked", [True, False], "configuration.locked")]:
        res = rig.set(name, value)
        assert not res.successful and word in res.reason, (name, res.reason)
    rig.deliver(lambda: rig.cmd.publish(JointState(name=JOINTS, velocity=[0.03, 0.0, 0.0])))
    rig.run(20)
    assert abs(rig.states[-1].effort[0]) > 0.0  # the rate servo drives joint 1
    assert rig.set("configuration.locked", [True, True, False]).successful  # brake on joint 1, at once
    assert rig.node.sim.locked == (True, True, False)
    rig.run(10)
    sim = rig.node.sim
    assert sim.drive_torques()[0] == 0.0  # drive idle
    assert sim.drive_modes[0] == "velocity"  # its command is kept for the release
    assert rig.set("publish_rate", 50.0).successful
    t0 = rig.step()["sim_time_ns"]
    assert rig.step()["sim_time_ns"] - t0 == 20_000_000


def test_reset_rebuild_calls_during_reset_fail_then_work(context, executor, client_node):
    gate = threading.Event()

    def slow_factory(arm, values):
        sim = _default_factory(arm, values)
        if values["damping_ratio"] == 0.1:
            gate.wait(scaled(DEADLINE))
        return sim
    r = Rig(context, executor, client_node, factory=slow_factory,
            extra=LIGHT + ["configuration.locked:=[false,true,false]"])
    try:
        r.deliver(lambda: r.cmd.publish(JointState(name=JOINTS, velocity=[0.02, 0.0, 0.0])))
        r.step(20)
        res = trigger(executor, r.reset_cli)
        assert res.success and json.loads(res.message) == {"sim_time_s": 0.0, "rebuilt": False}
        assert r.set("damping_ratio", 0.1).successful
        res = trigger(executor, r.reset_cli)
        assert res.success and json.loads(res.message)["rebuilt"] is True
        for cli, req in ((r.step_cli, Trigger.Request()), (r.reset_cli, Trigger.Request()),
                         (r.pause_cli, SetBool.Request(data=False))):
            res = call(executor, cli, req)
            assert not res.success and "reset in progress" in res.message
        r.deliver(lambda: r.cmd.publish(JointState(name=JOINTS, velocity=[0.02, 0.0, 0.0])),
                  counter="commands_rejected")
        gate.set()
        spin_until(executor, lambda: not r.node._rebuild.pending, what="rebuild to finish")
        out = r.step()
        assert out["sim_time_ns"] == 10_000_000
    finally:
        gate.set()
        executor.remove_node(r.node)
        r.node.destroy_node()


def test_diagnostics_and_clock_ownership(context, executor, client_node):
    r = Rig(context, executor, client_node, extra=["diagnostics_period:=0.1", "use_sim_time:=true"])
    try:
        spin_until(executor, lambda: r.diags, what="/diagnostics")
        values = {v.key: v.value for v in r.diags[-1].status[0].values}
        for key in ("sim_time_s", "step_wall_time_us", "real_time_factor_achieved", "energy_J",
                    "energy_drift_relative", "commands_rejected", "pending_reset"):
            assert key in values
        r.run(3)
        assert not r.clock  # use_sim_time true: another node owns /clock
    finally:
        executor.remove_node(r.node)
        r.node.destroy_node()


def test_integration_failure_pauses_reports_and_reset_recovers(context, executor, client_node):
    sims = []

    def factory(arm, values):
        sim = _default_factory(arm, values)
        real = sim.advance

        def advance(dt, *a, **k):
            if getattr(sim, "fail", False):
                raise RuntimeError("integration failed (test)")
            return real(dt, *a, **k)
        sim.advance = advance
        sims.append(sim)
        return sim
    r = Rig(context, executor, client_node, factory=factory, extra=["diagnostics_period:=0.1"])
    try:
        r.step(2)
        sims[-1].fail = True
        res = trigger(executor, r.step_cli)
        assert not res.success and "integration failed" in res.message
        res = call(executor, r.pause_cli, SetBool.Request(data=False))
        assert not res.success and "~/reset" in res.message
        spin_until(executor, lambda: r.diags and r.diags[-1].status[0].level == b"\x02", what="ERROR diagnostics")
        sims[-1].fail = False
        assert trigger(executor, r.reset_cli).success
        assert r.step()["sim_time_ns"] == 10_000_000
    finally:
        executor.remove_node(r.node)
        r.node.destroy_node()


def test_step_output_equals_the_core_simulator(context, executor, client_node):
    """~/step publishes what srms_core.sim.simulator.Simulator computes for the same commands
    at the same times (the node only translates)."""
    seen = {}

    def factory(arm, values):
        seen["arm"], seen["values"] = arm, dict(values)
        return _default_factory(arm, values)

    r = Rig(context, executor, client_node, extra=LIGHT + ["configuration.locked:=[false,true,true]"],
            factory=factory)
    try:
        r.run(1)
        r.deliver(lambda: r.cmd.publish(JointState(name=["shoulder_pitch"], effort=[0.0], velocity=[0.02])))
        r.run(40)
        got = np.array(r.states[-1].position + r.states[-1].velocity + r.states[-1].effort)
        tip = np.array([r.tips[-1].vector.x, r.tips[-1].vector.y])
    finally:
        executor.remove_node(r.node)
        r.node.destroy_node()
    sim = _default_factory(seen["arm"], seen["values"])
    sim.advance(0.01)
    sim.set_commands([(0, "velocity", 0.02)], ramp=0.01)
    for _ in range(40):
        sim.advance(0.01)
    st = sim.state()
    ref = np.concatenate([st.theta, st.theta_dot, st.effort])
    assert np.max(np.abs(got - ref) / np.maximum(np.abs(ref), 1e-9)) <= 1e-12
    assert np.max(np.abs(tip - st.tip_deflection[:2])) <= 1e-12 * np.max(np.abs(st.tip_deflection))
    assert abs(st.theta_dot[0]) > 1e-3                              # it moved


def _recording_factory(seen, calls):
    """A factory whose simulators record every advance(dt, sample_times) call in ``calls``."""
    def factory(arm, values):
        seen["arm"], seen["values"] = arm, dict(values)
        sim = _default_factory(arm, values)
        real = sim.advance

        def advance(dt, sample_times=None):
            calls.append((dt, None if sample_times is None else np.array(sample_times, dtype=float)))
            return real(dt, sample_times)
        sim.advance = advance
        return sim
    return factory


def _state_row(st):
    return np.concatenate([st.theta, st.theta_dot, st.effort])


@pytest.mark.parametrize("periods", [0, 5], ids=["adaptive_batches", "fixed_batches"])
def test_free_run_publishes_every_period_what_the_core_computes(context, executor, client_node, periods):
    """real_time_factor 0: periods are integrated in batches (one core call, samples
    read out together), yet every publish period gets its joint_states, stamped at
    the period, equal to the core simulator given the same calls (to rounding, whatever
    the batches, which with free_run.periods 0 follow the wall time); with
    free_run.periods 5 the batches are fixed, and so are the steps and the results."""
    seen, calls = {}, []
    r = Rig(context, executor, client_node, factory=_recording_factory(seen, calls),
            extra=LIGHT + ["configuration.locked:=[false,true,true]", "real_time_factor:=0.0",
                           f"free_run.periods:={periods}"])
    try:
        r.run(1)
        r.deliver(lambda: r.cmd.publish(JointState(name=["shoulder_pitch"], effort=[0.0], velocity=[0.02])))
        t_cmd = _ns(r.states[-1].header.stamp)
        published, publish = [], r.node._pubs.joint_states.publish
        r.node._pubs.joint_states.publish = lambda m: (published.append(
            (_ns(m.header.stamp), np.array(list(m.position) + list(m.velocity) + list(m.effort)))), publish(m))
        assert call(r.ex, r.pause_cli, SetBool.Request(data=False)).message == "running"
        spin_until(r.ex, lambda: r.node.t_ns >= t_cmd + 2_000_000_000, what="2 s of simulated time")
        assert call(r.ex, r.pause_cli, SetBool.Request(data=True)).message == "paused"
        spin_until(r.ex, lambda: _ns(r.states[-1].header.stamp) == r.node.t_ns, what="the last joint_states")
    finally:
        executor.remove_node(r.node)
        r.node.destroy_node()
    # every period published, in order; a subscriber in the same single-threaded executor takes
    # one message per turn, so it receives a subset, as published
    stamps = [t for t, _ in published]
    assert stamps == list(range(t_cmd + 10_000_000, r.node.t_ns + 1, 10_000_000))
    got = dict(published)
    received = [(_ns(m.header.stamp), np.array(m.position + m.velocity + m.effort)) for m in r.states]
    received = [(t, v) for t, v in received if t > t_cmd]
    assert len(received) >= 20 and all(np.array_equal(v, got[t]) for t, v in received)
    # the calls: ~/step's period, then batches of whole periods, a sample at each period's end
    assert calls[0][1] is None and all(te is not None for _, te in calls[1:])
    sampled = np.concatenate([te for _, te in calls[1:]])
    assert np.round(sampled * 1e9).astype(int).tolist() == stamps
    for dt, te in calls[1:]:
        assert dt == pytest.approx(te[-1] - te[0] + 0.01, abs=1e-12)
    sizes = [len(te) for _, te in calls[1:]]
    if periods:
        assert sizes == [periods] * len(sizes)               # fixed: independent of wall time
    # the node's messages are the core's states given the same calls (the node only translates)
    sim = _default_factory(seen["arm"], seen["values"])
    replay = {}
    for k, (dt, te) in enumerate(calls):
        if k == 1:
            sim.set_commands([(0, "velocity", 0.02)], ramp=0.01)
        out = sim.advance(dt, te)
        replay.update({} if te is None else {round(t * 1e9): _state_row(st) for t, st in zip(te, out)})
    ref = np.array([replay[t] for t in stamps])
    gots = np.array([got[t] for t in stamps])
    assert np.max(np.abs(gots - ref) / np.maximum(np.abs(ref), 1e-9)) <= 1e-12
    assert abs(ref[-1, 3]) > 1e-3                                    # it moved
    if not periods:
        return
    # fixed batches against the core advanced period by period over the first 2 s: the batches
    # take other integrator steps (up to integrator.max_step, the periods' states interpolated
    # between them), so they agree to the integration tolerance, per quantity against its range;
    # with fixed batches the figures are fixed too (the batch patterns wall time chose before
    # free_run.periods, run on past 2 s: up to 1.5e-3 of the locked elbow's rate, which carries the
    # joint-spring modes above the cut-off that the error control leaves unresolved)
    first = stamps[:200]
    sim = _default_factory(seen["arm"], seen["values"])
    sim.advance(0.01)
    sim.set_commands([(0, "velocity", 0.02)], ramp=0.01)
    refs = []
    for _ in first:
        sim.advance(0.01)
        refs.append(_state_row(sim.state()))
    refs, gots = np.array(refs), np.array([got[t] for t in first])
    worst = np.max(np.abs(gots - refs) / (np.ptp(refs, axis=0) + 1e-12), axis=0)
    # achieved: angles and efforts 2.0e-8 .. 4.5e-5; rates 4.5e-5 shoulder, 1.2e-2 elbow, 1.1e-3 wrist
    # (the locked joints' rates are their joint-spring vibration, of small range). A lone sample
    # no longer cuts the step it lies in (it gets a side step: srms_core.sim.stepping), so the
    # batches' steps differ from the period-by-period calls' steps, which end at every period
    # (before that change they agreed to 1e-13: both cut their steps at every period)
    assert np.all(worst[[0, 1, 2, 6, 7, 8]] <= 1e-4), worst
    assert np.all(worst[[3, 4, 5]] <= 3e-2), worst


def test_reset_after_an_arm_parameter_change_rebuilds_the_model(context, executor, client_node):
    """payload.mass 1 t -> 2 t acts at ~/reset: the model is rebuilt (pending_reset until
    then), and after it ~/step gives what the core gives for the 2 t arm, not the 1 t one."""
    seen = []

    def factory(arm, values):
        seen.append((arm, dict(values)))
        return _default_factory(arm, values)
    r = Rig(context, executor, client_node, factory=factory, extra=LIGHT + ["configuration.locked:=[false,true,true]"])
    try:
        assert r.set("payload.mass", 2000.0).successful
        assert r.node.sim.arm.values["payload.mass"] == 1000.0                 # not at the set
        r.node._publish_diagnostics()
        spin_until(executor, lambda: r.diags, what="/diagnostics")
        assert {v.key: v.value for v in r.diags[-1].status[0].values}["pending_reset"] == "True"
        res = trigger(executor, r.reset_cli)
        assert res.success and json.loads(res.message)["rebuilt"] is True
        spin_until(executor, lambda: not r.node._rebuild.pending and r.step_cli.service_is_ready(),
                   what="the rebuild")
        r.step()                                                               # takes the finished rebuild
        assert len(seen) == 2 and seen[1][0].values["payload.mass"] == 2000.0
        assert r.node.sim.arm.values["payload.mass"] == 2000.0
        r.deliver(lambda: r.cmd.publish(JointState(name=["shoulder_pitch"], velocity=[0.02])))
        t = r.run(50)
        got = np.array(r.states[-1].position + r.states[-1].velocity + r.states[-1].effort)
        assert _ns(r.states[-1].header.stamp) == t == 510_000_000
    finally:
        executor.remove_node(r.node)
        r.node.destroy_node()
    refs = []
    for arm, values in (seen[1], seen[0]):                                     # 2 t, then 1 t
        sim = _default_factory(arm, values)
        sim.advance(0.01)
        sim.set_commands([(0, "velocity", 0.02)], ramp=0.01)
        for _ in range(50):
            sim.advance(0.01)                                                  # the node's calls
        refs.append(np.concatenate([sim.state().theta, sim.state().theta_dot, sim.state().effort]))
    heavy, light = refs
    assert np.max(np.abs(got - heavy) / np.maximum(np.abs(heavy), 1e-9)) <= 1e-9
    assert np.max(np.abs(got - light) / np.maximum(np.abs(light), 1e-9)) > 1e-3  # the old model differs
