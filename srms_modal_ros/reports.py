"""The modal node's pure part (no rclpy): query defaults, report dispatch to the
core, the result cache, and mode-shape geometry for the RViz markers."""
from __future__ import annotations

import json
import threading
from collections import OrderedDict
from typing import Any, Callable, Mapping


from srms_core.model.arm import ArmModel

from .ros_params import NodeParam

__all__ = ["QUERY_PARAMS", "MARKER_PARAMS", "KINDS", "ReportCache", "compute_json", "query_key",
           "mode_outlines"]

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
    NodeParam("query.shaper_joint", 0, "joint (1-3) whose input shaper get_shaper / query_shaper report "
              "(srms.shape/1); 0 = the first released joint", low=0, high=3),
    NodeParam("query.shaper", "zvd", "shaper kind of get_shaper: zv, zvd, ei or auto",
              choices=("zv", "zvd", "ei", "auto")),
    NodeParam("query.shaper_modes", 3, "most vibration modes get_shaper shapes", low=1, high=10),
    NodeParam("query.shaper_drive", "velocity", "drive of the shaped joint: velocity (rate servo), effort "
              "or position", choices=("velocity", "effort", "position")),
    NodeParam("query.vibration_tolerance", 0.05, "EI's residual vibration V_tol of get_shaper (and the auto "
              "kind's target)", low=0.0, high=1.0, low_inclusive=False, high_inclusive=False),
)

#: Presentation of ~/mode_shapes (not part of the cache key of the reports).
MARKER_PARAMS = (
    NodeParam("markers.frame_id", "srms_base", "frame of ~/mode_shapes: origin at the shoulder O1, "
              "x along the Shuttle axis, y in the arm plane (the model's global frame)"),
    NodeParam("markers.amplitude", 1.0, "largest drawn deflection of each mode shape", unit="m",
              low=1e-6, high=100.0),
)

KINDS = ("frequencies", "modes", "table1", "shaper")

#: Each report: the srms_core.api function, the keyword it takes the arm as (None: the first
#: positional argument), and {keyword: query parameter} of what it reads. The call and the
#: cache key both come from this one table, so the key holds exactly what the report reads.
_REPORTS = {
    "frequencies": ("frequencies_report", None, {"n_modes": "query.n_modes", "model": "query.model"}),
    "modes": ("modes_report", None, {"n_modes": "query.n_mode_shapes", "model": "query.model",
                                     "n_samples": "query.n_samples", "tolerance": "query.tolerance"}),
    "table1": ("table1_report", "params", {"model": "query.model"}),
    "shaper": ("shaper_report", None, {"joint": "query.shaper_joint", "shaper": "query.shaper",
                                       "modes": "query.shaper_modes", "drive": "query.shaper_drive",
                                       "vibration_tolerance": "query.vibration_tolerance"}),
}


def shaper_report(arm: ArmModel, joint: int = 0, **kwargs) -> dict:
    """srms_core.api.shaping.shape_report (``srms.shape/1``) of joint ``joint`` (1-3; 0: the first
    released one; ValueError if every joint is locked)."""
    from srms_core.api.shaping import shape_report
    if joint == 0:
        released = [j for j in range(3) if not arm.locked[j]]
        if not released:
            raise ValueError(f"every joint is locked in {arm.joints_label}: no released joint to shape "
                             "(set configuration.locked or query.shaper_joint)")
        joint = released[0] + 1
    return shape_report(arm, joint, **kwargs)


def reads(kind: str) -> tuple[str, ...]:
    """The query parameters report ``kind`` reads, sorted."""
    return tuple(sorted(set(_REPORTS[kind][2].values())))


def query_key(kind: str, arm: ArmModel, query: Mapping[str, Any]) -> tuple:
    """Cache key: report kind, every arm value, and the query values that report reads."""
    return (kind, tuple(arm.values.values()), tuple(query[n] for n in reads(kind)))


def _call_core(kind: str, arm: ArmModel, q: Mapping[str, Any]) -> dict:
    from srms_core import api
    if kind not in _REPORTS:
        raise ValueError(f"unknown report {kind!r}; known: {', '.join(KINDS)}")
    function, arm_keyword, args = _REPORTS[kind]
    kwargs = {keyword: q[name] for keyword, name in args.items()}
    if kind == "shaper":
        return shaper_report(arm, **kwargs)
    if arm_keyword is None:
        return getattr(api, function)(arm, **kwargs)
    return getattr(api, function)(**kwargs, **{arm_keyword: arm})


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


# -- geometry for the markers: the core's deflected outline (srms_core.sim.outline), one for all
def mode_outlines(arm: ArmModel, n_modes: int, amplitude: float, n: int = 41) -> list:
    """The deformed arm of each of the first ``n_modes`` modes: a list of (index, omega,
    ArmOutline), each scaled so that its largest drawn displacement is ``amplitude``
    metres (mode sign as in the modes report), with the exact payload motion."""
    from srms_core.modes.shapes import compute_modes
    from srms_core.sim.outline import deflected_outline
    ms = compute_modes(arm, n_modes)
    return [(m, float(ms.omega[m]), deflected_outline(ms, m, None, amplitude=amplitude, n=n)) for m in range(len(ms))]
