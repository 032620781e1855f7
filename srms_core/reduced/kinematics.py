"""Kinematics of the reduced model's tangent-frame chain (Section 6.3): positions,
velocity Jacobians and velocity-product accelerations of every body point, and
what follows from them alone (the Jacobian form of M and h, momentum, the points
and their Jacobians for loads, outlines and the deflection readout).

With E(a) = (cos a, sin a), N(a) = (-sin a, cos a) and the link deflection
w_i(x) = sum_k eta_ik phi_ik(x) measured in the frame of the link's root joint
output (phi(0) = phi'(0) = 0, the *tangent shapes*; every body relative to the
previous one)::

    alpha1 = phi + theta1                         (link-1 root tangent)
    alpha2 = alpha1 + w1'(L1) + theta2            (link-2 root tangent)
    alpha3 = alpha2 + w2'(L2) + theta3            (end effector and payload)
    O1 = (X, Y) - dy E(phi)
    r1(x) = O1 + x E(alpha1) + w1(x) N(alpha1),   O2 = r1(L1)
    r2(x) = O2 + x E(alpha2) + w2(x) N(alpha2),   O3 = r2(L2)
    G = O3 + (L3 + a) E(alpha3),   end-effector tip = O3 + L3 E(alpha3)

(the undeformed terms are those of :mod:`srms_core.model.geometry`).  Kept: large
rotations of every frame, the elastic deflection and the elastic tip rotation
w_i'(L_i) that turns the downstream bodies (exactly, the alpha_i are linear in q).
Neglected: the axial foreshortening of the links, -1/2 int w'^2 dx (second order
in the deflection; it would add geometric stiffening proportional to the slew rate
squared; included at the link tips with ``foreshortening=True``, see
:class:`~srms_core.reduced.tangent_model.ReducedModel`), and the rotary inertia of the
beam cross-sections (Euler-Bernoulli).

Every velocity is linear in q' with a configuration-dependent Jacobian; a link
point's velocity is ``sum_a c_a(x) u_a`` with the basis c = [1, x, phi_1..phi_n]
(the rows ``A`` below), so the kinetic energy needs only the shape integrals
S_ab = m int c_a c_b dx (:mod:`srms_core.reduced.shape_integrals`).
"""
from __future__ import annotations

import math

import numpy as np

from ..model.geometry import rigid_arm, shoulder_position, unit_vectors
from ..model.validation import choice

__all__ = ["ChainKinematics", "charge_rows"]


class ChainKinematics:
    """Body-point kinematics of :class:`~srms_core.reduced.tangent_model.ReducedModel` (a base
    class: it reads the model's ``arm``, ``basis``, ``layout``, ``nq``, ``free``, ``c``,
    ``foreshortening``, shape integrals ``i1``, ``i2``, angle gradients ``g1..g3``
    (alpha_i = g_i . q) and ``M_const``)."""

    def _link(self, A0, b0, p0, alpha, omega, g, eta, etad, idx, ints):
        """Jacobian rows of one link's velocity basis vectors u_a (basis [1, x, phi_k])."""
        nq = self.nq
        E, N = unit_vectors(alpha)
        n = len(eta)
        A = np.zeros((n + 2, 2, nq))
        A[0] = A0
        A[1] = np.outer(N, g)
        A[2:] = -eta[:, None, None] * np.outer(E, g)[None]
        A[2 + np.arange(n), :, idx] += N  # fancy index: (n, 2)
        b = np.empty((n + 2, 2))
        b[0] = b0
        b[1] = -omega * omega * E
        b[2:] = -(omega * omega) * eta[:, None] * N - (2.0 * omega) * etad[:, None] * E
        P = np.empty((n + 2, 2))       # position vectors: r(x) = sum_a c_a(x) P_a
        P[0] = p0
        P[1] = E
        P[2:] = eta[:, None] * N
        return A, b, P

    def _shorten(self, A, b, p, alpha, omega, g, eta, etad, idx, D):
        """The link tip moved by -s E (s = 1/2 eta^T D eta): position, velocity
        Jacobian (-E (D eta)^T - s N g^T) and velocity-product acceleration
        (-(eta'^T D eta') E - 2 s' alpha' N + s alpha'^2 E)."""
        E, N = unit_vectors(alpha)
        De = D @ eta
        sh, shd = 0.5 * eta @ De, De @ etad
        Js = np.zeros(self.nq)
        Js[idx] = De
        A = A - np.outer(E, Js) - sh * np.outer(N, g)
        b = b - (etad @ D @ etad) * E - 2.0 * shd * omega * N + sh * omega * omega * E
        return A, b, p - sh * E

    def _chain(self, q, qd):
        """All body-point Jacobians at (q, q')."""
        lay, arm = self.layout, self.arm
        nq = self.nq
        A0 = np.zeros((2, nq))
        if self.free:
            phi, phid = q[2], qd[2]
            Ep, Np = unit_vectors(phi)
            A0[0, 0] = A0[1, 1] = 1.0
            A0[:, 2] = -arm.dy * Np
            b0 = arm.dy * phid * phid * Ep
            p0 = shoulder_position(arm, q[:3])
        else:
            b0 = np.zeros(2)
            p0 = np.zeros(2)
        e1, e2 = q[lay.eta1], q[lay.eta2]
        e1d, e2d = qd[lay.eta1], qd[lay.eta2]
        a1, a2, a3 = self.g1 @ q, self.g2 @ q, self.g3 @ q
        w1, w2, w3 = self.g1 @ qd, self.g2 @ qd, self.g3 @ qd
        A1, b1, P1 = self._link(A0, b0, p0, a1, w1, self.g1, e1, e1d, lay.eta1, self.i1)
        t1 = self.i1.tip
        A02, b02, p02 = np.tensordot(t1, A1, 1), t1 @ b1, t1 @ P1
        if self.foreshortening:
            A02, b02, p02 = self._shorten(A02, b02, p02, a1, w1, self.g1, e1, e1d, lay.eta1, self.i1.D)
        A2, b2, P2 = self._link(A02, b02, p02, a2, w2, self.g2, e2, e2d, lay.eta2, self.i2)
        t2 = self.i2.tip
        A03, b03, p03 = np.tensordot(t2, A2, 1), t2 @ b2, t2 @ P2
        if self.foreshortening:
            A03, b03, p03 = self._shorten(A03, b03, p03, a2, w2, self.g2, e2, e2d, lay.eta2, self.i2.D)
        E3, N3 = unit_vectors(a3)
        AG = A03 + self.c * np.outer(N3, self.g3)
        bG = b03 - self.c * w3 * w3 * E3
        pG = p03 + self.c * E3
        return (A1, b1, P1), (A2, b2, P2), (AG, bG, pG), (A03, p03, E3)

    def _rows(self, q, qd):
        """Mass-weighted Jacobian J (r, nq) and velocity-product accelerations (r,)."""
        (A1, b1, _), (A2, b2, _), (AG, bG, _), _ = self._chain(q, qd)
        R1, R2 = self.i1.R, self.i2.R
        n1, n2 = len(b1), len(b2)
        sq = math.sqrt(self.arm.Mp)
        J = np.concatenate([(R1 @ A1.reshape(n1, -1)).reshape(2 * n1, -1),
                            (R2 @ A2.reshape(n2, -1)).reshape(2 * n2, -1), sq * AG])
        bJ = np.concatenate([(R1 @ b1).ravel(), (R2 @ b2).ravel(), sq * bG])
        return J, bJ

    # -- dynamics ----------------------------------------------------------------

    def mass_and_bias_direct(self, q, qd) -> tuple[np.ndarray, np.ndarray]:
        """Reference evaluation of (M, h) from the body-point Jacobians,
        M = J^T J + M_const, h = J^T (J' q') (slower; used to check the expansion)."""
        J, bJ = self._rows(np.asarray(q, float), np.asarray(qd, float))
        return J.T @ J + self.M_const, J.T @ bJ


    def momentum(self, q, qd) -> tuple[np.ndarray, float]:
        """Linear momentum (2,) [kg m/s] and angular momentum [kg m^2/s] about the
        inertial origin (O1's reference position), summed body by body (Shuttle,
        links, payload; the gear inertias act on relative rotations and carry none)."""
        q, qd = np.asarray(q, float), np.asarray(qd, float)
        (A1, _, P1), (A2, _, P2), (AG, _, pG), _ = self._chain(q, qd)
        arm = self.arm
        P = np.zeros(2)
        H = 0.0
        for A, Pp, ints in ((A1, P1, self.i1), (A2, P2, self.i2)):
            u = A @ qd                       # (na, 2)
            P += ints.first @ u
            H += float(np.sum(ints.S * _cross(Pp[:, None, :], u[None, :, :])))
        vG = AG @ qd
        P += arm.Mp * vG
        H += arm.Mp * _cross(pG, vG) + arm.Ip * (self.g3 @ qd)
        if self.free:
            vS = qd[:2]
            P += arm.Ms * vS
            H += arm.Ms * _cross(q[:2], vS) + arm.Is * qd[2]
        return P, float(H)


    def points(self, q) -> dict:
        """Positions (2,) [m] of O1, O2, O3, the end-effector tip ('ee') and G, and the
        absolute angles alpha1..3 [rad], at q."""
        q = np.asarray(q, float)
        (_, _, P1), (_, _, P2), (_, _, pG), (_, p03, E3) = self._chain(q, np.zeros(self.nq))
        return {"O1": P1[0], "O2": self.i1.tip @ P1, "O3": p03, "ee": p03 + self.arm.L3 * E3, "G": pG,
                "alpha": np.array([self.g1 @ q, self.g2 @ q, self.g3 @ q])}

    def point_jacobian(self, q, point: str = "G") -> np.ndarray:
        """Velocity Jacobian (2, nq) of the payload centre ``'G'`` at q."""
        choice("point", point, ("G",))
        q = np.asarray(q, float)
        return self._chain(q, np.zeros(self.nq))[2][0]

    def point_hessian_force(self, q, point: str, force) -> np.ndarray:
        """d(J_P(q)^T F)/dq (nq, nq) for a constant force F (2,) [N] at the point
        (central differences of the analytic Jacobian; used by statics only)."""
        q = np.asarray(q, float)
        H = np.empty((self.nq, self.nq))
        for k in range(self.nq):
            e = np.zeros(self.nq)
            e[k] = 1e-7 * max(1.0, abs(q[k]))
            H[:, k] = (self.point_jacobian(q + e, point).T @ force
                       - self.point_jacobian(q - e, point).T @ force) / (2 * e[k])
        return 0.5 * (H + H.T)

    def kinematics(self, Q) -> dict:
        """Positions (n, 2) [m] of the end-effector tip ('ee') and the payload centre
        ('G'), and of the same points of the rigid arm at the same joint angles and
        Shuttle pose ('ee_rigid', 'G_rigid'), for n coordinate vectors Q (n, nq)."""
        Q = np.atleast_2d(np.asarray(Q, float))
        lay, arm = self.layout, self.arm
        al = Q @ np.vstack([self.g1, self.g2, self.g3]).T
        n = len(Q)
        if self.free:
            phi, O1 = Q[:, 2], shoulder_position(arm, Q[:, :3])
        else:
            phi, O1 = np.zeros(n), np.zeros((n, 2))
        E, N = unit_vectors(al)                                      # (n, 3, 2)
        e1, e2 = Q[:, lay.eta1], Q[:, lay.eta2]
        w1, w2 = e1 @ self.i1.tip[2:], e2 @ self.i2.tip[2:]
        if self.foreshortening:
            s1 = 0.5 * np.einsum("ni,ij,nj->n", e1, self.i1.D, e1)
            s2 = 0.5 * np.einsum("ni,ij,nj->n", e2, self.i2.D, e2)
        else:
            s1 = s2 = np.zeros(n)
        O2 = O1 + (arm.L1 - s1)[:, None] * E[:, 0] + w1[:, None] * N[:, 0]
        O3 = O2 + (arm.L2 - s2)[:, None] * E[:, 1] + w2[:, None] * N[:, 1]
        rigid = rigid_arm(arm, Q[:, lay.theta], phi, O1)
        return {"ee": O3 + arm.L3 * E[:, 2], "G": O3 + self.c * E[:, 2],
                "ee_rigid": rigid.end_effector_tip, "G_rigid": rigid.payload_centre}

    def deflection_jacobian(self, q, n_gauss: int = 24) -> tuple[np.ndarray, np.ndarray]:
        """Velocity of the arm's mass points per unit modal rate, and their weights.

        Rows: Gauss points of link 1 and link 2 (x and y), the payload centre G
        (x, y) and the payload rotation; columns: the modal coordinates (link 1
        first). Weights: the mass of each Gauss segment, Mp, Ip. Evaluated at q
        (joint angles and base pose as given).

        Returns
        -------
        (A (r, k), w (r,))
        """
        q = np.asarray(q, dtype=float)
        qd = np.zeros(self.nq)
        (A1, _, _), (A2, _, _), (AG, _, _), _ = self._chain(q, qd)
        xg, wg = np.polynomial.legendre.leggauss(n_gauss)
        idx = np.concatenate([self.layout.eta1, self.layout.eta2])
        rows, wts = [], []
        for A, shapes, L, m in ((A1, self.basis.shapes[0], self.arm.L1, self.arm.m1),
                                (A2, self.basis.shapes[1], self.arm.L2, self.arm.m2)):
            x, w = 0.5 * L * (xg + 1.0), 0.5 * L * wg
            Cx = np.vstack([np.ones_like(x), x] + [sh(x) for sh in shapes])      # (na, p)
            V = np.einsum("ap,aiq->piq", Cx, A[:, :, idx])                       # (p, 2, k)
            rows.append(V.reshape(-1, len(idx)))
            wts.append(np.repeat(m * w, 2))
        rows += [AG[:, idx], self.g3[idx][None, :]]
        wts += [np.full(2, self.arm.Mp), np.array([self.arm.Ip])]
        return np.vstack(rows), np.concatenate(wts)

    # -- linearisation (Eq. 28) --------------------------------------------------


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def charge_rows(A, q) -> np.ndarray:
    """Rows (3, n) [P_x, P_y, H] of the Noether charges from the rows of A (nq, n) that
    give the momenta p = A x (A = M(q): C(q); A = d(M q')/dq: its derivative's part):
    P = rows X, Y; H = row phi + X row Y - Y row X, at the Shuttle position q[:2]."""
    return np.vstack([A[0], A[1], A[2] + q[0] * A[1] - q[1] * A[0]])
