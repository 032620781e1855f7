"""Arm description: typed, validated parameters in SI units.

:class:`ArmModel` holds one value of every parameter of the schema
(:data:`srms_core.model.schema.SCHEMA`, the single source of truth for parameter names,
units, allowed ranges and descriptions), validated on construction; :func:`load_params`
reads a ROS 2 parameter file (the sections the srms nodes take:
:mod:`srms_core.model.parameter_files`), :func:`default_model` the shipped data set.

Names are dotted paths of the nested ROS-style parameter file::

    /**:
      ros__parameters:
        link1: {length: 6.37, ...}

Angles are radians inside the code; only names ending in ``_deg`` hold degrees.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field
from importlib import resources
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np
import yaml

from .parameter_files import (
    NODE_PARAMETERS,
    ignored_message,
    ROS_NODE_PARAMETERS,
    check_parameter_names,
    is_parameter_file,
    node_parameters,
    section_nodes,
    unknown_parameter,
)
from .schema import BASES, SCHEMA, SPEC_BY_NAME, ParamSpec, flatten, format_joints, parse_joints, validate_value
from .yaml_reader import excerpt, load_yaml

_LOG = logging.getLogger(__name__)

__all__ = [
    "ParamSpec", "SCHEMA", "ArmModel", "load_params", "default_model", "default_params_path",
    "parse_joints", "format_joints", "BASES",
    "NODE_PARAMETERS", "ROS_NODE_PARAMETERS", "check_parameter_names", "node_parameters", "stack_values",
]


@dataclass(frozen=True)
class ArmModel:
    """The planar SRMS model and its configuration (SI units, radians).

    Build with :meth:`from_dict` / :func:`load_params` (validated) or
    :meth:`replace` (re-validated).  Attribute names follow the paper:
    ``L1, m1, EI1`` for link 1, ``L2, m2, EI2`` for link 2, ``L3`` end effector,
    ``Mp, Ip, a`` payload, ``Ms, Is, dy`` Shuttle.

    Immutable: ``values`` (dotted name -> validated value) is a read-only mapping, and
    :meth:`with_values` / :meth:`with_configuration` / :meth:`replace` return new models.
    """

    values: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        checked = {}
        for spec in SCHEMA:
            if spec.name not in self.values:
                raise ValueError(f"missing parameter {spec.name!r} ({spec.description}; {spec.range_text()})")
            checked[spec.name] = validate_value(spec.name, self.values[spec.name])
        extra = set(self.values) - set(checked)
        if extra:
            raise ValueError(f"unknown parameter(s) {excerpt(sorted(map(str, extra)))}; known: "
                             f"{', '.join(SPEC_BY_NAME)}")
        object.__setattr__(self, "values", MappingProxyType(checked))  # read-only: the model is immutable

    def __reduce__(self):
        """Pickled as its plain values (a read-only mapping view cannot be pickled)."""
        return ArmModel, (dict(self.values),)

    # -- construction -------------------------------------------------------
    @classmethod
    def from_dict(cls, nested: Mapping[str, Any], base: "ArmModel | None" = None) -> "ArmModel":
        """From a nested mapping (``{'link1': {'length': ...}}``) or dotted keys.

        Keys missing from ``nested`` are taken from ``base`` (default: the
        shipped data set).
        """
        flat = flatten(nested)
        merged = dict((base or default_model()).values)
        for k, v in flat.items():
            if k not in SPEC_BY_NAME:
                raise ValueError(f"unknown parameter {excerpt(k)}; known: {', '.join(SPEC_BY_NAME)}")
            merged[k] = v
        return cls(merged)

    def replace(self, **dotted: Any) -> "ArmModel":
        """Copy with some parameters changed; keys use ``__`` for dots
        (``replace(link1__length=7.0)``) or pass a dict via ``with_values``."""
        return self.with_values({k.replace("__", "."): v for k, v in dotted.items()})

    def with_values(self, changes: Mapping[str, Any]) -> "ArmModel":
        """Copy with the dotted-name parameters in ``changes`` replaced."""
        merged = dict(self.values)
        for k, v in changes.items():
            if k not in SPEC_BY_NAME:
                raise ValueError(f"unknown parameter {excerpt(k)}; known: {', '.join(SPEC_BY_NAME)}")
            merged[k] = v
        return ArmModel(merged)

    def with_configuration(self, locked=None, base=None, theta_deg=None) -> "ArmModel":
        """Copy with the configuration overridden (None keeps the current value)."""
        ch = {}
        if locked is not None:
            ch["configuration.locked"] = tuple(locked)
        if base is not None:
            ch["configuration.base"] = base
        if theta_deg is not None:
            ch["configuration.theta_deg"] = tuple(theta_deg)
        return self.with_values(ch)

    def to_nested(self) -> dict:
        """Nested plain-Python dict (lists, not tuples) as in the YAML file."""
        out: dict = {}
        for k, v in self.values.items():
            grp, key = k.split(".")
            out.setdefault(grp, {})[key] = list(v) if isinstance(v, tuple) else v
        return out

    def to_yaml(self) -> str:
        """ROS-style parameter file text for this model."""
        return yaml.safe_dump({"/**": {"ros__parameters": self.to_nested()}}, sort_keys=False)

    # -- physics accessors (SI, radians) -------------------------------------
    L1 = property(lambda s: s.values["link1.length"])
    m1 = property(lambda s: s.values["link1.mass_per_length"])
    EI1 = property(lambda s: s.values["link1.flexural_rigidity"])
    L2 = property(lambda s: s.values["link2.length"])
    m2 = property(lambda s: s.values["link2.mass_per_length"])
    EI2 = property(lambda s: s.values["link2.flexural_rigidity"])
    L3 = property(lambda s: s.values["end_effector.length"])
    Mp = property(lambda s: s.values["payload.mass"])
    Ip = property(lambda s: s.values["payload.inertia"])
    a = property(lambda s: s.values["payload.offset"])
    Ms = property(lambda s: s.values["shuttle.mass"])
    Is = property(lambda s: s.values["shuttle.inertia"])
    dy = property(lambda s: s.values["shuttle.offset"])
    locked = property(lambda s: s.values["configuration.locked"])
    base = property(lambda s: s.values["configuration.base"])
    theta_deg = property(lambda s: s.values["configuration.theta_deg"])

    @property
    def theta(self) -> np.ndarray:
        """Joint angles (3,) [rad]."""
        return np.radians(np.asarray(self.theta_deg, dtype=float))

    @property
    def joint_stiffness(self) -> np.ndarray:
        """Effective torsional stiffness of each joint (3,) [N m/rad] for the current brakes."""
        lk = np.asarray(self.values["joints.locked_stiffness"])
        un = np.asarray(self.values["joints.unlocked_stiffness"])
        return np.where(self.locked, lk, un)

    @property
    def joint_inertia(self) -> np.ndarray:
        """Reflected gear inertia acting on each joint's relative rotation (3,) [kg m^2]
        (zero for a locked joint: the brake holds the gear train)."""
        return np.where(self.locked, 0.0, np.asarray(self.values["joints.gear_inertia"]))

    @property
    def joints_label(self) -> str:
        """Paper notation of the brake states, e.g. ``'1-0-1'``."""
        return format_joints(self.locked)



def default_params_path():
    """Path-like of the shipped default parameter file (``srms_core/data/default.yaml``)."""
    return resources.files("srms_core") / "data" / "default.yaml"


def ros_parameters(doc: Any, source: str) -> Mapping[str, Any]:
    """Extract the ``ros__parameters`` block from a ROS 2 parameter file."""
    if not isinstance(doc, Mapping):
        raise ValueError(f"{source}: expected a mapping at top level")
    if len(doc) == 1:
        (node_block,) = doc.values()
        if isinstance(node_block, Mapping) and "ros__parameters" in node_block:
            doc = node_block
    if "ros__parameters" in doc:
        if doc["ros__parameters"] is None:  # as rcl, which refuses the file (node_parameters)
            raise ValueError(f"{source}: ros__parameters is empty (null), which ROS 2 refuses (a truncated "
                             "file?): give its parameters, or write ros__parameters: {}")
        return doc["ros__parameters"]
    return doc  # a plain nested parameter mapping


_DEFAULT: ArmModel | None = None


def default_model() -> ArmModel:
    """The shipped default data set (cached)."""
    global _DEFAULT
    if _DEFAULT is None:
        with resources.as_file(default_params_path()) as path:
            params = ros_parameters(load_yaml(path, "shipped params file"), "default.yaml")
        _DEFAULT = ArmModel(flatten(params))
    return _DEFAULT


def read_yaml(path, what: str = "params file"):
    """Parsed YAML of ``path`` (bounded: :func:`srms_core.model.yaml_reader.load_yaml`); unreadable
    files, invalid or hostile YAML raise ValueError starting with ``what`` and the path."""
    return load_yaml(path, what)


def load_params(path=None) -> ArmModel:
    """Load a ROS-style parameter YAML file (``/**: ros__parameters: ...``).

    Parameters missing from the file take the shipped defaults; unknown
    parameters and invalid values raise ValueError naming them.
    ``path=None`` returns the shipped data set.
    """
    if path is None:
        return default_model()
    if isinstance(path, str) and not path.strip():
        raise ValueError("params file: empty file name")
    source = f"params file {path!s}"
    doc = read_yaml(path)
    if doc is None:  # as the nodes: rcl refuses a parameter file without a node section
        raise ValueError(f"{source}: empty (no /**: ros__parameters: section); leave --params out for the "
                         "shipped data set")
    if is_parameter_file(doc):  # `/**:` and node sections: what the srms nodes take (stack_values)
        return ArmModel(stack_values(doc, source))
    params = ros_parameters(doc, source)
    if not isinstance(params, Mapping):
        raise ValueError(f"{source}: ros__parameters must be a mapping, got {excerpt(params)}")
    try:
        return ArmModel.from_dict(params)
    except ValueError as e:
        raise ValueError(f"{source}: {e}") from None



def stack_values(doc: Mapping[str, Any], source: str) -> dict:
    """Arm values (dotted names, validated) of a parameter file as the srms nodes see it.

    The nodes with a section of their own are compared (both when neither has one): an
    arm parameter they would get with different values is an error, since the CLI has
    one model."""
    own = [n for n in NODE_PARAMETERS if any(not w and n in ns for w, ns in map(section_nodes, doc))]
    models, ignored = {}, set()
    for node in own or NODE_PARAMETERS:
        flat = node_parameters(doc, source, node, ignored)
        try:
            models[node] = ArmModel.from_dict({k: v for k, v in flat.items() if k in SPEC_BY_NAME})
        except ValueError as e:
            raise ValueError(f"{source}: {e}") from None
    if ignored:  # keys under /** for the stack's other nodes: one INFO line, as a node logs it
        _LOG.info(ignored_message(ignored, source))
    first, *others = models.items()
    for node, model in others:
        for name in SPEC_BY_NAME:
            a, b = first[1].values[name], model.values[name]
            if a != b:
                raise ValueError(f"{source}: {first[0]} and {node} would run different models ({name} = "
                                 f"{a!r} and {b!r}); give it under /** (or the same value in both sections)")
    return dict(first[1].values)

