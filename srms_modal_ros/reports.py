"""The modal node's pure part (no rclpy): query defaults, report dispatch to the
core, the result cache, and mode-shape geometry for the RViz markers."""
from __future__ import annotations

import json
import math
import threading
from collections import OrderedDict
from typing import Any, Callable, Mapping

import numpy as np

from srms_core.params import ArmModel

from .ros_params import NodeParam

__all__ = ["QUERY_PARAMS", "MARKER_PARAMS", "KINDS", "ReportCache", "compute_json", "query_key",
           "arm_polylines"]

#: Query defaults used by the Trigger services and the latched topics.
QUERY_PARAMS = (
    NodeParam("query.model", "full", "formulation used for every report: 'full' (exact, default) or "
              "'paper' (the paper's determinant)", choices=("full", "paper")),
    NodeParam("query.n_modes", 5, "number of flexible natural frequencies reported by get_frequencies "
              "and ~/frequencies", low=1, high=50),
    NodeParam("query.n_mode_shapes", 3, "number of mode shapes reported by get_modes and drawn on "
              "~/mode_shapes", low=1, high=20),
    NodeParam("query.n_samples", 21, "sample points per link for each mode shape", low=2, high=501),
    NodeParam("query.tolerance", 1e-3, "tolerance passed to the core's modes report "
              "(srms_core.api.modes_report)", low=1e-12, high=1.0),
)

#: Presentation of ~/mode_shapes (not part of the cache key of the reports).
MARKER_PARAMS = (
    NodeParam("markers.frame_id", "srms_base", "frame of ~/mode_shapes: origin at the shoulder O1, "
              "x along the Shuttle axis, y in the arm plane (the model's global frame)"),
    NodeParam("markers.amplitude", 1.0, "largest drawn deflection of each mode shape", unit="m",
              low=1e-6, high=100.0),
)

KINDS = ("frequencies", "modes", "table1")

#: Which query parameters each report depends on (the cache key uses only these).
_USES = {
    "frequencies": ("query.model", "query.n_modes"),
    "modes": ("query.model", "query.n_mode_shapes", "query.n_samples", "query.tolerance"),
    "table1": ("query.model",),
}


def query_key(kind: str, arm: ArmModel, query: Mapping[str, Any]) -> tuple:
    """Cache key: report kind, every arm value, and the query values that report uses."""
    return (kind, tuple(arm.values.values()), tuple(query[n] for n in _USES[kind]))


def _call_core(kind: str, arm: ArmModel, q: Mapping[str, Any]) -> dict:
    from srms_core import api
    if kind == "frequencies":
        return api.frequencies_report(arm, n_modes=q["query.n_modes"], model=q["query.model"])
    if kind == "modes":
        return api.modes_report(arm, n_modes=q["query.n_mode_shapes"], model=q["query.model"],
                                n_samples=q["query.n_samples"], tolerance=q["query.tolerance"])
    if kind == "table1":
        return api.table1_report(model=q["query.model"], params=arm)
    raise ValueError(f"unknown report {kind!r}; known: {', '.join(KINDS)}")


def compute_json(kind: str, arm: ArmModel, query: Mapping[str, Any]) -> tuple[str, dict]:
    """Run the core and serialise; returns (json text, report dict)."""
    report = _call_core(kind, arm, query)
    return json.dumps(report, separators=(",", ":"), allow_nan=True), report


class ReportCache:
    """LRU cache of (json, report) per :func:`query_key`; failures are not cached.

    Thread-safe: the lock guards the bookkeeping only, a report is computed outside it
    (two threads missing the same key both compute it; the results are equal)."""

    def __init__(self, maxsize: int = 64, compute: Callable = compute_json):
        self.maxsize = maxsize
        self._compute = compute
        self._items: OrderedDict = OrderedDict()
        self._lock = threading.Lock()
        self.hits = self.misses = 0

    def get(self, kind: str, arm: ArmModel, query: Mapping[str, Any], key: tuple | None = None):
        key = key if key is not None else query_key(kind, arm, query)
        with self._lock:
            item = self._items.get(key)
            if item is not None:
                self.hits += 1
                self._items.move_to_end(key)
                return item
            self.misses += 1
        item = self._compute(kind, arm, query)
        with self._lock:
            self._items[key] = item
            if len(self._items) > self.maxsize:
                self._items.popitem(last=False)
        return item

    def __len__(self) -> int:
        return len(self._items)


# -- geometry for the markers (the model's global frame: O1 at the origin, x along the Shuttle axis)
def _unit(a: float) -> np.ndarray:
    return np.array([math.cos(a), math.sin(a)])


def arm_polylines(arm: ArmModel) -> dict:
    """Undeformed arm: joint points O1, O2, O3 and payload centre G, with the link
    directions (e1, e2, e3) and normals (n1, n2, n3)."""
    th = arm.theta
    alpha = np.cumsum(th)
    e = [_unit(a) for a in alpha]
    n = [np.array([-v[1], v[0]]) for v in e]
    o1 = np.zeros(2)
    o2 = o1 + arm.L1 * e[0]
    o3 = o2 + arm.L2 * e[1]
    g = o3 + (arm.L3 + arm.a) * e[2]
    return {"points": [o1, o2, o3, g], "e": e, "n": n}


def mode_polylines(arm: ArmModel, modes_report: Mapping[str, Any] | None, amplitude: float) -> list:
    """Deformed arm of each mode in ``modes_report``: a list of (index, omega, points (p, 2)).

    Links: sampled transverse displacement (``absolute_m``, along the link normal;
    the links' small axial motion is not drawn); end effector and payload: a rigid
    segment from the deformed O3 turned by the payload rotation (slope at the end
    of link 2 plus the wrist deflection r3).  Each mode is scaled so that its
    largest drawn deflection is ``amplitude`` metres (mode sign as in the report).
    """
    if not modes_report:
        return []
    geo = arm_polylines(arm)
    o, e, n = geo["points"], geo["e"], geo["n"]
    out = []
    for mode in modes_report.get("modes", []):
        pts, defl = [], []
        for lk in mode["links"]:
            i = int(lk["link"]) - 1
            x = np.asarray(lk["x_m"], dtype=float)
            w = np.asarray(lk["absolute_m"], dtype=float)
            pts.append(o[i][None, :] + x[:, None] * e[i][None, :])
            defl.append(w[:, None] * n[i][None, :])
        x2, w2 = np.asarray(mode["links"][-1]["x_m"]), np.asarray(mode["links"][-1]["absolute_m"])
        slope = (w2[-1] - w2[-2]) / (x2[-1] - x2[-2]) if len(x2) > 1 else 0.0
        phi_p = slope + float(mode["joint_deflection_rad"][2])
        arm_len = arm.L3 + arm.a
        # payload: rigid, small rotation phi_p about O3 (displacement phi_p * r along n3)
        pts.append(np.array([o[2], o[3]]))
        defl.append(np.array([defl[-1][-1], defl[-1][-1] + phi_p * arm_len * n[2]]))
        peak = max(float(np.max(np.linalg.norm(d, axis=1))) for d in defl)
        scale = amplitude / peak if peak > 0 and math.isfinite(peak) else 0.0
        poly = np.vstack([p + scale * d for p, d in zip(pts, defl)])
        out.append((int(mode["index"]), float(mode["omega_rad_s"]), poly))
    return out
