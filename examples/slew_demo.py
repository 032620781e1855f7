"""A short shoulder slew of the loaded arm through the simulator node, as a robot stack drives it.

The simulator node (``srms_sim``) and a client run in one process and talk over ROS topics and
services: the client sends a rate command on ``joint_commands`` (shoulder 0.5 deg/s for 20 s,
then 0), advances the paused simulator with ``~/step`` and prints ``joint_states`` and
``tip_deflection``. Run: ``python examples/slew_demo.py`` (``make demo`` runs it).
"""
import math
import os
import random
import tempfile

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(random.randint(100, 199)))
os.environ.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="srms_demo_log_"))

import rclpy  # noqa: E402
from geometry_msgs.msg import Vector3Stamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from srms_modal_ros.sim_node import SimNode  # noqa: E402

RATE_DEG_S, T_SLEW, T_END, PUBLISH_HZ = 0.5, 20.0, 40.0, 10.0


def spin_until(executor, done, timeout=20.0):
    import time
    end = time.monotonic() + timeout
    while not done():
        if time.monotonic() > end:
            raise TimeoutError("no answer from the simulator node")
        executor.spin_once(timeout_sec=0.05)


def main():
    rclpy.init()
    executor = SingleThreadedExecutor()
    sim = SimNode(parameter_overrides=[
        Parameter("start_paused", value=True),
        Parameter("publish_rate", value=PUBLISH_HZ),
        Parameter("damping_ratio", value=0.02),
        Parameter("configuration.locked", value=[False, True, True]),  # shoulder brake released
    ])
    client = rclpy.create_node("slew_demo_client")
    latest = {}
    client.create_subscription(JointState, "joint_states", lambda m: latest.__setitem__("js", m), 10)
    client.create_subscription(Vector3Stamped, "tip_deflection", lambda m: latest.__setitem__("tip", m), 10)
    commands = client.create_publisher(JointState, "joint_commands", 10)
    step = client.create_client(Trigger, "/srms_sim/step")
    for node in (sim, client):
        executor.add_node(node)
    try:
        spin_until(executor, lambda: step.service_is_ready() and commands.get_subscription_count() > 0
                   and client.count_publishers("/joint_states") > 0 and client.count_publishers("/tip_deflection") > 0)
        print(f"shoulder rate command {RATE_DEG_S} deg/s for {T_SLEW:g} s, joint 1 unlocked, payload 30 t")
        print(f"{'t [s]':>6} {'theta1 [deg]':>13} {'rate [deg/s]':>13} {'torque [N m]':>13} {'|tip defl.| [mm]':>17}")
        n_steps = int(T_END * PUBLISH_HZ)
        peak_slew = peak_after = 0.0
        for k in range(n_steps):
            t = k / PUBLISH_HZ
            rate = math.radians(RATE_DEG_S) if t < T_SLEW else 0.0
            commands.publish(JointState(name=["shoulder_pitch"], velocity=[rate]))
            for _ in range(3):
                executor.spin_once(timeout_sec=0.0)
            before = latest.get("js")
            fut = step.call_async(Trigger.Request())
            spin_until(executor, fut.done)
            if not fut.result().success:
                raise RuntimeError(f"~/step failed: {fut.result().message}")
            spin_until(executor, lambda: latest.get("js") is not before and "tip" in latest)
            js, tip = latest["js"], latest["tip"].vector
            defl = 1e3 * math.hypot(tip.x, tip.y)
            if t < T_SLEW:
                peak_slew = max(peak_slew, defl)
            else:
                peak_after = max(peak_after, defl)
            if k % int(5 * PUBLISH_HZ) == int(5 * PUBLISH_HZ) - 1:
                ts = js.header.stamp.sec + 1e-9 * js.header.stamp.nanosec
                print(f"{ts:6.1f} {math.degrees(js.position[0]):13.4f} {math.degrees(js.velocity[0]):13.4f} "
                      f"{js.effort[0]:13.1f} {defl:17.3f}")
        print(f"peak tip deflection during the slew {peak_slew:.3f} mm, after it {peak_after:.3f} mm")
    finally:
        executor.shutdown()
        sim.destroy_node()
        client.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
