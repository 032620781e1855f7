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
import re
import signal


def _interrupt(signum, frame):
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
    let long work run beside the parameter services (default: single-threaded)."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    _stop_quietly_on_signals()
    rclpy.init(args=args)
    node = executor = None
    try:
        try:
            node = factory()
            check_overrides(node)
        except ValueError as e:  # invalid or unknown overrides: one line, exit 2
            if rclpy.ok():
                print(f"{label}: {e}", flush=True)
                raise SystemExit(2)
            return  # a signal stopped the start-up
        executor = (executor_factory or SingleThreadedExecutor)()
        executor.add_node(node)
        node.get_logger().info(ready_line(node))
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.5)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:  # noqa: BLE001
        if rclpy.ok():
            raise  # a real failure: show it
        # else the context was shut down under a running callback (a signal): the stop itself
    finally:
        if executor is not None:
            executor.shutdown(timeout_sec=0.0)
            _retire(executor)  # before the node goes: running callbacks end on a live node
        if node is not None:
            node.destroy_node()
        if executor is not None:
            _retire(executor)
        rclpy.try_shutdown()


def _retire(executor) -> None:
    """Let a multi-threaded executor's workers finish (a callback running when the signal
    came ends first: its failure to answer or publish is part of the stop) and mark their
    failures as seen, so that none is reported at exit. rclpy exposes neither the pool
    nor its tasks, hence the private names (None on a single-threaded executor)."""
    pool = getattr(executor, "_executor", None)
    if pool is not None:
        pool.shutdown(wait=True, cancel_futures=True)
    tasks = list(getattr(executor, "_futures", [])) + [t[0] for t in getattr(executor, "_tasks", [])]
    for task in tasks:
        if task.done():
            task.exception()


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

