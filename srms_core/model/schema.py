"""The parameter schema: the single source of truth for the names, units, allowed
ranges and descriptions of the arm's parameters (:data:`SCHEMA`), and the check of one
value against it (:func:`validate_value`).

The YAML loader and :class:`~srms_core.model.arm.ArmModel` (:mod:`srms_core.model.arm`), the
batched cases (:mod:`srms_core.model.cases`), the CLI overrides and the ROS parameter
declarations (``srms_modal_ros.ros_params``) all use it.  Names are dotted paths of the
nested ROS-style parameter file (``link1.length``; :func:`flatten`).  Angles are radians
inside the code; only names ending in ``_deg`` hold degrees.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from .validation import number
from .yaml_reader import excerpt

__all__ = ["ParamSpec", "SCHEMA", "SPEC_BY_NAME", "BASES", "validate_value", "flatten", "parse_joints",
           "format_joints"]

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

    def admits(self, value) -> np.ndarray:
        """Element-wise: ``value`` (a number or an array of numbers) finite and within
        the allowed range, as a bool array of its shape (the one range check of the
        schema: ArmModel, the batched cases, study rows, the fit bounds, the draws)."""
        x = np.asarray(value, dtype=float)
        with np.errstate(invalid="ignore"):
            ok = np.isfinite(x)
            if self.low is not None:
                ok &= (x >= self.low) if self.low_inclusive else (x > self.low)
            if self.high is not None:
                ok &= x <= self.high
        return ok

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


def _link(k: int, role: str) -> tuple[ParamSpec, ...]:
    """Length L_k, mass per unit length m_bk and bending stiffness EI_k of link k, the
    uniform Euler-Bernoulli beam from joint O_k to joint O_k+1."""
    return (_pos(f"link{k}.length", "m", f"length L{k} of link {k} ({role}), O{k} to O{k + 1}"),
            _pos(f"link{k}.mass_per_length", "kg/m", f"mass per unit length m_b{k} of link {k}"),
            _pos(f"link{k}.flexural_rigidity", "N m^2", f"bending stiffness EI{k} of link {k}"))


def _rigid_body(group: str, mass: str, inertia: str, offset: str) -> tuple[ParamSpec, ...]:
    """Mass [kg], moment of inertia [kg m^2] and centre-of-mass offset [m] of a rigid body."""
    return _pos(f"{group}.mass", "kg", mass), _pos(f"{group}.inertia", "kg m^2", inertia), \
        _nonneg(f"{group}.offset", "m", offset)


#: The parameter schema (order = order of documentation and ROS declaration).
SCHEMA: tuple[ParamSpec, ...] = (
    *_link(1, "upper arm"),
    *_link(2, "lower arm"),
    _nonneg("end_effector.length", "m", "length L3 of the rigid, massless end effector, O3 onwards"),
    *_rigid_body("payload", "payload mass Mp", "payload moment of inertia Ip about its centre of mass G",
                 "distance a of G beyond the end of the end effector"),
    *_rigid_body("shuttle", "Shuttle mass Ms (free base)",
                 "Shuttle moment of inertia Is about its centre of mass (free base)",
                 "distance Delta_y of the Shuttle centre of mass from O1, along the Shuttle axis"),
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
    """:func:`srms_core.model.validation.number` in the spec's range; the message is the schema's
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



def flatten(nested: Mapping[str, Any], prefix: str = "") -> dict:
    """``{'link1': {'length': 6.37}}`` -> ``{'link1.length': 6.37}`` (dotted names)."""
    out = {}
    for k, v in nested.items():
        key = f"{prefix}{k}"
        if isinstance(v, Mapping):
            out.update(flatten(v, key + "."))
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

