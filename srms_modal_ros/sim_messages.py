"""Messages of the simulator node, built from one ``Simulator.state()``."""
from collections.abc import Mapping

import numpy as np
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

MODAL_ROWS = "eta,eta_dot"


def get(st, name):
    """A field of the simulator state (a mapping or an object with attributes)."""
    return st[name] if isinstance(st, Mapping) else getattr(st, name)


def _list(st, name) -> list:
    return np.asarray(get(st, name), dtype=float).ravel().tolist()


def stamp(t_ns: int) -> Time:
    return Time(sec=t_ns // 1_000_000_000, nanosec=t_ns % 1_000_000_000)


def joint_state(st, joints, t_ns: int) -> JointState:
    msg = JointState(name=list(joints))
    msg.header.stamp = stamp(t_ns)
    msg.position = _list(st, "theta")
    msg.velocity = _list(st, "theta_dot")
    msg.effort = _list(st, "effort")
    return msg


def tip_deflection(st, frame_id: str, t_ns: int) -> Vector3Stamped:
    msg = Vector3Stamped()
    msg.header.stamp = stamp(t_ns)
    msg.header.frame_id = frame_id
    d = _list(st, "tip_deflection")
    msg.vector.x, msg.vector.y, msg.vector.z = d[0], d[1], d[2]
    return msg


def modal_state(st) -> Float64MultiArray:
    """2 x k row-major: row 0 the modal coordinates eta, row 1 their rates;
    dim[1].label lists the k mode labels, comma separated."""
    eta, eta_dot = _list(st, "modal"), _list(st, "modal_dot")
    k = len(eta)
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=MODAL_ROWS, size=2, stride=2 * k),
                      MultiArrayDimension(label=",".join(str(x) for x in get(st, "modal_labels")), size=k, stride=k)]
    msg.data = eta + eta_dot
    return msg


def clock(t_ns: int) -> Clock:
    return Clock(clock=stamp(t_ns))


def diagnostics(t_ns: int, level: bytes, message: str, values: dict) -> DiagnosticArray:
    msg = DiagnosticArray()
    msg.header.stamp = stamp(t_ns)
    status = DiagnosticStatus(level=level, name="srms_sim: simulator", message=message, hardware_id="srms_sim")
    status.values = [KeyValue(key=k, value=(f"{v:.6g}" if isinstance(v, float) else str(v)))
                     for k, v in values.items()]
    msg.status = [status]
    return msg
