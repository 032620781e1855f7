"""Messages of the simulator node, built from one ``Simulator.state()``."""
import array
from collections.abc import Mapping

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from visualization_msgs.msg import MarkerArray

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)

MODAL_ROWS = "eta,eta_dot"


def get(st, name):
    """A field of the simulator state (a mapping or an object with attributes)."""
    return st[name] if isinstance(st, Mapping) else getattr(st, name)


def _list(st, name) -> list:
    return np.asarray(get(st, name), dtype=float).ravel().tolist()


def _array(st, name) -> array.array:
    return array.array("d", _list(st, name))


def stamp(t_ns: int) -> Time:
    return Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


class StateMessages:
    """joint_states, tip_deflection, ~/modal_state and /clock of one state: built once
    and refilled for every publish period (``publish`` serialises the message at once,
    so one instance per topic suffices; building them afresh took about 30 us of the
    0.33 ms a period may take at 100 Hz and 30x real time)."""

    def __init__(self):
        self.joint_state = JointState()
        self.tip_deflection = Vector3Stamped()
        self.modal_state = Float64MultiArray()
        self.clock = Clock()
        self._layout_key = None

    def fill(self, st, joints, frame_id: str, t_ns: int) -> "StateMessages":
        """Refill the four messages from state ``st`` at time ``t_ns`` [ns]."""
        sec, nanosec = divmod(int(t_ns), 1_000_000_000)
        js, tip, modal = self.joint_state, self.tip_deflection, self.modal_state
        for stamp_ in (js.header.stamp, tip.header.stamp, self.clock.clock):
            stamp_.sec, stamp_.nanosec = sec, nanosec
        js.name = list(joints)
        js.position = _array(st, "theta")
        js.velocity = _array(st, "theta_dot")
        js.effort = _array(st, "effort")
        tip.header.frame_id = frame_id
        tip.vector.x, tip.vector.y, tip.vector.z = _list(st, "tip_deflection")[:3]
        eta, eta_dot = _array(st, "modal"), _array(st, "modal_dot")
        labels = tuple(str(x) for x in get(st, "modal_labels"))
        if self._layout_key != (labels, len(eta)):
            # 2 x k row-major: row 0 the modal coordinates eta, row 1 their rates;
            # dim[1].label lists the k mode labels, comma separated
            k = len(eta)
            modal.layout.dim = [MultiArrayDimension(label=MODAL_ROWS, size=2, stride=2 * k),
                                MultiArrayDimension(label=",".join(labels), size=k, stride=k)]
            self._layout_key = (labels, k)
        modal.data = eta + eta_dot
        return self


def trajectory(msg) -> tuple[int, list, list]:
    """A trajectory_msgs/JointTrajectory -> (header stamp [ns], joint names, points as
    (time_from_start [s], positions, velocities))."""
    points = [(p.time_from_start.sec + p.time_from_start.nanosec * 1e-9, p.positions, p.velocities)
              for p in msg.points]
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec, list(msg.joint_names), points


def diagnostics(t_ns: int, level: bytes, message: str, values: dict) -> DiagnosticArray:
    msg = DiagnosticArray()
    msg.header.stamp = stamp(t_ns)
    status = DiagnosticStatus(level=level, name="srms_sim: simulator", message=message, hardware_id="srms_sim")
    status.values = [KeyValue(key=k, value=(f"{v:.6g}" if isinstance(v, float) else str(v)))
                     for k, v in values.items()]
    msg.status = [status]
    return msg


class StatePublishers:
    """The simulator node's output topics (RELIABLE, depth 10): joint_states, tip_deflection,
    ~/modal_state and /clock of one state (:class:`StateMessages`), ~/arm_shape and
    /diagnostics."""

    def __init__(self, node):
        pub = lambda kind, topic: node.create_publisher(kind, topic, RELIABLE)  # noqa: E731
        self.joint_states, self.tip = pub(JointState, "joint_states"), pub(Vector3Stamped, "tip_deflection")
        self.modal, self.clock = pub(Float64MultiArray, "~/modal_state"), pub(Clock, "/clock")
        self.diagnostics, self.shape = pub(DiagnosticArray, "/diagnostics"), pub(MarkerArray, "~/arm_shape")
        self._messages = StateMessages()

    def state(self, st, joints, frame_id: str, t_ns: int, clock: bool) -> None:
        """State ``st`` at ``t_ns`` [ns]; /clock too if ``clock``."""
        m = self._messages.fill(st, joints, frame_id, t_ns)
        self.joint_states.publish(m.joint_state)
        self.tip.publish(m.tip_deflection)
        self.modal.publish(m.modal_state)
        if clock:
            self.clock.publish(m.clock)
