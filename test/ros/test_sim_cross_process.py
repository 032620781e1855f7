"""Cross-process: srms_sim_node as a subprocess, commanded over DDS from here, stepped with ~/step."""
import json
import math
import time

from geometry_msgs.msg import Vector3Stamped
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from .ros_helpers import run_query, spin_until, trigger


JOINTS = ["shoulder_pitch", "elbow_pitch", "wrist_pitch"]
PERIOD_NS = 10_000_000


def _ns(stamp):
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def test_velocity_slew_moves_joint_bends_arm_and_decays(spawn, executor, client_node):
    # the elbow slews (shoulder and wrist braked), the Section 5 payload, modal damping 0.5
    node = spawn("srms_sim_node", "srms_modal_ros.sim_node", "--ros-args", "-p", "start_paused:=true",
                 "-p", "configuration.locked:=[true,false,true]", "-p", "damping_ratio:=0.5")
    states, tips = [], []
    client_node.create_subscription(JointState, "/joint_states", states.append, 1000)
    client_node.create_subscription(Vector3Stamped, "/tip_deflection", tips.append, 1000)
    cmd = client_node.create_publisher(JointState, "/joint_commands", 10)
    step_cli = client_node.create_client(Trigger, "/srms_sim/step")
    spin_until(executor, lambda: step_cli.service_is_ready() and cmd.get_subscription_count() > 0,
               what="srms_sim services and joint_commands subscription")

    def step():
        res = trigger(executor, step_cli)
        assert res.success, res.message
        return json.loads(res.message)["sim_time_ns"]

    def latest_state_at(t_ns):
        spin_until(executor, lambda: states and _ns(states[-1].header.stamp) >= t_ns, what="joint_states")
        return states[-1]

    # ~/step advances simulated time by exactly one publish period
    t1 = step()
    t2 = step()
    assert t2 - t1 == PERIOD_NS
    s1 = latest_state_at(t2)
    assert _ns(s1.header.stamp) == t2 and s1.name == JOINTS

    def command_until(velocity, predicate, max_steps=200):
        """Publish the command before each step until the node has visibly taken it."""
        for _ in range(max_steps):
            cmd.publish(JointState(name=["elbow_pitch"], velocity=[velocity]))
            if predicate(latest_state_at(step())):
                return
        raise AssertionError(f"velocity command {velocity} not taken within {max_steps} steps")

    def tip_norm():
        spin_until(executor, lambda: tips and _ns(tips[-1].header.stamp) == _ns(states[-1].header.stamp),
                   what="tip_deflection")
        return math.hypot(tips[-1].vector.x, tips[-1].vector.y)

    theta0 = s1.position[1]
    command_until(0.01, lambda s: s.velocity[1] > 0.001)
    slew = []
    for _ in range(200):  # 2 s slew at 0.01 rad/s
        latest_state_at(step())
        slew.append(tip_norm())
    moving = latest_state_at(0)
    moved = moving.position[1] - theta0
    assert 0.012 < moved < 0.025, moved
    assert moving.velocity[1] > 0.005
    assert max(slew) > 0.01  # the arm bends during the slew [m]
    command_until(0.0, lambda s: abs(s.velocity[1]) < 0.002)
    after = []
    for _ in range(600):  # 6 s after the stop
        latest_state_at(step())
        after.append(tip_norm())
    peak = max(slew + after)
    assert max(after[-100:]) < 0.35 * peak, (peak, max(after[-100:]))
    held = latest_state_at(0).position[1]
    assert abs(held - moving.position[1]) < 0.01
    assert node.alive()
    # srms-query reaches the simulator's parameters and services
    r = run_query("--node", "/srms_sim", "get", "command_interface", "publish_rate")
    assert json.loads(r.stdout) == {"command_interface": "velocity", "publish_rate": 100.0}
    r = run_query("--node", "/srms_sim", "trigger", "step")
    assert r.returncode == 0 and json.loads(r.stdout)["success"] is True
    assert node.stop() == 0, node.output()


def test_sim_runs_in_real_time_with_clock(spawn, executor, client_node):
    from rosgraph_msgs.msg import Clock
    # slow motion (0.5): paced by wall time whatever the machine's speed
    node = spawn("srms_sim_node", "srms_modal_ros.sim_node", "--ros-args", "-p", "real_time_factor:=0.5")
    clocks = []
    client_node.create_subscription(Clock, "/clock", clocks.append, 100)
    spin_until(executor, lambda: len(clocks) > 20, what="/clock")
    w0, c0 = time.monotonic(), _ns(clocks[-1].clock)
    spin_until(executor, lambda: _ns(clocks[-1].clock) - c0 >= 1_000_000_000, what="1 s of simulated time")
    rtf = (_ns(clocks[-1].clock) - c0) * 1e-9 / (time.monotonic() - w0)
    assert 0.35 < rtf < 0.65, rtf
    assert all((_ns(b.clock) - _ns(a.clock)) % PERIOD_NS == 0 for a, b in zip(clocks[:-1], clocks[1:]))
    assert node.stop() == 0, node.output()
