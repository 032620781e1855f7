"""Uncertainty propagation: frequency distributions of configurations from a calibration.

``calibrate`` (:mod:`srms_core.studies.calibration`) reports the fitted values, their 1-sigma
uncertainties and correlation, linearised in its fit coordinates (``ln p`` for a
parameter fitted in log, ``p`` for one fitted linearly).  Here parameter sets are
drawn from that Gaussian in the same coordinates (log-normal for log-fitted
parameters, so they stay positive),

    u ~ N(u_hat, C),  C_ij = rho_ij s_i s_j,  s_i = relative_sigma_i (log) or sigma_i (linear),

every configuration is solved for every draw with the batched solver (one sweep,
configuration-major, the same draws for every configuration), and each
configuration's frequencies are summarised: mean, standard deviation, percentiles,
with the nominal (fitted) value beside them.  Here the distribution and the statistics;
the run and its report (schema ``srms.uncertainty/1``): :mod:`srms_core.api.uncertainty`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from ..model.arm import SPEC_BY_NAME, ArmModel, read_yaml
from ..model.validation import integer
from ..model.yaml_reader import excerpt, load_json
from .study_sources import column_spec

__all__ = ["FittedDistribution", "load_calibration", "distribution_from_report", "summarize"]


#: Largest calibration report read [bytes] (a report of 20 parameters and 1000
#: measurements is about 0.5 MB)
CALIBRATION_MAX_BYTES = 16 * 1024 * 1024

#: Rounds of redrawing the draws that fall outside a parameter's allowed range
_REDRAWS = 100


@dataclass(frozen=True)
class FittedDistribution:
    """The fitted parameters' distribution of one calibration report.

    Attributes
    ----------
    arm : ArmModel
        Every parameter at its fitted value (the report's ``params``).
    names : list of str
        Fitted names, as in the report (a tie ``a=b`` is one name).
    targets : list of list of str
        Study columns each name sets (``link1.flexural_rigidity``, ``joints.locked_stiffness[2]``).
    values : ndarray, shape (p,)
        Fitted values [parameter units].
    log : ndarray of bool, shape (p,)
        Drawn log-normally (fitted in log).
    cov : ndarray, shape (p, p)
        Covariance in the draw coordinates (ln p or p).
    """

    arm: ArmModel
    names: list
    targets: list
    values: np.ndarray
    log: np.ndarray
    cov: np.ndarray

    def sample(self, n: int, rng: np.random.Generator) -> tuple[dict, int]:
        """``n`` parameter sets: {column: (n,) values} and how many draws outside a
        parameter's allowed range were redrawn."""
        n = integer("--samples", n, 1)
        mean = np.where(self.log, np.log(self.values), self.values)
        out = np.empty((n, len(mean)))
        todo = np.arange(n)
        redrawn = 0
        for _ in range(_REDRAWS):
            u = rng.multivariate_normal(mean, self.cov, size=len(todo), method="eigh")
            p = np.where(self.log, np.exp(u), u)
            ok = np.ones(len(todo), dtype=bool)
            for k, cols in enumerate(self.targets):
                spec = SPEC_BY_NAME[column_spec(cols[0])[0]]
                ok &= spec.admits(p[:, k])
            out[todo[ok]] = p[ok]
            todo = todo[~ok]
            if not len(todo):
                break
            redrawn += len(todo)
        else:
            raise ValueError(f"the fitted distribution puts most draws outside the parameters' allowed ranges "
                             f"({redrawn} redrawn): check the calibration's uncertainties")
        cols = {}
        for k, targets in enumerate(self.targets):
            for c in targets:
                cols[c] = out[:, k]
        return cols, redrawn


def distribution_from_report(report: Mapping, scaled: bool = False,
                             source: str = "calibration report") -> FittedDistribution:
    """The :class:`FittedDistribution` of a ``srms.calibration/1`` report.

    Parameters
    ----------
    report : mapping
        What ``calibrate --json`` prints (:func:`srms_core.api.calibration.calibration_report`).
    scaled : bool
        Use ``sigma_scaled`` (inflated by sqrt(chi2 / dof)) instead of ``sigma``.
    source : str
        Name used in error messages.

    Raises
    ------
    ValueError
        Not a calibration report, or a parameter without a finite uncertainty (the data
        did not identify it: it cannot be drawn).
    """
    if not isinstance(report, Mapping) or not str(report.get("schema", "")).startswith("srms.calibration/"):
        raise ValueError(f"{source}: not a calibration report (schema srms.calibration/1): give what "
                         "`python -m srms_core calibrate ... --json` prints (a fitted parameter file "
                         "written by --output holds no covariance)")
    key = "sigma_scaled" if scaled else "sigma"
    for flag in ("success", "identifiable"):
        if report.get(flag) is not True:
            raise ValueError(f"{source}: {flag}: {excerpt(report.get(flag, 'missing'))}; the uncertainty of a "
                             f"calibration that {'did not converge' if flag == 'success' else 'did not identify every parameter'}"
                             " cannot be propagated: fix the calibration first")
    params = _field(report, "parameters", list, source)
    if not params:
        raise ValueError(f"{source}: parameters: an empty list")
    try:
        arm = ArmModel.from_dict(_field(report, "params", Mapping, source))
    except ValueError as e:
        raise ValueError(f"{source}: params: {e}") from None
    names, s, log, values, targets = [], [], [], [], []
    for i, p in enumerate(params):
        where = f"parameters[{i}]"
        if not isinstance(p, Mapping):
            raise ValueError(f"{source}: {where}: expected an object, got {excerpt(p)}")
        name = _field(p, "name", str, source, where)
        where = f"parameters[{i}] ({excerpt(name, 60)[1:-1]})"
        if p.get("identifiable") is not True:
            raise ValueError(f"{source}: {where}.identifiable: {excerpt(p.get('identifiable', 'missing'))}: the "
                             "calibration data do not identify it: fit it with more data, or hold it fixed")
        sig = p.get(key)
        if sig is None:
            raise ValueError(f"{source}: parameter {name} has no finite uncertainty (the calibration data do not "
                             "identify it: fit it with more data, or hold it fixed and fit the others)")
        lg = _field(p, "log_scale", bool, source, where)
        tg = _field(p, "targets", list, source, where)
        if not tg or not all(isinstance(t, str) for t in tg):
            raise ValueError(f"{source}: {where}.targets: expected a non-empty list of column names, "
                             f"got {excerpt(tg)}")
        for t in tg:
            try:
                spec = column_spec(t)
            except ValueError as e:
                raise ValueError(f"{source}: {where}.targets: {e}") from None
            if spec is None:
                raise ValueError(f"{source}: {where}.targets: {t!r} is a configuration column, not a parameter")
        value = _num(p, "value", source, where)
        if not SPEC_BY_NAME[column_spec(tg[0])[0]].admits(np.array([value]))[0]:
            raise ValueError(f"{source}: {where}.value: {value!r} is outside the parameter's allowed range "
                             f"({SPEC_BY_NAME[column_spec(tg[0])[0]].range_text()})")
        sigma = _num(p, key, source, where, positive=True)
        if lg:
            rel = _num(p, "relative_sigma", source, where, positive=True)
            base_sigma = _num(p, "sigma", source, where, positive=True) if scaled else sigma
            s.append(rel * sigma / base_sigma)
        else:
            s.append(sigma)
        names.append(name)
        log.append(lg)
        values.append(value)
        targets.append(list(tg))
    corr_doc = _field(report, "correlation", Mapping, source)
    if corr_doc.get("names") != names:
        raise ValueError(f"{source}: correlation.names: {excerpt(corr_doc.get('names', 'missing'))} differ from "
                         f"the parameters' names {excerpt(names)}")
    corr = _correlation(corr_doc.get("matrix"), len(names), source)
    s = np.array(s)
    return FittedDistribution(arm, names, targets, np.array(values), np.array(log), corr * np.outer(s, s))


#: Tolerance of the checks of a reported correlation matrix (symmetry, unit diagonal,
#: eigenvalues >= -tol): the report's JSON holds it to full precision
CORRELATION_TOL = 1e-9


def _field(doc: Mapping, key: str, kind, source: str, where: str = ""):
    name = f"{where}.{key}" if where else key
    if key not in doc:
        raise ValueError(f"{source}: incomplete calibration report (missing {name})")
    v = doc[key]
    if not isinstance(v, kind) or (kind is not bool and isinstance(v, bool)):
        what = {list: "a list", str: "a string", bool: "true or false", (int, float): "a number"}.get(kind, "an object")
        raise ValueError(f"{source}: {name}: expected {what}, got {excerpt(v)}")
    return v


def _num(doc: Mapping, key: str, source: str, where: str, positive: bool = False) -> float:
    v = _field(doc, key, (int, float), source, where)
    if not math.isfinite(v) or (positive and not v > 0):
        raise ValueError(f"{source}: {where}.{key}: must be a finite number{' > 0' if positive else ''}, "
                         f"got {excerpt(v)}")
    return float(v)


def _correlation(matrix, p: int, source: str) -> np.ndarray:
    """The reported correlation matrix, checked: p x p, finite, symmetric, unit diagonal,
    positive semi-definite (ValueError naming correlation.matrix)."""
    where = f"{source}: correlation.matrix"
    if not isinstance(matrix, list) or len(matrix) != p or \
            not all(isinstance(r, list) and len(r) == p for r in matrix):
        raise ValueError(f"{where}: expected {p} rows of {p} numbers, got {excerpt(matrix)}")
    if not all(isinstance(x, (int, float)) and not isinstance(x, bool) for r in matrix for x in r):
        raise ValueError(f"{where}: expected numbers, got {excerpt(matrix)}")
    c = np.array(matrix, dtype=float)
    if not np.all(np.isfinite(c)):
        raise ValueError(f"{where}: not finite")
    tol = CORRELATION_TOL
    if np.max(np.abs(c - c.T)) > tol:
        i, j = np.unravel_index(np.argmax(np.abs(c - c.T)), c.shape)
        raise ValueError(f"{where}: not symmetric ([{i}][{j}] = {c[i, j]:g}, [{j}][{i}] = {c[j, i]:g})")
    if np.max(np.abs(np.diag(c) - 1.0)) > tol:
        i = int(np.argmax(np.abs(np.diag(c) - 1.0)))
        raise ValueError(f"{where}: diagonal [{i}][{i}] = {c[i, i]:g}, a correlation's diagonal is 1")
    if np.max(np.abs(c)) > 1.0 + tol:
        raise ValueError(f"{where}: an entry of magnitude {np.max(np.abs(c)):g} > 1")
    low = float(np.min(np.linalg.eigvalsh(c)))
    if low < -tol:
        raise ValueError(f"{where}: not positive semi-definite (smallest eigenvalue {low:.3g})")
    return c


def load_calibration(path, scaled: bool = False) -> FittedDistribution:
    """:func:`distribution_from_report` of a report file (JSON, or the same as YAML;
    bounded readers: at most :data:`CALIBRATION_MAX_BYTES`)."""
    path = str(path)
    what = "calibration report"
    if path.endswith((".yaml", ".yml")):
        doc = read_yaml(path, what)
    else:
        doc = load_json(path, what, CALIBRATION_MAX_BYTES)
    return distribution_from_report(doc, scaled, f"{what} {path}")


def summarize(omega: np.ndarray, checked: np.ndarray, percentiles: Sequence[float]) -> list:
    """Per configuration: mean, standard deviation (ddof 1), percentiles of each mode.

    Parameters
    ----------
    omega : ndarray, shape (C, S, K)
        Frequencies of C configurations for S draws [rad/s].
    checked : ndarray, shape (C, S)
        Draws with a result (the others are left out).
    percentiles : sequence of float in [0, 100]

    Returns
    -------
    list of dict (one per configuration)
    """
    out = []
    for w, ok in zip(omega, checked):
        x = w[ok]
        n = len(x)
        out.append({
            "samples": int(n),
            "mean_rad_s": [float(v) for v in x.mean(axis=0)] if n else None,
            "std_rad_s": [float(v) for v in x.std(axis=0, ddof=1)] if n > 1 else None,
            "percentiles_rad_s": {f"{p:g}": [float(v) for v in np.percentile(x, p, axis=0)] for p in percentiles}
            if n else None,
        })
    return out

