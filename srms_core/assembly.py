"""The exact system matrix of the full planar model (``model=full``).

Exact dynamic-stiffness members (links 1 and 2, :mod:`srms_core.beam`) joined at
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
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import beam
from .params import ArmModel

__all__ = ["FullModel"]


def _unit(angle):
    return np.array([np.cos(angle), np.sin(angle)]), np.array([-np.sin(angle), np.cos(angle)])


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
    """

    def __init__(self, arm: ArmModel):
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
        # congruence scaling: rotations times a reference length, overall EI/L^3
        # (keeps D well scaled; inertia, hence the mode count, is unchanged)
        Lr = arm.L1
        self.scale = np.ones(n)
        rot = [2, 3, 5, 6, 8, 9] if self.free else [0, 2, 3, 5, 6]
        self.scale[rot] = 1.0 / Lr
        self.scale *= np.sqrt(Lr**3 / arm.EI1)
        # pre-scaled maps for the hot path
        s = self.scale
        self._T1 = mp.beam1 * s[None, :]
        self._T2 = mp.beam2 * s[None, :]
        self._K = s[:, None] * self.K_c * s[None, :]
        self._M = s[:, None] * self.M_c * s[None, :]
        self._links = ((arm.L1, arm.m1, arm.EI1), (arm.L2, arm.m2, arm.EI2))

    @staticmethod
    def _build_maps(arm: ArmModel, n: int) -> _Maps:
        th = arm.theta
        e1, n1 = _unit(th[0])
        e2, n2 = _unit(th[0] + th[1])
        e3, n3 = _unit(th[0] + th[1] + th[2])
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

    # -- hot path --------------------------------------------------------------
    def matrix(self, omega: float) -> np.ndarray:
        """Scaled dynamic stiffness S D(omega) S, shape (ndof, ndof), symmetric."""
        (L1, m1, E1), (L2, m2, E2) = self._links
        D = self._K - omega**2 * self._M
        D += self._T1.T @ beam.dynamic_stiffness(omega, L1, m1, E1) @ self._T1
        D += self._T2.T @ beam.dynamic_stiffness(omega, L2, m2, E2) @ self._T2
        return D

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
        (static Hermite stiffness, consistent mass), shape (ndof, ndof) each."""
        K = self.K_c.copy()
        M = self.M_c.copy()
        for T, (L, m, EI) in zip((self.maps.beam1, self.maps.beam2), self._links):
            K += T.T @ _hermite_k(L, EI) @ T
            M += T.T @ _hermite_m(L, m) @ T
        return K, M

    def unscale(self, q_scaled: np.ndarray) -> np.ndarray:
        """Physical coordinates q from the scaled ones used in :meth:`matrix`."""
        return self.scale * q_scaled


def _hermite_k(L, EI):
    return EI / L**3 * np.array([[12, 6 * L, -12, 6 * L], [6 * L, 4 * L**2, -6 * L, 2 * L**2],
                                 [-12, -6 * L, 12, -6 * L], [6 * L, 2 * L**2, -6 * L, 4 * L**2]])


def _hermite_m(L, m):
    return m * L / 420 * np.array([[156, 22 * L, 54, -13 * L], [22 * L, 4 * L**2, 13 * L, -3 * L**2],
                                   [54, 13 * L, 156, -22 * L], [-13 * L, -3 * L**2, -22 * L, 4 * L**2]])
