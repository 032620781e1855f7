"""Shared fixtures for the launch-free ROS tests.

Isolation: LOCALHOST discovery, a random ROS_DOMAIN_ID and a temporary
ROS_LOG_DIR, set before any context is created (test/run_tests.sh sets them
too; these defaults make a bare ``pytest test/ros`` safe as well).
Waiting is always on a condition with a deadline, never a fixed sleep.
"""
from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(random.randint(100, 199)))
os.environ.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="srms_ros_log_"))
os.environ.setdefault("RCUTILS_LOGGING_USE_STDOUT", "0")

rclpy = pytest.importorskip("rclpy")
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402

DEADLINE = 20.0  # s, generous upper bound for any single wait (discovery is < 0.5 s here)


def spin_until(executor, predicate, timeout: float = DEADLINE, what: str = "condition"):
    """Spin ``executor`` until ``predicate()`` is true; fail after ``timeout`` seconds."""
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            raise AssertionError(f"timed out after {timeout:g} s waiting for {what}")
        executor.spin_once(timeout_sec=0.05)


def call(executor, client, request, timeout: float = DEADLINE):
    """Call a service and wait for the response (never spin_until_future_complete)."""
    spin_until(executor, client.service_is_ready, timeout, f"service {client.srv_name}")
    fut = client.call_async(request)
    spin_until(executor, fut.done, timeout, f"response from {client.srv_name}")
    return fut.result()


def trigger(executor, client, timeout: float = DEADLINE):
    from std_srvs.srv import Trigger
    return call(executor, client, Trigger.Request(), timeout)


def trigger_json(executor, client, timeout: float = DEADLINE) -> dict:
    resp = trigger(executor, client, timeout)
    assert resp.success, resp.message
    return json.loads(resp.message)


@pytest.fixture
def context():
    """A fresh rclpy context per test."""
    ctx = Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


@pytest.fixture
def executor(context):
    ex = SingleThreadedExecutor(context=context)
    yield ex
    ex.shutdown(timeout_sec=1.0)


@pytest.fixture
def client_node(context, executor):
    node = Node(f"test_client_{os.getpid()}_{random.randint(0, 1 << 30)}", context=context)
    executor.add_node(node)
    yield node
    executor.remove_node(node)
    node.destroy_node()


def make_node(request_cls, context, executor, *args, **kwargs):
    """Construct a node class in ``context`` and add it to ``executor``."""
    node = request_cls(*args, context=context, **kwargs)
    executor.add_node(node)
    return node


def console_script(name: str, module: str) -> list[str]:
    """The installed console script next to this interpreter, else ``python -m module``."""
    exe = shutil.which(name, path=str(Path(sys.executable).parent))
    return [exe] if exe else [sys.executable, "-m", module]


class Proc:
    """A node process started with the normal environment (the ROS wheels re-exec
    Python once to set the library path: never drop LD_LIBRARY_PATH or use -S)."""

    def __init__(self, argv, log_dir: Path, name: str):
        self.log = log_dir / f"{name}.log"
        self._fh = open(self.log, "w")
        self.popen = subprocess.Popen(argv, stdout=self._fh, stderr=subprocess.STDOUT, env=dict(os.environ))

    def alive(self) -> bool:
        return self.popen.poll() is None

    def output(self) -> str:
        self._fh.flush()
        return self.log.read_text()

    def stop(self, timeout: float = 10.0) -> int:
        if self.alive():
            self.popen.send_signal(signal.SIGINT)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(5)
        self._fh.close()
        return self.popen.returncode


@pytest.fixture
def spawn(tmp_path):
    """spawn(script, module, *args) -> Proc; every process is stopped (SIGINT) at teardown."""
    procs = []

    def _spawn(script: str, module: str, *args: str) -> Proc:
        p = Proc(console_script(script, module) + list(args), tmp_path, f"{script}_{len(procs)}")
        procs.append(p)
        return p

    yield _spawn
    for p in procs:
        p.stop()


def run_query(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """Run the srms-query console script to completion."""
    return subprocess.run(console_script("srms-query", "srms_modal_ros.query") + list(args),
                          capture_output=True, text=True, timeout=timeout, env=dict(os.environ))
