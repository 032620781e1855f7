"""Benchmark of the ROS layer (cross-process, on loopback, isolated ROS graph).

1. ``~/get_frequencies`` round trip for a cached query vs an empty std_srvs/Trigger
   service in another process, same client and waiting loop, same run (goal <= 2x).
2. srms_sim_node at ``real_time_factor: 0`` with 100 Hz publication: real-time factor
   achieved (sim time advanced / wall time), from joint_states stamps and /diagnostics.
3. A 1 kHz joint_commands stream for 60 s: node memory (VmRSS) before/after, commands
   still obeyed, joint_states rate kept.

Run: ``python bench/bench_ros.py [--calls N] [--stream-seconds S] [--skip-sim]``.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(random.randint(100, 199)))
os.environ.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="srms_bench_log_"))

DEADLINE = 30.0


def _script(name: str, module: str) -> list[str]:
    exe = shutil.which(name, path=str(Path(sys.executable).parent))
    return [exe] if exe else [sys.executable, "-m", module]


def _start(argv):
    return subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=dict(os.environ))


def _stop(p):
    if p.poll() is None:
        p.send_signal(signal.SIGINT)
        try:
            p.wait(10)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait(5)


def _rss_kib(pid: int) -> int:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1])
    return -1


def serve_empty():
    """The baseline server: one node with an empty Trigger service, spun like the nodes."""
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from std_srvs.srv import Trigger
    rclpy.init()
    node = rclpy.create_node("bench_empty")

    def cb(request, response):
        response.success = True
        return response
    node.create_service(Trigger, "~/trigger", cb)
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def _until(executor, pred, what, timeout=DEADLINE):
    end = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > end:
            raise RuntimeError(f"timed out waiting for {what}")
        executor.spin_once(timeout_sec=0.05)


def _latencies(executor, client, n):
    from std_srvs.srv import Trigger
    req = Trigger.Request()
    _until(executor, client.service_is_ready, client.srv_name)
    out = []
    for _ in range(n):
        t = time.perf_counter()
        fut = client.call_async(req)
        while not fut.done():
            executor.spin_once(timeout_sec=0.05)
        out.append(time.perf_counter() - t)
        assert fut.result().success
    return out


def _summary(xs):
    xs = sorted(xs)
    return {"median_ms": 1e3 * statistics.median(xs), "p90_ms": 1e3 * xs[int(0.9 * len(xs))],
            "mean_ms": 1e3 * statistics.fmean(xs)}


def bench_services(node, executor, n_calls):
    from std_srvs.srv import Trigger
    modal = _start(_script("srms_modal_node", "srms_modal_ros.modal_node"))
    empty = _start([sys.executable, __file__, "--serve-empty"])
    try:
        c_modal = node.create_client(Trigger, "/srms_modal/get_frequencies")
        c_empty = node.create_client(Trigger, "/bench_empty/trigger")
        _latencies(executor, c_modal, 20)  # computes once, fills the cache; warms both paths
        _latencies(executor, c_empty, 20)
        lat_m, lat_e = [], []
        for _ in range(10):  # interleaved blocks: both see the same machine load
            lat_m += _latencies(executor, c_modal, n_calls // 10)
            lat_e += _latencies(executor, c_empty, n_calls // 10)
        sm, se = _summary(lat_m), _summary(lat_e)
        print(f"[services] {n_calls} calls each, cross-process, cached ~/get_frequencies vs empty Trigger")
        print(f"  get_frequencies (cached): median {sm['median_ms']:.3f} ms  p90 {sm['p90_ms']:.3f} ms  "
              f"mean {sm['mean_ms']:.3f} ms")
        print(f"  empty Trigger           : median {se['median_ms']:.3f} ms  p90 {se['p90_ms']:.3f} ms  "
              f"mean {se['mean_ms']:.3f} ms")
        ratio = sm["median_ms"] / se["median_ms"]
        print(f"  ratio (median) {ratio:.2f}x  (goal <= 2x: {'met' if ratio <= 2 else 'NOT met'})", flush=True)
        return {"get_frequencies": sm, "empty_trigger": se, "ratio_median": ratio}
    finally:
        _stop(modal)
        _stop(empty)


def bench_sim(node, executor, measure_s, stream_s):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    sim = _start(_script("srms_sim_node", "srms_modal_ros.sim_node") +
                 ["--ros-args", "-p", "real_time_factor:=0.0", "-p", "publish_rate:=100.0",
                  "-p", "command_interface:=velocity", "-p", "damping_ratio:=0.02"])
    try:
        states, diags = [], []
        qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
        node.create_subscription(JointState, "/joint_states",
                                 lambda m: states.append((time.monotonic(), m.header.stamp.sec +
                                                          1e-9 * m.header.stamp.nanosec, list(m.position))), qos)
        node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
        _until(executor, lambda: len(states) > 10, "joint_states")
        states.clear()
        t_end = time.monotonic() + measure_s
        while time.monotonic() < t_end:
            executor.spin_once(timeout_sec=0.05)
        (w0, s0, _), (w1, s1, _) = states[0], states[-1]
        rtf = (s1 - s0) / (w1 - w0)
        rate = (len(states) - 1) / (w1 - w0)
        diag_rtf = None
        for d in reversed(diags):
            for st in d.status:
                kv = {v.key: v.value for v in st.values}
                if "real_time_factor_achieved" in kv:
                    diag_rtf = kv["real_time_factor_achieved"]
                    break
            if diag_rtf:
                break
        print(f"[sim] real_time_factor 0 (as fast as possible), 100 Hz publication of sim time:")
        print(f"  achieved RTF {rtf:.1f} (sim s / wall s over {w1 - w0:.1f} s), /diagnostics says {diag_rtf}; "
              f"joint_states received {rate:.0f} msg/s wall", flush=True)
        out = {"rtf_as_fast_as_possible": rtf, "joint_states_per_wall_s": rate}
        _stop(sim)

        # 1 kHz command stream at real time
        sim2 = _start(_script("srms_sim_node", "srms_modal_ros.sim_node") +
                      ["--ros-args", "-p", "real_time_factor:=1.0", "-p", "publish_rate:=100.0",
                       "-p", "command_interface:=velocity", "-p", "damping_ratio:=0.02"])
        try:
            pub = node.create_publisher(JointState, "/joint_commands", qos)
            states.clear()
            _until(executor, lambda: len(states) > 10 and pub.get_subscription_count() > 0, "sim node")
            rss0 = _rss_kib(sim2.pid)
            cmd = JointState(name=["shoulder_pitch", "elbow_pitch", "wrist_pitch"], velocity=[0.01, -0.01, 0.0])
            n_sent = 0
            t0 = time.monotonic()
            next_t = t0
            states.clear()
            while time.monotonic() - t0 < stream_s:
                now = time.monotonic()
                if now >= next_t:
                    cmd.header.stamp = node.get_clock().now().to_msg()
                    pub.publish(cmd)
                    n_sent += 1
                    next_t += 0.001
                    if next_t < now - 0.05:  # do not burst after a stall
                        next_t = now
                executor.spin_once(timeout_sec=0.0)
                if time.monotonic() < next_t:
                    time.sleep(max(0.0, next_t - time.monotonic() - 0.0002))
            wall = time.monotonic() - t0
            rss1 = _rss_kib(sim2.pid)
            _until(executor, lambda: states and time.monotonic() - states[-1][0] < 0.5, "joint_states after")
            rate = len(states) / wall
            p_first, p_last = states[0][2], states[-1][2]
            moved = [b - a for a, b in zip(p_first, p_last)]
            print(f"[sim] 1 kHz velocity command stream for {wall:.0f} s at real_time_factor 1: "
                  f"{n_sent / wall:.0f} commands/s sent")
            print(f"  node RSS before {rss0 / 1024:.1f} MiB, after {rss1 / 1024:.1f} MiB "
                  f"(delta {(rss1 - rss0) / 1024:+.1f} MiB); joint_states {rate:.0f} msg/s; "
                  f"joint motion over the stream {[round(m, 4) for m in moved]} rad "
                  f"(commanded {[round(0.01 * wall, 4), round(-0.01 * wall, 4), 0.0]})", flush=True)
            out.update({"stream_commands_per_s": n_sent / wall, "rss_before_kib": rss0, "rss_after_kib": rss1,
                        "joint_states_per_s_during_stream": rate})
        finally:
            _stop(sim2)
        return out
    finally:
        _stop(sim)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--measure-seconds", type=float, default=10.0)
    ap.add_argument("--stream-seconds", type=float, default=60.0)
    ap.add_argument("--skip-sim", action="store_true")
    ap.add_argument("--serve-empty", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--json", action="store_true", help="also print the figures as JSON")
    args = ap.parse_args(argv)
    if args.serve_empty:
        return serve_empty()
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    rclpy.init()
    node = rclpy.create_node(f"bench_client_{os.getpid()}")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        figures = {"services": bench_services(node, executor, args.calls)}
        if not args.skip_sim:
            figures["sim"] = bench_sim(node, executor, args.measure_seconds, args.stream_seconds)
        if args.json:
            print(json.dumps(figures, indent=1))
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
