"""The equations of motion of one brake configuration (Eq. 27) in the form the
integrators take: the residual R(t, q, q', q''), its Jacobian, consistent
accelerations and, on the free base, the momentum rows.

:class:`Equations` holds the reduced model of the configuration, the held joint
angles, the drives and the damping; :class:`AtTime` freezes its inputs at one
time (the left limit at a jump of a setpoint).  The generalised-alpha method
(:mod:`srms_core.sim.integrators`) and scipy's solvers (:mod:`srms_core.sim.reference_method`)
call them; :mod:`srms_core.sim.fast_step` compiles the same arithmetic (the ``backend`` of
:mod:`srms_core.sim.backend` says which runs).
"""
from __future__ import annotations

import numpy as np
import scipy.linalg

from ..reduced.tangent_model import charge_rows
from .backend import backend_for

__all__ = ["Equations", "AtTime", "FREE_BASE_NEWTON_TOL"]

#: Newton tolerance [m, rad] of the free base's momentum-row equations (see Equations)
FREE_BASE_NEWTON_TOL = 1e-13


class Equations:
    """R(t, q, q', q'') of one configuration: Lagrange's equations (Eq. 27)
    M q'' + h + K (q - q_held) + C q' - tau(t, theta, theta') = 0.

    Free base: the Shuttle's three equations are the time derivative of the
    conservation of linear and angular momentum (joint torques and damping are
    internal).  They are integrated in their conserved form, C(q) q' = p0, and
    eliminated from the arm's equations (Schur complement), so the Shuttle's
    velocities are exact to the Newton tolerance; its accelerations keep the
    generalised-alpha method's coefficients (docs/simulator-notes.md).  Newton then
    takes at least two iterations (``min_iterations``).

    ``backend`` (:mod:`srms_core.sim.backend`) is the arithmetic of the step:
    ``compiled`` its arrays of this configuration for the compiled Newton iteration
    (None: the Python loop); :meth:`use_backend` changes both.

    Parameters
    ----------
    model : srms_core.reduced.tangent_model.ReducedModel
        The reduced model of the configuration (nq coordinates: Shuttle pose on the
        free base, joint angles, elastic coordinates).
    held : ndarray (3,) [rad]
        Held joint angles: the joint springs act about them.
    drives : srms_core.reduced.joints.Drives
        Drive modes and setpoint profiles (torques on the unlocked joints only).
    C : ndarray (nq, nq) [N m s/rad, ...] or None
        Damping matrix of the model (modal ratio); None: undamped.
    locked : 3 bool
        Brake states (True = locked).
    p0 : ndarray (3,) or None
        Free base: the conserved momenta [P_x [kg m/s], P_y [kg m/s], H [kg m^2/s]].
    """

    def __init__(self, model, held, drives, C, locked, p0=None):
        self.m, self.drives, self.C = model, drives, C
        lay = model.layout
        self.th = lay.theta
        self.q_held = np.zeros(model.nq)
        self.q_held[lay.theta] = held
        self.unlocked = ~np.asarray(locked)
        self.free = model.free
        self.p0 = p0
        self.momentum_rows = self.free
        self.min_iterations = 2 if self.momentum_rows else 1
        # the momentum rows hold the Shuttle's velocities: solved to rounding, for the
        # energy to be conserved (docs/simulator-notes.md)
        self.newton_tol = FREE_BASE_NEWTON_TOL if self.momentum_rows else None
        self.C_model = C
        self.use_backend(backend_for(model))

    def use_backend(self, backend) -> None:
        """Run the equations on ``backend`` (:data:`srms_core.sim.backend.NUMPY` or ``NUMBA``)."""
        self.backend = backend
        self.compiled = backend.kernels(self)

    def set_high_damping(self, C_high) -> None:
        """Total damping = the model's (modal ratio) + ``C_high`` (the modes above the
        cut-off at the present joint angles; None: none)."""
        C = self.C_model if C_high is None else (C_high if self.C_model is None else self.C_model + C_high)
        self.C = C
        if self.compiled is not None:
            self.compiled.set_damping(C)

    def charges(self, q, M, qd):
        """[P_x, P_y, H] = C(q) q' (free base)."""
        p = M @ qd
        return np.array([p[0], p[1], p[2] + q[0] * p[1] - q[1] * p[0]])

    def residual(self, t, q, qd, qdd):
        """R (nq,) of Eq. 27 at time ``t`` [s] and (q, q', q'') (nq,) each; on the free
        base the first three rows are the momentum rows C(q) q' - p0."""
        m = self.m
        M, F, _, _ = m.inertial_residual(q, qd, qdd, tangent=False)
        R = F + m.K @ (q - self.q_held)
        if self.C is not None:
            R += self.C @ qd
        R[self.th] -= self.drives.torque(t, q[self.th], qd[self.th], self.unlocked)
        if self.momentum_rows:
            # arm rows without the Shuttle accelerations: subtract M_ab M_bb^-1 times the
            # Shuttle's equations (the time derivative of momentum conservation); the
            # Shuttle rows become the conserved momenta themselves
            R[3:] -= M[3:, :3] @ np.linalg.solve(M[:3, :3], R[:3])
            R[:3] = self.charges(q, M, qd) - self.p0
        return R

    def jacobian(self, t, q, qd, qdd, conserved=True):
        """(dR/dq, dR/dq', dR/dq'') (nq, nq) each: the complete analytic Jacobian of
        :meth:`residual` (inertia, springs, damping, servo gains; momentum rows).
        ``conserved=False``: of Eq. 27 itself, the Shuttle's rows as equations of motion
        (dR/dq'' = M, regular; the form of the first-order ODE of the reference method,
        whose momentum-row form has dR/dq'' singular)."""
        m = self.m
        M, F, Kq, Cq = m.inertial_residual(q, qd, qdd, tangent=True)
        Kq = Kq + m.K
        if self.C is not None:
            Cq = Cq + self.C
        _, kth, kd = self.drives.torque_and_gains(t, q[self.th], qd[self.th], self.unlocked)
        th = self.th
        Kq[th, th] -= kth
        Cq[th, th] -= kd
        Mq = M.copy()
        if self.momentum_rows and conserved:
            G = M[3:, :3] @ np.linalg.inv(M[:3, :3])    # (the derivative of G itself is left out)
            for A in (Kq, Cq, Mq):
                A[3:] -= G @ A[:3]
            p = M @ qd
            dMv = m.inertial_residual(q, np.zeros(m.nq), qd, tangent=True)[2]     # d(M q')/dq
            rows = charge_rows(dMv, q)
            rows[2, 0] += p[1]
            rows[2, 1] -= p[0]
            Kq[:3] = rows
            Cq[:3] = charge_rows(M, q)
            Mq[:3] = 0.0
        return Kq, Cq, Mq

    def project(self, q, qd):
        """q' with the Shuttle's velocity corrected so that the momenta C(q) q' equal
        p0 (free base; for interpolated samples, whose error is O(h^4))."""
        if not self.free:
            return qd
        M = self.m.mass_matrix(q)
        C = charge_rows(M, q)
        out = qd.copy()
        out[:3] += np.linalg.solve(C[:, :3], self.p0 - C @ qd)
        return out

    def acceleration(self, t, q, qd):
        """q'' solving the equations of motion at (t, q, q') (the momentum rows
        become their time derivative: the Shuttle rows of Eq. 27)."""
        m = self.m
        M, F, _, _ = m.inertial_residual(q, qd, np.zeros(m.nq), tangent=False)
        f = -F - m.K @ (q - self.q_held)
        if self.C is not None:
            f -= self.C @ qd
        f[self.th] += self.drives.torque(t, q[self.th], qd[self.th], self.unlocked)
        return scipy.linalg.solve(M, f, assume_a="pos", check_finite=False)


class AtTime:
    """The equations with the inputs evaluated at a fixed time (the left limit at a jump).

    Parameters
    ----------
    eq : Equations
    t : float [s]
        The time at which the drives' setpoints are evaluated.
    """

    def __init__(self, eq, t):
        self.eq, self.t = eq, t
        self.min_iterations = eq.min_iterations
        self.newton_tol = eq.newton_tol
        self.compiled = eq.compiled

    def residual(self, t, q, qd, qdd):
        return self.eq.residual(self.t, q, qd, qdd)

    def jacobian(self, t, q, qd, qdd):
        return self.eq.jacobian(self.t, q, qd, qdd)
