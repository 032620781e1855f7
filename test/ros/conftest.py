"""Shared fixtures for the launch-free ROS tests (helpers in ros_helpers.py).

Isolation: LOCALHOST discovery, a random ROS_DOMAIN_ID and a temporary
ROS_LOG_DIR, set (by importing ros_helpers) before any context is created;
test/run_tests.sh sets them too.

Warm-up: the numba kernels of the simulator (the ``fast`` extra) are compiled once per
session before the first test (on a fresh clone about 25 s here, more than a 20 s deadline;
then cached on disk, so the node processes the tests start load them). Deadlines scale with
SRMS_TEST_TIME_FACTOR (ros_helpers.py).
"""
import os
import random
import subprocess
import sys

import pytest

from .ros_helpers import Proc, console_script  # also sets the isolation environment

import rclpy  # noqa: E402 -- ROS wheels are part of the test install (no skip)
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402


#: The warm-up, run in this process and in one started as the nodes are (see warm_simulator_kernels).
WARM_UP = """
import numpy as np
from srms_core import default_model
from srms_modal_ros.rebuild import default_factory
from srms_modal_ros.sim_support import SIM_PARAMS
values = {p.name: p.default for p in SIM_PARAMS}
arm = default_model().with_configuration(locked=(False, True, True))
for adaptive in (True, False):
    sim = default_factory(arm, values | {"integrator.adaptive": adaptive})
    sim.set_commands([(0, "velocity", 0.01)], ramp=0.01)
    sim.advance(0.05, sim.time + 0.01 * np.arange(1, 6))
    sim.advance(0.01)
"""


@pytest.fixture(scope="session", autouse=True)
def warm_simulator_kernels(tmp_path_factory):
    """Compile (or load) the simulator's numba kernels as the nodes use them: the default
    node parameters, a rate command, samples read out in a batch, a fixed-step run.

    numba caches by source file, and under ``colcon test`` this process imports srms_core
    from the source folder while the node processes import the installed copy (installed.py):
    so the warm-up also runs in a child started like a node (no current folder on sys.path,
    ``python -P``, the PYTHONPATH installed.py set). Without it the first node test compiled
    for about 25 s, past its 20 s deadline (colcon check, loaded machine)."""
    exec(WARM_UP, {})
    subprocess.run([sys.executable, "-P", "-c", WARM_UP], cwd=tmp_path_factory.mktemp("warm"), env=os.environ.copy(),
                   check=True, timeout=900, stdout=subprocess.DEVNULL)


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


