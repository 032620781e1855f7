"""ROS parameters from the core's schema: one source of truth for names, units and ranges.

The arm model is declared from :data:`srms_core.model.arm.SCHEMA` (the same dotted
names as ``srms_core/data/default.yaml``: ``link1.length`` ...), each with a
descriptor carrying its description, unit and range.  Node-specific parameters
(query defaults, rates, ...) are :class:`NodeParam` entries declared the same way.

:class:`ParameterGuard` validates every set request as a whole (the core's
``validate_value`` and ``ArmModel`` construction, i.e. the same checks as the
YAML loader and the CLI) and rejects it with the core's reason, so the node keeps
its previous state; accepted changes are handed to the node in one callback.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable, Iterable, Mapping, Sequence

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
from rclpy.exceptions import InvalidParameterTypeException
from rclpy.parameter import Parameter, parameter_value_to_python

from srms_core.model.arm import SCHEMA, SPEC_BY_NAME, ArmModel, ParamSpec, default_model, validate_value
from srms_core.model.yaml_reader import excerpt

__all__ = ["NodeParam", "arm_descriptor", "declare_arm", "declare_node_params",
           "ParameterGuard", "overrides_from_msgs", "apply_changes", "ARM_NAMES"]

ARM_NAMES = tuple(s.name for s in SCHEMA)

_ROS_TYPE = {"float": ParameterType.PARAMETER_DOUBLE, "float3": ParameterType.PARAMETER_DOUBLE_ARRAY,
             "bool3": ParameterType.PARAMETER_BOOL_ARRAY, "choice": ParameterType.PARAMETER_STRING}


@dataclass(frozen=True)
class NodeParam:
    """A node-specific parameter; its kind follows the type of ``default``
    (bool, int, float, str or a list of str).  ``low``/``high`` are inclusive."""

    name: str
    default: Any
    description: str
    unit: str = ""
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] = ()
    read_only: bool = False
    length: int | None = None  # lists only: required number of entries
    high_inclusive: bool = True
    low_inclusive: bool = True

    def range_text(self) -> str:
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if isinstance(self.default, bool):
            return "a boolean"
        if self._numbers():
            lo, hi = ("-inf" if self.low is None else f"{self.low:g}"), ("inf" if self.high is None else f"{self.high:g}")
            return (f"{self.length or 'a list of'} finite numbers, each in {'[' if self.low_inclusive or self.low is None else '('}"
                    f"{lo}, {hi}{']' if self.high_inclusive and self.high is not None else ')'}")
        if isinstance(self.default, list):
            return f"{self.length or 'a list of'} distinct non-empty strings"
        if isinstance(self.default, str):
            return "a non-empty string"
        lo = "-inf" if self.low is None else f"{self.low:g}"
        hi = "inf" if self.high is None else f"{self.high:g}"
        what = "an integer" if isinstance(self.default, int) else "a finite number"
        return f"{what} in {'[' if self.low_inclusive or self.low is None else '('}{lo}, {hi}{']' if self.high_inclusive and self.high is not None else ')'}"

    def _numbers(self) -> bool:
        """A list of floats (a DOUBLE_ARRAY parameter, ``low``/``high`` bound each entry)."""
        return isinstance(self.default, list) and bool(self.default) and isinstance(self.default[0], float)

    def validate(self, value: Any) -> Any:
        bad = ValueError(f"{self.name} must be {self.range_text()}"
                         f"{' [' + self.unit + ']' if self.unit else ''}, got {excerpt(value)}")
        d = self.default
        if isinstance(d, bool):
            if not isinstance(value, bool):
                raise bad
            return value
        if isinstance(d, str):
            if not isinstance(value, str) or not value or (self.choices and value not in self.choices):
                raise bad
            return value
        if self._numbers():
            if isinstance(value, str) or not hasattr(value, "__len__") or \
                    (self.length is not None and len(value) != self.length):
                raise bad
            scalar = NodeParam(self.name, 0.0, "", low=self.low, high=self.high, low_inclusive=self.low_inclusive,
                               high_inclusive=self.high_inclusive)
            try:
                return [scalar.validate(v) for v in value]
            except ValueError:
                raise bad from None
        if isinstance(d, list):
            if isinstance(value, str) or not hasattr(value, "__len__"):
                raise bad
            out = list(value)
            if not all(isinstance(v, str) and v for v in out) or len(set(out)) != len(out) or \
                    (self.length is not None and len(out) != self.length):
                raise bad
            return out
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad
        if isinstance(d, int) and not isinstance(value, int):
            raise bad
        v = int(value) if isinstance(d, int) else float(value)
        if not math.isfinite(v) or (self.low is not None and (v < self.low or (v == self.low and not self.low_inclusive))) or \
                (self.high is not None and (v > self.high or (v == self.high and not self.high_inclusive))):
            raise bad
        return v

    def descriptor(self) -> ParameterDescriptor:
        desc = ParameterDescriptor(
            name=self.name, read_only=self.read_only,
            description=self.description + (f" [{self.unit}]" if self.unit else ""),
            additional_constraints=self.range_text())
        d = self.default
        if isinstance(d, int) and not isinstance(d, bool):
            desc.integer_range = [IntegerRange(
                from_value=int(self.low if self.low is not None else -2**63),
                to_value=int(self.high if self.high is not None else 2**63 - 1), step=0)]
        elif isinstance(d, float):
            desc.floating_point_range = [FloatingPointRange(
                from_value=-math.inf if self.low is None else float(self.low),
                to_value=math.inf if self.high is None else float(self.high), step=0.0)]
        return desc


def arm_descriptor(spec: ParamSpec) -> ParameterDescriptor:
    """Descriptor of one arm parameter: description with unit, range text and
    (for numbers) a FloatingPointRange.  ROS ranges are inclusive; an exclusive
    lower bound such as ``(0, inf)`` is enforced by the on-set validation."""
    desc = ParameterDescriptor(
        name=spec.name, type=_ROS_TYPE[spec.kind],
        description=spec.description + (f" [{spec.unit}]" if spec.unit else ""),
        additional_constraints=spec.range_text())
    if spec.kind in ("float", "float3"):
        desc.floating_point_range = [FloatingPointRange(
            from_value=-math.inf if spec.low is None else float(spec.low),
            to_value=math.inf if spec.high is None else float(spec.high), step=0.0)]
    return desc


def _ros_value(spec: ParamSpec, value: Any) -> Any:
    """Core value -> value of the declared ROS type (tuples -> lists, numbers -> float)."""
    if spec.kind == "float":
        return float(value)
    if spec.kind == "float3":
        return [float(v) for v in value]
    if spec.kind == "bool3":
        return [bool(v) for v in value]
    return str(value)


def _coerce(name: str, value: Any) -> Any:
    """Integers given for a float (array) arm parameter become floats, as the YAML
    loader accepts them (``length: 7`` in a params file, ``ros2 param set ... 7``)."""
    spec = SPEC_BY_NAME.get(name)
    if spec is None:
        return value
    if spec.kind == "float" and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if spec.kind == "float3" and not isinstance(value, (str, bytes)) and hasattr(value, "__len__") and \
            len(value) > 0 and all(isinstance(v, int) and not isinstance(v, bool) for v in value):
        return [float(v) for v in value]
    return value


def _plain(value: Any) -> Any:
    """array.array / tuple values of array parameters -> list."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__iter__"):
        return value
    return list(value)


def declare_arm(node, defaults: ArmModel | None = None) -> ArmModel:
    """Declare every SCHEMA parameter on ``node`` (overrides from ``--params-file``
    or ``-p`` apply) and return the validated ArmModel.

    Raises ValueError naming the parameter when the overrides are invalid."""
    defaults = defaults or default_model()
    values = {}
    for spec in SCHEMA:
        default = _ros_value(spec, defaults.values[spec.name])
        try:
            p = node.declare_parameter(spec.name, default, arm_descriptor(spec))
        except InvalidParameterTypeException:
            # An integer where a double is declared (``length: 7``): accept it as the
            # core's loader does.  rclpy has no public accessor for the override.
            override = getattr(node, "_parameter_overrides", {}).get(spec.name)
            value = _coerce(spec.name, override.value) if override is not None else None
            if override is None or value is override.value:
                raise ValueError(f"{spec.name} must be {spec.range_text()}"
                                 f"{' [' + spec.unit + ']' if spec.unit else ''}, "
                                 f"got {excerpt(None if override is None else override.value)}") from None
            p = node.declare_parameter(spec.name, value, arm_descriptor(spec), ignore_override=True)
        values[spec.name] = p.value
    return ArmModel(values)


def declare_node_params(node, params: Sequence[NodeParam]) -> dict:
    """Declare node-specific parameters and return their validated values."""
    out = {}
    for np_ in params:
        default = list(np_.default) if isinstance(np_.default, list) else np_.default
        if isinstance(default, list) and not default:
            p = node.declare_parameter(np_.name, Parameter.Type.STRING_ARRAY, np_.descriptor())
        else:
            p = node.declare_parameter(np_.name, default, np_.descriptor())
        out[np_.name] = np_.validate(p.value)
    return out


def apply_changes(arm: ArmModel, values: Mapping[str, Any], changes: Mapping[str, Any],
                  node_params: Mapping[str, NodeParam]) -> tuple[ArmModel, dict, set]:
    """Validate ``changes`` (name -> python value) against the current state.

    Returns ``(new_arm, new_values, changed_names)``; raises ValueError with a
    reason naming the parameter.  Names that are neither arm nor node parameters
    (``use_sim_time``, ...) are ignored here."""
    arm_changes = {}
    new_values = dict(values)
    for name, value in changes.items():
        if name in SPEC_BY_NAME:
            value = _coerce(name, value)
            validate_value(name, value)
            arm_changes[name] = value
        elif name in node_params:
            new_values[name] = node_params[name].validate(value)
    new_arm = arm.with_values(arm_changes) if arm_changes else arm
    changed = {n for n in arm_changes if new_arm.values[n] != arm.values[n]}
    changed |= {n for n in new_values if new_values[n] != values.get(n)}
    return new_arm, new_values, changed


def overrides_from_msgs(msgs: Iterable[Any], known: Iterable[str]) -> dict:
    """rcl_interfaces/msg/Parameter list -> {name: python value}; unknown names raise."""
    known = set(known)
    out = {}
    for m in msgs:
        if m.name not in known:
            raise ValueError(f"unknown parameter {excerpt(m.name)}; known: {', '.join(sorted(known))}")
        if m.value.type == ParameterType.PARAMETER_NOT_SET:
            raise ValueError(f"{m.name}: no value given (parameter type not set)")
        out[m.name] = _plain(parameter_value_to_python(m.value))
    return out


class ParameterGuard:
    """Validate-then-commit for a node's parameters.

    * pre-set: integers for float arm parameters become doubles;
    * on-set: the whole request is checked against the current state with
      :func:`apply_changes` (and ``extra_check(arm, values)`` if given); a failure
      rejects all of it with the reason, nothing changes;
    * post-set: the new state is stored and ``on_change(arm, values, changed)`` runs.

    Set requests run one at a time (the node's default callback group). On a
    single-threaded node every other callback runs between them too, so ``arm`` and
    ``values`` are one consistent pair; a node that serves from other threads (srms_modal)
    keeps its own snapshot, replaced whole in ``on_change``.
    """

    def __init__(self, node, arm: ArmModel, values: Mapping[str, Any], node_params: Sequence[NodeParam],
                 on_change: Callable[[ArmModel, dict, set], None] | None = None,
                 extra_check: Callable[[ArmModel, dict], None] | None = None):
        self.arm = arm
        self.values = dict(values)
        self.params = {p.name: p for p in node_params}
        self._on_change = on_change
        self._extra_check = extra_check
        node.add_pre_set_parameters_callback(self._pre_set)
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._post_set)

    @staticmethod
    def _pre_set(parameters: list) -> list:
        out = []
        for p in parameters:
            v = _coerce(p.name, p.value)
            out.append(p if v is p.value else Parameter(p.name, value=v))
        return out

    def _evaluate(self, parameters: list):
        changes = {p.name: _plain(p.value) for p in parameters}
        arm, values, changed = apply_changes(self.arm, self.values, changes, self.params)
        if self._extra_check is not None:
            self._extra_check(arm, values)
        return arm, values, changed

    def _on_set(self, parameters: list) -> SetParametersResult:
        try:
            self._evaluate(parameters)
        except ValueError as e:
            return SetParametersResult(successful=False, reason=str(e))
        return SetParametersResult(successful=True)

    def _post_set(self, parameters: list) -> None:
        arm, values, changed = self._evaluate(parameters)
        self.arm, self.values = arm, values
        if changed and self._on_change is not None:
            self._on_change(arm, dict(values), changed)


def markdown_table(params: Sequence[NodeParam]) -> str:
    """The documentation table of node parameters (msg_docs/ros.md embeds it verbatim; tested)."""
    def fmt(v):
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, list):
            return "[" + ", ".join(str(x) for x in v) + "]"
        return f"{v:g}" if isinstance(v, float) else str(v)
    rows = ["| name | type | unit | allowed | default | meaning |", "|---|---|---|---|---|---|"]
    for p in params:
        kind = ("bool" if isinstance(p.default, bool) else "integer" if isinstance(p.default, int) else
                "double" if isinstance(p.default, float) else "double[]" if p._numbers() else "string[]" if isinstance(p.default, list) else "string")
        allowed = p.range_text() + (" (read-only)" if p.read_only else "")
        rows.append(f"| `{p.name}` | {kind} | {p.unit or '-'} | {allowed} | {fmt(p.default)} | {p.description} |")
    return "\n".join(rows)
