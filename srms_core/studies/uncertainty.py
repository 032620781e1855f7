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

import json
import math
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from ..model.arm import SPEC_BY_NAME, ArmModel, read_yaml
from ..model.validation import integer
from .study_sources import column_spec

__all__ = ["FittedDistribution", "load_calibration", "distribution_from_report", "summarize"]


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
    try:
        arm = ArmModel.from_dict(report["params"])
        params = report["parameters"]
        corr = np.asarray(report["correlation"]["matrix"], dtype=float)
        names = [p["name"] for p in params]
        if report["correlation"]["names"] != names:
            raise ValueError("correlation names differ from the parameters'")
        key = "sigma_scaled" if scaled else "sigma"
        s, log, values, targets = [], [], [], []
        for p in params:
            sig = p.get(key)
            if sig is None or not math.isfinite(float(sig)) or float(sig) < 0:
                raise ValueError(f"parameter {p['name']} has no finite uncertainty (the calibration data do not "
                                 "identify it: fit it with more data, or hold it fixed and fit the others)")
            log.append(bool(p["log_scale"]))
            values.append(float(p["value"]))
            s.append(float(p["relative_sigma"]) * float(sig) / float(p["sigma"]) if p["log_scale"] and p["sigma"]
                     else float(sig))
            targets.append(list(p["targets"]))
            for t in p["targets"]:
                column_spec(t)
    except (KeyError, TypeError) as e:
        raise ValueError(f"{source}: incomplete calibration report (missing {e})") from None
    s = np.array(s)
    if corr.shape != (len(s), len(s)):
        raise ValueError(f"{source}: correlation matrix shape {corr.shape}, expected {(len(s), len(s))}")
    return FittedDistribution(arm, names, targets, np.array(values), np.array(log), corr * np.outer(s, s))


def load_calibration(path, scaled: bool = False) -> FittedDistribution:
    """:func:`distribution_from_report` of a report file (JSON, or the same as YAML)."""
    path = str(path)
    if path.endswith((".yaml", ".yml")):
        doc = read_yaml(path, "calibration report")
    else:
        try:
            with open(path) as f:
                doc = json.load(f)
        except OSError as e:
            raise ValueError(f"calibration report {path}: {e.strerror}") from None
        except json.JSONDecodeError as e:
            raise ValueError(f"calibration report {path}: not valid JSON ({e})") from None
    return distribution_from_report(doc, scaled, f"calibration report {path}")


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

