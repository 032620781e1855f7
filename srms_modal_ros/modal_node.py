"""srms_modal: exact modal analysis of the arm as ROS services and latched topics.

Parameters: the arm model (srms_core's schema, same names as its YAML file) and
the query defaults ``query.*``; see msg_docs/ros.md.
"""
import json

from rcl_interfaces.srv import SetParametersAtomically
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from .node_main import spin_node
from .markers import mode_shape_markers
from .reports import KINDS, MARKER_PARAMS, QUERY_PARAMS, ReportCache, query_key
from .ros_params import ARM_NAMES, ParameterGuard, apply_changes, declare_arm, declare_node_params, \
    overrides_from_msgs

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL,
                     reliability=ReliabilityPolicy.RELIABLE)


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
        self._keys = {}
        self._frequencies_pub = self.create_publisher(String, "~/frequencies", LATCHED)
        self._markers_pub = self.create_publisher(MarkerArray, "~/mode_shapes", LATCHED)
        for kind in KINDS:
            self.create_service(Trigger, f"~/get_{kind}", self._trigger_callback(kind))
            self.create_service(SetParametersAtomically, f"~/query_{kind}", self._query_callback(kind))
        self._publish_timer = self.create_timer(0.0, self._publish)  # first turn of the executor
        self._on_change(arm, values, set(ARM_NAMES))

    def _on_change(self, arm, values, changed):
        self._keys = {k: query_key(k, arm, values) for k in KINDS}
        self._publish_timer.reset()

    def _report(self, kind, arm, query, key=None):
        """(success, message): the cached JSON text, or a readable reason. A frequencies or
        modes report of the full model that is not certified (``count_checked`` false:
        srms_core.certify) is a failure whose reason lists the report's warnings."""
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
            g = self.guard
            response.success, response.message = self._report(kind, g.arm, g.values, self._keys[kind])
            return response
        return callback

    def _query_callback(self, kind):
        def callback(request, response):
            g = self.guard
            try:
                changes = overrides_from_msgs(request.parameters, ARM_NAMES + tuple(g.params))
                arm, values, _ = apply_changes(g.arm, g.values, changes, g.params)
            except ValueError as e:
                response.result.successful, response.result.reason = False, str(e)
                return response
            response.result.successful, response.result.reason = self._report(kind, arm, values)
            return response
        return callback

    def _publish(self):
        """Latched topics for the current parameters (after start and each accepted change)."""
        self._publish_timer.cancel()
        g = self.guard
        ok, text = self._report("frequencies", g.arm, g.values, self._keys["frequencies"])
        if not ok:
            text = json.dumps({"schema": "srms.error/1", "error": text,
                               "inputs": {"params": g.arm.to_nested(), "query": g.values}})
        self._frequencies_pub.publish(String(data=text))
        ok, text = self._report("modes", g.arm, g.values, self._keys["modes"])
        modes = json.loads(text) if ok else None
        self._markers_pub.publish(mode_shape_markers(g.arm, modes, g.values, None if ok else text))


def main(args=None):
    spin_node(ModalNode, "srms_modal", args)


if __name__ == "__main__":
    main()
