"""Frequencies of the linearised tangent-frame model (Eq. 28) for the CLI's
``lagrange`` command and the report (schema ``srms.lagrange/1``, msg_docs/json.md).

Inputs in degrees, as the user gives them; the numerics are
:func:`srms_core.modes.ritz_basis.mode_basis` and
:meth:`srms_core.reduced.tangent_model.ReducedModel.eigen`.
"""
from __future__ import annotations

import numpy as np

from ..exact.certify import domain_warnings
from ..model.arm import ArmModel
from ..model.validation import angles_deg
from ..modes.ritz_basis import mode_basis
from ..reduced.tangent_model import ReducedModel

__all__ = ["omega_lag", "lagrange_report"]


def _linearised(arm: ArmModel, modes_at_deg, theta_deg, modes_per_link: int, source: str, tol: float):
    """(modes_at_deg, theta_deg, basis, omega, near_zero): the mode set computed at
    ``arm`` with joint angles ``modes_at_deg`` (3,) [deg], the model linearised at
    ``theta_deg`` (3,) [deg] (default: the arm's)."""
    modes_at = angles_deg("modes_at_deg", modes_at_deg)
    theta = angles_deg("theta_deg", arm.theta_deg if theta_deg is None else theta_deg)
    basis = mode_basis(arm.with_configuration(theta_deg=modes_at), modes_per_link, source, tol)
    w, nz, _ = ReducedModel(arm, basis).eigen(np.radians(theta))
    return modes_at, theta, basis, w, nz


def omega_lag(arm: ArmModel, modes_at_deg=(90.0, 0.0, 0.0), theta_deg=None, modes_per_link: int = 1,
              source: str = "poly", tol: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies of the linearised reduced model (Eq. 28).

    The mode set is computed at ``arm`` with joint angles ``modes_at_deg`` (3,) [deg]
    and the model is linearised at ``theta_deg`` (3,) [deg] (default: the arm's).

    Returns
    -------
    (omega (nq - k,), near_zero (k,)) [rad/s]
    """
    return _linearised(arm, modes_at_deg, theta_deg, modes_per_link, source, tol)[3:]


def lagrange_report(arm: ArmModel, modes_at_deg=(90.0, 0.0, 0.0), theta_deg=None,
                    modes_per_link: int = 1, source: str = "poly", tol: float = 1e-3) -> dict:
    """JSON-ready frequencies of the linearised tangent-frame model (Eq. 28), schema
    ``srms.lagrange/1``.

    Parameters
    ----------
    arm : ArmModel
        Parameters, brakes and base (its angles are the default ``theta_deg``).
    modes_at_deg : 3 floats [deg]
        Joint angles at which the exact mode set is computed (default 90 0 0).
    theta_deg : 3 floats [deg], optional
        Joint angles of the linearisation.
    modes_per_link : int, 1..40
    source : {'poly', 'exact', 'clamped-free'}
    tol : float in (0, 1)
        Polynomial tolerance (Section 6.2).

    Returns
    -------
    dict with ``omega_rad_s`` (flexible frequencies, ascending), ``near_zero_rad_s``,
    ``modal_labels``, ``polynomial_max_deviation``, ``mode_set_omega_rad_s``,
    ``warnings`` (parameters outside the certified domain of the exact solver,
    :mod:`srms_core.exact.certify`, which the mode sets come from) and ``inputs``.
    """
    modes_at, theta, basis, w, nz = _linearised(arm, modes_at_deg, theta_deg, modes_per_link, source, tol)
    return {
        "schema": "srms.lagrange/1",
        "inputs": {"joints": arm.joints_label, "base": arm.base, "theta_deg": list(theta),
                   "modes_at_deg": list(modes_at), "modes_per_link": int(modes_per_link),
                   "source": source, "tolerance": float(tol), "params": arm.to_nested()},
        "omega_rad_s": [float(v) for v in w],
        "near_zero_rad_s": [float(v) for v in nz],
        "modal_labels": list(basis.labels),
        "mode_set_omega_rad_s": [float(v) for v in basis.omega_ref],
        "polynomial_max_deviation": float(basis.max_deviation),
        "warnings": list(domain_warnings(arm)),
    }
