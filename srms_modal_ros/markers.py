"""visualization_msgs/MarkerArray of the arm outlines (for RViz): the modal node's
``~/mode_shapes`` and the simulator's ``~/arm_shape``, both drawn from the core's
:func:`srms_core.sim.outline.deflected_outline`."""
import math

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

__all__ = ["OUTLINE_IDS", "outline_markers", "mode_shape_markers", "arm_shape_markers", "marker_angle"]

_PALETTE = [(0.90, 0.30, 0.20), (0.20, 0.60, 0.90), (0.30, 0.80, 0.30), (0.90, 0.70, 0.10),
            (0.70, 0.30, 0.90), (0.10, 0.80, 0.80)]
#: marker ids of one outline within its namespace
OUTLINE_IDS = {"link_1": 0, "link_2": 1, "end_effector": 2, "payload": 3, "joints": 4}
PAYLOAD_SIZE = (2.0, 1.0, 1.0)  # drawn payload box [m] (its long side along the end effector)


def _marker(frame_id, ns, mid, mtype, rgb, alpha=1.0, scale=(0.1, 0.1, 0.1), stamp=None):
    m = Marker(ns=ns, id=mid, type=mtype, action=Marker.ADD)
    m.header.frame_id = frame_id
    m.header.stamp = stamp if stamp is not None else Time()  # zero: RViz uses the latest transform
    m.pose.orientation.w = 1.0
    m.scale.x, m.scale.y, m.scale.z = scale
    m.color = ColorRGBA(r=rgb[0], g=rgb[1], b=rgb[2], a=alpha)
    m.frame_locked = True
    return m


def _points(xy):
    return [Point(x=float(p[0]), y=float(p[1]), z=0.0) for p in xy]


def marker_angle(marker) -> float:
    """Rotation about z [rad] of a marker's pose (the payload's absolute angle)."""
    q = marker.pose.orientation
    return 2.0 * math.atan2(q.z, q.w)


def outline_markers(outline, frame_id, ns, rgb=(0.6, 0.6, 0.6), width=0.12, stamp=None) -> list:
    """Markers of one :class:`srms_core.sim.outline.ArmOutline` in namespace ``ns``: each
    link's centre line and the end effector (LINE_STRIPs), the payload (CUBE at G turned
    by the payload angle) and the joints O1-O3 (SPHERE_LIST); ids :data:`OUTLINE_IDS`."""
    out = []
    for name, pts in (("link_1", outline.links[0]), ("link_2", outline.links[1]),
                      ("end_effector", outline.end_effector)):
        m = _marker(frame_id, ns, OUTLINE_IDS[name], Marker.LINE_STRIP, rgb, 1.0, (width, 0.0, 0.0), stamp)
        m.points = _points(pts)
        out.append(m)
    m = _marker(frame_id, ns, OUTLINE_IDS["payload"], Marker.CUBE, (0.8, 0.8, 0.2), 0.9, PAYLOAD_SIZE, stamp)
    m.pose.position = _points([outline.payload])[0]
    half = 0.5 * outline.payload_angle
    m.pose.orientation.z, m.pose.orientation.w = math.sin(half), math.cos(half)
    out.append(m)
    m = _marker(frame_id, ns, OUTLINE_IDS["joints"], Marker.SPHERE_LIST, (0.3, 0.3, 0.3), 1.0,
                (0.35, 0.35, 0.35), stamp)
    m.points = _points(outline.joints)
    out.append(m)
    return out


def mode_shape_markers(rigid, modes, frame_id, error: str | None = None) -> MarkerArray:
    """``~/mode_shapes``: DELETEALL, the undeformed arm (ns 'arm'), and per mode k (ns
    'mode_k') its outline and a label (id 5). ``rigid``: the undeformed ArmOutline;
    ``modes``: [(index, omega, ArmOutline)] (srms_modal_ros.reports.mode_outlines)."""
    out = MarkerArray()
    clear = Marker(action=Marker.DELETEALL)
    clear.header.frame_id = frame_id
    out.markers.append(clear)
    out.markers.extend(outline_markers(rigid, frame_id, "arm", (0.6, 0.6, 0.6), 0.12))
    for index, omega, outline in modes:
        rgb = _PALETTE[index % len(_PALETTE)]
        ns = f"mode_{index + 1}"
        out.markers.extend(outline_markers(outline, frame_id, ns, rgb, 0.06))
        t = _marker(frame_id, ns, 5, Marker.TEXT_VIEW_FACING, rgb, 1.0, (0.0, 0.0, 0.4))
        t.pose.position = _points([outline.payload])[0]
        t.pose.position.z = 0.5 * (index + 1)
        t.text = f"mode {index + 1}: {omega:.4f} rad/s (x{outline.scale:.3g})"
        out.markers.append(t)
    if error:
        t = _marker(frame_id, "error", 0, Marker.TEXT_VIEW_FACING, (1.0, 0.2, 0.2), 1.0, (0.0, 0.0, 0.4))
        t.text = error
        out.markers.append(t)
    return out


def arm_shape_markers(outline, frame_id, stamp) -> MarkerArray:
    """``~/arm_shape``: the simulated arm (ns 'arm_shape'), stamped with the sim time."""
    return MarkerArray(markers=outline_markers(outline, frame_id, "arm_shape", (0.2, 0.6, 0.9), 0.12, stamp))


def simulator_shape_markers(sim, scale: float, frame_id: str, stamp) -> MarkerArray:
    """``~/arm_shape`` of a core simulator's present state: its deflected outline
    (srms_core.sim.outline, elastic deflection magnified ``scale`` times)."""
    from srms_core.sim.outline import deflected_outline
    return arm_shape_markers(deflected_outline(sim, scale=scale), frame_id, stamp)
