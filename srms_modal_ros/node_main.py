"""The ``main()`` of both nodes (ros2/examples jazzy pattern), their console scripts,
and what guards them.

* start-up: bad start-ups end with one line ``label: reason`` and exit code 2, never a
  traceback: every ``--params-file`` is read first with the core's bounded YAML reader
  (:func:`srms_core.model.yaml_reader.load_yaml`: missing, binary, non-UTF-8, anchor/alias,
  deeply nested or oversized files), rcl's own argument and parameter-file errors are
  caught, and so is any failure while the node is built (invalid overrides: the
  parameter and its allowed range). Keys the node does not declare (a typo in a
  ``--params-file``, ``-p``) are refused the same way, naming the parameter, as the CLI
  does for the same file (``srms_core.model.arm.check_parameter_names``);
* a second node with the same fully qualified name is detected on the hidden latched
  topic ``~/_instance`` (pid, host and start time of each instance): the one started
  later prints one line and exits with code 2, the earlier one logs a warning and goes
  on, so services and topics are not served twice;
* ready: one INFO line saying what the node serves;
* SIGINT / SIGTERM: a clean stop with exit code 0, whenever the signal comes. rclpy's
  handler shuts the context down under whatever callback is running; what that
  callback then does with the context (publish, wait) fails, and such a failure
  after the shutdown is the stop itself, not an error.

Heavy imports (rclpy) happen inside the entry functions, after the signal handlers are
set, so that a signal during start-up stops the program quietly too.
"""
from __future__ import annotations

import importlib
import json
import os
import re
import signal
import socket
import sys
import time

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
    from srms_core.model.yaml_reader import load_yaml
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

    import rclpy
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
        # the reader's history is shared by all writers (one keyless instance): with depth 1
        # our own announcement, arriving last, could overwrite the first instance's
        readers = QoSProfile(depth=100, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                             reliability=ReliabilityPolicy.RELIABLE)
        self._sub = node.create_subscription(String, "~/_instance", self._on_instance, readers)
        self._pub.publish(String(data=json.dumps(self.me)))

    def deliver(self, timeout: float = 5.0) -> bool:
        """Before a duplicate exits: wait, at most ``timeout`` [s], until the running instance
        has matched and acknowledged our announcement, so that it logs the second start (a
        duplicate that exits as soon as it reads the first's announcement could otherwise be
        gone before discovery brought it the other way). True when delivered."""
        from rclpy.duration import Duration
        end = time.monotonic() + timeout
        while self._pub.get_subscription_count() < 2 and time.monotonic() < end:  # our reader and theirs
            time.sleep(0.02)
        left = max(0.0, end - time.monotonic())
        return self._pub.get_subscription_count() >= 2 and self._pub.wait_for_all_acked(Duration(seconds=left))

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


_RCLPY_HANDLES_SIGNALS = False  # set once rclpy.init() has installed its handlers (which chain to ours)


def _interrupt(signum, frame):
    # Before rclpy.init(): stop the start-up. After it, rclpy's handler has already shut the
    # context down and the spin loop ends on its own; raising here would land in whatever
    # Python code runs at that moment (a weakref callback of numba, say) and print
    # "Exception ignored ... KeyboardInterrupt" with a traceback.
    if not _RCLPY_HANDLES_SIGNALS:
        raise KeyboardInterrupt


def _stop_quietly_on_signals():
    """SIGTERM as SIGINT (KeyboardInterrupt) until rclpy installs its handlers, which chain to these."""
    signal.signal(signal.SIGINT, _interrupt)
    signal.signal(signal.SIGTERM, _interrupt)


_HIDDEN = re.compile(r"/(get|set|list|describe)_parameters?(_atomically)?$|/get_parameter_types$"
                     r"|/get_type_description$|^/parameter_events$|^/rosout$|/_instance$")


def ready_line(node) -> str:
    """``<node> ready: serves ...`` from the node's own services and topics (standard ones left out)."""
    def names(items, attr):
        out = [node.resolve_service_name(n) if attr == "srv_name" else n for n in (getattr(i, attr) for i in items)]
        return ", ".join(sorted(n for n in out if not _HIDDEN.search(n))) or "none"
    return (f"{node.get_fully_qualified_name()} ready: services {names(node.services, 'srv_name')}; "
            f"publishes {names(node.publishers, 'topic_name')}; "
            f"subscribes {names(node.subscriptions, 'topic_name')}")


def check_overrides(node, args=()) -> None:
    """The parameter overrides the node does not declare, read as the CLI reads them
    (srms_core.model.parameter_files): a key under a wildcard section (``/**``) of a
    ``--params-file`` in ``args`` is the stack's (another node's), left alone, and the keys no
    srms node declares are listed in one INFO line; under the node's own section, or given
    with ``-p``, an undeclared key is a ValueError naming it, with the name it is close to
    (it would be silently ignored otherwise)."""
    from srms_core.model.parameter_files import (NODE_PARAMETERS, check_parameter_names, ignored_message,
                                                 node_parameters, wildcard_names)
    from srms_core.model.yaml_reader import load_yaml
    overrides = getattr(node, "_parameter_overrides", {})  # rclpy has no public accessor
    declared = set(node.list_parameters([], 0).names)
    kind = next(k for k, names in NODE_PARAMETERS.items() if set(names) <= declared)
    ignored, shared = set(), set()
    for path in params_files(args):
        doc = load_yaml(path, "--params-file")
        node_parameters(doc, f"--params-file {path}", kind, ignored)      # the own section's typos
        shared |= wildcard_names(doc)
    stray = [name for name in overrides if name not in declared and name not in shared]
    check_parameter_names(stray, declared, " in the parameter overrides (--params-file / -p)", node.get_name())
    if ignored:
        node.get_logger().info(ignored_message(ignored, node.get_name()))


def spin_node(factory, label: str, args=None, executor_factory=None) -> None:
    """Init, build the node with ``factory()``, spin until shutdown, clean up.

    Bad start-ups (unreadable or hostile ``--params-file``, rcl argument errors,
    invalid or undeclared ``-p`` / params-file overrides, a failure while building the
    node) and a second node of the same name print one line ``label: reason`` to stderr
    and exit with code 2.

    ``executor_factory``: e.g. a MultiThreadedExecutor for a node whose callback groups
    let long work run beside the parameter services (default: single-threaded). After a
    clean stop of such a node the process ends at once (``os._exit(0)``, once the
    executor is shut down; the context already is): a worker still busy with a long query, or a callback
    that became ready as the signal came, has nothing left to do but fail on the shut-down
    context, and Python would otherwise wait for it and report its failure at exit."""
    global _RCLPY_HANDLES_SIGNALS
    _stop_quietly_on_signals()
    argv = sys.argv if args is None else args
    node = executor = guard = None
    clean = False
    refused = None  # the one line of a bad start-up or a duplicate node
    try:
        import rclpy
        from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    except KeyboardInterrupt:  # a signal during the imports
        return
    try:
        try:
            _check_params_files(argv)
            _init_quietly(args)
        except ValueError as e:
            refused = e
            return
        _RCLPY_HANDLES_SIGNALS = True
        try:
            node = factory()
            check_overrides(node, argv)
        except Exception as e:  # noqa: BLE001 -- a start-up failure is one line, not a traceback
            if not rclpy.ok():
                clean = True
                return  # a signal stopped the start-up
            refused = e if isinstance(e, ValueError) else \
                f"start-up failed: {type(e).__name__}: {_rcl_reason(e)}"
            files = params_files(argv)
            if files and not any(f in str(refused) for f in files):  # a value of a file: say which
                refused = f"{refused} (parameter overrides from --params-file {', '.join(files)} / -p)"
            return
        guard = InstanceGuard(node, label)
        executor = (executor_factory or SingleThreadedExecutor)()
        executor.add_node(node)
        node.get_logger().info(ready_line(node))
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.5)
        clean = True
    except (KeyboardInterrupt, ExternalShutdownException):
        clean = True
    except DuplicateNode as e:
        refused = e
        if guard is not None:
            guard.deliver()
    except Exception:  # noqa: BLE001
        if rclpy.ok():
            raise  # a real failure: show it
        clean = True  # the context was shut down under a running callback (a signal): the stop itself
    finally:
        workers = getattr(executor, "_executor", None) is not None  # rclpy's thread pool (multi-threaded)
        if refused is not None:
            print(f"{label}: {' '.join(str(refused).split())}", file=sys.stderr, flush=True)
        if executor is not None:
            executor.shutdown(timeout_sec=0.0)
        if clean and workers and refused is None:
            # stopped by a signal with rclpy's worker threads: nothing is left to release that
            # the exit does not release, and destroying the node could wait on a busy worker
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(0)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        if refused is not None:
            if workers:
                sys.stdout.flush()
                os._exit(2)
            raise SystemExit(2)
    if clean and workers:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)


def _run(module: str, label: str) -> int:
    """The node ``module``'s main(), once its ``--params-file`` files are read: a hostile one
    is answered (``label: reason``, exit code 2) before the node's imports (the simulator's
    numba kernels, rclpy: 200 MB)."""
    _stop_quietly_on_signals()
    try:
        _check_params_files(sys.argv)
    except ValueError as e:
        print(f"{label}: {' '.join(str(e).split())}", file=sys.stderr, flush=True)
        return 2
    except KeyboardInterrupt:
        return 0
    try:
        importlib.import_module(module).main()
    except KeyboardInterrupt:  # a signal before rclpy took over
        pass
    return 0


def modal_main() -> int:
    """Console script ``srms_modal_node``."""
    return _run("srms_modal_ros.modal_node", "srms_modal")


def sim_main() -> int:
    """Console script ``srms_sim_node``."""
    return _run("srms_modal_ros.sim_node", "srms_sim")
