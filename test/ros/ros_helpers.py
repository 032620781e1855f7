"""Helpers for the launch-free ROS tests (imported by conftest.py and the tests).

Isolation: LOCALHOST discovery, a random ROS_DOMAIN_ID and a temporary
ROS_LOG_DIR, set before any context is created (test/run_tests.sh sets them
too; these defaults make a bare ``pytest test/ros`` safe as well).
Waiting is always on a condition with a deadline, never a fixed sleep.

Deadlines: every timeout here and in the tests is a nominal figure in seconds that
:func:`scaled` multiplies by the environment variable ``SRMS_TEST_TIME_FACTOR``
(default 1; e.g. 3 on a slow or loaded machine or under a debugger). A deadline only
bounds how long a wait may take before the test fails; no test asserts on wall time.
The first compilation of the numba kernels is done before the first test
(conftest.py's session fixture), so it is not charged to any deadline.
"""
from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import tempfile
import time
from pathlib import Path

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("ROS_DOMAIN_ID", str(random.randint(100, 199)))
os.environ.setdefault("ROS_LOG_DIR", tempfile.mkdtemp(prefix="srms_ros_log_"))
os.environ.setdefault("RCUTILS_LOGGING_USE_STDOUT", "0")


DEADLINE = 20.0  # s (nominal, see scaled), generous upper bound for any single wait (discovery is < 0.5 s here)


def time_factor() -> float:
    """SRMS_TEST_TIME_FACTOR (default 1), a positive number."""
    raw = os.environ.get("SRMS_TEST_TIME_FACTOR", "1")
    try:
        factor = float(raw)
    except ValueError:
        factor = float("nan")
    if not factor > 0 or factor == float("inf"):
        raise ValueError(f"SRMS_TEST_TIME_FACTOR must be a positive number, got {raw!r}")
    return factor


def scaled(seconds: float) -> float:
    """A nominal deadline [s] scaled by SRMS_TEST_TIME_FACTOR."""
    return seconds * time_factor()


def spin_until(executor, predicate, timeout: float = DEADLINE, what: str = "condition"):
    """Spin ``executor`` until ``predicate()`` is true; fail after ``scaled(timeout)`` seconds."""
    timeout = scaled(timeout)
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


def make_node(request_cls, context, executor, *args, **kwargs):
    """Construct a node class in ``context`` and add it to ``executor``."""
    node = request_cls(*args, context=context, **kwargs)
    executor.add_node(node)
    return node


from installed import console_script  # noqa: E402 -- installed executables first (test/installed.py)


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
                self.popen.wait(scaled(timeout))
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait(scaled(5))
        self._fh.close()
        return self.popen.returncode


def run_query(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    """Run the srms-query console script to completion."""
    return subprocess.run(console_script("srms-query", "srms_modal_ros.query") + list(args),
                          capture_output=True, text=True, timeout=scaled(timeout), env=dict(os.environ))
