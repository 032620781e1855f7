"""The ``main()`` of both nodes (ros2/examples jazzy pattern), and what guards it.

Bad start-ups end with one line and exit code 2, never a traceback: every
``--params-file`` is read first with the core's bounded YAML reader
(:func:`srms_core.yaml_safe.load_yaml`: missing, binary, non-UTF-8, anchor/alias,
deeply nested or oversized files), rcl's own argument and parameter-file errors are
caught, and so is any failure while the node is built (invalid overrides: the
parameter and its allowed range).

A second node with the same fully qualified name is detected on the hidden latched
topic ``~/_instance`` (pid, host and start time of each instance): the one started
later prints one line and exits with code 2, the earlier one logs a warning and goes
on, so services and topics are not served twice.
"""
from __future__ import annotations

import json
import os
import socket
import sys
import time

import rclpy
from rclpy.executors import ExternalShutdownException

__all__ = ["spin_node", "params_files", "InstanceGuard", "DuplicateNode"]


class DuplicateNode(Exception):
    """This node was started after another one with the same fully qualified name."""


def params_files(args) -> list[str]:
    """The files given with ``--params-file`` inside ``--ros-args`` sections of ``args``."""
    out, in_ros = [], False
    args = list(args)
    for i, a in enumerate(args):
        if a == "--ros-args":
            in_ros = True
        elif a == "--":
            in_ros = False
        elif in_ros and a == "--params-file" and i + 1 < len(args):
            out.append(args[i + 1])
        elif in_ros and a.startswith("--params-file="):
            out.append(a.split("=", 1)[1])
    return out


def _check_params_files(args) -> None:
    from srms_core.yaml_safe import load_yaml
    for path in params_files(args):
        doc = load_yaml(path, "--params-file")
        if not isinstance(doc, dict):
            raise ValueError(f"--params-file {path}: expected a mapping of node names at top level")


def _rcl_reason(e: Exception) -> str:
    """rcl's error text without its source locations (', at /project/src/...')."""
    text = " ".join(str(e).split())
    return text.split(", at /")[0][:300]


def _init_quietly(args) -> None:
    """rclpy.init(args); an rcl error (bad --ros-args, a params file rcl cannot parse, e.g.
    a list of mixed types) is a ValueError with rcl's reason. What rcl writes to the
    standard streams meanwhile (its own "[ERROR] [rcl]: Failed to parse global
    arguments" line) is held back and dropped on failure, written out on success."""
    import tempfile
    try:
        for stream in (sys.stdout, sys.stderr):
            stream.flush()
        held = {fd: (os.dup(fd), tempfile.TemporaryFile()) for fd in (1, 2)}
    except (OSError, ValueError, AttributeError):  # no real standard streams: no holding back
        held = {}
    for fd, (_, tmp) in held.items():
        os.dup2(tmp.fileno(), fd)
    error = None
    try:
        rclpy.init(args=args)
    except Exception as e:  # noqa: BLE001 -- rclpy's RCLError
        error = e
    finally:
        for fd, (keep, _) in held.items():
            os.dup2(keep, fd)
            os.close(keep)
    for fd, (_, tmp) in held.items():
        if error is None:
            tmp.seek(0)
            data = tmp.read()
            if data:
                os.write(fd, data)
        tmp.close()
    if error is not None:
        raise ValueError(f"invalid ROS arguments: {_rcl_reason(error)}")


class InstanceGuard:
    """Publishes this instance on the latched hidden topic ``~/_instance`` and compares
    it with every other instance of the same name seen there.

    Parameters
    ----------
    node : rclpy.node.Node
    label : str
        Name used in the message, e.g. ``'srms_sim'``.
    """

    def __init__(self, node, label: str):
        from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String
        self.node, self.label = node, label
        self.me = {"pid": os.getpid(), "host": socket.gethostname(), "start_ns": time.time_ns()}
        qos = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                         reliability=ReliabilityPolicy.RELIABLE)
        self._pub = node.create_publisher(String, "~/_instance", qos)
        self._sub = node.create_subscription(String, "~/_instance", self._on_instance, qos)
        self._pub.publish(String(data=json.dumps(self.me)))

    @staticmethod
    def _key(d):
        return (int(d["start_ns"]), str(d["host"]), int(d["pid"]))

    def _on_instance(self, msg):
        try:
            other = json.loads(msg.data)
            key = self._key(other)
        except (ValueError, TypeError, KeyError):
            self.node.get_logger().warning("ignored a malformed message on ~/_instance",
                                           throttle_duration_sec=10.0)
            return
        if key == self._key(self.me):
            return
        name = self.node.get_fully_qualified_name()
        if key < self._key(self.me):
            raise DuplicateNode(f"another node named {name} is already running (pid {other['pid']} on "
                                f"{other['host']}); exiting so that its services and topics are not doubled")
        self.node.get_logger().warning(
            f"a second node named {name} was started (pid {other['pid']} on {other['host']}); "
            "it exits, this one goes on", throttle_duration_sec=10.0)


def spin_node(factory, label: str, args=None) -> None:
    """Init, build the node with ``factory()``, spin until shutdown, clean up.

    Bad start-ups (unreadable or hostile ``--params-file``, rcl argument errors,
    invalid ``-p`` overrides, a failure while building the node) and a second node of
    the same name print one line ``label: reason`` and exit with code 2.
    """
    argv = sys.argv if args is None else args
    node = None
    try:
        _check_params_files(argv)
        _init_quietly(args)
        try:
            node = factory()
        except ValueError:
            raise
        except Exception as e:  # noqa: BLE001 -- a start-up failure is one line, not a traceback
            raise ValueError(f"start-up failed: {type(e).__name__}: {_rcl_reason(e)}") from None
        InstanceGuard(node, label)
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, DuplicateNode) as e:
        print(f"{label}: {' '.join(str(e).split())}", file=sys.stderr, flush=True)
        raise SystemExit(2)
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
