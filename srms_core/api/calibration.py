"""The calibration report (schema ``srms.calibration/1``, ``msg_docs/calibration.md``),
its text and the fitted parameter file: what ``python -m srms_core calibrate`` prints
and writes.  The fit itself: :func:`srms_core.studies.calibration.calibrate`."""
from __future__ import annotations

import math
from typing import TYPE_CHECKING, Mapping

from ..model.arm import ArmModel, load_params
from ..studies.calibration import calibrate
from ..studies.measurements import load_measurements

if TYPE_CHECKING:  # the fit imports scipy.optimize: on first use only
    from ..studies.calibration import CalibrationResult

__all__ = ["calibration_report", "calibration_text", "write_params", "run_calibration"]

SCHEMA_VERSION = 1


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
        As for :func:`srms_core.studies.calibration.calibrate`.
    result : CalibrationResult, optional
        A result already computed with these inputs (else :func:`srms_core.studies.calibration.calibrate` runs).
    **options
        Passed to :func:`srms_core.studies.calibration.calibrate` (``starts``, ``bounds``, ``seed``,
        ``max_relative_sigma``, ``max_correlation``).

    Returns
    -------
    dict
    """
    if result is None:
        result = calibrate(arm, cases, fit_names, model, **options)
    res = result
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
            f.write("# Fitted by srms_core.studies.calibration (python -m srms_core calibrate)\n")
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
        Names to fit (see :func:`srms_core.studies.calibration.calibrate`).
    model : {'full', 'paper'}
    output : path, optional
        Where to write the fitted parameter file.
    **options
        Passed to :func:`srms_core.studies.calibration.calibrate`.

    Returns
    -------
    dict
        The :func:`calibration_report`; with ``output``, its ``output`` key
        holds the path written.
    """
    arm = load_params(params)
    cases = load_measurements(measured)
    res = calibrate(arm, cases, fit, model, **options)
    rep = calibration_report(arm, cases, fit, model, result=res, **options)
    if output is not None:
        write_params(output, res.arm)
        rep["output"] = str(output)
    return rep
