"""Which vibration modes a released joint's drive excites: the participation of each mode of
the linearised reduced model (Eq. 28) in the response to the joint's drive.

The model is the simulator's (:class:`srms_core.sim.simulator.Simulator` defaults: the
Craig-Bampton basis below ``max_frequency``, the modal damping ``damping_ratio`` of
:func:`srms_core.reduced.joints.modal_damping_matrix`) linearised about rest at the joint
angles, M q'' + (C + C_s) q' + (K + K_s) q = b tau, b the unit vector of the driven joint's
angle.  The drive closes a loop on that joint (:class:`srms_core.reduced.joints.Drives`):

* ``'effort'`` (torque): no loop, C_s = K_s = 0; the modes are those of the configuration
  with the joint released (1-0-1 for the elbow), at the model's damping ratio;
* ``'velocity'`` (rate servo, tau = Kv (rate_cmd - theta')): C_s = Kv b b^T, the servo damps the
  joint, and the arm rings at the *closed-loop* poles (default gains: about 0.18-0.35 rad/s with
  damping ratios 0.09-0.19, not the released configuration's 0.4-1.05 rad/s);
* ``'position'`` (PD): C_s = Kd b b^T, K_s = Kp b b^T.

The vibration modes are the complex pole pairs lambda = -zeta omega +- i omega_d of the
first-order form x' = A x + B tau (real poles, the rigid and servo poles, do not ring).  The
participation of pair k is its share of the joint's static compliance, the collocated transfer
G(s) = b^T q(s) / tau(s) = sum_k r_k / (s - lambda_k) + c.c., r_k = (b^T v_k)(u_k^H B)/(u_k^H v_k)
with right / left eigenvectors v_k, u_k:

    s_k = -2 Re(r_k / lambda_k),   share_k = |s_k| / sum_j |s_j|.

Undamped and without a loop, r_k / lambda_k = -f_k^2 / (2 omega_k^2) with f_k = phi_k^T b the
modal force of a unit joint torque on the mass-normalised mode phi_k, so s_k = f_k^2 / omega_k^2,
the mode's share of the static flexibility b^T K^-1 b (issue 20).  The static payload
deflection per unit torque of each mode (the same residue with the payload-deflection output)
is reported beside it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..model.arm import ArmModel
from ..model.validation import choice, number
from ..modes.craig_bampton import DEFAULT_MAX_FREQUENCY, craig_bampton_basis
from ..reduced.joints import DriveParams, check_damping_ratio, check_joint, modal_damping_matrix
from ..reduced.tangent_model import ReducedModel
from ..sim.error_modes import RIGID_FREQUENCY  # rigid-body poles, as the step control takes them

__all__ = ["ModeParticipation", "mode_participation", "SHAPED_DRIVES", "RIGID_FREQUENCY", "reduced_model"]

#: Drives whose modes can be shaped.
SHAPED_DRIVES = ("effort", "velocity", "position")


@dataclass(frozen=True)
class ModeParticipation:
    """One vibration mode of the driven arm.

    omega [rad/s] (|lambda|), zeta [1], omega_d [rad/s] (Im lambda), share [1] (of the joint's
    static compliance), compliance [rad/(N m)] (s_k), payload_deflection [m/(N m)] (static payload
    deflection per unit joint torque)."""

    omega: float
    zeta: float
    omega_d: float
    share: float
    compliance: float
    payload_deflection: float

    def to_dict(self) -> dict:
        return {"omega_rad_s": self.omega, "zeta": self.zeta, "omega_d_rad_s": self.omega_d, "share": self.share,
                "static_compliance_rad_per_Nm": self.compliance,
                "static_payload_deflection_m_per_Nm": self.payload_deflection}


def cut_off(max_frequency) -> float:
    """The simulator's cut-off [rad/s] of a ``max_frequency`` setting (None: automatic mode
    resolution, whose basis is that of DEFAULT_MAX_FREQUENCY), validated."""
    if max_frequency is None:
        return DEFAULT_MAX_FREQUENCY
    return number("max_frequency", max_frequency, 0.0, 1e9, low_open=True, unit="rad/s")


def reduced_model(arm: ArmModel, max_frequency: float | None = DEFAULT_MAX_FREQUENCY) -> ReducedModel:
    """The simulator's reduced model of ``arm`` (Craig-Bampton basis below ``max_frequency``;
    None: the simulator's automatic setting, DEFAULT_MAX_FREQUENCY)."""
    return ReducedModel(arm, craig_bampton_basis(arm, cut_off(max_frequency)))


def mode_participation(arm: ArmModel, joint: int, drive: str = "velocity", theta_deg=None, *,
                  damping_ratio: float = 0.0, drive_params: DriveParams | None = None,
                  max_frequency: float | None = DEFAULT_MAX_FREQUENCY, model: ReducedModel | None = None) -> list:
    """The vibration modes of ``arm`` with joint ``joint`` (0..2, released in ``arm``) under
    ``drive``, ascending in omega, at ``theta_deg`` (default the arm's angles); see the module
    docstring.  ValueError if the joint is locked."""
    j = check_joint(joint)
    choice("drive", drive, SHAPED_DRIVES)
    if arm.locked[j]:
        raise ValueError(f"joint {j + 1} is locked in {arm.joints_label}: a shaper drives a released joint "
                         f"(release it in --joints, e.g. {'-'.join('0' if k == j else '1' for k in range(3))})")
    zeta = check_damping_ratio(damping_ratio)
    max_frequency = cut_off(max_frequency)
    dp = drive_params or DriveParams()
    m = model if model is not None else reduced_model(arm, max_frequency)
    theta = np.radians(arm.theta_deg if theta_deg is None else theta_deg)
    K, M = m.linearise(theta)
    C = modal_damping_matrix(m, zeta, theta)
    C = np.zeros_like(M) if C is None else C.copy()
    n = m.nq
    tj = m.layout.theta[j]
    if drive == "velocity":
        C[tj, tj] += dp.rate_gain[j]
    elif drive == "position":
        C[tj, tj] += dp.position_kd[j]
        K = K.copy()
        K[tj, tj] += dp.position_kp[j]
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])
    B = np.concatenate([np.zeros(n), Minv[:, tj]])
    idx = np.concatenate([m.layout.eta1, m.layout.eta2])
    JG = m.point_jacobian(m.q_reference(theta), "G")
    out_theta = np.zeros(2 * n)
    out_theta[tj] = 1.0
    out_g = np.zeros((2, 2 * n))
    out_g[:, idx] = JG[:, idx]
    lam, U, V = scipy.linalg.eig(A, left=True, right=True)
    modes = []
    for k in np.flatnonzero((lam.imag > RIGID_FREQUENCY) & (np.abs(lam) > RIGID_FREQUENCY)):
        v, u = V[:, k], U[:, k]
        gain = (u.conj() @ B) / (u.conj() @ v)
        s = -2.0 * np.real(out_theta @ v * gain / lam[k])
        d = -2.0 * np.real(out_g @ v * gain / lam[k])
        w = float(abs(lam[k]))
        modes.append([w, max(0.0, float(-lam[k].real / w)), float(lam[k].imag), abs(float(s)), float(np.linalg.norm(d))])
    modes.sort()
    total = sum(x[3] for x in modes) or 1.0
    return [ModeParticipation(w, z, wd, s / total, s, d) for w, z, wd, s, d in modes]
