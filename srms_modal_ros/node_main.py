"""The ``main()`` of both nodes (ros2/examples jazzy pattern)."""
import rclpy
from rclpy.executors import ExternalShutdownException


def spin_node(factory, label: str, args=None) -> None:
    """Init, build the node with ``factory()``, spin until shutdown, clean up.

    Invalid ``--params-file`` / ``-p`` overrides (ValueError from the node's
    constructor) print one line naming the parameter and exit with code 2.
    """
    rclpy.init(args=args)
    node = None
    try:
        node = factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as e:
        print(f"{label}: {e}", flush=True)
        raise SystemExit(2)
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
