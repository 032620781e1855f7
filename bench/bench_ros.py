"""Benchmark of the ROS layer (cross-process, on loopback, isolated ROS graph).

1. ``~/get_frequencies`` round trip for a cached query vs an empty std_srvs/Trigger
   service in another process, same client and waiting loop, same run (goal <= 2x).
2. srms_sim_node at ``real_time_factor: 0`` publishing every 10 ms and every 100 ms of
   simulated time, at rest and slewing: real-time factor achieved (sim time advanced /
   wall time), from joint_states stamps and /diagnostics (goals >= 30 and >= 200).
3. A 1 kHz joint_commands stream for 60 s at ``real_time_factor: 1``: node memory
   (VmRSS) every 10 s, commands obeyed, joint_states rate and the share of late
   periods (goal <= 1 %).

4. ``srms-query frequencies`` as a user runs it (a new process per call, the modal node
   already up): wall time per call, median (goal <= 0.5 s on an idle machine), against the
   floor of the least client process (rclpy, wait for the service, one call, shut down),
   alternated: both wait for DDS discovery, which is most of either.

Run: ``python bench/bench_ros.py [--calls N] [--stream-seconds S] [--skip-sim] [--query-calls N]``.
"""
from __future__ import annotations

import argparse
import json
import math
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

import numpy as np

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


#: The least a user's own client process can do: start rclpy, wait for the service (discovery),
#: call it once, shut down (no JSON, no argument parsing).
FLOOR = ("import rclpy; from rclpy.executors import SingleThreadedExecutor; from std_srvs.srv import Trigger\n"
         "rclpy.init(); n = rclpy.create_node('bench_floor'); ex = SingleThreadedExecutor(); ex.add_node(n)\n"
         "c = n.create_client(Trigger, '/srms_modal/get_frequencies')\n"
         "while not c.service_is_ready(): ex.spin_once(timeout_sec=0.05)\n"
         "f = c.call_async(Trigger.Request())\n"
         "while not f.done(): ex.spin_once(timeout_sec=0.05)\n"
         "assert f.result().success; ex.shutdown(); n.destroy_node(); rclpy.try_shutdown()\n")


def _wall(argv):
    t = time.perf_counter()
    done = subprocess.run(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=dict(os.environ), timeout=60)
    return time.perf_counter() - t, done


def bench_query(n_calls):
    """Item 4: whole-process srms-query calls, alternated with the rclpy floor process."""
    modal = _start(_script("srms_modal_node", "srms_modal_ros.modal_node"))
    query = _script("srms-query", "srms_modal_ros.query") + ["frequencies"]
    try:
        _wall(query)  # the first call waits for the node's start-up and fills its cache
        t_query, t_floor = [], []
        for _ in range(n_calls):
            dt, done = _wall(query)
            if done.returncode != 0:
                raise RuntimeError(f"srms-query failed: {done.stderr.decode()[-300:]}")
            t_query.append(dt)
            t_floor.append(_wall([sys.executable, "-c", FLOOR])[0])
        mq, mf = statistics.median(t_query), statistics.median(t_floor)
        print(f"[query] {n_calls} calls of `srms-query frequencies`, one process each, modal node up")
        print(f"  srms-query  : median {mq:.3f} s  max {max(t_query):.3f} s  "
              f"(goal <= 0.5 s idle: {'met' if mq <= 0.5 else 'NOT met'})")
        print(f"  rclpy client: median {mf:.3f} s  max {max(t_floor):.3f} s  (the least client: wait, one call)",
              flush=True)
        return {"srms_query_median_s": mq, "srms_query_max_s": max(t_query), "floor_median_s": mf}
    finally:
        _stop(modal)


INTEGRATOR = []  # extra -p arguments for the simulator (--integrator, --rtol)


def _sim_argv(rtf, publish_rate=100.0):
    return _script("srms_sim_node", "srms_modal_ros.sim_node") + [
        "--ros-args", "-p", f"real_time_factor:={rtf}", "-p", f"publish_rate:={publish_rate}",
        "-p", "command_interface:=velocity", "-p", "damping_ratio:=0.05",
        "-p", "configuration.locked:=[true,false,true]"] + INTEGRATOR  # elbow free, Section 5 payload


def _diag_value(diags, key):
    for d in reversed(diags):
        for st in d.status:
            kv = {v.key: v.value for v in st.values}
            if key in kv:
                return kv[key]
    return None


def bench_sim(node, executor, measure_s, stream_s):
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    states, diags = [], []
    node.create_subscription(JointState, "/joint_states", lambda m: states.append(
        (time.monotonic(), m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec, list(m.position))), qos)
    node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
    pub = node.create_publisher(JointState, "/joint_commands", qos)
    out = {}

    # 1. real_time_factor 0: at rest (brakes idle the arm), then slewing the elbow at 0.01 rad/s,
    #    publishing every 10 ms and every 100 ms of simulated time
    for rate in (100.0, 10.0):
        sim = _start(_sim_argv(0.0, rate))
        try:
            states.clear()
            _until(executor, lambda: len(states) > 10 and pub.get_subscription_count() > 0, "sim node")
            for label, velocity in (("at rest", 0.0), ("elbow slewing 0.01 rad/s", 0.01)):
                pub.publish(JointState(name=["elbow_pitch"], velocity=[velocity]))
                t_end = time.monotonic() + 1.0
                while time.monotonic() < t_end:
                    executor.spin_once(timeout_sec=0.05)
                states.clear()
                diags.clear()
                t_end = time.monotonic() + measure_s
                while time.monotonic() < t_end:
                    executor.spin_once(timeout_sec=0.05)
                (w0, s0, _), (w1, s1, _) = states[0], states[-1]
                rtf = (s1 - s0) / (w1 - w0)
                print(f"[sim] real_time_factor 0, {rate:g} Hz publication, {label}: achieved RTF {rtf:.2f} "
                      f"(sim s / wall s over {w1 - w0:.1f} s; /diagnostics {_diag_value(diags, 'real_time_factor_achieved')}, "
                      f"step {_diag_value(diags, 'step_wall_time_us')} us per 10 ms step); joint_states "
                      f"{(len(states) - 1) / (w1 - w0):.0f} msg/s wall", flush=True)
                out[f"rtf0_{rate:g}Hz_{'rest' if velocity == 0 else 'slewing'}"] = rtf
        finally:
            _stop(sim)

    # 2. a 1 kHz velocity command stream at real_time_factor 1
    sim = _start(_sim_argv(1.0))
    try:
        states.clear()
        _until(executor, lambda: len(states) > 10, "joint_states")
        _until(executor, lambda: pub.get_subscription_count() > 0, "joint_commands subscription")
        rss0 = _rss_kib(sim.pid)
        cmd = JointState(name=["shoulder_pitch", "elbow_pitch", "wrist_pitch"], velocity=[0.0, 0.0, 0.0])
        n_sent, t0 = 0, time.monotonic()
        next_t = t0
        states.clear()
        diags.clear()
        rss_trace, next_rss = [], t0 + 10.0
        while time.monotonic() - t0 < stream_s:
            now = time.monotonic()
            if now >= next_rss:
                rss_trace.append(_rss_kib(sim.pid) / 1024)
                next_rss += 10.0
            if now >= next_t:
                cmd.header.stamp = node.get_clock().now().to_msg()
                cmd.velocity = [0.0, 0.01 * math.sin(2 * math.pi * (now - t0) / 20.0), 0.0]
                pub.publish(cmd)
                n_sent += 1
                next_t += 0.001
                if next_t < now - 0.05:  # no burst after a stall
                    next_t = now
            executor.spin_once(timeout_sec=0.0)
            pause = next_t - time.monotonic() - 0.0002
            if pause > 0:
                time.sleep(pause)
        wall = time.monotonic() - t0
        rss1 = _rss_kib(sim.pid)
        _until(executor, lambda: states and time.monotonic() - states[-1][0] < 0.5, "joint_states after")
        sim_span = states[-1][1] - states[0][1]
        elbow = [p[1] for _, _, p in states]
        gaps = np.diff([w for w, _, _ in states])
        late = float(np.mean(gaps > 0.015))          # periods of 10 ms arriving 5 ms late or more
        print(f"[sim] 1 kHz joint_commands stream (elbow velocity 0.01 sin(2 pi t / 20 s) rad/s) for {wall:.0f} s "
              f"at real_time_factor 1: {n_sent / wall:.0f} commands/s sent; {len(states) / wall:.0f} joint_states/s; "
              f"sim time advanced {sim_span:.1f} s (RTF {sim_span / wall:.2f}); elbow range "
              f"{min(elbow):.4f}..{max(elbow):.4f} rad (commanded amplitude {0.01 * 20 / math.pi:.4f} rad about the start)")
        print(f"  node VmRSS before {rss0 / 1024:.1f} MiB, after {rss1 / 1024:.1f} MiB ({(rss1 - rss0) / 1024:+.1f} MiB; "
              f"every 10 s: {', '.join(f'{r:.1f}' for r in rss_trace)}); "
              f"/diagnostics: commands_received {_diag_value(diags, 'commands_received')}, "
              f"rejected {_diag_value(diags, 'commands_rejected')}, overruns {_diag_value(diags, 'overruns')}", flush=True)
        print(f"  joint_states periods late by >= 5 ms: {100 * late:.2f} % (goal <= 1 %)", flush=True)
        out.update({"stream_commands_per_s": n_sent / wall, "stream_rtf": sim_span / wall, "late_fraction": late,
                    "rss_before_kib": rss0, "rss_after_kib": rss1})
    finally:
        _stop(sim)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--calls", type=int, default=2000)
    ap.add_argument("--measure-seconds", type=float, default=10.0)
    ap.add_argument("--stream-seconds", type=float, default=60.0)
    ap.add_argument("--skip-sim", action="store_true")
    ap.add_argument("--skip-services", action="store_true")
    ap.add_argument("--query-calls", type=int, default=20, help="srms-query processes to time (0: skip)")
    ap.add_argument("--integrator", choices=("generalized-alpha", "reference"),
                    help="simulator integrator.method (default: the node's, generalized-alpha)")
    ap.add_argument("--rtol", type=float, help="simulator integrator.rtol (default: the node's, 1e-6)")
    ap.add_argument("--serve-empty", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--json", action="store_true", help="also print the figures as JSON")
    args = ap.parse_args(argv)
    if args.serve_empty:
        return serve_empty()
    if args.integrator:
        INTEGRATOR.extend(["-p", f"integrator.method:={args.integrator}"])
    if args.rtol:
        INTEGRATOR.extend(["-p", f"integrator.rtol:={args.rtol}"])
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    rclpy.init()
    node = rclpy.create_node(f"bench_client_{os.getpid()}")
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        figures = {} if args.skip_services else {"services": bench_services(node, executor, args.calls)}
        if args.query_calls:
            figures["query"] = bench_query(args.query_calls)
        if INTEGRATOR:
            print(f"[sim] simulator options: {' '.join(INTEGRATOR[1::2])}")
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
