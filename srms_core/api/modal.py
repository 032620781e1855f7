"""JSON-ready reports: the one place that turns core results into the documented
schemas (msg_docs/json.md). The CLI prints them; the ROS nodes serve them."""
from __future__ import annotations

import numpy as np

from ..exact import batch
from ..exact.certify import domain_warnings
from ..exact.spectra import MODELS, frequencies
from ..model import paper_tables, validation
from ..model.arm import ArmModel, default_model, parse_joints
from ..modes.shapes import compute_modes

__all__ = ["frequencies", "frequencies_report", "modes_report", "table1_report", "inputs_of",
           "fundamentals", "MODELS"]

SCHEMA_VERSION = 1
#: Largest number of shape samples per link in a modes report (bounds the JSON size).
MAX_SAMPLES = 10001


def inputs_of(arm: ArmModel, **query) -> dict:
    """The inputs actually used: configuration, query options and all parameters."""
    return {"joints": arm.joints_label, "base": arm.base, "theta_deg": list(arm.theta_deg),
            **query, "params": arm.to_nested()}


def _floats(a) -> list:
    return [float(v) for v in np.ravel(a)]


def frequencies_report(arm: ArmModel, n_modes: int = 5, model: str = "full") -> dict:
    """Natural frequencies (schema ``srms.frequencies``)."""
    spec = frequencies(arm, n_modes, model)
    return {
        "schema": f"srms.frequencies/{SCHEMA_VERSION}",
        "inputs": inputs_of(arm, n_modes=n_modes, model=model),
        "omega_rad_s": _floats(spec.omega),
        "near_zero_rad_s": _floats(spec.near_zero),
        "count_checked": spec.count_checked,
        "warnings": list(spec.warnings),
    }


def modes_report(arm: ArmModel, n_modes: int = 3, model: str = "full", n_samples: int = 21,
                 tolerance: float = 1e-3) -> dict:
    """Mode shapes, polynomial fits and generalised matrices (schema ``srms.modes``).

    Shapes are exact modes of the full model; with ``model='paper'`` the
    frequencies of the paper's determinant are reported beside them.
    """
    validation.choice("model", model, MODELS)
    validation.integer("n_samples", n_samples, 2, MAX_SAMPLES)
    ms = compute_modes(arm, n_modes)
    M, K = ms.generalized_matrices()
    modes = []
    for m in range(len(ms)):
        links = []
        for link, L in ((1, arm.L1), (2, arm.L2)):
            x = np.linspace(0.0, L, n_samples)
            poly, dev = ms.poly(m, link, tolerance)
            entry = {
                "link": link,
                "x_m": _floats(x),
                "absolute_m": _floats(ms.link_shape(m, link, x, kind="absolute")),
                "paper_m": _floats(ms.link_shape(m, link, x, kind="paper")),
                "tangent_m": _floats(ms.tangent_shape(m, link, x)),
                "polynomial": {"kind": "tangent", "coefficients": _floats(poly.coef),
                               "degree": int(poly.degree()), "max_relative_deviation": dev,
                               "tolerance": tolerance},
            }
            if link == 1:
                entry["link1_corrected_m"] = _floats(ms.link1_corrected(m, x))
            links.append(entry)
        modes.append({"index": m, "omega_rad_s": float(ms.omega[m]),
                      "joint_deflection_rad": _floats(ms.joint_deflection(m)),
                      "shuttle_motion": _floats(ms.shuttle_motion(m)), "links": links})
    out = {
        "schema": f"srms.modes/{SCHEMA_VERSION}",
        "inputs": inputs_of(arm, n_modes=n_modes, model=model, n_samples=n_samples, tolerance=tolerance),
        "omega_rad_s": _floats(ms.omega),
        "near_zero_rad_s": _floats(ms.near_zero),
        "normalisation": "mass-normalised (generalised mass 1); payload centre moves along +n3",
        "modes": modes,
        "generalized_mass": M.tolist(),
        "generalized_stiffness": K.tolist(),
        "orthogonality": ms.orthogonality(),
        "count_checked": ms.count_checked,
        "warnings": list(ms.warnings),
        # which formulation each number comes from (shapes are always the full model's)
        "models": {"omega_rad_s": "full", "near_zero_rad_s": "full", "modes": "full",
                   "generalized_mass": "full", "generalized_stiffness": "full", "orthogonality": "full"},
    }
    if model == "paper":
        out["paper_omega_rad_s"] = _floats(frequencies(arm, n_modes, "paper").omega)
        out["models"]["paper_omega_rad_s"] = "paper"
    return out


def _rel(model_value, paper_value):
    return float((model_value - paper_value) / paper_value)


def fundamentals(cases, model: str = "full") -> np.ndarray:
    """First flexible natural frequency [rad/s] of each ArmModel in ``cases``, shape (n,):
    batched (:func:`srms_core.exact.batch.batch_frequencies`) for the full model, one by one
    for the paper's determinant."""
    validation.choice("model", model, MODELS)
    if model == "full":
        res = batch.batch_frequencies(cases, 1)
        if not res.checked.all():  # the scalar fallback failed too: say so, never a silent NaN
            raise RuntimeError("; ".join(res.stats.get("errors", {}).values()) or "a case could not be solved")
        return res.omega[:, 0]
    return np.array([frequencies(c, 1, model).omega[0] for c in cases])


def table1_report(model: str = "full", params: ArmModel | None = None) -> dict:
    """Table 1 (16 cases) and the omega_det sweeps of Tables 2 and 3 beside the
    paper's values (schema ``srms.table1``). Configurations as in the paper;
    every other parameter from ``params`` (default: the shipped data set).
    All 24 fundamentals of the full model are solved in one batch."""
    arm = params or default_model()
    t1 = [(joints, base, ref) for joints, (free, fixed) in paper_tables.TABLE1.items()
          for base, ref in (("free", free), ("fixed", fixed))]
    cases = [arm.with_configuration(locked=parse_joints(j), base=b, theta_deg=(90.0, 0.0, 0.0)) for j, b, _ in t1]
    sweeps = []
    for joints, which, table in (("1-0-1", 1, paper_tables.TABLE2), ("1-1-0", 2, paper_tables.TABLE3)):
        for angle, (det, lag) in table.items():
            theta = [90.0, 0.0, 0.0]
            theta[which] = angle
            cases.append(arm.with_configuration(locked=parse_joints(joints), base="fixed", theta_deg=theta))
            sweeps.append((which, angle, det, lag))
    w = fundamentals(cases, model)
    warnings = dict.fromkeys(x for c in cases for x in domain_warnings(c))  # ordered set
    rows = [{"joints": j, "base": b, "omega_rad_s": float(x), "paper_rad_s": ref,
             "relative_difference": _rel(x, ref)} for (j, b, ref), x in zip(t1, w)]
    out = {1: [], 2: []}
    for (which, angle, det, lag), x in zip(sweeps, w[len(t1):]):
        out[which].append({f"theta{which + 1}_deg": angle, "omega_det_rad_s": float(x), "paper_det_rad_s": det,
                           "paper_lag_rad_s": lag, "relative_difference": _rel(x, det)})
    return {
        "schema": f"srms.table1/{SCHEMA_VERSION}",
        "inputs": {"model": model, "params": arm.to_nested()},
        "table1": rows,
        "table2": out[1],
        "table3": out[2],
        "warnings": list(warnings),
    }
