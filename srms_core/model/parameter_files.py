"""ROS 2 parameter files as the srms nodes read them: which sections a node takes, the
parameters each node declares besides the arm model, and the one-line error for an
undeclared name.  :func:`srms_core.model.arm.load_params` and the nodes
(``srms_modal_ros``) share these rules, so one file gives one model everywhere.
"""
from __future__ import annotations

import difflib
import logging
from typing import Any, Mapping

from .schema import SPEC_BY_NAME, flatten
from .yaml_reader import excerpt

__all__ = ["NODE_PARAMETERS", "ROS_NODE_PARAMETERS", "unknown_parameter", "check_parameter_names",
           "is_parameter_file", "section_nodes", "node_parameters", "ignored_message", "wildcard_names"]

_LOG = logging.getLogger(__name__)

# -- ROS 2 parameter files: one behaviour for the CLI and the nodes -----------------------------
# A node started with `--ros-args --params-file F` takes, in file order (later wins), the
# `ros__parameters` of every section whose name matches it: `/**`, `/*`, `srms_sim`,
# `/srms_sim`, `/<ns>/srms_sim`, `/**/srms_sim` (rcl's rules; other nodes' sections are
# ignored). A key under a node's own section that it does not declare is refused (start-up
# exits 2 naming it, with a close match); a key under a wildcard section (`/**`, `/*`) that
# no srms node declares belongs to another node of the stack (robot_state_publisher's
# publish_frequency) and is ignored, as ROS 2 ignores it, with one INFO line naming it.

#: Parameters of the srms nodes besides the arm model, by node name. The nodes define them
#: (srms_modal_ros.reports / sim_support); test/ros/test_params_files.py checks these lists
#: against the parameters the nodes declare.
NODE_PARAMETERS: dict[str, tuple[str, ...]] = {
    "srms_modal": ("query.model", "query.n_modes", "query.n_mode_shapes", "query.n_samples", "query.tolerance",
                   "query.shaper_joint", "query.shaper", "query.shaper_modes", "query.shaper_drive",
                   "query.vibration_tolerance", "markers.frame_id", "markers.amplitude"),
    "srms_sim": ("joints", "command_interface", "publish_rate", "integration_step", "real_time_factor", "free_run.periods",
                 "damping_ratio", "basis", "max_frequency", "modes_per_link", "high_mode_damping", "foreshortening",
                 "integrator.method", "integrator.reference_solver", "integrator.step", "integrator.adaptive",
                 "integrator.max_step", "integrator.rho_inf", "integrator.rtol", "integrator.atol",
                 "start_paused", "publish_clock", "frame_id", "diagnostics_period", "arm_shape.rate",
                 "arm_shape.scale", "shaping.enabled", "shaping.shaper", "shaping.modes",
                 "shaping.vibration_tolerance", "servo.position_kp", "servo.position_kd", "servo.rate_gain",
                 "trajectory.goal_tolerance", "trajectory.path_tolerance", "trajectory.goal_time"),
}
#: Declared by rclpy on every node (a stack file may set them under `/**`).
ROS_NODE_PARAMETERS = ("use_sim_time", "start_type_description_service")
_IGNORED_PREFIXES = ("qos_overrides.",)  # rclpy's QoS overrides: accepted, our publishers take none


def unknown_parameter(name: str, known, where: str = "", node: str | None = None) -> ValueError:
    """The one-line error for an undeclared parameter ``name``: a close match if any,
    and which srms node declares it if another one does."""
    msg = f"unknown parameter {excerpt(name)}{where}"
    owners = [n for n, names in NODE_PARAMETERS.items() if name in names and n != node]
    close = difflib.get_close_matches(name, sorted(known), n=1, cutoff=0.75)
    if owners:
        msg += f" (a {owners[0]} parameter: put it under {owners[0]}:)"
    elif close:
        msg += f" (did you mean {close[0]!r}?)"
    else:
        msg += f"; known: {', '.join(sorted(known))}"
    return ValueError(msg)


def check_parameter_names(names, known, where: str = "", node: str | None = None) -> None:
    """ValueError (:func:`unknown_parameter`) for the first of ``names`` not in ``known``."""
    known = set(known)
    for name in names:
        if name not in known and not name.startswith(_IGNORED_PREFIXES):
            raise unknown_parameter(name, known, where, node)


def is_parameter_file(doc: Any) -> bool:
    """True for a ROS 2 parameter file (top-level sections holding ``ros__parameters``)."""
    return isinstance(doc, Mapping) and "ros__parameters" not in doc and \
        any(isinstance(v, Mapping) and "ros__parameters" in v for v in doc.values())


def section_nodes(key: str) -> tuple[bool, tuple[str, ...]]:
    """(wildcard?, the srms nodes a section name matches)."""
    last = str(key).rstrip("/").rsplit("/", 1)[-1]
    if last in ("*", "**"):
        return True, tuple(NODE_PARAMETERS)
    return False, (last,) if last in NODE_PARAMETERS else ()


def wildcard_names(doc: Mapping[str, Any]) -> set:
    """The dotted names given under the wildcard sections (``/**``, ``/*``) of a parameter file."""
    names: set = set()
    for key, block in doc.items():
        if section_nodes(key)[0] and isinstance(block, Mapping) and isinstance(block.get("ros__parameters"), Mapping):
            names |= set(flatten(block["ros__parameters"]))
    return names


def ignored_message(names, source: str) -> str:
    """The INFO line for keys under a wildcard section that no srms node declares."""
    known = set(SPEC_BY_NAME) | set(ROS_NODE_PARAMETERS) | {n for ns in NODE_PARAMETERS.values() for n in ns}
    parts = []
    for name in sorted(names):
        close = difflib.get_close_matches(name, sorted(known), n=1, cutoff=0.75)
        parts.append(excerpt(name, 60)[1:-1] + (f" (did you mean {close[0]!r}?)" if close else ""))
    return (f"{source}: ignoring {len(parts)} parameter(s) under /** that no srms node declares (for the "
            f"other nodes of the stack, as ROS 2 does): {', '.join(parts[:20])}"
            + (f", ... ({len(parts) - 20} more)" if len(parts) > 20 else ""))


def node_parameters(doc: Mapping[str, Any], source: str, node: str, ignored: set | None = None) -> dict:
    """Flat ``{dotted name: value}`` that ``node`` (srms_sim or srms_modal) takes from a
    parameter file, keys checked as the node checks them: under the node's own section
    an undeclared key is a ValueError (:func:`unknown_parameter`); under a wildcard
    section a key no srms node declares is left out, and added to ``ignored`` (None:
    logged at once, one INFO line, :func:`ignored_message`)."""
    arm = set(SPEC_BY_NAME)
    every_node = {n for ns in NODE_PARAMETERS.values() for n in ns}
    out: dict = {}
    skipped: set = set()
    for key, block in doc.items():
        if not isinstance(block, Mapping) or "ros__parameters" not in block:
            raise ValueError(f"{source}: section {excerpt(key)} has no ros__parameters (a ROS 2 parameter file "
                             f"has NODE: {{ros__parameters: {{...}}}} sections)")
        if block["ros__parameters"] is None:  # rcl refuses the whole file: "Cannot have a value before ..."
            raise ValueError(f"{source}: section {excerpt(key)}: ros__parameters is empty (null), which ROS 2 "
                             "refuses (a truncated file?): give its parameters, or write ros__parameters: {}")
        wildcard, nodes = section_nodes(key)
        if node not in nodes:
            continue  # another node's section
        params = block["ros__parameters"] or {}
        if not isinstance(params, Mapping):
            raise ValueError(f"{source}: section {excerpt(key)}: ros__parameters must be a mapping, "
                             f"got {excerpt(params)}")
        flat = flatten(params)
        if wildcard:
            declared = arm | set(ROS_NODE_PARAMETERS) | every_node
            skipped |= {k for k in flat if k not in declared and not k.startswith(_IGNORED_PREFIXES)}
            flat = {k: v for k, v in flat.items() if k not in skipped and
                    (k not in every_node or k in NODE_PARAMETERS[node])}
        else:
            known = arm | set(ROS_NODE_PARAMETERS) | set(NODE_PARAMETERS[node])
            check_parameter_names(flat, known, f" under {excerpt(key)} in {source}", node)
        out.update(flat)
    if skipped:
        if ignored is None:
            _LOG.info(ignored_message(skipped, source))
        else:
            ignored |= skipped
    return out
