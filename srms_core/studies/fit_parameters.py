"""The fitted quantities of a calibration (:mod:`srms_core.studies.calibration`).

A fitted quantity is a numeric model parameter of the schema
(:data:`srms_core.model.arm.SCHEMA`), named as in the parameter YAML file, one element
``name[i]`` of a 3-vector, or a tie ``a=b`` of parameters of one unit fitted as one
value.  Here: the names that can be fitted, their parsing and fit bounds
(:func:`fit_parameters`), reading and setting their values in an
:class:`~srms_core.model.arm.ArmModel`, and the solver's coordinates
(:class:`FitCoordinates`: ln of the value, or the value itself for a parameter
whose lower bound is 0).
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from ..model.arm import SCHEMA, SPEC_BY_NAME, ArmModel
from ..model.validation import number

__all__ = ["FitParameter", "fittable_names", "fit_parameters", "value_of", "apply_values", "FitCoordinates",
           "DEFAULT_RANGE"]

#: Default fit bounds of a parameter: its start value divided / multiplied by this.
DEFAULT_RANGE = 1e3

_MEMBER = re.compile(r"^([A-Za-z0-9_]+\.[A-Za-z0-9_]+)(?:\[(\d+)\])?$")


def fittable_names() -> list[str]:
    """Names that can be fitted: every float parameter, and every element
    ``name[i]`` of a float3 parameter (``configuration.*`` excluded: the
    configuration is set per measurement case)."""
    out = []
    for s in SCHEMA:
        if s.name.startswith("configuration."):
            continue
        if s.kind == "float":
            out.append(s.name)
        elif s.kind == "float3":
            out += [f"{s.name}[{i}]" for i in range(3)]
    return out


@dataclass(frozen=True)
class FitParameter:
    """One fitted quantity.

    Attributes
    ----------
    name : str
        As given: ``'link1.flexural_rigidity'``, ``'joints.locked_stiffness[2]'``
        or a tie ``'link1.mass_per_length=link2.mass_per_length'`` (one value
        for all members).
    targets : tuple of (str, int or None)
        The schema parameters (and float3 index) it sets.
    unit : str
    low, high : float
        Fit bounds.
    log : bool
        True: fitted as ln(value) (low > 0); False: linearly.
    """

    name: str
    targets: tuple
    unit: str
    low: float
    high: float
    log: bool


def _allowed_text() -> str:
    return ", ".join(fittable_names()) + " (tie members with '=', e.g. " \
        "'link1.mass_per_length=link2.mass_per_length')"


def _parse_member(text: str, whole: str) -> tuple[str, int | None]:
    m = _MEMBER.match(text.strip())
    spec = SPEC_BY_NAME.get(m.group(1)) if m else None
    if spec is None:
        raise ValueError(f"unknown parameter {text.strip()!r} in --fit {whole!r}; allowed: {_allowed_text()}")
    name, idx = m.group(1), m.group(2)
    if name.startswith("configuration."):
        raise ValueError(f"{name} is not a model parameter that can be fitted ({spec.kind}: the configuration "
                         f"is set per measurement case); allowed: {_allowed_text()}")
    if spec.kind == "float":
        if idx is not None:
            raise ValueError(f"{name} is a single number: no index [{idx}] allowed")
        return name, None
    if spec.kind == "float3":
        if idx is None or int(idx) > 2:
            raise ValueError(f"{name} has 3 elements: fit one as {name}[0], {name}[1] or {name}[2]"
                             + ("" if idx is None else f", got index [{idx}]"))
        return name, int(idx)
    raise ValueError(f"{name} is not numeric ({spec.kind}: {spec.range_text()}); allowed: {_allowed_text()}")


def value_of(arm: ArmModel, target) -> float:
    name, idx = target
    v = arm.values[name]
    return float(v if idx is None else v[idx])


def apply_values(arm: ArmModel, params: Sequence[FitParameter], values: Sequence[float]) -> ArmModel:
    changes: dict = {}
    for p, v in zip(params, values):
        for name, idx in p.targets:
            if idx is None:
                changes[name] = float(v)
            else:
                cur = list(changes.get(name, arm.values[name]))
                cur[idx] = float(v)
                changes[name] = tuple(cur)
    return arm.with_values(changes)


def _bounds_of(name: str, bounds: Mapping | None, start: float, unit: str, low_ok) -> tuple[float, float]:
    if bounds is not None and name in bounds:
        b = bounds[name]
        if isinstance(b, (str, bytes)) or not hasattr(b, "__len__") or len(b) != 2:
            raise ValueError(f"bounds of {name} must be (low, high) [{unit}], got {b!r}")
        try:
            lo, hi = (number(f"bounds of {name}", v) for v in b)
        except ValueError:
            raise ValueError(f"bounds of {name} must be two finite numbers [{unit}], got {b!r}") from None
        if not lo < hi:
            raise ValueError(f"impossible bounds for {name}: low {lo:g} >= high {hi:g} [{unit}]")
        if not low_ok(lo):
            raise ValueError(f"impossible bounds for {name}: low {lo:g} is outside the parameter's "
                             f"allowed range ({unit}); it must be a positive physical value")
        return lo, hi
    if start > 0:
        return start / DEFAULT_RANGE, start * DEFAULT_RANGE
    raise ValueError(f"{name} starts at {start:g}: no default bounds (start/{DEFAULT_RANGE:g}, "
                     f"start*{DEFAULT_RANGE:g}); give bounds for it")


def fit_parameters(arm: ArmModel, fit_names, bounds: Mapping | None) -> list[FitParameter]:
    if isinstance(fit_names, str):
        fit_names = [fit_names]
    fit_names = list(fit_names or [])
    if not fit_names:
        raise ValueError(f"no parameter to fit; allowed: {_allowed_text()}")
    if bounds is not None:
        unknown = sorted(set(bounds) - set(fit_names))
        if unknown:
            raise ValueError(f"bounds given for {unknown}, which are not fitted (fitted: {fit_names})")
    seen: dict = {}
    out = []
    for whole in fit_names:
        if not isinstance(whole, str):
            raise ValueError(f"parameter names must be strings, got {whole!r}")
        members = [_parse_member(t, whole) for t in whole.split("=")]
        for t in members:
            label = t[0] + ("" if t[1] is None else f"[{t[1]}]")
            if t in seen:
                raise ValueError(f"{label} is fitted twice (in {seen[t]!r} and {whole!r})")
            seen[t] = whole
        specs = [SPEC_BY_NAME[t[0]] for t in members]
        if len({s.unit for s in specs}) > 1:
            raise ValueError(f"tied parameters in {whole!r} have different units "
                             f"({', '.join(s.unit for s in specs)})")
        spec = specs[0]
        start = value_of(arm, members[0])

        def low_ok(v, specs=specs):
            return all(bool(s.admits(v)) for s in specs)

        lo, hi = _bounds_of(whole, bounds, start, spec.unit, low_ok)
        if any(s.high is not None and hi > s.high for s in specs):
            raise ValueError(f"impossible bounds for {whole}: high {hi:g} above the allowed "
                             f"{spec.range_text()}")
        out.append(FitParameter(whole, tuple(members), spec.unit, lo, hi, lo > 0))
    return out


class FitCoordinates:
    """Maps parameter values <-> solver coordinates u (u = ln(p/p_ref) or (p - p_ref)/scale)."""

    def __init__(self, params: Sequence[FitParameter], ref: np.ndarray):
        self.params = params
        self.log = np.array([p.log for p in params])
        self.ref = np.asarray(ref, dtype=float)
        self.scale = np.array([1.0 if p.log else (r if r > 0 else p.high - p.low)
                               for p, r in zip(params, ref)], dtype=float)
        self.ref_log = np.where(self.log, np.log(np.where(self.log, np.maximum(self.ref, 1e-300), 1.0)), 0.0)

    def to_u(self, p):
        p = np.asarray(p, dtype=float)
        return np.where(self.log, np.log(np.where(self.log, np.maximum(p, 1e-300), 1.0)) - self.ref_log,
                        (p - self.ref) / self.scale)

    def to_p(self, u):
        u = np.asarray(u, dtype=float)
        return np.where(self.log, np.exp(self.ref_log + np.where(self.log, u, 0.0)), self.ref + u * self.scale)

    def dp_du(self, p):
        """Derivative of the parameter with respect to u (for uncertainty propagation)."""
        return np.where(self.log, np.asarray(p, dtype=float), self.scale)

    def bounds(self):
        lo = np.array([p.low for p in self.params])
        hi = np.array([p.high for p in self.params])
        return self.to_u(lo), self.to_u(hi)

