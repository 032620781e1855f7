"""Static deflection of the reduced model under a force at the payload centre G:
the start state of a free vibration (``Simulator.set_static_load``).

Equilibrium of Eq. 27 at rest: K (q - q_held) - J_G(q)^T F - tau(t, theta, 0) = 0,
solved by Newton's method on the tangent stiffness K - d(J_G^T F)/dq - d tau/d theta
(the geometric stiffness of the load and the position servos' gains), with the
Shuttle pose held (on the free base the deflection is the one relative to the
Shuttle).
"""
from __future__ import annotations

import math

import numpy as np

__all__ = ["static_deflection", "STATIC_ITERATIONS", "STATIC_TOL"]

#: Newton iterations of the static deflection before "no equilibrium found".
STATIC_ITERATIONS = 50
#: Convergence of the static Newton: largest correction relative to max(1, |q|).
STATIC_TOL = 1e-14


def static_deflection(model, q, q_held, drives, t: float, unlocked, force) -> np.ndarray:
    """The equilibrium coordinates under ``force`` at the payload centre G.

    Parameters
    ----------
    model : srms_core.reduced.tangent_model.ReducedModel
    q : ndarray (nq,)
        Start of the iteration (the present coordinates); its Shuttle pose is kept.
    q_held : ndarray (nq,)
        Rest coordinates of the springs (held joint angles, zero elsewhere).
    drives : srms_core.reduced.joints.Drives
        The drives (position servos hold their joints).
    t : float [s]
        Time of the drives' setpoints.
    unlocked : ndarray (3,) bool
    force : ndarray (2,) [N]
        The load at G in the Shuttle frame (x along the Shuttle axis).

    Returns
    -------
    ndarray (nq,)

    Raises
    ------
    ValueError
        No equilibrium within STATIC_ITERATIONS Newton steps (load too large?).
    """
    m = model
    f = force
    q = q.copy()
    phi = q[2] if m.free else 0.0
    c, s = math.cos(phi), math.sin(phi)
    F = np.array([c * f[0] - s * f[1], s * f[0] + c * f[1]])        # inertial frame
    keep = np.arange(m.layout.nb, m.nq)                             # Shuttle held
    zero = np.zeros(m.nq)
    for _ in range(STATIC_ITERATIONS):
        Jg = m.point_jacobian(q, "G")
        R = m.K @ (q - q_held) - Jg.T @ F
        R[m.layout.theta] -= drives.torque(t, q[m.layout.theta], zero[m.layout.theta], unlocked)
        _, kth, _ = drives.torque_and_gains(t, q[m.layout.theta], zero[m.layout.theta], unlocked)
        Kt = m.K - m.point_hessian_force(q, "G", F)
        Kt[m.layout.theta, m.layout.theta] -= kth
        dq = np.zeros(m.nq)
        dq[keep] = np.linalg.solve(Kt[np.ix_(keep, keep)], -R[keep])
        q += dq
        if np.max(np.abs(dq)) < STATIC_TOL * max(1.0, np.max(np.abs(q))):
            return q
    raise ValueError(f"static load {list(f)} N: no equilibrium found (load too large?)")
