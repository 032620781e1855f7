"""Model calibration: fit chosen parameters to measured natural frequencies.

An engineer holds the parameters they trust and fits the ones they do not to
modal-test data.  Here the data are natural frequencies of the arm in several
configurations (joint brakes, base, angles), listed in a measurement file
(``msg_docs/calibration.md``, :mod:`srms_core.studies.measurements`); the fitted parameters
are any numeric model parameters of the schema (:data:`srms_core.model.arm.SCHEMA`),
named as in the parameter YAML file (:mod:`srms_core.studies.fit_parameters`).  The JSON
report, its text and the fitted parameter file: :mod:`srms_core.api.calibration`.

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
from dataclasses import dataclass, field
from typing import Iterable, Mapping, Sequence

import numpy as np
from scipy.optimize import least_squares

from ..exact.spectra import MODELS, frequencies
from ..model.arm import ArmModel, parse_joints
from ..model.validation import choice, integer, number
from .fit_parameters import (
    DEFAULT_RANGE,
    FitCoordinates,
    FitParameter,
    apply_values,
    fit_parameters,
    fittable_names,
    value_of,
)
from .measurements import (
    DEFAULT_SIGMA_RAD_S,
    Measurement,
    example_measurements_path,
    load_measurements,
    parse_measurements,
)

__all__ = [
    "Measurement", "FitParameter", "CalibrationResult", "load_measurements", "parse_measurements",
    "fittable_names", "calibrate", "example_measurements_path", "DEFAULT_SIGMA_RAD_S", "DEFAULT_RANGE",
]

#: Relative step of the central-difference Jacobian used for the uncertainties.
JAC_STEP = 1e-5
#: Singular values below RCOND * largest count as zero (rank deficiency).
RCOND = 1e-6
#: Most starts of one fit (each a full least-squares run).
MAX_STARTS = 100


@dataclass(frozen=True)
class CalibrationResult:
    """Outcome of :func:`calibrate`: the fitted values, their linearised uncertainties
    and what the data leave undetermined.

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
        fitted = apply_values(self.arm, self.params, values)
        out = np.empty(len(self.cases))
        for (joints, base, theta), idx in self.groups.items():
            case = fitted.with_configuration(locked=parse_joints(joints), base=base, theta_deg=theta)
            w = frequencies(case, self.n_modes[(joints, base, theta)], self.model).omega
            for i in idx:
                out[i] = w[self.cases[i].mode - 1]
        return out

    def residuals(self, values) -> np.ndarray:
        return (np.log(self.omega(values)) - self.ln_meas) / self.rel_sigma


def _starts(coords: FitCoordinates, lb, ub, p0: np.ndarray, starts, seed, params) -> list[tuple]:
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
        Frequency model (:func:`srms_core.exact.eigen.frequencies`).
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
        number(what, v, 0.0, low_open=True)
    if isinstance(cases, (Mapping, str, bytes)) or cases is None or not all(isinstance(c, Measurement)
                                                                           for c in cases):
        cases = parse_measurements(cases)
    cases = list(cases)
    if not cases:
        raise ValueError("empty measurement set (no cases)")
    params = fit_parameters(arm, fit_names, bounds)
    p0 = np.array([value_of(arm, p.targets[0]) for p in params])
    for p, v in zip(params, p0):
        if not p.low <= v <= p.high:
            raise ValueError(f"start value of {p.name} = {v:g} {p.unit} (from the params) is outside its "
                             f"bounds [{p.low:g}, {p.high:g}]")
    coords = FitCoordinates(params, p0)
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
        arm=apply_values(arm, params, values), parameters=list(params), start=p0, values=values,
        sigma=sigma, relative_sigma=rel, sigma_scaled=sigma * inflate, covariance=cov, correlation=corr,
        singular_values=s_full, rank=rank, identifiable=np.array([not f for f in flags]), flags=flags,
        cases=list(cases), omega_model=ev.omega(values), normalized_residuals=r, cost=0.5 * chi2, chi2=chi2,
        dof=dof, success=bool(sol.success), message=str(sol.message), starts=runs, best_start=best,
        model=model)

