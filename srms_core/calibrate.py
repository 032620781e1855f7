"""Model calibration: fit chosen parameters to measured natural frequencies.

An engineer holds the parameters they trust and fits the ones they do not to
modal-test data.  Here the data are natural frequencies of the arm in several
configurations (joint brakes, base, angles), listed in a measurement file
(``msg_docs/calibration.md``); the fitted parameters are any numeric model
parameters of the schema (:data:`srms_core.params.SCHEMA`), named as in the
parameter YAML file.

Method
------
Weighted least squares on log frequency,
``r_i = (ln omega_model_i - ln omega_meas_i) / (sigma_i / omega_meas_i)``,
with :func:`scipy.optimize.least_squares` (trust-region reflective, bounded),
in the log of each parameter (all fittable parameters are positive physical
quantities; a parameter whose lower bound is 0 is fitted linearly), from
several starts (the given values and seeded log-normal perturbations); the best
cost is kept.  The 1-sigma uncertainties come from the Jacobian at the optimum,
``cov = (J^T J)^-1`` with the stated measurement uncertainties (not rescaled by
the misfit; ``sigma_scaled`` is).  Parameters the data cannot identify are
flagged: a numerically rank-deficient J (singular values), a relative
uncertainty above ``max_relative_sigma``, |correlation| above
``max_correlation`` with another fitted parameter, or a value at a bound.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
from scipy.optimize import least_squares

from .eigen import MODELS, frequencies
from .validation import MAX_MODES, choice, integer, number
from .yaml_safe import excerpt
from .params import (BASES, read_yaml, SCHEMA, SPEC_BY_NAME, ArmModel, format_joints, parse_joints,
                     validate_value)

__all__ = [
    "Measurement", "FitParameter", "CalibrationResult", "load_measurements", "parse_measurements",
    "fittable_names", "calibrate", "calibration_report", "calibration_text", "run_calibration",
    "write_params", "example_measurements_path", "DEFAULT_SIGMA_RAD_S", "DEFAULT_RANGE",
]

SCHEMA_VERSION = 1
#: Default measurement uncertainty [rad/s]: half the last printed digit of a
#: two-decimal frequency (the paper's rounding).
DEFAULT_SIGMA_RAD_S = 0.005
#: Default fit bounds of a parameter: its start value divided / multiplied by this.
DEFAULT_RANGE = 1e3
#: Relative step of the central-difference Jacobian used for the uncertainties.
JAC_STEP = 1e-5
#: Singular values below RCOND * largest count as zero (rank deficiency).
RCOND = 1e-6
#: Most starts of one fit (each a full least-squares run).
MAX_STARTS = 100

_CASE_KEYS = ("joints", "base", "theta_deg", "mode", "omega_rad_s", "sigma_rad_s", "weight", "label")
_MEMBER = re.compile(r"^([A-Za-z0-9_]+\.[A-Za-z0-9_]+)(?:\[(\d+)\])?$")


# --------------------------------------------------------------------------
# measurements
# --------------------------------------------------------------------------
def _positive(what: str, value) -> float:
    return number(what, value, 0.0, low_open=True)


@dataclass(frozen=True)
class Measurement:
    """One measured natural frequency.

    Attributes
    ----------
    joints : str
        Brake states in paper notation, ``'1-0-1'`` (1 = locked, joint 1 first).
    base : {'fixed', 'free'}
    theta_deg : tuple of 3 float
        Joint angles [deg].
    mode : int
        Flexible mode number, 1-based (1 = fundamental, the first mode above the
        near-zero mechanism and rigid-body modes).
    omega_rad_s : float
        Measured natural frequency [rad/s], > 0.
    sigma_rad_s : float
        1-sigma measurement uncertainty [rad/s], > 0.
    label : str
        Free text (provenance), echoed in the report.
    """

    joints: str
    base: str
    theta_deg: tuple
    mode: int
    omega_rad_s: float
    sigma_rad_s: float = DEFAULT_SIGMA_RAD_S
    label: str = ""

    def __post_init__(self):
        object.__setattr__(self, "joints", format_joints(parse_joints(self.joints)))
        choice("base", self.base, BASES)
        object.__setattr__(self, "theta_deg", validate_value("configuration.theta_deg", self.theta_deg))
        object.__setattr__(self, "mode", integer("mode (1-based flexible mode number)", self.mode, 1, MAX_MODES))
        object.__setattr__(self, "omega_rad_s", _positive("omega_rad_s", self.omega_rad_s))
        object.__setattr__(self, "sigma_rad_s", _positive("sigma_rad_s", self.sigma_rad_s))
        object.__setattr__(self, "label", str(self.label))

    @property
    def configuration(self) -> tuple:
        """Key of the configuration (joints, base, theta_deg)."""
        return (self.joints, self.base, self.theta_deg)

    def to_dict(self) -> dict:
        """Plain dict as in the measurement file (sigma explicit)."""
        return {"label": self.label, "joints": self.joints, "base": self.base,
                "theta_deg": list(self.theta_deg), "mode": self.mode,
                "omega_rad_s": self.omega_rad_s, "sigma_rad_s": self.sigma_rad_s}


def _case_from_mapping(raw: Any, default_sigma: float) -> Measurement:
    if isinstance(raw, Measurement):
        return raw
    if not isinstance(raw, Mapping):
        raise ValueError(f"expected a mapping with keys {', '.join(_CASE_KEYS)}, got {excerpt(raw)}")
    unknown = sorted(map(str, set(raw) - set(_CASE_KEYS)))
    if unknown:
        raise ValueError(f"unknown key(s) {excerpt(unknown)}; allowed: {', '.join(_CASE_KEYS)}")
    missing = [k for k in ("joints", "base", "theta_deg", "mode", "omega_rad_s") if k not in raw]
    if missing:
        raise ValueError(f"missing key(s) {missing} (required: joints, base, theta_deg, mode, omega_rad_s)")
    if "sigma_rad_s" in raw and "weight" in raw:
        raise ValueError("give sigma_rad_s or weight, not both")
    sigma = default_sigma
    if "sigma_rad_s" in raw:
        sigma = _positive("sigma_rad_s", raw["sigma_rad_s"])
    elif "weight" in raw:
        sigma = default_sigma / math.sqrt(_positive("weight", raw["weight"]))
    return Measurement(joints=str(raw["joints"]), base=raw["base"], theta_deg=raw["theta_deg"],
                       mode=raw["mode"], omega_rad_s=raw["omega_rad_s"], sigma_rad_s=sigma,
                       label=str(raw.get("label", "")))


def parse_measurements(doc: Any, source: str = "measurements") -> list[Measurement]:
    """Measurements from a parsed measurement document.

    Parameters
    ----------
    doc : mapping or sequence
        ``{'sigma_rad_s': default, 'cases': [case, ...]}`` or a bare list of
        cases; a case is a mapping (keys ``joints, base, theta_deg, mode,
        omega_rad_s``, optional ``sigma_rad_s`` or ``weight``, ``label``) or a
        :class:`Measurement`.
    source : str
        Name used in error messages.

    Returns
    -------
    list of Measurement

    Raises
    ------
    ValueError
        Empty set, unknown keys, or an invalid value; the message names the
        case (1-based) and the key.
    """
    default_sigma = DEFAULT_SIGMA_RAD_S
    if isinstance(doc, Mapping):
        extra = sorted(map(str, set(doc) - {"sigma_rad_s", "cases"}))
        if extra:
            raise ValueError(f"{source}: unknown top-level key(s) {excerpt(extra)}; allowed: sigma_rad_s, cases")
        if "sigma_rad_s" in doc:
            default_sigma = _positive(f"{source}: sigma_rad_s", doc["sigma_rad_s"])
        cases = doc.get("cases")
    else:
        cases = doc
    if cases is None or isinstance(cases, (str, bytes, Mapping)) or not isinstance(cases, Iterable):
        if cases is None:
            raise ValueError(f"{source}: empty measurement set (no cases)")
        raise ValueError(f"{source}: 'cases' must be a list of measurement cases, got {excerpt(cases)}")
    out = []
    for i, raw in enumerate(cases):
        label = raw.get("label", "") if isinstance(raw, Mapping) else getattr(raw, "label", "")
        try:
            out.append(_case_from_mapping(raw, default_sigma))
        except ValueError as e:
            name = f" ({excerpt(str(label))[1:-1]})" if label else ""
            raise ValueError(f"{source}: case {i + 1}{name}: {e}") from None
    if not out:
        raise ValueError(f"{source}: empty measurement set (no cases)")
    return out


def example_measurements_path():
    """Path-like of the shipped example measurement file
    (``srms_core/data/measured_table1.yaml``: the paper's fixed-base entries)."""
    from importlib import resources
    return resources.files("srms_core") / "data" / "measured_table1.yaml"


def load_measurements(path) -> list[Measurement]:
    """Load a measurement file (YAML, format in ``msg_docs/calibration.md``).

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    list of Measurement

    Raises
    ------
    ValueError
        Unreadable file, invalid YAML, empty set or an invalid case.
    """
    doc = read_yaml(path, "measurement file")
    return parse_measurements(doc, f"measurement file {path!s}")


# --------------------------------------------------------------------------
# fitted parameters
# --------------------------------------------------------------------------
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


def _value_of(arm: ArmModel, target) -> float:
    name, idx = target
    v = arm.values[name]
    return float(v if idx is None else v[idx])


def _apply(arm: ArmModel, params: Sequence[FitParameter], values: Sequence[float]) -> ArmModel:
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


def _fit_parameters(arm: ArmModel, fit_names, bounds: Mapping | None) -> list[FitParameter]:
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
        start = _value_of(arm, members[0])

        def low_ok(v, specs=specs):
            return all((v >= s.low if s.low_inclusive else v > s.low) if s.low is not None else True
                       for s in specs) and all(s.high is None or v <= s.high for s in specs)

        lo, hi = _bounds_of(whole, bounds, start, spec.unit, low_ok)
        if any(s.high is not None and hi > s.high for s in specs):
            raise ValueError(f"impossible bounds for {whole}: high {hi:g} above the allowed "
                             f"{spec.range_text()}")
        out.append(FitParameter(whole, tuple(members), spec.unit, lo, hi, lo > 0))
    return out


class _Coords:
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


# --------------------------------------------------------------------------
# the fit
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class CalibrationResult:
    """Outcome of :func:`calibrate`.

    Attributes
    ----------
    arm : ArmModel
        The model with the fitted values (configuration as given).
    parameters : list of FitParameter
    start : ndarray
        Values of the fitted parameters before the fit (from ``arm``).
    values : ndarray
        Fitted values, in the parameters' units.
    sigma : ndarray
        1-sigma uncertainties from the stated measurement uncertainty
        (linearised; inf for an unidentifiable parameter).
    relative_sigma : ndarray
        sigma / |value|; for log-fitted parameters the 1-sigma of ln(value).
    sigma_scaled : ndarray
        sigma * sqrt(max(1, chi2 / dof)): inflated when the model does not
        reproduce the data within the stated uncertainty.
    covariance : ndarray
        Covariance of the values (parameters' units), from (J^T J)^-1.
    correlation : ndarray
    singular_values : ndarray
        Of the weighted Jacobian in the solver's coordinates (relative change of
        each parameter), descending.
    rank : int
    identifiable : ndarray of bool
    flags : list of list of str
        Per parameter, why it is not identifiable (empty when it is).
    cases : list of Measurement
    omega_model : ndarray
        Model frequency of each case at the fitted values [rad/s].
    normalized_residuals : ndarray
        (ln omega_model - ln omega_meas) / (sigma / omega_meas) per case.
    cost : float
        0.5 * sum(normalized_residuals**2) (scipy's cost).
    chi2 : float
    dof : int
        Number of cases minus number of fitted parameters.
    success : bool
    message : str
    starts : list of dict
        Every start: its values, the cost reached, function evaluations, status.
    best_start : int
    model : str
    """

    arm: ArmModel
    parameters: list
    start: np.ndarray
    values: np.ndarray
    sigma: np.ndarray
    relative_sigma: np.ndarray
    sigma_scaled: np.ndarray
    covariance: np.ndarray
    correlation: np.ndarray
    singular_values: np.ndarray
    rank: int
    identifiable: np.ndarray
    flags: list
    cases: list
    omega_model: np.ndarray
    normalized_residuals: np.ndarray
    cost: float
    chi2: float
    dof: int
    success: bool
    message: str
    starts: list = field(default_factory=list)
    best_start: int = 0
    model: str = "full"

    @property
    def names(self) -> list[str]:
        """Names of the fitted parameters, in order."""
        return [p.name for p in self.parameters]


class _Evaluator:
    """Model frequencies of all cases, each configuration solved once."""

    def __init__(self, arm: ArmModel, cases: Sequence[Measurement], params, model: str):
        self.arm, self.cases, self.params, self.model = arm, cases, params, model
        self.groups: dict = {}
        for i, c in enumerate(cases):
            self.groups.setdefault(c.configuration, []).append(i)
        self.n_modes = {k: max(cases[i].mode for i in idx) for k, idx in self.groups.items()}
        self.ln_meas = np.log([c.omega_rad_s for c in cases])
        self.rel_sigma = np.array([c.sigma_rad_s / c.omega_rad_s for c in cases])
        self.nfev = 0

    def omega(self, values) -> np.ndarray:
        self.nfev += 1
        fitted = _apply(self.arm, self.params, values)
        out = np.empty(len(self.cases))
        for (joints, base, theta), idx in self.groups.items():
            case = fitted.with_configuration(locked=parse_joints(joints), base=base, theta_deg=theta)
            w = frequencies(case, self.n_modes[(joints, base, theta)], self.model).omega
            for i in idx:
                out[i] = w[self.cases[i].mode - 1]
        return out

    def residuals(self, values) -> np.ndarray:
        return (np.log(self.omega(values)) - self.ln_meas) / self.rel_sigma


def _starts(coords: _Coords, lb, ub, p0: np.ndarray, starts, seed, params) -> list[tuple]:
    """Start points as (values, u)."""
    names = [p.name for p in params]
    if isinstance(starts, bool):
        raise ValueError(f"starts must be an integer >= 1 or a list of {{name: value}}, got {starts!r}")
    if isinstance(starts, (int, np.integer)):
        integer("starts (or a list of {name: value})", starts, 1, MAX_STARTS)
        rng = np.random.default_rng(seed)
        u0 = coords.to_u(p0)
        out = [(p0.copy(), u0)]
        width = np.where(coords.log, 0.5, 0.25 * (ub - lb))
        for _ in range(int(starts) - 1):
            u = u0 + width * rng.standard_normal(len(u0))
            margin = 1e-3 * (ub - lb)
            u = np.clip(u, lb + margin, ub - margin)
            out.append((coords.to_p(u), u))
        return out
    if isinstance(starts, (str, bytes, Mapping)) or not isinstance(starts, Iterable):
        raise ValueError(f"starts must be an integer >= 1 or a list of {{name: value}}, got {starts!r}")
    out = []
    for k, s in enumerate(starts):
        if not isinstance(s, Mapping):
            raise ValueError(f"start {k + 1} must be a mapping {{name: value}}, got {s!r}")
        unknown = sorted(set(s) - set(names))
        if unknown:
            raise ValueError(f"start {k + 1} names {unknown}, which are not fitted (fitted: {names})")
        p = p0.copy()
        for j, n in enumerate(names):
            if n in s:
                p[j] = number(f"start {k + 1}: {n}", s[n])
            if not params[j].low <= p[j] <= params[j].high:
                raise ValueError(f"start {k + 1}: {n} = {p[j]:g} is outside its bounds "
                                 f"[{params[j].low:g}, {params[j].high:g}] {params[j].unit}")
        out.append((p, coords.to_u(p)))
    if not out:
        raise ValueError("starts is an empty list: give at least one start")
    return out


def _jacobian(fun, u, lb, ub, h=JAC_STEP) -> np.ndarray:
    """Central differences (one-sided next to a bound) in the solver coordinates."""
    r0 = fun(u)
    J = np.empty((len(r0), len(u)))
    for j in range(len(u)):
        e = np.zeros(len(u))
        e[j] = h
        if u[j] - h >= lb[j] and u[j] + h <= ub[j]:
            J[:, j] = (fun(u + e) - fun(u - e)) / (2 * h)
        elif u[j] + h <= ub[j]:
            J[:, j] = (fun(u + e) - r0) / h
        else:
            J[:, j] = (r0 - fun(u - e)) / h
    return J


def calibrate(arm: ArmModel, cases, fit_names, model: str = "full", starts=3,
              bounds: Mapping | None = None, seed: int = 0, max_relative_sigma: float = 0.25,
              max_correlation: float = 0.95) -> CalibrationResult:
    """Fit model parameters to measured natural frequencies.

    Parameters
    ----------
    arm : ArmModel
        Every parameter not fitted is held at its value here; the fitted ones
        start from it.  Its configuration is irrelevant (each case sets its own).
    cases : sequence of Measurement or mapping, or a measurement document
        See :func:`parse_measurements`.
    fit_names : sequence of str
        Parameter names as in the YAML file (:func:`fittable_names`):
        ``'end_effector.length'``, ``'joints.locked_stiffness[2]'``; a tie
        ``'link1.mass_per_length=link2.mass_per_length'`` fits one value for
        all its members (same unit), starting from the first member's value.
    model : {'full', 'paper'}
        Frequency model (:func:`srms_core.eigen.frequencies`).
    starts : int or list of mapping
        An integer n: the values in ``arm`` and n - 1 seeded log-normal
        perturbations (1-sigma 0.5 in ln, i.e. a factor ~1.6), clipped into
        the bounds.  A list: explicit start points ``{name: value}`` (names as
        in ``fit_names``; missing names start from ``arm``).  The best cost wins.
    bounds : mapping, optional
        ``{name: (low, high)}`` in the parameter's unit.  Default
        ``(start / 1e3, start * 1e3)``.  ``low`` must be a physical value (> 0
        for a positive parameter, >= 0 for a non-negative one); with ``low > 0``
        the parameter is fitted in log, with ``low == 0`` linearly.
    seed : int
        Seed of the perturbed starts.
    max_relative_sigma : float
        A parameter whose relative 1-sigma exceeds this is flagged.
    max_correlation : float
        A parameter whose |correlation| with another exceeds this is flagged.

    Returns
    -------
    CalibrationResult

    Raises
    ------
    ValueError
        Unknown or non-numeric parameter name, empty or invalid measurement
        set, impossible bounds (low >= high, low not physical), a start outside
        the bounds, unknown model.
    """
    if not isinstance(arm, ArmModel):
        raise ValueError(f"arm must be an ArmModel, got {type(arm).__name__}")
    choice("model", model, MODELS)
    for v, what in ((max_relative_sigma, "max_relative_sigma"), (max_correlation, "max_correlation")):
        _positive(what, v)
    if isinstance(cases, (Mapping, str, bytes)) or cases is None or not all(isinstance(c, Measurement)
                                                                           for c in cases):
        cases = parse_measurements(cases)
    cases = list(cases)
    if not cases:
        raise ValueError("empty measurement set (no cases)")
    params = _fit_parameters(arm, fit_names, bounds)
    p0 = np.array([_value_of(arm, p.targets[0]) for p in params])
    for p, v in zip(params, p0):
        if not p.low <= v <= p.high:
            raise ValueError(f"start value of {p.name} = {v:g} {p.unit} (from the params) is outside its "
                             f"bounds [{p.low:g}, {p.high:g}]")
    coords = _Coords(params, p0)
    lb, ub = coords.bounds()
    ev = _Evaluator(arm, cases, params, model)
    fun = lambda u: ev.residuals(coords.to_p(u))
    u_starts = _starts(coords, lb, ub, p0, starts, seed, params)

    runs, best, best_sol = [], None, None
    for k, (p_start, u_start) in enumerate(u_starts):
        n0 = ev.nfev
        sol = least_squares(fun, u_start, bounds=(lb, ub), method="trf", x_scale=1.0,
                            ftol=1e-12, xtol=1e-12, gtol=1e-12, max_nfev=100 * (len(params) + 1))
        runs.append({"start": [float(v) for v in p_start],
                     "values": [float(v) for v in coords.to_p(sol.x)],
                     "cost": float(sol.cost), "nfev": ev.nfev - n0, "status": int(sol.status),
                     "message": str(sol.message)})
        if best_sol is None or sol.cost < best_sol.cost:
            best, best_sol = k, sol

    u = best_sol.x
    values = coords.to_p(u)
    r = fun(u)
    J = _jacobian(fun, u, lb, ub)
    return _analyse(arm, params, p0, values, coords, u, lb, ub, r, J, cases, ev, best_sol, runs, best,
                    model, max_relative_sigma, max_correlation)


def _analyse(arm, params, p0, values, coords, u, lb, ub, r, J, cases, ev, sol, runs, best, model,
             max_rel, max_corr) -> CalibrationResult:
    n = len(params)
    _, s, Vt = np.linalg.svd(J, full_matrices=False)
    s_full = np.zeros(n)
    s_full[:len(s)] = s
    tol = RCOND * (s_full[0] if n else 0.0)
    rank = int(np.sum(s_full > tol)) if s_full[0] > 0 else 0
    # parameters taking part in a null direction (singular value below the tolerance)
    null_part = np.zeros(n, dtype=bool)
    if rank < n:
        V = Vt.T if len(s) == n else np.linalg.svd(J, full_matrices=True)[2].T
        for k in range(rank, n):
            null_part |= np.abs(V[:, k]) > 0.1
    cov_u = np.linalg.pinv(J.T @ J, rcond=RCOND ** 2, hermitian=True)
    d = coords.dp_du(values)
    cov = cov_u * np.outer(d, d)
    var_u = np.clip(np.diag(cov_u), 0.0, None)
    sigma = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    sigma = np.where(null_part, np.inf, sigma)
    rel = np.where(coords.log, np.sqrt(var_u), sigma / np.maximum(np.abs(values), 1e-300))
    rel = np.where(null_part, np.inf, rel)
    with np.errstate(invalid="ignore", divide="ignore"):
        sd = np.sqrt(var_u)
        corr = cov_u / np.outer(sd, sd)
    corr = np.where(np.isfinite(corr), corr, 0.0)
    np.fill_diagonal(corr, 1.0)
    chi2 = float(r @ r)
    dof = len(cases) - n
    inflate = math.sqrt(max(1.0, chi2 / dof)) if dof > 0 else 1.0
    flags = []
    for j, p in enumerate(params):
        f = []
        if null_part[j]:
            f.append("rank-deficient: the data do not determine it (singular value of the Jacobian "
                     f"below {RCOND:g} of the largest)")
        if not null_part[j] and rel[j] > max_rel:
            f.append(f"weakly identified: relative 1-sigma {rel[j]:.3g} > {max_rel:g}")
        others = [(params[k].name, corr[j, k]) for k in range(n) if k != j and abs(corr[j, k]) > max_corr]
        for name, c in others:
            f.append(f"correlated with {name} ({c:+.3f}, |c| > {max_corr:g})")
        at = (u[j] - lb[j] <= 1e-6 * max(1.0, ub[j] - lb[j])) or (ub[j] - u[j] <= 1e-6 * max(1.0, ub[j] - lb[j]))
        if at:
            f.append(f"at a bound of [{p.low:g}, {p.high:g}]: the optimum may lie outside")
        flags.append(f)
    return CalibrationResult(
        arm=_apply(arm, params, values), parameters=list(params), start=p0, values=values,
        sigma=sigma, relative_sigma=rel, sigma_scaled=sigma * inflate, covariance=cov, correlation=corr,
        singular_values=s_full, rank=rank, identifiable=np.array([not f for f in flags]), flags=flags,
        cases=list(cases), omega_model=ev.omega(values), normalized_residuals=r, cost=0.5 * chi2, chi2=chi2,
        dof=dof, success=bool(sol.success), message=str(sol.message), starts=runs, best_start=best,
        model=model)


# --------------------------------------------------------------------------
# reports and files
# --------------------------------------------------------------------------
def _num(v):
    """JSON-safe float: None for inf/nan."""
    v = float(v)
    return v if math.isfinite(v) else None


def calibration_report(arm: ArmModel, cases, fit_names, model: str = "full",
                       result: CalibrationResult | None = None, **options) -> dict:
    """JSON-ready calibration report (schema ``srms.calibration/1``,
    ``msg_docs/calibration.md``).

    Parameters
    ----------
    arm, cases, fit_names, model
        As for :func:`calibrate`.
    result : CalibrationResult, optional
        A result already computed with these inputs (else :func:`calibrate` runs).
    **options
        Passed to :func:`calibrate` (``starts``, ``bounds``, ``seed``,
        ``max_relative_sigma``, ``max_correlation``).

    Returns
    -------
    dict
    """
    res = result if result is not None else calibrate(arm, cases, fit_names, model, **options)
    bounds_in = options.get("bounds")
    starts_in = options.get("starts", 3)
    params = []
    for j, p in enumerate(res.parameters):
        params.append({
            "name": p.name,
            "targets": [t[0] + ("" if t[1] is None else f"[{t[1]}]") for t in p.targets],
            "unit": p.unit,
            "start": float(res.start[j]),
            "value": float(res.values[j]),
            "sigma": _num(res.sigma[j]),
            "relative_sigma": _num(res.relative_sigma[j]),
            "sigma_scaled": _num(res.sigma_scaled[j]),
            "bounds": [p.low, p.high],
            "log_scale": p.log,
            "identifiable": bool(res.identifiable[j]),
            "flags": list(res.flags[j]),
        })
    residuals = []
    for c, w, rn in zip(res.cases, res.omega_model, res.normalized_residuals):
        residuals.append({**c.to_dict(), "omega_model_rad_s": float(w),
                          "residual_rad_s": float(w - c.omega_rad_s),
                          "relative_residual": float(w / c.omega_rad_s - 1.0),
                          "normalized_residual": float(rn)})
    return {
        "schema": f"srms.calibration/{SCHEMA_VERSION}",
        "inputs": {
            "model": model,
            "fit": [p.name for p in res.parameters],
            "bounds": {p.name: [p.low, p.high] for p in res.parameters},
            "bounds_given": sorted(bounds_in) if bounds_in else [],
            "starts": starts_in if isinstance(starts_in, int) else [dict(s) for s in starts_in],
            "seed": options.get("seed", 0),
            "measurements": [c.to_dict() for c in res.cases],
            "params": arm.to_nested(),
        },
        "parameters": params,
        "correlation": {"names": [p.name for p in res.parameters], "matrix": res.correlation.tolist()},
        "singular_values": [float(v) for v in res.singular_values],
        "rank": res.rank,
        "identifiable": all(bool(v) for v in res.identifiable),
        "weakly_identified": [p.name for p, ok in zip(res.parameters, res.identifiable) if not ok],
        "residuals": residuals,
        "cost": res.cost,
        "chi2": res.chi2,
        "dof": res.dof,
        "reduced_chi2": _num(res.chi2 / res.dof) if res.dof > 0 else None,
        "success": res.success,
        "message": res.message,
        "starts": res.starts,
        "best_start": res.best_start,
        "params": res.arm.to_nested(),
    }


def calibration_text(report: Mapping) -> str:
    """Human-readable summary of a :func:`calibration_report` dict."""
    i = report["inputs"]
    lines = [f"calibration: {len(i['measurements'])} cases, model {i['model']}, "
             f"chi2 = {report['chi2']:.4g} (dof {report['dof']})"]
    lines.append(f"{'parameter':<48}{'start':>12}{'fitted':>13}{'1-sigma':>11}{'rel':>8}  flags")
    for p in report["parameters"]:
        sig = "inf" if p["sigma"] is None else f"{p['sigma']:.3g}"
        rel = "inf" if p["relative_sigma"] is None else f"{100 * p['relative_sigma']:.1f}%"
        lines.append(f"{p['name']:<48}{p['start']:12.5g}{p['value']:13.6g}{sig:>11}{rel:>8}  "
                     + ("; ".join(p["flags"]) or "ok"))
    names = report["correlation"]["names"]
    if len(names) > 1:
        lines.append("correlation:")
        for n, row in zip(names, report["correlation"]["matrix"]):
            lines.append(f"  {n:<46}" + " ".join(f"{c:+.3f}" for c in row))
    lines.append(f"{'case':<28}{'mode':>5}{'measured':>10}{'model':>10}{'rel diff':>10}{'r/sigma':>9}")
    for c in report["residuals"]:
        name = c["label"] or f"{c['joints']} {c['base']} {c['theta_deg']}"
        lines.append(f"{name[:27]:<28}{c['mode']:>5}{c['omega_rad_s']:10.4f}{c['omega_model_rad_s']:10.4f}"
                     f"{100 * c['relative_residual']:+9.2f}%{c['normalized_residual']:+9.2f}")
    if report["weakly_identified"]:
        lines.append("not identified by these data: " + ", ".join(report["weakly_identified"]))
    if not report["success"]:
        lines.append(f"warning: the optimiser did not converge ({report['message']})")
    return "\n".join(lines)


def write_params(path, arm: ArmModel) -> None:
    """Write a ROS-style parameter file of ``arm`` (:meth:`ArmModel.to_yaml`).

    Raises
    ------
    ValueError
        The file cannot be written.
    """
    try:
        with open(path, "w") as f:
            f.write("# Fitted by srms_core.calibrate (python -m srms_core calibrate)\n")
            f.write(arm.to_yaml())
    except OSError as e:
        raise ValueError(f"cannot write params file {path!s}: {e.strerror}") from None


def run_calibration(params, measured, fit, model: str = "full", output=None, **options) -> dict:
    """What ``python -m srms_core calibrate`` does.

    Parameters
    ----------
    params : path or None
        Parameter YAML (None: the shipped data set).
    measured : path
        Measurement file.
    fit : sequence of str
        Names to fit (see :func:`calibrate`).
    model : {'full', 'paper'}
    output : path, optional
        Where to write the fitted parameter file.
    **options
        Passed to :func:`calibrate`.

    Returns
    -------
    dict
        The :func:`calibration_report`; with ``output``, its ``output`` key
        holds the path written.
    """
    from .params import load_params
    arm = load_params(params)
    cases = load_measurements(measured)
    res = calibrate(arm, cases, fit, model, **options)
    rep = calibration_report(arm, cases, fit, model, result=res, **options)
    if output is not None:
        write_params(output, res.arm)
        rep["output"] = str(output)
    return rep
