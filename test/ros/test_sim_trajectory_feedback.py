"""srms_sim's trajectory feedback (issue 21): ~/trajectory_state/{desired,actual,error} while a
~/joint_trajectory runs, the latched ~/trajectory_result (succeeded / aborted / preempted), and the
servo.* gains reaching the core's DriveParams at ~/reset.  In process, deterministic via ~/step."""
import json

import numpy as np
import pytest
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from .ros_helpers import spin_until, trigger
from .test_sim_node import LIGHT, Rig, _ns
from .test_sim_trajectory import SLOW, _traj

from srms_modal_ros.trajectory_feedback import LATCHED


@pytest.fixture
def rig(context, executor, client_node):
    r = Rig(context, executor, client_node, extra=LIGHT + SLOW + ["configuration.locked:=[false,true,true]"])
    r.traj_state = {q: [] for q in ("desired", "actual", "error")}
    for q, box in r.traj_state.items():
        client_node.create_subscription(JointState, f"/srms_sim/trajectory_state/{q}", box.append, 200)
    r.results = []
    client_node.create_subscription(String, "/srms_sim/trajectory_result", lambda m: r.results.append(json.loads(m.data)),
                                    LATCHED)
    from trajectory_msgs.msg import JointTrajectory
    r.traj = client_node.create_publisher(JointTrajectory, "/srms_sim/joint_trajectory", 10)
    spin_until(executor, lambda: r.traj.get_subscription_count(), what="~/joint_trajectory matched")
    yield r
    executor.remove_node(r.node)
    r.node.destroy_node()


def _send(rig, th0, dth=0.02, t=4.0):
    rig.deliver(lambda: rig.traj.publish(_traj(["shoulder_pitch"], [(t, [th0 + dth])])), counter="trajectories_received")


def _result(rig, n):
    spin_until(rig.ex, lambda: len(rig.results) >= n, what=f"{n} trajectory result(s)")
    return rig.results[n - 1]


def test_finished_trajectory_reports_desired_actual_error_then_succeeded(rig):
    th0 = rig.node.sim.state().theta[0]
    _send(rig, th0)
    for k in range(200):
        t_ns = rig.run(1)
        spin_until(rig.ex, lambda: rig.results or (rig.traj_state["error"]
                                                   and _ns(rig.traj_state["error"][-1].header.stamp) == t_ns),
                   what="trajectory state of the step")
        if rig.results:
            break
    res = _result(rig, 1)
    d, a, e = (rig.traj_state[q] for q in ("desired", "actual", "error"))
    assert len(d) == len(a) == len(e) >= 8 and all(m.name == ["shoulder_pitch"] for m in d + a + e)
    states = {_ns(m.header.stamp): m for m in rig.states}
    for md, ma, me in zip(d, a, e):
        t = _ns(md.header.stamp)
        assert _ns(ma.header.stamp) == _ns(me.header.stamp) == t
        ref = np.interp(t * 1e-9, [0.0, 4.0], [th0, th0 + 0.02])     # the core's Table, linear in sim time
        slope = 0.02 / 4.0 if t * 1e-9 < 4.0 else 0.0
        js = states[t]
        assert md.position[0] == pytest.approx(ref, abs=1e-12) and md.velocity[0] == pytest.approx(slope, abs=1e-12)
        assert ma.position[0] == js.position[0] and ma.velocity[0] == js.velocity[0] and ma.effort[0] == js.effort[0]
        assert me.position[0] == pytest.approx(ref - js.position[0], abs=1e-12)
    final = ref - js.position[0]
    print(f"succeeded at t = {res['t']:g} s, final error {final:.3e} rad, largest {max(abs(m.position[0]) for m in e):.3e}")
    assert res["result"] == "succeeded" and res["joints"] == ["shoulder_pitch"]
    assert res["t"] >= 4.0 and abs(final) <= 0.01
    assert res["final_error_rad"] == pytest.approx([final], abs=1e-12)
    n = len(e)
    rig.run(2)                                                         # no longer active: nothing more
    assert len(rig.traj_state["error"]) == n and not rig.node.traj.active


def test_brake_aborts_and_new_trajectory_preempts(rig):
    th0 = rig.node.sim.state().theta[0]
    _send(rig, th0)
    rig.run(2)
    _send(rig, th0, dth=0.01)                                          # replaces the first
    assert _result(rig, 1)["result"] == "preempted"
    rig.run(2)
    assert rig.set("configuration.locked", [True, True, True]).successful
    res = _result(rig, 2)
    assert res["result"] == "aborted" and "brake" in res["reason"]
    assert res["final_error_rad"] == pytest.approx([rig.traj_state["error"][-1].position[0]], abs=1e-15)
    assert rig.set("configuration.locked", [False, True, True]).successful
    _send(rig, th0)
    rig.run(1)
    cmd = rig.c.create_publisher(JointState, "/joint_commands", 10)      # a joint command for its joint preempts too
    spin_until(rig.ex, lambda: cmd.get_subscription_count(), what="joint_commands matched")
    rig.deliver(lambda: cmd.publish(JointState(name=["shoulder_pitch"], velocity=[0.0])))
    assert _result(rig, 3)["result"] == "preempted"
    _send(rig, th0)
    rig.run(1)
    assert trigger(rig.ex, _reset_client(rig)).success                  # ~/reset aborts
    res = _result(rig, 4)
    assert res["result"] == "aborted" and "reset" in res["reason"]


def _reset_client(rig):
    from std_srvs.srv import Trigger
    cli = rig.c.create_client(Trigger, "/srms_sim/reset")
    spin_until(rig.ex, cli.service_is_ready, what="~/reset")
    return cli


def test_servo_gains_reach_the_core_drive_params_at_reset(rig):
    kp, kd, kv = [2.0e5, 5.0e4, 1.0e4], [2.0e6, 8.0e5, 2.0e5], [6.0e6, 3.0e6, 6.0e5]
    for name, value in (("servo.position_kp", kp), ("servo.position_kd", kd), ("servo.rate_gain", kv)):
        assert rig.set(name, value).successful
    assert not rig.set("servo.rate_gain", [1.0, -1.0, 1.0]).successful      # validated: > 0
    assert not rig.set("servo.rate_gain", [1.0, 1.0]).successful            # three entries
    before = rig.node.sim
    np.testing.assert_array_equal(before.drives.params.position_kp, [1.0e5, 4.0e4, 9.0e3])  # at ~/reset only
    res = trigger(rig.ex, _reset_client(rig))
    assert res.success and json.loads(res.message)["rebuilt"]
    spin_until(rig.ex, lambda: rig.node.sim is not before and not rig.node._rebuild.pending, timeout=300,
               what="the rebuild")
    p = rig.node.sim.drives.params
    np.testing.assert_array_equal(p.position_kp, kp)
    np.testing.assert_array_equal(p.position_kd, kd)
    np.testing.assert_array_equal(p.rate_gain, kv)
