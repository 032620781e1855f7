"""The ``main()`` of both nodes (ros2/examples jazzy pattern), and their console scripts.

* start-up: invalid overrides and keys the node does not declare (a typo in a
  ``--params-file``, ``-p``) print one line naming the parameter and exit with code 2,
  as the CLI does for the same file (``srms_core.params.check_parameter_names``);
* ready: one INFO line saying what the node serves;
* SIGINT / SIGTERM: a clean stop with exit code 0, whenever the signal comes. rclpy's
  handler shuts the context down under whatever callback is running; what that
  callback then does with the context (publish, wait) fails, and such a failure
  after the shutdown is the stop itself, not an error.

Heavy imports happen inside the entry functions, after the signal handlers are set,
so that a signal during start-up stops the program quietly too.
"""
import importlib
import os
import re
import signal
import sys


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
                     r"|/get_type_description$|^/parameter_events$|^/rosout$")


def ready_line(node) -> str:
    """``<node> ready: serves ...`` from the node's own services and topics (standard ones left out)."""
    def names(items, attr):
        out = [node.resolve_service_name(n) if attr == "srv_name" else n for n in (getattr(i, attr) for i in items)]
        return ", ".join(sorted(n for n in out if not _HIDDEN.search(n))) or "none"
    return (f"{node.get_fully_qualified_name()} ready: services {names(node.services, 'srv_name')}; "
            f"publishes {names(node.publishers, 'topic_name')}; "
            f"subscribes {names(node.subscriptions, 'topic_name')}")


def check_overrides(node) -> None:
    """ValueError naming the first parameter override (``--params-file``, ``-p``) the node
    does not declare: it would be silently ignored otherwise."""
    from srms_core.params import check_parameter_names
    overrides = getattr(node, "_parameter_overrides", {})  # rclpy has no public accessor
    declared = node.list_parameters([], 0).names
    check_parameter_names(overrides, declared, " in the parameter overrides (--params-file / -p)",
                          node.get_name())


def spin_node(factory, label: str, args=None, executor_factory=None) -> None:
    """Init, build the node with ``factory()``, spin until shutdown, clean up.

    ``executor_factory``: e.g. a MultiThreadedExecutor for a node whose callback groups
    let long work run beside the parameter services (default: single-threaded). After a
    clean stop of such a node the process ends at once (``os._exit(0)``, after the node
    and the context are shut down): a worker still busy with a long query, or a callback
    that became ready as the signal came, has nothing left to do but fail on the shut-down
    context, and Python would otherwise wait for it and report its failure at exit."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    global _RCLPY_HANDLES_SIGNALS
    _stop_quietly_on_signals()
    rclpy.init(args=args)
    _RCLPY_HANDLES_SIGNALS = True
    node = executor = None
    clean = False
    try:
        try:
            node = factory()
            check_overrides(node)
        except ValueError as e:  # invalid or unknown overrides: one line, exit 2
            if rclpy.ok():
                print(f"{label}: {e}", flush=True)
                raise SystemExit(2)
            clean = True
            return  # a signal stopped the start-up
        executor = (executor_factory or SingleThreadedExecutor)()
        executor.add_node(node)
        node.get_logger().info(ready_line(node))
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.5)
        clean = True
    except (KeyboardInterrupt, ExternalShutdownException):
        clean = True
    except Exception:  # noqa: BLE001
        if rclpy.ok():
            raise  # a real failure: show it
        clean = True  # the context was shut down under a running callback (a signal): the stop itself
    finally:
        workers = getattr(executor, "_executor", None) is not None  # rclpy's thread pool (multi-threaded)
        if executor is not None:
            executor.shutdown(timeout_sec=0.0)
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    if clean and workers:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(0)


def _run(module: str) -> int:
    _stop_quietly_on_signals()
    try:
        importlib.import_module(module).main()
    except KeyboardInterrupt:  # a signal before rclpy took over
        pass
    return 0


def modal_main() -> int:
    """Console script ``srms_modal_node``."""
    return _run("srms_modal_ros.modal_node")


def sim_main() -> int:
    """Console script ``srms_sim_node``."""
    return _run("srms_modal_ros.sim_node")

