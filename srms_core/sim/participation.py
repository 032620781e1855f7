"""Which coupled modes the run's inputs excite: the resolved set of the step control
chosen from the run, not from a fixed cut-off.

A fixed cut-off (30 rad/s) lies above the released joint's gear-rotor mode only for the
straight arm (23.1 rad/s); on bent arms that mode sits at 34-42 rad/s, and a step drive
excites it strongly (7.7 mm of payload deflection after an elbow slew at theta2 = -120 deg),
so a fixed cut-off damps it (``high_mode_damping``) and leaves it unresolved.  Instead:

* **inputs** (:func:`input_forces`): the generalised force of a unit torque at every joint
  whose drive is active (effort, rate or position servo; a joint torque acts on the
  relative angle), at every joint whose brake was applied during the run (the brake's
  torque arrests the joint's motion: a torque step at that joint), and the static load at
  the payload centre a free vibration starts from;
* **participation** (:func:`participation`) of input b in mode k (mass-normalised phi_k,
  frequency omega_k of the linearised reduced model, Eq. 28): modal force f_k = phi_k^T b;
  the mode's share of the step (static) response in the payload deflection,
  |C phi_k| |f_k| / omega_k^2 over the sum of these over the flexible modes (C: the
  payload-centre deflection per unit q, the elastic part), and in the strain energy,
  f_k^2 / omega_k^2 over the static compliance sum_j f_j^2 / omega_j^2; the larger of the
  two.  A step input of size F makes mode k oscillate about its static share with the
  amplitude of that share: dropping the mode's vibration (leaving it to the damping of the
  unresolved modes) errs by its share of the response;
* **rule** (:func:`excited_modes`): for each input, the modes above the base cut-off are
  resolved, largest share first, until the shares left unresolved sum to at most
  :data:`PARTICIPATION_TOL`.
"""
from __future__ import annotations

import math

import numpy as np

from ..modes.craig_bampton import fixed_interface_beta
from .error_modes import RIGID_FREQUENCY

__all__ = ["PARTICIPATION_TOL", "input_forces", "deflection_rows", "participation", "excited_modes",
           "basis_limit", "resolver"]

#: Largest summed participation share (payload deflection or strain energy of the step
#: response, per input) left to the unresolved, quasi-static modes.  The share is the
#: dropped mode's vibration relative to the response (module docstring); the campaign
#: against the flexible-multibody reference (test/test_mode_campaign.py) accepts step
#: cases at 3 % of the peak (peak and RMS), so the unresolved modes may carry 2 % (a 1 %
#: margin for the resolved modes' error): the straight shoulder slew then leaves its
#: 93 rad/s joint-spring mode and those above (1.1 % together) quasi-static as before (its
#: reference figures unchanged), the bent elbow and shoulder slews resolve their 34-42 rad/s
#: rotor mode (28-54 %).  (1 % resolved the straight arm's 93 rad/s mode as well: the same
#: figures to 1e-5, at more steps.)
PARTICIPATION_TOL = 0.02


def input_forces(model, theta, joints, load=None) -> np.ndarray:
    """Generalised forces (nq, ni) of the run's inputs at the joint angles ``theta``:
    a unit torque [N m] on the relative angle of each joint in ``joints`` (0..2), and
    the force ``load`` (2,) [N] at the payload centre (Shuttle frame) if given."""
    cols = []
    for j in sorted(set(int(j) for j in joints)):
        b = np.zeros(model.nq)
        b[model.layout.theta[j]] = 1.0
        cols.append(b)
    if load is not None and np.any(np.asarray(load, float) != 0.0):
        q0 = model.q_reference(theta)
        cols.append(model.point_jacobian(q0, "G").T @ np.asarray(load, float))
    return np.column_stack(cols) if cols else np.zeros((model.nq, 0))


def deflection_rows(model, theta) -> np.ndarray:
    """(2, nq): the payload centre's elastic deflection (relative to the rigid arm at
    the same joint angles) per unit of q, linearised at rest at ``theta`` [rad]."""
    q0 = model.q_reference(theta)
    C = np.array(model.point_jacobian(q0, "G"), dtype=float)
    C[:, :model.layout.nb + 3] = 0.0           # base pose and joint angles move the rigid arm
    return C


def participation(w, Phi, F, C) -> np.ndarray:
    """Shares (ni, n) in [0, 1] of each mode in each input's step response: the larger of
    its share in the payload deflection and in the strain energy (module docstring).

    w (n,) [rad/s], Phi (nq, n) mass-normalised columns, F (nq, ni) input forces, C (2, nq)
    deflection rows.  Rigid-body and mechanism modes have share 0."""
    w = np.asarray(w, float)
    flex = w > RIGID_FREQUENCY
    f = Phi.T @ F                                              # (n, ni) modal forces
    out = np.zeros((F.shape[1], len(w)))
    if not np.any(flex) or F.shape[1] == 0:
        return out
    wf = w[flex]
    defl = np.linalg.norm(C @ Phi[:, flex], axis=0)[:, None] * np.abs(f[flex]) / wf[:, None] ** 2
    energy = f[flex] ** 2 / wf[:, None] ** 2
    with np.errstate(invalid="ignore", divide="ignore"):
        sd = np.nan_to_num(defl / defl.sum(axis=0))
        se = np.nan_to_num(energy / energy.sum(axis=0))
    out[:, flex] = np.maximum(sd, se).T
    return out


def excited_modes(w, Phi, F, C, cutoff: float, tol: float = PARTICIPATION_TOL):
    """(excited (n,) bool, shares (n,)): the modes above ``cutoff`` [rad/s] to resolve so
    that, for every input, the shares left unresolved above the cut-off sum to at most
    ``tol`` (largest share first); ``shares``: each mode's largest share over the inputs."""
    S = participation(w, Phi, F, C)
    excited = np.zeros(len(w), dtype=bool)
    above = np.asarray(w) >= cutoff
    for s in S:
        s = np.where(above, s, 0.0)
        order = np.argsort(-s, kind="stable")
        left = float(s.sum())
        for k in order:
            if left <= tol:
                break
            excited[k] = True
            left -= s[k]
    shares = S.max(axis=0) if len(S) else np.zeros(len(w))
    return excited, shares


def basis_limit(arm) -> float:
    """Highest frequency [rad/s] worth resolving with the Craig-Bampton basis of the
    default cut-off: the lowest clamped-clamped mode of either link (396 rad/s for the
    shipped data set), which that basis holds only quasi-statically (its vibration above
    is not the arm's)."""
    b1 = float(fixed_interface_beta(1)[0])
    return min(b1 ** 2 * math.sqrt(EI / m) / L ** 2
               for L, m, EI in ((arm.L1, arm.m1, arm.EI1), (arm.L2, arm.m2, arm.EI2)))


def resolver(model, theta, forces, cutoff: float, limit: float, unresolved: dict):
    """The ``resolve`` argument of :func:`srms_core.sim.error_modes.linearised_modes`: the
    modes the inputs ``forces`` (nq, ni) excite above ``cutoff`` [rad/s] and below
    ``limit`` [rad/s] (a user's cap: ``limit = cutoff``, nothing is added).  The excited
    modes at or above ``limit`` are entered in ``unresolved`` (frequency rounded to
    0.1 rad/s -> largest share) when ``record`` is true."""
    C = deflection_rows(model, theta)

    def resolve(w, Phi, record=True):
        if forces.shape[1] == 0:
            return np.zeros(len(w), dtype=bool)
        excited, shares = excited_modes(w, Phi, forces, C, cutoff)
        if record:
            for k in np.flatnonzero(excited & (w >= limit)):
                key = round(float(w[k]), 1)
                unresolved[key] = max(unresolved.get(key, 0.0), float(shares[k]))
        return excited & (w < limit)
    return resolve
