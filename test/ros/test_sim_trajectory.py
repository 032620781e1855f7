"""srms_sim's ~/arm_shape (the core's deflected outline of the simulated state) and
~/joint_trajectory (trajectory_msgs/JointTrajectory, linear in sim time): in process,
deterministic via ~/step."""
import numpy as np
import pytest
from builtin_interfaces.msg import Duration
from rcl_interfaces.msg import Log
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import MarkerArray

from .ros_helpers import spin_until
from .test_sim_node import LIGHT, Rig, _ns

from srms_modal_ros.sim_node import _default_factory

from srms_core.reduced.profiles import Table
from srms_core.reduced.joints import DriveParams
from srms_core.sim.outline import deflected_outline
from srms_modal_ros.markers import OUTLINE_IDS, marker_angle

RATE, DURATION = 2.0, 60.0
SLOW = [f"publish_rate:={RATE}"]  # ~/step = 0.5 s: 60 s in 120 calls


@pytest.fixture
def rig(context, executor, client_node):
    r = Rig(context, executor, client_node, extra=LIGHT + SLOW + ["configuration.locked:=[false,true,true]",
                                                                   "arm_shape.rate:=1.0"])
    r.shapes, r.traj = [], client_node.create_publisher(JointTrajectory, "/srms_sim/joint_trajectory", 10)
    client_node.create_subscription(MarkerArray, "/srms_sim/arm_shape", r.shapes.append, 100)
    spin_until(executor, lambda: r.traj.get_subscription_count(), what="~/joint_trajectory matched")
    yield r
    executor.remove_node(r.node)
    r.node.destroy_node()


def _traj(names, points, stamp_ns=0):
    msg = JointTrajectory(joint_names=names)
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    for t, pos, *vel in points:
        sec = int(t)
        msg.points.append(JointTrajectoryPoint(positions=pos, velocities=vel[0] if vel else [],
                                               time_from_start=Duration(sec=sec, nanosec=round((t - sec) * 1e9))))
    return msg


def _reference(times, values, t):
    return np.interp(t, times, values)


def test_slew_trajectory_followed_within_the_drive_limits_and_arm_shape_is_the_core_outline(rig):
    """A 0.02 rad shoulder slew in 4 s, then hold: the joint follows the linear reference
    through the position servo (lag of the servo, no overshoot past the drive limits), as
    the core simulator does with the same Table profile, and settles on the target."""
    th0 = rig.node.sim.state().theta[0]
    times, targets = [0.0, 4.0], [th0, th0 + 0.02]
    rig.deliver(lambda: rig.traj.publish(_traj(["shoulder_pitch"], [(4.0, [th0 + 0.02])])),
                counter="trajectories_received")
    assert rig.node.sim.drive_modes[0] == "position"
    core = _default_factory(rig.node.guard.arm, rig.node.guard.values)  # the same simulator, driven directly
    core.set_profile(0, "position", Table(times, targets))
    errors, rates, efforts, vs_core = [], [], [], []
    for _ in range(int(DURATION * RATE)):
        t_ns = rig.run(1)
        core.advance(1.0 / RATE)
        st = rig.states[-1]
        errors.append(st.position[0] - _reference(times, targets, t_ns * 1e-9))
        rates.append(st.velocity[0])
        efforts.append(st.effort[0])
        vs_core.append(st.position[0] - core.state().theta[0])
    limits = DriveParams()
    lag, final = np.abs(errors).max(), abs(errors[-1])
    print(f"slew: largest lag {lag:.2e} rad, final error {final:.2e} rad after {DURATION:g} s, peak rate "
          f"{np.abs(rates).max():.2e} rad/s, peak effort {np.abs(efforts).max():.0f} N m, "
          f"node - core {np.abs(vs_core).max():.1e} rad")
    assert np.abs(vs_core).max() <= 1e-12  # interpolated in sim time exactly as the core's Table (achieved 0)
    assert np.abs(rates).max() <= limits.rate_limit[0]
    assert np.abs(efforts).max() <= limits.torque_limit[0]
    # the position loop (about 0.1 rad/s) trails the 5 mrad/s ramp: achieved lag 0.018 rad, final 6.4e-4 rad
    assert lag <= 0.02 and final < 0.05 * 0.02  # settles within 5 % of the slew
    assert max(m.position[0] for m in rig.states) <= th0 + 0.02 + 1e-6  # no overshoot past the target
    # ~/arm_shape: at 1 Hz of sim time (every other publication), stamped, equal to the core's outline of the state now
    spin_until(rig.ex, lambda: rig.shapes and _ns(rig.shapes[-1].markers[0].header.stamp) == t_ns,
               what="~/arm_shape of the last step")
    stamps = sorted({_ns(m.markers[0].header.stamp) for m in rig.shapes})
    assert np.all(np.diff(stamps[1:]) == 1_000_000_000)
    outline = deflected_outline(rig.node.sim)
    by = {m.id: m for m in rig.shapes[-1].markers}
    assert all(m.ns == "arm_shape" and m.header.frame_id == "srms_base" for m in by.values())
    for name, pts in (("link_1", outline.links[0]), ("link_2", outline.links[1]),
                      ("end_effector", outline.end_effector), ("joints", outline.joints)):
        np.testing.assert_allclose([(p.x, p.y) for p in by[OUTLINE_IDS[name]].points], pts, atol=1e-12)
    payload = by[OUTLINE_IDS["payload"]]
    np.testing.assert_allclose([payload.pose.position.x, payload.pose.position.y], outline.payload, atol=1e-12)
    assert marker_angle(payload) == pytest.approx(outline.payload_angle, abs=1e-12)
    assert np.linalg.norm(outline.payload - deflected_outline(rig.node.sim, scale=0.0).payload) > 1e-5  # bent


def test_malformed_trajectories_rejected_counted_node_alive(rig):
    logs = []
    rig.c.create_subscription(Log, "/rosout", lambda m: logs.append(m) if m.name == "srms_sim" else None, 100)
    nan = float("nan")
    bad = [
        _traj(["shoulder_pitch"], [(2.0, [1.6]), (1.0, [1.7])]),                  # times decrease
        _traj(["shoulder_pitch"], [(1.0, [1.6]), (1.0, [1.7])]),                  # repeated time
        _traj(["shoulder_pitch", "elbow_pitch"], [(1.0, [1.6])]),                 # wrong length
        _traj(["shoulder_pitch"], [(1.0, [1.6], [0.0, 0.0])]),                    # velocities' length
        _traj(["shoulder_pitch"], [(1.0, [nan])]),                                # NaN
        _traj(["gripper"], [(1.0, [0.1])]),                                       # unknown joint
        _traj(["shoulder_pitch", "shoulder_pitch"], [(1.0, [1.6, 1.6])]),         # duplicate
        _traj(["shoulder_pitch"], []),                                            # no points
        _traj([], [(1.0, [])]),                                                   # no names
        _traj(["shoulder_pitch"], [(1.0, [9.0])]),                                # beyond +-2 pi
    ]
    for msg in bad:
        rig.deliver(lambda m=msg: rig.traj.publish(m), counter="trajectories_rejected")
    assert rig.node.diag.stats["trajectories_rejected"] == len(bad) and rig.node.diag.stats["trajectories_received"] == 0
    assert rig.node.sim.drive_modes[0] == "none"  # nothing applied
    spin_until(rig.ex, lambda: any("trajectory rejected" in m.msg for m in logs), what="a warning on /rosout")
    warnings = [m for m in logs if "trajectory rejected" in m.msg]
    assert warnings[0].level == Log.WARN and len(warnings) <= 3  # throttled
    rig.node._publish_diagnostics()
    spin_until(rig.ex, lambda: rig.diags, what="/diagnostics")
    values = {v.key: v.value for v in rig.diags[-1].status[0].values}
    assert values["trajectories_rejected"] == str(len(bad))
    rig.run(3)  # alive; a good one is taken after the bad ones
    th0 = rig.node.sim.state().theta[0]
    rig.deliver(lambda: rig.traj.publish(_traj(["shoulder_pitch"], [(1.0, [th0 + 0.001])])),
                counter="trajectories_received")
    # a later joint_commands message on the same joint replaces the trajectory (last command wins)
    rig.deliver(lambda: rig.cmd.publish(JointState(name=["shoulder_pitch"], velocity=[0.0])))
    assert rig.node.sim.drive_modes[0] == "velocity"


def test_trajectory_for_a_braked_joint_is_kept_warned_and_counted(rig):
    """The elbow's brake is on (configuration.locked [false, true, true]): its trajectory is
    accepted and kept for the release, as a command is, but it cannot move the joint; the node
    says so (a warning naming the joint, trajectories_braked in /diagnostics)."""
    logs = []
    rig.c.create_subscription(Log, "/rosout", lambda m: logs.append(m) if m.name == "srms_sim" else None, 100)
    st0 = rig.node.sim.state()
    rig.deliver(lambda: rig.traj.publish(_traj(["shoulder_pitch", "elbow_pitch"],
                                               [(1.0, [st0.theta[0], st0.theta[1] + 0.01])])),
                counter="trajectories_received")
    assert rig.node.diag.stats["trajectories_braked"] == 1
    assert rig.node.sim.drive_modes[1] == "position"                     # kept for the release
    spin_until(rig.ex, lambda: any("braked" in m.msg for m in logs), what="a warning on /rosout")
    warning = next(m for m in logs if "braked" in m.msg)
    assert warning.level == Log.WARN and "elbow_pitch" in warning.msg and "shoulder_pitch" not in warning.msg
    rig.run(4)                                                           # 2 s: the elbow is held
    assert abs(rig.states[-1].position[1] - st0.theta[1]) < 1e-3 * 0.01
    rig.deliver(lambda: rig.traj.publish(_traj(["shoulder_pitch"], [(1.0, [st0.theta[0]])])),
                counter="trajectories_received")
    assert rig.node.diag.stats["trajectories_braked"] == 1               # a free joint's: not counted
    rig.node._publish_diagnostics()
    spin_until(rig.ex, lambda: rig.diags, what="/diagnostics")
    values = {v.key: v.value for v in rig.diags[-1].status[0].values}
    assert values["trajectories_braked"] == "1" and values["trajectories_received"] == "2"
