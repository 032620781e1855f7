"""Shared fixtures for the launch-free ROS tests (helpers in ros_helpers.py).

Isolation: LOCALHOST discovery, a random ROS_DOMAIN_ID and a temporary
ROS_LOG_DIR, set (by importing ros_helpers) before any context is created;
test/run_tests.sh sets them too.
"""
import os
import random

import pytest

from .ros_helpers import Proc, console_script  # also sets the isolation environment

import rclpy  # noqa: E402 -- ROS wheels are part of the test install (no skip)
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402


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


