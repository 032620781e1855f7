"""Arm description: typed, validated parameters in SI units.

One schema (:data:`SCHEMA`) is the single source of truth for parameter names,
units, allowed ranges and descriptions.  The YAML loader, the CLI overrides and
the ROS parameter declarations (``srms_modal_ros.ros_params``) all use it.

Names are dotted paths of the nested ROS-style parameter file::

    /**:
      ros__parameters:
        link1: {length: 6.37, ...}

Angles are radians inside the code; only names ending in ``_deg`` hold degrees.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources
from typing import Any, Mapping

import numpy as np

from .validation import number
from .yaml_safe import excerpt, load_yaml

__all__ = [
    "ParamSpec", "SCHEMA", "ArmModel", "load_params", "default_params_path",
    "parse_joints", "format_joints", "BASES",
    "NODE_PARAMETERS", "ROS_NODE_PARAMETERS", "check_parameter_names", "node_parameters", "stack_values",
]

BASES = ("fixed", "free")


@dataclass(frozen=True)
class ParamSpec:
    """One model parameter.

    ``kind`` is ``"float"``, ``"float3"``, ``"bool3"`` or ``"choice"``.
    ``low`` is the lower bound (``low_inclusive`` says whether it is allowed);
    ``high`` the upper bound (inclusive) or None.
    """

    name: str
    kind: str
    unit: str
    description: str
    low: float | None = None
    low_inclusive: bool = False
    high: float | None = None
    choices: tuple[str, ...] = ()

    def range_text(self) -> str:
        """Human-readable allowed range, used in every error message."""
        if self.kind == "choice":
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.kind == "bool3":
            return "3 booleans (true = locked)"
        lo = "(-inf" if self.low is None else ("[" if self.low_inclusive else "(") + f"{self.low:g}"
        hi = "inf)" if self.high is None else f"{self.high:g}]"
        span = f"{lo}, {hi}"
        return ("3 finite numbers, each in " if self.kind == "float3" else "a finite number in ") + span


def _pos(name, unit, desc):
    return ParamSpec(name, "float", unit, desc, low=0.0)


def _nonneg(name, unit, desc):
    return ParamSpec(name, "float", unit, desc, low=0.0, low_inclusive=True)


#: The parameter schema (order = order of documentation and ROS declaration).
SCHEMA: tuple[ParamSpec, ...] = (
    _pos("link1.length", "m", "length L1 of link 1 (upper arm), O1 to O2"),
    _pos("link1.mass_per_length", "kg/m", "mass per unit length m_b1 of link 1"),
    _pos("link1.flexural_rigidity", "N m^2", "bending stiffness EI1 of link 1"),
    _pos("link2.length", "m", "length L2 of link 2 (lower arm), O2 to O3"),
    _pos("link2.mass_per_length", "kg/m", "mass per unit length m_b2 of link 2"),
    _pos("link2.flexural_rigidity", "N m^2", "bending stiffness EI2 of link 2"),
    _nonneg("end_effector.length", "m", "length L3 of the rigid, massless end effector, O3 onwards"),
    _pos("payload.mass", "kg", "payload mass Mp"),
    _pos("payload.inertia", "kg m^2", "payload moment of inertia Ip about its centre of mass G"),
    _nonneg("payload.offset", "m", "distance a of G beyond the end of the end effector"),
    _pos("shuttle.mass", "kg", "Shuttle mass Ms (free base)"),
    _pos("shuttle.inertia", "kg m^2", "Shuttle moment of inertia Is about its centre of mass (free base)"),
    _nonneg("shuttle.offset", "m", "distance Delta_y of the Shuttle centre of mass from O1, along the Shuttle axis"),
    ParamSpec("joints.locked_stiffness", "float3", "N m/rad",
              "torsional stiffness lambda of each joint with its brake on", low=0.0),
    ParamSpec("joints.unlocked_stiffness", "float3", "N m/rad",
              "residual torsional stiffness of each back-driven (unlocked) joint", low=0.0),
    ParamSpec("joints.gear_inertia", "float3", "kg m^2",
              "reflected gear inertia Ig on the relative rotation of each unlocked joint",
              low=0.0, low_inclusive=True),
    ParamSpec("configuration.locked", "bool3", "",
              "brake state of joints 1-3 (true = locked; paper notation 1-1-1)"),
    ParamSpec("configuration.base", "choice", "",
              "'fixed' (Shuttle held) or 'free' (free-floating Shuttle)", choices=BASES),
    ParamSpec("configuration.theta_deg", "float3", "deg",
              "joint angles: Shuttle axis to link 1, link 1 to link 2, link 2 to end effector",
              low=-360.0, low_inclusive=True, high=360.0),
)

SPEC_BY_NAME: dict[str, ParamSpec] = {s.name: s for s in SCHEMA}


def _spec_number(spec: ParamSpec, value: Any, label: str) -> float:
    """:func:`srms_core.validation.number` in the spec's range; the message is the schema's
    (its range text, as msg_docs/parameters.md and the ROS parameter descriptors print it)."""
    low = -math.inf if spec.low is None else spec.low
    high = math.inf if spec.high is None else spec.high
    try:
        return number(label, value, low, high, low_open=not spec.low_inclusive)
    except (ValueError, OverflowError):  # OverflowError: an integer beyond the float range
        raise ValueError(f"{label} must be {spec.range_text()} [{spec.unit}], got {excerpt(value)}") from None


def validate_value(name: str, value: Any) -> Any:
    """Validate and normalise one parameter value; raise ValueError naming it.

    Returns a float, a tuple of 3 floats, a tuple of 3 bools or a str.
    """
    spec = SPEC_BY_NAME.get(name)
    if spec is None:
        raise ValueError(f"unknown parameter {excerpt(name)}; known: {', '.join(SPEC_BY_NAME)}")
    if spec.kind == "float":
        return _spec_number(spec, value, name)
    if spec.kind == "choice":
        if not isinstance(value, str) or value not in spec.choices:
            raise ValueError(f"{name} must be {spec.range_text()}, got {excerpt(value)}")
        return str(value)
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 3:
        raise ValueError(f"{name} must be {spec.range_text()}, got {excerpt(value)}")
    if spec.kind == "bool3":
        out = []
        for i, v in enumerate(value):
            if not isinstance(v, (bool, np.bool_)):
                raise ValueError(f"{name} (joint {i + 1}) must be a boolean (true = locked), got {excerpt(v)}")
            out.append(bool(v))
        return tuple(out)
    return tuple(_spec_number(spec, v, f"{name} (joint {i + 1})") for i, v in enumerate(value))


@dataclass(frozen=True)
class ArmModel:
    """The planar SRMS model and its configuration (SI units, radians).

    Build with :meth:`from_dict` / :func:`load_params` (validated) or
    :meth:`replace` (re-validated).  Attribute names follow the paper:
    ``L1, m1, EI1`` for link 1, ``L2, m2, EI2`` for link 2, ``L3`` end effector,
    ``Mp, Ip, a`` payload, ``Ms, Is, dy`` Shuttle.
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
        object.__setattr__(self, "values", checked)

    # -- construction -------------------------------------------------------
    @classmethod
    def from_dict(cls, nested: Mapping[str, Any], base: "ArmModel | None" = None) -> "ArmModel":
        """From a nested mapping (``{'link1': {'length': ...}}``) or dotted keys.

        Keys missing from ``nested`` are taken from ``base`` (default: the
        shipped data set).
        """
        flat = _flatten(nested)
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
        import yaml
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


def _flatten(nested: Mapping[str, Any], prefix: str = "") -> dict:
    out = {}
    for k, v in nested.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def parse_joints(text: str) -> tuple[bool, bool, bool]:
    """Parse the paper's joint notation ``'1-0-1'`` (1 = locked, joint 1 first)."""
    parts = str(text).strip().split("-")
    if len(parts) != 3 or any(p not in ("0", "1") for p in parts):
        raise ValueError(f"joints must be three 0/1 digits joined by '-' (1 = locked, joint 1 first), "
                         f"e.g. '1-0-1'; got {excerpt(text)}")
    return tuple(p == "1" for p in parts)


def format_joints(locked) -> str:
    """Inverse of :func:`parse_joints`."""
    return "-".join("1" if b else "0" for b in locked)


def default_params_path():
    """Path-like of the shipped default parameter file (``srms_core/data/default.yaml``)."""
    return resources.files("srms_core") / "data" / "default.yaml"


def _ros_parameters(doc: Any, source: str) -> Mapping[str, Any]:
    """Extract the ``ros__parameters`` block from a ROS 2 parameter file."""
    if not isinstance(doc, Mapping):
        raise ValueError(f"{source}: expected a mapping at top level")
    if len(doc) == 1:
        (node_block,) = doc.values()
        if isinstance(node_block, Mapping) and "ros__parameters" in node_block:
            return node_block["ros__parameters"] or {}
    if "ros__parameters" in doc:
        return doc["ros__parameters"] or {}
    return doc  # a plain nested parameter mapping


_DEFAULT: ArmModel | None = None


def default_model() -> ArmModel:
    """The shipped default data set (cached)."""
    global _DEFAULT
    if _DEFAULT is None:
        with resources.as_file(default_params_path()) as path:
            params = _ros_parameters(load_yaml(path, "shipped params file"), "default.yaml")
        _DEFAULT = ArmModel(_flatten(params))
    return _DEFAULT


def read_yaml(path, what: str = "params file"):
    """Parsed YAML of ``path`` (bounded: :func:`srms_core.yaml_safe.load_yaml`); unreadable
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
    doc = read_yaml(path) or {}
    if is_parameter_file(doc):  # `/**:` and node sections: what the srms nodes take (stack_values)
        return ArmModel(stack_values(doc, source))
    params = _ros_parameters(doc, source)
    if not isinstance(params, Mapping):
        raise ValueError(f"{source}: ros__parameters must be a mapping, got {excerpt(params)}")
    try:
        return ArmModel.from_dict(params)
    except ValueError as e:
        raise ValueError(f"{source}: {e}") from None


# -- ROS 2 parameter files: one behaviour for the CLI and the nodes -----------------------------
# A node started with `--ros-args --params-file F` takes, in file order (later wins), the
# `ros__parameters` of every section whose name matches it: `/**`, `/*`, `srms_sim`,
# `/srms_sim`, `/<ns>/srms_sim`, `/**/srms_sim` (rcl's rules; other nodes' sections are
# ignored). Both srms nodes reject a key they do not declare (start-up exits 2 naming it);
# the CLI takes the same sections and applies the same check, so one file gives one model
# everywhere.

#: Parameters of the srms nodes besides the arm model, by node name. The nodes define them
#: (srms_modal_ros.reports / sim_support); test/ros/test_params_files.py checks these lists
#: against the parameters the nodes declare.
NODE_PARAMETERS: dict[str, tuple[str, ...]] = {
    "srms_modal": ("query.model", "query.n_modes", "query.n_mode_shapes", "query.n_samples", "query.tolerance",
                   "markers.frame_id", "markers.amplitude"),
    "srms_sim": ("joints", "command_interface", "publish_rate", "integration_step", "real_time_factor",
                 "damping_ratio", "basis", "max_frequency", "modes_per_link", "high_mode_damping", "foreshortening",
                 "integrator.method", "integrator.reference_solver", "integrator.step", "integrator.adaptive",
                 "integrator.rho_inf", "integrator.rtol", "integrator.atol",
                 "start_paused", "publish_clock", "frame_id", "diagnostics_period", "arm_shape.rate",
                 "arm_shape.scale"),
}
#: Declared by rclpy on every node (a stack file may set them under `/**`).
ROS_NODE_PARAMETERS = ("use_sim_time", "start_type_description_service")
_IGNORED_PREFIXES = ("qos_overrides.",)  # rclpy's QoS overrides: accepted, our publishers take none


def unknown_parameter(name: str, known, where: str = "", node: str | None = None) -> ValueError:
    """The one-line error for an undeclared parameter ``name``: a close match if any,
    and which srms node declares it if another one does."""
    import difflib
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


def _section_nodes(key: str) -> tuple[bool, tuple[str, ...]]:
    """(wildcard?, the srms nodes a section name matches)."""
    last = str(key).rstrip("/").rsplit("/", 1)[-1]
    if last in ("*", "**"):
        return True, tuple(NODE_PARAMETERS)
    return False, (last,) if last in NODE_PARAMETERS else ()


def node_parameters(doc: Mapping[str, Any], source: str, node: str) -> dict:
    """Flat ``{dotted name: value}`` that ``node`` (srms_sim or srms_modal) takes from a
    parameter file, keys checked as the node checks them."""
    arm = set(SPEC_BY_NAME)
    out: dict = {}
    for key, block in doc.items():
        if not isinstance(block, Mapping) or "ros__parameters" not in block:
            raise ValueError(f"{source}: section {excerpt(key)} has no ros__parameters (a ROS 2 parameter file "
                             f"has NODE: {{ros__parameters: {{...}}}} sections)")
        wildcard, nodes = _section_nodes(key)
        if node not in nodes:
            continue  # another node's section
        params = block["ros__parameters"] or {}
        if not isinstance(params, Mapping):
            raise ValueError(f"{source}: section {excerpt(key)}: ros__parameters must be a mapping, "
                             f"got {excerpt(params)}")
        flat = _flatten(params)
        known = arm | set(ROS_NODE_PARAMETERS) | (set() if wildcard else set(NODE_PARAMETERS[node]))
        check_parameter_names(flat, known, f" under {excerpt(key)} in {source}", None if wildcard else node)
        out.update(flat)
    return out


def stack_values(doc: Mapping[str, Any], source: str) -> dict:
    """Arm values (dotted names, validated) of a parameter file as the srms nodes see it.

    The nodes with a section of their own are compared (both when neither has one): an
    arm parameter they would get with different values is an error, since the CLI has
    one model."""
    own = [n for n in NODE_PARAMETERS if any(not w and n in ns for w, ns in map(_section_nodes, doc))]
    models = {}
    for node in own or NODE_PARAMETERS:
        flat = node_parameters(doc, source, node)
        try:
            models[node] = ArmModel.from_dict({k: v for k, v in flat.items() if k in SPEC_BY_NAME})
        except ValueError as e:
            raise ValueError(f"{source}: {e}") from None
    first, *others = models.items()
    for node, model in others:
        for name in SPEC_BY_NAME:
            a, b = first[1].values[name], model.values[name]
            if a != b:
                raise ValueError(f"{source}: {first[0]} and {node} would run different models ({name} = "
                                 f"{a!r} and {b!r}); give it under /** (or the same value in both sections)")
    return dict(first[1].values)

