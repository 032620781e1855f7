"""srms_modal: exact modal analysis of the arm as ROS services and latched topics.

Parameters: the arm model (srms_core's schema, same names as its YAML file) and
the query defaults ``query.*``; see msg_docs/ros.md.

Threads: the report services run in a bounded parallel group and the latched topics in
a group of their own, on a multi-threaded executor, so that a long query never blocks
the parameter services (default group) or another report. Every callback works on one
snapshot ``(arm, values, keys)`` of the parameters, replaced whole on each change.
"""
import json
import sys

from rcl_interfaces.srv import SetParametersAtomically
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.exceptions import ParameterException
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from srms_core.sim.outline import deflected_outline

from .callback_groups import BoundedCallbackGroup
from .node_main import spin_node
from .markers import mode_shape_markers
from .reports import KINDS, MARKER_PARAMS, QUERY_PARAMS, ReportCache, mode_outlines, query_key
from .ros_params import ARM_NAMES, ParameterGuard, apply_changes, declare_arm, declare_node_params, \
    overrides_from_msgs

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     reliability=ReliabilityPolicy.RELIABLE)
PARALLEL_QUERIES = 4  # report callbacks at once; executor threads: these + latched topics + default group


class ModalNode(Node):

    def __init__(self, **kwargs):
        super().__init__("srms_modal", **kwargs)
        params = QUERY_PARAMS + MARKER_PARAMS
        try:
            arm = declare_arm(self)
            values = declare_node_params(self, params)
        except (ParameterException, ValueError) as e:
            raise ValueError(f"invalid parameter override: {e}") from None
        self.guard = ParameterGuard(self, arm, values, params, on_change=self._on_change)
        self.cache = ReportCache()
        self._state = None
        queries, latched = BoundedCallbackGroup(PARALLEL_QUERIES), MutuallyExclusiveCallbackGroup()
        self._frequencies_pub = self.create_publisher(String, "~/frequencies", LATCHED)
        self._markers_pub = self.create_publisher(MarkerArray, "~/mode_shapes", LATCHED)
        for kind in KINDS:
            self.create_service(Trigger, f"~/get_{kind}", self._trigger_callback(kind), callback_group=queries)
            self.create_service(SetParametersAtomically, f"~/query_{kind}", self._query_callback(kind),
                                callback_group=queries)
        # first turn of the executor
        self._publish_timer = self.create_timer(0.0, self._publish, callback_group=latched)
        self._on_change(arm, values, set(ARM_NAMES))

    def _on_change(self, arm, values, changed):
        self._state = (arm, dict(values), {k: query_key(k, arm, values) for k in KINDS})  # one assignment
        self._publish_timer.reset()

    def _report(self, kind, arm, query, key=None):
        """(success, message): the cached JSON text, or a readable reason. A frequencies or
        modes report of the full model that is not certified (``count_checked`` false:
        srms_core.exact.certify) is a failure whose reason lists the report's warnings."""
        try:
            text, report = self.cache.get(kind, arm, query, key)
        except Exception as e:  # noqa: BLE001 -- any core failure becomes an error response
            reason = f"{kind} report failed for the inputs given: {type(e).__name__}: {e}"
            self.get_logger().warning(reason)
            return False, reason
        if report.get("count_checked") is False and report["inputs"].get("model") == "full":
            reason = f"{kind} not certified for the inputs given: " + "; ".join(report.get("warnings", []))
            self.get_logger().warning(reason, throttle_duration_sec=1.0)
            return False, reason
        return True, text

    def _trigger_callback(self, kind):
        def callback(request, response):
            arm, values, keys = self._state
            response.success, response.message = self._report(kind, arm, values, keys[kind])
            return response
        return callback

    def _query_callback(self, kind):
        def callback(request, response):
            arm, values, _ = self._state
            params = self.guard.params
            try:
                changes = overrides_from_msgs(request.parameters, ARM_NAMES + tuple(params))
                arm, values, _ = apply_changes(arm, values, changes, params)
            except ValueError as e:
                response.result.successful, response.result.reason = False, str(e)
                return response
            response.result.successful, response.result.reason = self._report(kind, arm, values)
            return response
        return callback

    def _publish(self):
        """Latched topics for the current parameters (after start and each accepted change)."""
        self._publish_timer.cancel()
        arm, values, keys = self._state  # after cancel: a change from now on fires the timer again
        ok, text = self._report("frequencies", arm, values, keys["frequencies"])
        if not ok:
            text = json.dumps({"schema": "srms.error/1", "error": text,
                               "inputs": {"params": arm.to_nested(), "query": values}})
        self._frequencies_pub.publish(String(data=text))
        ok, text = self._report("modes", arm, values, keys["modes"])
        outlines = []
        if ok:
            try:  # the core's outlines (exact payload motion), sampled as the modes report
                outlines = mode_outlines(arm, values["query.n_mode_shapes"], values["markers.amplitude"],
                                         values["query.n_samples"])
            except Exception as e:  # noqa: BLE001 -- drawn as the error text
                ok, text = False, f"mode shapes failed: {type(e).__name__}: {e}"
        self._markers_pub.publish(mode_shape_markers(deflected_outline(arm, n=values["query.n_samples"]), outlines,
                                                     values["markers.frame_id"], None if ok else text))


def _executor():
    # the core computes in Python: hand the GIL over every 1 ms (default 5 ms) so that the
    # threads serving parameters and cached answers get it quickly during a long query
    sys.setswitchinterval(1e-3)
    return MultiThreadedExecutor(num_threads=PARALLEL_QUERIES + 2)


def main(args=None):
    spin_node(ModalNode, "srms_modal", args, executor_factory=_executor)


if __name__ == "__main__":
    main()
