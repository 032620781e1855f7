"""Reduced flexible dynamics in the tangent frame: Lagrange's equations (Eq. 27)
with a few mode shapes per link (Section 6), and their linearisation (Eq. 28).

Generalised coordinates (``q``, SI units, radians)::

    free base : q = [X, Y, phi, theta1, theta2, theta3, eta1 (n1), eta2 (n2)]
    fixed base: q = [           theta1, theta2, theta3, eta1 (n1), eta2 (n2)]

``(X, Y, phi)`` is the Shuttle pose (its centre of mass CM_S and attitude) in the
inertial frame of ``msg_docs/model.md`` (fixed base: CM_S at (dy, 0), phi = 0,
O1 at the origin).  ``theta_j`` are the joint angles (relative rotations across
the joints, so a locked joint's spring deflection lives in theta_j) and
``eta_i`` the modal coordinates of link i (the Ritz basis of
:mod:`srms_core.modes.ritz_basis` or :mod:`srms_core.modes.craig_bampton`).  The kinematics of the
chain (Section 6.3) are in :mod:`srms_core.reduced.kinematics`.  Within them T and V
below are exact, so the equations of motion conserve energy and momentum exactly;
about a configuration at rest they reduce to the linear ``full`` model of
``msg_docs/model.md`` (the Ritz subspace contains the exact mode when the shapes
are its tangent shapes).

Energies (Eq. 27)
-----------------
T = 1/2 sum_i int m_i |r_i'|^2 dx + 1/2 Mp |G'|^2 + 1/2 Ip alpha3'^2
    + 1/2 Ms |(X', Y')|^2 + 1/2 Is phi'^2 + 1/2 sum_j Ig_j theta_j'^2 (unlocked joints)
V = 1/2 sum_i EI_i int w_i''^2 dx + 1/2 sum_j lambda_j (theta_j - theta_held_j)^2

Every velocity is linear in q' with a configuration-dependent Jacobian; a link
point's velocity is ``sum_a c_a(x) u_a`` with the basis c = [1, x, phi_1..phi_n],
so T needs only the shape integrals S_ab = m int c_a c_b dx, precomputed once
per mode set (exactly, by numpy.polynomial, for polynomial shapes;
:mod:`srms_core.reduced.shape_integrals`).  Lagrange's equations (Eq. 27) read

    M(q) q'' + h(q, q') + K (q - q_held) = Q.

The canonical names (those of sympy.physics.mechanics): :meth:`ReducedModel.mass_matrix`
M(q) and :meth:`ReducedModel.forcing` Q - h - K (q - q_held) (- C q'), so that
M q'' = forcing; :meth:`ReducedModel.inertial_residual` returns M, M q'' + h and their
derivatives (what the integrators need); :meth:`ReducedModel.linearise` the (K, M) of Eq. 28.

Two evaluations, equal to rounding (``test/test_reduced.py``):

* the fast path, :class:`~srms_core.reduced.inertia_expansion.InertiaExpansion`:
  M(q) = M_c + sum_t f_t(q) M_t exactly, f_t = 1, cos or sin of an angle difference
  times 1, eta_k or eta_k eta_l, with constant matrices M_t enumerated once per mode
  set; h from the Christoffel form with the analytic dM/dq = sum_t M_t grad f_t.
  One right-hand side is a few small numpy operations (no shape evaluation, no
  quadrature);
* the reference, the Jacobian (Kane) form M = J^T J, h = J^T (J' q'), the rows of J
  being the mass-weighted (Cholesky factor of S) body-point Jacobians and J' q'
  their velocity-product accelerations, derived by hand
  (:meth:`ReducedModel.mass_and_bias_direct`).

Joint torques act equal and opposite on the two bodies a joint connects: their
generalised force is tau_j on theta_j, internal for the free base.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..model.arm import ArmModel
from ..modes.ritz_basis import ModeBasis
from . import kernels
from .inertia_expansion import InertiaExpansion
from .kinematics import ChainKinematics
from .shape_integrals import LinkIntegrals

__all__ = ["charge_rows", "ReducedModel", "CoordinateLayout"]


@dataclass(frozen=True)
class CoordinateLayout:
    """Where the coordinates sit in q (index arrays into q)."""

    nq: int
    nb: int                 # 3 for the free base, else 0
    theta: np.ndarray       # (3,) indices of the joint angles in q
    eta1: np.ndarray        # (n1,)
    eta2: np.ndarray        # (n2,)


class ReducedModel(ChainKinematics):
    """Tangent-frame Lagrange model (Eq. 27) of one arm configuration and mode set.

    The brake states, the base and all parameters come from ``arm``; the joint
    angles of ``arm`` are only the default linearisation point.  Immutable: no
    method changes a model; a change of the brakes (see :mod:`srms_core.reduced.joints`) or
    of the shape integrals builds a new one.

    Parameters
    ----------
    arm : ArmModel
    basis : ModeBasis
        Tangent shapes of both links (from :func:`srms_core.modes.ritz_basis.mode_basis`,
        :func:`srms_core.modes.ritz_basis.clamped_free_basis` or
        :func:`srms_core.modes.craig_bampton.craig_bampton_basis`).
    quadrature : int, optional
        Force Gauss quadrature with this many points for the shape integrals even
        for polynomial shapes (default: exact polynomial integrals).
    integrals : (LinkIntegrals, LinkIntegrals), optional
        Shape integrals of link 1 and link 2 of ``basis`` to use instead of computing
        them (``quadrature`` is then unused); every matrix of the model follows them.
    foreshortening : bool
        Include the second-order axial shortening of each bent link at its tip,
        s_i = 1/2 int_0^L w_i'^2 dx = 1/2 eta_i^T D_i eta_i: the tip sits at
        (L_i - s_i) E_i + w_i(L_i) N_i, so the bodies beyond it (the next link,
        the payload) move closer as the link bends.  This is the geometric
        nonlinearity of an inextensible link: it couples bending to the axial
        motion of the payload (geometric stiffening).  The links' own mass points
        are not shortened (their share of the kinetic energy, m_b L against the
        payload, is about 1e-3 for the shipped data set).

    Attributes
    ----------
    nq : int
        Number of generalised coordinates (fixed base 3 + n1 + n2, free base 6 + n1 + n2).
    layout : indices of theta / eta in q
    K : ndarray, shape (nq, nq)
        Constant stiffness (joint springs on theta, modal stiffness on eta).
    """

    def __init__(self, arm: ArmModel, basis: ModeBasis, quadrature: int | None = None,
                 foreshortening: bool = False, integrals: tuple | None = None):
        self.arm = arm
        self.basis = basis
        self.foreshortening = bool(foreshortening)
        self.free = arm.base == "free"
        n1, n2 = basis.n_per_link
        nb = 3 if self.free else 0
        nq = nb + 3 + n1 + n2
        th = nb + np.arange(3)
        e1 = nb + 3 + np.arange(n1)
        e2 = nb + 3 + n1 + np.arange(n2)
        self.layout = CoordinateLayout(nq, nb, th, e1, e2)
        self.nq = nq
        self.n_modal = n1 + n2
        self.c = arm.L3 + arm.a
        self.quadrature = quadrature
        if integrals is None:
            integrals = (LinkIntegrals.compute(basis.shapes[0], arm.L1, arm.m1, arm.EI1, quadrature),
                         LinkIntegrals.compute(basis.shapes[1], arm.L2, arm.m2, arm.EI2, quadrature))
        elif not (isinstance(integrals, (tuple, list)) and len(integrals) == 2
                  and all(isinstance(i, LinkIntegrals) and len(i.tip_slope) == n for i, n in zip(integrals, (n1, n2)))):
            raise ValueError(f"integrals must be 2 LinkIntegrals of the basis's links ({n1} and {n2} shapes), "
                             f"got {type(integrals).__name__}")
        self.i1, self.i2 = integrals
        self.g1, self.g2, self.g3 = self._angle_gradients()
        self.lam = np.asarray(arm.joint_stiffness, dtype=float)
        self.Ig = np.asarray(arm.joint_inertia, dtype=float)
        # constant mass: Shuttle, gear inertias on relative joint rates, payload rotation
        Mc = np.zeros((nq, nq))
        if self.free:
            Mc[0, 0] = Mc[1, 1] = arm.Ms
            Mc[2, 2] = arm.Is
        Mc[th, th] += self.Ig
        Mc += arm.Ip * np.outer(self.g3, self.g3)
        self.M_const = Mc
        K = np.zeros((nq, nq))
        K[th, th] = self.lam
        K[np.ix_(e1, e1)] = self.i1.K
        K[np.ix_(e2, e2)] = self.i2.K
        self.K = K
        self.expansion = InertiaExpansion(self)
        self._view = self.expansion.view
        self._sparse = None
        if kernels.AVAILABLE:
            short = (e1, e2, self.i1.D, self.i2.D) if self.foreshortening else None
            self._sparse = kernels.SparseExpansion(self._view, self.expansion, short)

    @property
    def sparse_expansion(self):
        """The inertia expansion in the layout of the compiled kernels
        (:class:`srms_core.reduced.kernels.SparseExpansion`; None without numba)."""
        return self._sparse

    def with_integrals(self, i1: LinkIntegrals, i2: LinkIntegrals) -> "ReducedModel":
        """A new model of the same arm, basis and options with the shape integrals
        ``i1``, ``i2`` of link 1 and link 2 (this model is unchanged)."""
        return ReducedModel(self.arm, self.basis, self.quadrature, self.foreshortening, integrals=(i1, i2))

    def _angle_gradients(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """g1, g2, g3 (nq,) with alpha_i = g_i . q (they hold the tip slopes of the shapes)."""
        lay, i1, i2 = self.layout, self.i1, self.i2
        g1 = np.zeros(lay.nq)
        if self.free:
            g1[2] = 1.0
        g1[lay.theta[0]] = 1.0
        g2 = g1.copy()
        g2[lay.theta[1]] = 1.0
        g2[lay.eta1] = i1.tip_slope
        g3 = g2.copy()
        g3[lay.theta[2]] = 1.0
        g3[lay.eta2] = i2.tip_slope
        # alpha_i = g_i . q exactly (absolute angles are linear in q)
        return g1, g2, g3

    # -- state helpers ---------------------------------------------------------
    def q_reference(self, theta=None) -> np.ndarray:
        """Coordinates at rest: joint angles ``theta`` (3,) [rad] (default the arm's),
        no deflection, Shuttle CM at (dy, 0) with attitude 0. Shape (nq,)."""
        q = np.zeros(self.nq)
        if self.free:
            q[0] = self.arm.dy
        q[self.layout.theta] = self.arm.theta if theta is None else theta
        return q

    # -- kinematics --------------------------------------------------------------
    def mass_matrix(self, q) -> np.ndarray:
        """M(q), shape (nq, nq) [kg, kg m, kg m^2 ...]: T = 1/2 q'^T M q'."""
        q = np.asarray(q, dtype=float)
        return self.inertial_residual(q, np.zeros(self.nq), np.zeros(self.nq), tangent=False)[0]

    def mass_and_bias(self, q, qd) -> tuple[np.ndarray, np.ndarray]:
        """(M(q) (nq, nq), h(q, q') (nq,)): h holds the velocity-dependent generalised
        inertia forces (centrifugal, Coriolis) of Eq. 27, d/dt dT/dq' - dT/dq = M q'' + h."""
        M, F, _, _ = self.inertial_residual(np.asarray(q, float), np.asarray(qd, float), np.zeros(self.nq),
                                            tangent=False)
        return M, F

    def forcing(self, q, qd, t: float = 0.0, tau=None, theta_held=None, C=None) -> np.ndarray:
        """The generalised forces of Eq. 27 without the inertia forces M q'':
        M(q) q'' = forcing(q, q', t) (the name of sympy.physics.mechanics).

        forcing = -h(q, q') - dV/dq + Q_tau - C q', with h the velocity terms of
        :meth:`mass_and_bias`, dV/dq the joint springs about ``theta_held`` and the
        links' strain (:meth:`spring_force`) and Q_tau the joint torques on the theta
        rows.  Sign: component k is positive when it does positive work on an
        increase of q_k; units: N on X, Y, N m on phi and theta_j, and J per unit of
        eta_k on the modal coordinates (the work conjugate of each coordinate).

        Parameters
        ----------
        q, qd : ndarray, shape (nq,)
        t : float [s]
            Time at which a callable ``tau`` is evaluated (the model itself has no
            time-dependent input).
        tau : None, ndarray (3,) or callable ``tau(t, theta, theta_dot) -> (3,)``
            Joint torques [N m], positive in the sense of theta_j, acting equal and
            opposite on the two bodies of joint j (None: no torque).
        theta_held : ndarray, shape (3,), optional
            Spring reference angles [rad] (default: the arm's joint angles).
        C : ndarray, shape (nq, nq), optional
            Damping matrix [N m s per unit].
        """
        q, qd = np.asarray(q, float), np.asarray(qd, float)
        return self._forcing(self.mass_and_bias(q, qd)[1], q, qd, t, tau, theta_held, C)

    def _forcing(self, h, q, qd, t, tau, theta_held, C) -> np.ndarray:
        """-h - dV/dq + Q_tau - C q' (see :meth:`forcing`) from the velocity terms ``h``."""
        f = -h - self.spring_force(q, self.arm.theta if theta_held is None else theta_held)
        if tau is not None:
            th = self.layout.theta
            f[th] += tau(t, q[th], qd[th]) if callable(tau) else tau
        if C is not None:
            f -= C @ qd
        return f

    def inertial_residual(self, q, qd, qdd, tangent: bool = True):
        """Inertia forces of Lagrange's equations (Eq. 27) and their exact derivatives.

        Parameters
        ----------
        q, qd, qdd : ndarray, shape (nq,)

        Returns
        -------
        M : ndarray (nq, nq)
        F : ndarray (nq,)       M(q) q'' + h(q, q')
        dF_dq, dF_dqd : ndarray (nq, nq) or None (``tangent=False``)

        With foreshortening the expansion lives in the extended coordinates
        [q, u1, u2] with u_i = s_i(eta_i) = 1/2 eta_i^T D_i eta_i; the forces in q
        follow by the chain rule through J = d[q, u]/dq (linear in eta).
        """
        if self._sparse is not None:
            return self._sparse.inertial_residual(q, qd, qdd, tangent)
        view = self._view
        if not self.foreshortening:
            return view.inertial_residual(q, qd, qdd, tangent)
        lay, nq = self.layout, self.nq
        D1, D2 = self.i1.D, self.i2.D
        i1, i2 = lay.eta1, lay.eta2
        e1, e2 = q[i1], q[i2]
        v1, v2 = qd[i1], qd[i2]
        De1, De2 = D1 @ e1, D2 @ e2
        Dv1, Dv2 = D1 @ v1, D2 @ v2
        qe = np.concatenate([q, [0.5 * e1 @ De1, 0.5 * e2 @ De2]])
        ve = np.concatenate([qd, [De1 @ v1, De2 @ v2]])
        ae = np.concatenate([qdd, [De1 @ qdd[i1] + v1 @ Dv1, De2 @ qdd[i2] + v2 @ Dv2]])
        Me, Fe, Ke, Ce = view.inertial_residual(qe, ve, ae, tangent)
        # J = d[q, u]/dq = [I; Ds], Ds (2, nq): rows D_i eta_i on the eta_i columns
        Ds = np.zeros((2, nq))
        Ds[0, i1], Ds[1, i2] = De1, De2
        Mqu, Muu = Me[:nq, nq:], Me[nq:, nq:]
        MquDs = Mqu @ Ds
        M = Me[:nq, :nq] + MquDs + MquDs.T + Ds.T @ Muu @ Ds
        F = Fe[:nq] + Ds.T @ Fe[nq:]
        if not tangent:
            return M, F, None, None

        def rows(a, b):                               # (2, nq): rows a on eta1, b on eta2
            r = np.zeros((2, nq))
            r[0, i1], r[1, i2] = a, b
            return r

        Z = rows(Dv1, Dv2)                            # d(u')/dq
        Y = rows(D1 @ qdd[i1], D2 @ qdd[i2])          # d(u'')/dq
        X = 2.0 * Z                                   # d(u'')/dq'
        KeJ = Ke[:, :nq] + Ke[:, nq:] @ Ds            # Ke J       (nq + 2, nq)
        CeJ = Ce[:, :nq] + Ce[:, nq:] @ Ds
        inner_q = KeJ + Ce[:, nq:] @ Z + Me[:, nq:] @ Y
        inner_v = CeJ + Me[:, nq:] @ X
        dF_dq = inner_q[:nq] + Ds.T @ inner_q[nq:]
        dF_dq[np.ix_(i1, i1)] += Fe[nq] * D1
        dF_dq[np.ix_(i2, i2)] += Fe[nq + 1] * D2
        dF_dqd = inner_v[:nq] + Ds.T @ inner_v[nq:]
        return M, F, dF_dq, dF_dqd

    def spring_force(self, q, theta_held) -> np.ndarray:
        """dV/dq (nq,): joint springs about ``theta_held`` (3,) [rad] and link strain."""
        lay = self.layout
        f = self.K @ q
        f[lay.theta] -= self.lam * np.asarray(theta_held, dtype=float)
        return f

    def accelerations(self, q, qd, tau, theta_held, C=None) -> np.ndarray:
        """q'' (nq,) from M q'' = Q - h - dV/dq - C q' (= :meth:`forcing`).

        Parameters
        ----------
        q, qd : ndarray, shape (nq,)
        tau : ndarray, shape (3,)
            Joint torques [N m], positive in the sense of theta_j, acting equal and
            opposite on the two bodies of joint j.
        theta_held : ndarray, shape (3,)
            Spring reference angles [rad].
        C : ndarray, shape (nq, nq), optional
            Damping matrix [N m s per unit].
        """
        M, h = self.mass_and_bias(q, qd)
        f = self._forcing(h, np.asarray(q, float), np.asarray(qd, float), 0.0, tau, theta_held, C)
        return scipy.linalg.solve(M, f, assume_a="pos", check_finite=False)

    # -- observables ----------------------------------------------------------------
    def energy(self, q, qd, theta_held) -> tuple[float, float]:
        """(kinetic, potential) energy [J]."""
        M = self.mass_matrix(q)
        return float(0.5 * qd @ M @ qd), self.potential_energy(q, theta_held)

    def potential_energy(self, q, theta_held) -> float:
        """Potential energy [J] of the joint springs about ``theta_held`` (3,) [rad] and
        of the links' bending (Eq. 27's K)."""
        lay = self.layout
        dth = q[lay.theta] - np.asarray(theta_held)
        return float(0.5 * dth @ (self.lam * dth) + 0.5 * q[lay.eta1] @ self.i1.K @ q[lay.eta1]
                     + 0.5 * q[lay.eta2] @ self.i2.K @ q[lay.eta2])

    def charge_matrix(self, q) -> np.ndarray:
        """C (3, nq) with [P_x, P_y, H] = C q' (free base): the Noether charges of the
        translations and of the rotation about the inertial origin,
        P = p_(X, Y), H = p_phi + X p_Y - Y p_X with p = M(q) q'."""
        if not self.free:
            raise ValueError("charge_matrix needs the free base")
        return charge_rows(self.mass_matrix(q), q)

    # -- linearisation (Eq. 28) --------------------------------------------------
    def linearise(self, theta=None) -> tuple[np.ndarray, np.ndarray]:
        """(K, M) about rest at joint angles ``theta`` (3,) [rad], each (nq, nq).

        At rest the velocity terms vanish and the held angles equal theta, so the
        linear equations are M(q0) q'' + K q = 0: K = -d forcing/dq at rest and
        M = mass_matrix(q0) (the linearisation of the canonical pair :meth:`mass_matrix`,
        :meth:`forcing`).
        """
        return self.K.copy(), self.mass_matrix(self.q_reference(theta))

    def n_near_zero(self) -> int:
        """Rigid-body (3 for the free base) plus mechanism modes (one per unlocked joint)."""
        return (3 if self.free else 0) + int(np.count_nonzero(~np.asarray(self.arm.locked)))

    def eigen(self, theta=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Solve |K - omega^2 M| = 0 (Eq. 28) at joint angles ``theta`` (3,) [rad].

        Returns
        -------
        omega : ndarray, shape (nq - k,)  flexible frequencies [rad/s], ascending
        near_zero : ndarray, shape (k,)   rigid-body / mechanism frequencies [rad/s]
        vectors : ndarray, shape (nq, nq) M-normalised eigenvectors, columns, ascending
        """
        K, M = self.linearise(theta)
        lam, vec = scipy.linalg.eigh(K, M)
        w = np.sqrt(np.clip(lam, 0.0, None))
        k = self.n_near_zero()
        return w[k:], w[:k], vec


def charge_rows(A, q) -> np.ndarray:
    """Rows (3, n) [P_x, P_y, H] of the Noether charges from the rows of A (nq, n) that
    give the momenta p = A x (A = M(q): C(q); A = d(M q')/dq: its derivative's part):
    P = rows X, Y; H = row phi + X row Y - Y row X, at the Shuttle position q[:2]."""
    return np.vstack([A[0], A[1], A[2] + q[0] * A[1] - q[1] * A[0]])
