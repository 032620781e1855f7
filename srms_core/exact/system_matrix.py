"""The exact system matrix of the full planar model (``model=full``).

Exact dynamic-stiffness members (links 1 and 2, :mod:`srms_core.exact.beam`) joined at
the joints to rigid bodies (Shuttle, payload) and joint springs / gear inertias,
assembled on independent coordinates (see ``msg_docs/model.md``)::

    free base : q = [X, Y, phi_S, psi1(0), v1(L1), psi1(L1), psi2(0), v2(L2), psi2(L2), phi_P]
    fixed base: q = [                psi1(0), v1(L1), psi1(L1), psi2(0), v2(L2), psi2(L2), phi_P]

Every physical quantity (end displacements of each member, axial translation of
each inextensible link, rigid-body motions, relative joint rotations) is a
linear map of q, built once per configuration.  Then

    D(omega) = sum_members T_m^T D_m(omega) T_m + K_c - omega^2 M_c,

symmetric, replacing the paper's 8x8 coefficient determinant (Eqs. 3-21).  The
boundary conditions of Eqs. 8-19 are the rows of D (equilibrium of each
coordinate), here including everything the paper neglects (integral terms of
Eqs. 13-14, axial motion of O1, sin(theta) components of the payload motion).

Coordinate variants (``relative=``): the same D on other coordinates p, q = G p,
where any of the five elements (joint 1, link 1, joint 2, link 2, joint 3) may
carry its own deformation as coordinate (r_j for a joint; w_i, d_i, the tip
deflection and slope change relative to the root tangent, for a link) instead of
the absolute coordinate of its outboard end.  A very stiff element then puts its
large stiffness on a diagonal block of its own (a link's rigid motion carries none,
exactly: :func:`srms_core.exact.beam.split_stiffness_hat`), where absolute coordinates
would bury the small remainder in rounding; absolute coordinates are the better
choice where a heavy body moves little.  Congruence changes no eigenvalue sign, so
the mode count is the same on every variant; :mod:`srms_core.exact.certify` picks one
whose rounding bound (:meth:`FullModel.bound`) leaves the signs certain.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..model.arm import ArmModel
from ..model.geometry import unit_vectors
from . import beam

__all__ = ["FullModel", "ABSOLUTE", "RELATIVE"]

#: Coordinate variants: relative flags of (joint 1, link 1, joint 2, link 2, joint 3).
ABSOLUTE = (False,) * 5
RELATIVE = (True,) * 5


@dataclass(frozen=True)
class _Maps:
    """Rows of linear maps from q (each array has ndof columns)."""

    beam1: np.ndarray      # (4, n): v1(0), psi1(0), v1(L1), psi1(L1)
    beam2: np.ndarray      # (4, n)
    axial: np.ndarray      # (2, n): s1, s2 (rigid axial translation of each link)
    shuttle: np.ndarray    # (3, n): X, Y, phi_S (zero rows for a fixed base)
    payload: np.ndarray    # (3, n): u_G (x, y), phi_P
    joints: np.ndarray     # (3, n): relative rotations r1, r2, r3
    o3: np.ndarray         # (2, n): u(O3)


class FullModel:
    """Exact dynamic stiffness of the full model at one configuration.

    Parameters
    ----------
    arm : ArmModel
        Parameters and configuration (joint angles, brakes, base).
    relative : tuple of 5 bool or None
        Coordinate variant (module docstring).  None: the documented coordinates q
        with a fixed scaling (the default solver path); a tuple: coordinates p with
        the omega-dependent diagonal scaling of :meth:`scale_at`.
    """

    def __init__(self, arm: ArmModel, relative: tuple | None = None):
        self.arm = arm
        self.free = arm.base == "free"
        n = 10 if self.free else 7
        self.ndof = n
        self.maps = self._build_maps(arm, n)
        mp = self.maps
        lam, Ig = arm.joint_stiffness, arm.joint_inertia
        # constant stiffness: joint springs on relative rotations
        self.K_c = mp.joints.T @ (lam[:, None] * mp.joints)
        # constant mass: gear inertias, link axial rigid translation, Shuttle, payload
        M = mp.joints.T @ (Ig[:, None] * mp.joints)
        M += arm.m1 * arm.L1 * np.outer(mp.axial[0], mp.axial[0])
        M += arm.m2 * arm.L2 * np.outer(mp.axial[1], mp.axial[1])
        M += mp.shuttle.T @ (np.array([arm.Ms, arm.Ms, arm.Is])[:, None] * mp.shuttle)
        M += mp.payload.T @ (np.array([arm.Mp, arm.Mp, arm.Ip])[:, None] * mp.payload)
        self.M_c = M
        self._links = ((arm.L1, arm.m1, arm.EI1), (arm.L2, arm.m2, arm.EI2))
        self.relative = relative
        self.G = self._physical_of(arm, n, relative or ABSOLUTE)
        # terms of the constant matrices, rows on the solver's coordinates, for the bounds
        G = self.G
        self._k_terms = [(mp.joints @ G, lam)]
        self._m_terms = [(mp.joints @ G, Ig), (mp.axial @ G, np.array([arm.m1 * arm.L1, arm.m2 * arm.L2])),
                         (mp.shuttle @ G, np.array([arm.Ms, arm.Ms, arm.Is])),
                         (mp.payload @ G, np.array([arm.Mp, arm.Mp, arm.Ip]))]
        o = 3 if self.free else 0
        self._members = []  # (A: rows of the member's end values on the coordinates, L, m, EI, split)
        for T, (L, mb, EI), j, flag in zip((mp.beam1, mp.beam2), self._links, (o + 1, o + 4),
                                            (relative or ABSOLUTE)[1::2]):
            TG = T @ G
            A = np.vstack([TG[:2], np.eye(n)[[j, j + 1]]]) if flag else TG
            self._members.append((A, L, mb, EI, bool(flag)))
        # omega-independent parts of the rounding bound (:meth:`bound`)
        self._HK = sum(np.abs(J).T @ (w[:, None] * np.abs(J)) for J, w in self._k_terms)
        self._HM = sum(np.abs(J).T @ (w[:, None] * np.abs(J)) for J, w in self._m_terms)
        self._absA = [np.abs(A) for A, *_ in self._members]
        if relative is None:
            # congruence scaling: rotations times a reference length, overall EI/L^3
            # (keeps D well scaled; inertia, hence the mode count, is unchanged)
            Lr = arm.L1
            self.scale = np.ones(n)
            rot = [2, 3, 5, 6, 8, 9] if self.free else [0, 2, 3, 5, 6]
            self.scale[rot] = 1.0 / Lr
            self.scale *= np.sqrt(Lr**3 / arm.EI1)
            s = self.scale
            self._T1 = mp.beam1 * s[None, :]
            self._T2 = mp.beam2 * s[None, :]
            self._K = s[:, None] * self.K_c * s[None, :]
            self._M = s[:, None] * self.M_c * s[None, :]
        else:
            self._K = sum(J.T @ (w[:, None] * J) for J, w in self._k_terms)
            self._M = sum(J.T @ (w[:, None] * J) for J, w in self._m_terms)
            K0, M0 = self._static_on_coordinates()
            self._kd, self._md = np.abs(np.diag(K0)), np.abs(np.diag(M0))

    @staticmethod
    def _build_maps(arm: ArmModel, n: int) -> _Maps:
        th = arm.theta
        e1, n1 = unit_vectors(th[0])
        e2, n2 = unit_vectors(th[0] + th[1])
        e3, n3 = unit_vectors(th[0] + th[1] + th[2])
        I = np.eye(n)
        o = 3 if n == 10 else 0
        psi10, v1L, psi1L, psi20, v2L, psi2L, phiP = (I[o + i] for i in range(7))
        if n == 10:
            X, Y, phiS = I[0], I[1], I[2]
            # O1 - CM_S = (-dy, 0): u(O1) = (X, Y) + phi_S z x (O1 - CM_S) = (X, Y - dy phi_S)
            uO1 = np.vstack([X, Y - arm.dy * phiS])
            shuttle = np.vstack([X, Y, phiS])
        else:
            phiS = np.zeros(n)
            uO1 = np.zeros((2, n))
            shuttle = np.zeros((3, n))
        s1 = e1 @ uO1
        v10 = n1 @ uO1
        uO2 = np.outer(e1, s1) + np.outer(n1, v1L)
        s2 = e2 @ uO2
        v20 = n2 @ uO2
        uO3 = np.outer(e2, s2) + np.outer(n2, v2L)
        uG = uO3 + (arm.L3 + arm.a) * np.outer(n3, phiP)
        return _Maps(
            beam1=np.vstack([v10, psi10, v1L, psi1L]),
            beam2=np.vstack([v20, psi20, v2L, psi2L]),
            axial=np.vstack([s1, s2]),
            shuttle=shuttle,
            payload=np.vstack([uG, phiP]),
            joints=np.vstack([psi10 - phiS, psi20 - psi1L, phiP - psi2L]),
            o3=uO3,
        )

    @staticmethod
    def _physical_of(arm: ArmModel, n: int, relative: tuple) -> np.ndarray:
        """G (n, n): q = G p for the variant ``relative`` (identity for ABSOLUTE).

        p holds, in the positions of q: [X, Y, phi_S,] then r1 or psi1(0); (w1, d1) or
        (v1(L1), psi1(L1)); r2 or psi2(0); (w2, d2) or (v2(L2), psi2(L2)); r3 or phi_P."""
        rj1, rl1, rj2, rl2, rj3 = relative
        th = arm.theta
        e1, n1 = unit_vectors(th[0])
        e2, n2 = unit_vectors(th[0] + th[1])
        I = np.eye(n)
        o = 3 if n == 10 else 0
        c = [I[o + i] for i in range(7)]
        if n == 10:
            X, Y, phiS = I[0], I[1], I[2]
            uO1 = np.vstack([X, Y - arm.dy * phiS])
            head = [X, Y, phiS]
        else:
            phiS, uO1, head = np.zeros(n), np.zeros((2, n)), []
        psi10 = phiS + c[0] if rj1 else c[0]
        v1L = n1 @ uO1 + arm.L1 * psi10 + c[1] if rl1 else c[1]
        psi1L = psi10 + c[2] if rl1 else c[2]
        uO2 = np.outer(e1, e1 @ uO1) + np.outer(n1, v1L)
        psi20 = psi1L + c[3] if rj2 else c[3]
        v2L = n2 @ uO2 + arm.L2 * psi20 + c[4] if rl2 else c[4]
        psi2L = psi20 + c[5] if rl2 else c[5]
        phiP = psi2L + c[6] if rj3 else c[6]
        return np.vstack(head + [psi10, v1L, psi1L, psi20, v2L, psi2L, phiP])

    # -- members -----------------------------------------------------------------
    @staticmethod
    def _member(omega, L, mb, EI, split) -> np.ndarray:
        """The member's dynamic stiffness on its end values (4, 4): [v(0), v'(0), v(L), v'(L)],
        or [v(0), v'(0), w, d] for a split member."""
        if not split:
            return beam.dynamic_stiffness(omega, L, mb, EI)
        S = np.array([1.0, L, 1.0, L])
        Dh = beam.split_stiffness_hat(float(beam.nu_of(omega, L, mb, EI)))
        return (EI / L**3) * (S[:, None] * Dh * S[None, :])

    def _static_on_coordinates(self) -> tuple[np.ndarray, np.ndarray]:
        series = beam.split_series()
        K, M = self._K.copy(), self._M.copy()
        for A, L, mb, EI, split in self._members:
            S = np.array([1.0, L, 1.0, L])
            Kh, Mh = (series[0], -series[1]) if split else \
                (beam.P_INV.T @ series[0] @ beam.P_INV, -beam.P_INV.T @ series[1] @ beam.P_INV)
            K += A.T @ ((EI / L**3) * (S[:, None] * Kh * S[None, :])) @ A
            M += A.T @ ((mb * L) * (S[:, None] * Mh * S[None, :])) @ A
        return K, 0.5 * (M + M.T)

    # -- hot path --------------------------------------------------------------
    def scale_at(self, omega: float) -> np.ndarray:
        """Congruence scaling of :meth:`matrix` at omega, shape (ndof,): fixed for the
        default variant; else 1 / sqrt(K_ii + omega^2 M_ii) of the static stiffness and
        consistent mass, so that every diagonal entry of the scaled D is O(1)."""
        if self.relative is None:
            return self.scale
        h = self._kd + omega**2 * self._md
        return 1.0 / np.sqrt(np.maximum(h, 1e-300 * np.max(h)))

    def matrix_and_bound(self, omega: float) -> tuple[np.ndarray, np.ndarray]:
        """(:meth:`matrix`, :meth:`bound`) at omega, each member evaluated once."""
        members, kappas = zip(*(beam.member_stiffness(omega, L, mb, EI, split)
                                for _, L, mb, EI, split in self._members))
        if self.relative is None:
            D = self._K - omega**2 * self._M
            D += self._T1.T @ members[0] @ self._T1
            D += self._T2.T @ members[1] @ self._T2
        else:
            D = self._K - omega**2 * self._M
            for (A, *_), Dm in zip(self._members, members):
                D += A.T @ Dm @ A
        s = self.scale_at(omega)
        H = self._HK + omega**2 * self._HM
        for aA, Dm, kappa in zip(self._absA, members, kappas):
            H = H + kappa * (aA.T @ np.abs(Dm) @ aA)
        H = s[:, None] * H * s[None, :]
        return (D if self.relative is None else s[:, None] * D * s[None, :]), H

    def matrix(self, omega: float) -> np.ndarray:
        """Scaled dynamic stiffness S D(omega) S, shape (ndof, ndof), symmetric
        (on the variant's coordinates; :meth:`unscale` maps its vectors to q)."""
        if self.relative is None:
            (L1, m1, E1), (L2, m2, E2) = self._links
            D = self._K - omega**2 * self._M
            D += self._T1.T @ beam.dynamic_stiffness(omega, L1, m1, E1) @ self._T1
            D += self._T2.T @ beam.dynamic_stiffness(omega, L2, m2, E2) @ self._T2
            return D
        D = self._K - omega**2 * self._M
        for A, L, mb, EI, split in self._members:
            D += A.T @ self._member(omega, L, mb, EI, split) @ A
        s = self.scale_at(omega)
        return s[:, None] * D * s[None, :]

    def bound(self, omega: float) -> np.ndarray:
        """Entrywise scale of the rounding in :meth:`matrix` (same scaling), shape
        (ndof, ndof): the sum of the absolute values of every term that enters each
        entry, ``|J|^T w |J|`` per spring and body, ``kappa |A|^T |D_m| |A|`` per member
        (kappa: :func:`srms_core.exact.beam.member_stiffness`)."""
        return self.matrix_and_bound(omega)[1]

    def clamped_count(self, omega: float) -> int:
        """J0: clamped-clamped member frequencies below omega (Wittrick-Williams)."""
        return sum(beam.clamped_count(omega, *p) for p in self._links)

    def count(self, omega: float) -> tuple[int, int]:
        """(J, J0): natural frequencies below omega, and the J0 part of it.

        J = J0 + s{D(omega)} (Wittrick-Williams), s = number of negative
        eigenvalues of the symmetric dynamic stiffness.
        """
        j0 = self.clamped_count(omega)
        s = int(np.count_nonzero(np.linalg.eigvalsh(self.matrix(omega)) < 0.0))
        return j0 + s, j0

    def static_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """Unscaled (K, M) of the omega -> 0 expansion D = K - omega^2 M + O(omega^4)
        (static Hermite stiffness, consistent mass) on the variant's coordinates,
        shape (ndof, ndof) each; each split member's rigid motion carries no stiffness,
        exactly."""
        if self.relative is not None:
            return self._static_on_coordinates()
        K = self.K_c.copy()
        M = self.M_c.copy()
        for T, (L, m, EI) in zip((self.maps.beam1, self.maps.beam2), self._links):
            K += T.T @ _hermite_k(L, EI) @ T
            M += T.T @ _hermite_m(L, m) @ T
        return K, M

    def unscale(self, q_scaled: np.ndarray, omega: float | None = None) -> np.ndarray:
        """Physical coordinates q of a vector of :meth:`matrix` at ``omega``
        (``omega`` is needed for the omega-dependent scaling of the variants)."""
        if self.relative is None:
            return self.scale * q_scaled
        if omega is None:
            raise ValueError("unscale: omega is required for a coordinate variant")
        return self.G @ (self.scale_at(omega) * np.asarray(q_scaled))


def _hermite_k(L, EI):
    return EI / L**3 * np.array([[12, 6 * L, -12, 6 * L], [6 * L, 4 * L**2, -6 * L, 2 * L**2],
                                 [-12, -6 * L, 12, -6 * L], [6 * L, 2 * L**2, -6 * L, 4 * L**2]])


def _hermite_m(L, m):
    return m * L / 420 * np.array([[156, 22 * L, 54, -13 * L], [22 * L, 4 * L**2, 13 * L, -3 * L**2],
                                   [54, 13 * L, 156, -22 * L], [-13 * L, -3 * L**2, -22 * L, 4 * L**2]])
