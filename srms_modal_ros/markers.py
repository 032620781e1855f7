"""visualization_msgs/MarkerArray of the arm and its mode shapes (for RViz)."""
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from .reports import arm_polylines, mode_polylines

_PALETTE = [(0.90, 0.30, 0.20), (0.20, 0.60, 0.90), (0.30, 0.80, 0.30), (0.90, 0.70, 0.10),
            (0.70, 0.30, 0.90), (0.10, 0.80, 0.80)]


def _marker(frame_id, ns, mid, mtype, rgb, alpha=1.0, scale=(0.1, 0.1, 0.1)):
    m = Marker(ns=ns, id=mid, type=mtype, action=Marker.ADD)
    m.header.frame_id = frame_id
    m.header.stamp = Time()  # zero: RViz uses the latest transform of frame_id
    m.pose.orientation.w = 1.0
    m.scale.x, m.scale.y, m.scale.z = scale
    m.color = ColorRGBA(r=rgb[0], g=rgb[1], b=rgb[2], a=alpha)
    m.frame_locked = True
    return m


def _points(xy):
    return [Point(x=float(p[0]), y=float(p[1]), z=0.0) for p in xy]


def mode_shape_markers(arm, modes_report, values, error: str | None = None) -> MarkerArray:
    """DELETEALL, then ns 'arm' (0: links as a line strip O1-O2-O3-G, 1: joints,
    2: payload) and per mode k ns 'mode_k' (0: deformed line strip, 1: label)."""
    frame = values["markers.frame_id"]
    out = MarkerArray()
    clear = Marker(action=Marker.DELETEALL)
    clear.header.frame_id = frame
    out.markers.append(clear)
    geo = arm_polylines(arm)
    pts = geo["points"]
    m = _marker(frame, "arm", 0, Marker.LINE_STRIP, (0.6, 0.6, 0.6), 0.8, (0.12, 0.0, 0.0))
    m.points = _points(pts)
    out.markers.append(m)
    m = _marker(frame, "arm", 1, Marker.SPHERE_LIST, (0.3, 0.3, 0.3), 1.0, (0.35, 0.35, 0.35))
    m.points = _points(pts[:3])
    out.markers.append(m)
    m = _marker(frame, "arm", 2, Marker.SPHERE, (0.8, 0.8, 0.2), 0.9, (0.8, 0.8, 0.8))
    m.pose.position = _points(pts[3:])[0]
    out.markers.append(m)
    for index, omega, poly in mode_polylines(arm, modes_report, values["markers.amplitude"]):
        rgb = _PALETTE[index % len(_PALETTE)]
        m = _marker(frame, f"mode_{index + 1}", 0, Marker.LINE_STRIP, rgb, 1.0, (0.06, 0.0, 0.0))
        m.points = _points(poly)
        out.markers.append(m)
        t = _marker(frame, f"mode_{index + 1}", 1, Marker.TEXT_VIEW_FACING, rgb, 1.0, (0.0, 0.0, 0.4))
        t.pose.position = _points(poly[-1:])[0]
        t.pose.position.z = 0.5 * (index + 1)
        t.text = f"mode {index + 1}: {omega:.4f} rad/s"
        out.markers.append(t)
    if error:
        t = _marker(frame, "error", 0, Marker.TEXT_VIEW_FACING, (1.0, 0.2, 0.2), 1.0, (0.0, 0.0, 0.4))
        t.text = error
        out.markers.append(t)
    return out
