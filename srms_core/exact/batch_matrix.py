"""The full model's scaled system matrices for a batch of B cases, as arrays.

The model of :mod:`srms_core.exact.system_matrix` (the same independent coordinates, maps and
congruence scaling), built for B cases at once: the constant stiffness and mass, the
maps to each member's end displacements, the dynamic stiffness D(omega) of all cases
in one pass (:meth:`BatchModel.matrix`), its Wittrick-Williams count and pole-free
determinant (:meth:`BatchModel.count`, :meth:`BatchModel.det`), and the
quasi-static Rayleigh-Ritz estimates that start the batched solver
(:meth:`BatchModel.ritz`, :mod:`srms_core.exact.batch`).

The fixed base is embedded in the free base's 10 coordinates with the Shuttle's
three coordinates decoupled (D = identity there: no root, no negative eigenvalue),
so every case is assembled at the same size; its counts, determinants and Ritz
eigenvalues are taken on the 7 x 7 block that remains.
"""
from __future__ import annotations

import numpy as np

from ..model.cases import CaseSet
from ..model.geometry import unit_vectors
from . import members

__all__ = ["BatchModel", "NDOF"]

#: Independent coordinates of the free base (X, Y, phi_S, the links' end values, phi_P)
NDOF = 10
#: Coordinates that are rotations (scaled by the reference length, as in assembly.FullModel)
_ROT = (2, 3, 5, 6, 8, 9)


#: Hermite-cubic element on [v0, h v0', vh, h vh']: static stiffness (times EI/h^3, the
#: static limit of members.stiffness_entries) and consistent mass (times m h)
_HK = np.array([[12.0, 6, -12, 6], [6, 4, -6, 2], [-12, -6, 12, -6], [6, 2, -6, 4]])
_HM = np.array([[156.0, 22, 54, -13], [22, 4, 13, -3], [54, 13, 156, -22], [-13, -3, -22, 4]]) / 420.0


def _chain(ne: int) -> tuple[np.ndarray, np.ndarray]:
    """Stiffness (times EI/L^3) and mass (times m L^4 / EI * EI/L^3) of ``ne`` equal
    Hermite elements of one link, on the nodes' [v, L v'] (shape (2 ne + 2,) * 2)."""
    n = 2 * ne + 2
    K, M = np.zeros((n, n)), np.zeros((n, n))
    S = np.diag([1.0, 1.0 / ne, 1.0, 1.0 / ne])  # h v' = (L v') / ne
    for e in range(ne):
        sl = slice(2 * e, 2 * e + 4)
        K[sl, sl] += ne**3 * S @ _HK @ S
        M[sl, sl] += S @ _HM @ S / ne
    return K, M


class BatchModel:
    """The full model's scaled system matrices for B cases.

    Parameters
    ----------
    cases : CaseSet

    Attributes
    ----------
    K, M : ndarray, shape (B, 10, 10)
        Scaled constant stiffness (joint springs) and mass (rigid bodies, gear
        inertias, axial link translation) of D(omega) = K - omega^2 M + members.
    T1, T2 : ndarray, shape (B, 4, 10)
        Maps from the scaled coordinates to each member's dimensionless end
        displacements, with sqrt(EI/L^3) folded in: the member's contribution is
        T^T D_hat(nu) T, D_hat built from :func:`members.stiffness_entries`.
    links : ndarray, shape (B, 2, 3)
        (L, m, EI) of links 1 and 2.
    k : ndarray, shape (B,), int
        Near-zero modes.
    """

    def __init__(self, cases: CaseSet):
        v = cases.values
        B = len(cases)
        self.n = B
        free = cases.free
        L1, m1, EI1 = v["link1.length"], v["link1.mass_per_length"], v["link1.flexural_rigidity"]
        L2, m2, EI2 = v["link2.length"], v["link2.mass_per_length"], v["link2.flexural_rigidity"]
        locked = cases.locked
        lam = np.where(locked, v["joints.locked_stiffness"], v["joints.unlocked_stiffness"])
        Ig = np.where(locked, 0.0, v["joints.gear_inertia"])
        th = cases.theta
        e1, n1 = unit_vectors(th[:, 0])
        e2, n2 = unit_vectors(th[:, 0] + th[:, 1])
        _, n3 = unit_vectors(th.sum(axis=1))
        I = np.eye(NDOF)
        X, Y, phiS, psi10, v1L, psi1L, psi20, v2L, psi2L, phiP = I
        fr = free[:, None].astype(float)
        # u(O1) = (X, Y - dy phi_S) on a free base, 0 on a fixed one: (B, 2, 10)
        uO1 = np.stack([fr * X, fr * (Y - v["shuttle.offset"][:, None] * phiS)], axis=1)
        phiS_b = fr * phiS
        s1 = np.einsum("bk,bkn->bn", e1, uO1)
        v10 = np.einsum("bk,bkn->bn", n1, uO1)
        uO2 = e1[:, :, None] * s1[:, None, :] + n1[:, :, None] * v1L[None, None, :]
        s2 = np.einsum("bk,bkn->bn", e2, uO2)
        v20 = np.einsum("bk,bkn->bn", n2, uO2)
        uO3 = e2[:, :, None] * s2[:, None, :] + n2[:, :, None] * v2L[None, None, :]
        uG = uO3 + ((v["end_effector.length"] + v["payload.offset"])[:, None, None]
                    * n3[:, :, None] * phiP[None, None, :])
        ones = np.ones((B, NDOF))
        beam1 = np.stack([v10, ones * psi10, ones * v1L, ones * psi1L], axis=1)
        beam2 = np.stack([v20, ones * psi20, ones * v2L, ones * psi2L], axis=1)
        joints = np.stack([ones * psi10 - phiS_b, ones * (psi20 - psi1L), ones * (phiP - psi2L)], axis=1)
        shuttle = np.stack([fr * X, fr * Y, phiS_b], axis=1)
        payload = np.concatenate([uG, (ones * phiP)[:, None, :]], axis=1)
        tr = lambda a: np.swapaxes(a, 1, 2)
        Kc = tr(joints) @ (lam[:, :, None] * joints)
        Mc = tr(joints) @ (Ig[:, :, None] * joints)
        Mc += (m1 * L1)[:, None, None] * s1[:, :, None] * s1[:, None, :]
        Mc += (m2 * L2)[:, None, None] * s2[:, :, None] * s2[:, None, :]
        Ms, Is = v["shuttle.mass"], v["shuttle.inertia"]
        Mc += tr(shuttle) @ (np.stack([Ms, Ms, Is], axis=1)[:, :, None] * shuttle)
        Mp, Ip = v["payload.mass"], v["payload.inertia"]
        Mc += tr(payload) @ (np.stack([Mp, Mp, Ip], axis=1)[:, :, None] * payload)
        # congruence scaling of assembly.FullModel: rotations x L1, overall sqrt(L1^3 / EI1)
        s = np.ones((B, NDOF))
        s[:, list(_ROT)] = 1.0 / L1[:, None]
        s *= np.sqrt(L1**3 / EI1)[:, None]
        self.scale = s
        ss = s[:, :, None] * s[:, None, :]
        self.K = Kc * ss
        self.M = Mc * ss
        fixed = ~free
        pad = np.zeros((B, NDOF, NDOF))
        pad[:, [0, 1, 2], [0, 1, 2]] = 1.0
        self.K[fixed] += pad[fixed]  # decoupled Shuttle coordinates of a fixed base: D = 1
        # member end maps in dimensionless form: [v0, L v0', vL, L vL'] * sqrt(EI / L^3)
        def member(T, L, EI):
            S = np.array([1.0, 0.0, 1.0, 0.0])[None, :] + np.array([0.0, 1.0, 0.0, 1.0])[None, :] * L[:, None]
            return (S * np.sqrt(EI / L**3)[:, None])[:, :, None] * T * s[:, None, :]
        self.T1 = member(beam1, L1, EI1)
        self.T2 = member(beam2, L2, EI2)
        self.links = np.stack([np.stack([L1, m1, EI1], axis=1), np.stack([L2, m2, EI2], axis=1)], axis=1)
        self.k = cases.n_near_zero()
        self.free = free

    # -- Rayleigh-Ritz starting estimates ------------------------------------------
    def ritz(self, n_elements: int = 1) -> np.ndarray:
        """Frequencies of the quasi-static Rayleigh-Ritz model (Hermite-cubic elements,
        static stiffness and consistent mass, ``n_elements`` per link), shape
        (B, 10 + 4 (n_elements - 1)), ascending [rad/s]; each an upper bound of the
        exact frequency of the same index (inf for the padded coordinates of a fixed base).
        """
        tr = lambda a: np.swapaxes(a, 1, 2)
        B, ne = self.n, int(n_elements)
        ni = 2 * (ne - 1)  # interior (v, L v') of one link, dimensionless like T's rows
        size = NDOF + 2 * ni
        K = np.zeros((B, size, size))
        M = np.zeros((B, size, size))
        K[:, :NDOF, :NDOF] = self.K
        M[:, :NDOF, :NDOF] = self.M
        Kch, Mch = _chain(ne)
        mL4 = self.links[:, :, 1] * self.links[:, :, 0] ** 4 / self.links[:, :, 2]  # m L^4 / EI
        for i, T in enumerate((self.T1, self.T2)):
            # chain nodes [v0, L v0', interior ..., vL, L vL'] from [q, interior of both links]
            P = np.zeros((B, 2 * ne + 2, size))
            P[:, :2, :NDOF] = T[:, :2]
            P[:, -2:, :NDOF] = T[:, 2:]
            P[:, 2:2 + ni, NDOF + i * ni:NDOF + (i + 1) * ni] = np.eye(ni)
            K += tr(P) @ Kch @ P
            M += tr(P) @ (mL4[:, i, None, None] * Mch) @ P
        # shift-inverted (K + sigma M)^-1 M, as eigen._near_zero_ritz: the near-zero
        # modes and the rigid-body modes of a free base stay well defined
        sigma = 1e-6 * np.trace(K, axis1=1, axis2=2) / np.trace(M, axis1=1, axis2=2)
        Ci = np.linalg.inv(np.linalg.cholesky(K + sigma[:, None, None] * M))
        Z = Ci @ M @ tr(Ci)
        Z = 0.5 * (Z + tr(Z))
        mu = np.zeros((B, size))  # a fixed base's padded coordinates have no mass: mu = 0
        for rows, lam in self._split(None, Z, np.linalg.eigvalsh):
            mu[rows, size - lam.shape[1]:] = lam
        mu = mu[:, ::-1]
        with np.errstate(divide="ignore"):
            lam = np.where(mu > 0, 1.0 / np.where(mu > 0, mu, 1.0) - sigma[:, None], np.inf)
        return np.sqrt(np.clip(lam, 0.0, None))

    # -- the exact system matrix ------------------------------------------------------
    def take(self, rows) -> "BatchModel":
        """The model restricted to ``rows`` (indices, repeats allowed), in that order."""
        out = object.__new__(BatchModel)
        for name in ("K", "M", "T1", "T2", "links", "k", "free", "scale"):
            setattr(out, name, getattr(self, name)[rows])
        out.n = len(out.k)
        return out

    def matrix(self, idx, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """D(omega) of the cases ``idx`` (None: all, in order) at ``omega`` (P,).

        Returns
        -------
        D : ndarray, shape (P, 10, 10)
            Scaled dynamic stiffness; non-finite only at a member pole.
        nu : ndarray, shape (2, P)
            nu = k L of links 1 and 2.
        pole : ndarray, shape (P,)
            Product of the two members' :func:`members.pole_factor`.
        """
        sel = (lambda a: a) if idx is None else (lambda a: a[idx])
        lk = sel(self.links)
        nu = members.nu_of(omega[None, :], lk[:, :, 0].T, lk[:, :, 1].T, lk[:, :, 2].T)
        P = len(omega)
        ent, pole = members.entries_and_pole(nu)  # both links in one pass: (6, 2P), (2P,)
        D = sel(self.K) - (omega * omega)[:, None, None] * sel(self.M)
        for i, T in enumerate((self.T1, self.T2)):
            Dh = ent[:, i * P:(i + 1) * P].T[:, _ENTRY] * _SIGN  # (P, 4, 4)
            Ti = sel(T)
            D += np.swapaxes(Ti, 1, 2) @ (Dh @ Ti)
        return D, nu, pole[:P] * pole[P:]

    def _split(self, idx, D: np.ndarray, fn) -> list:
        """``fn`` on the free-base matrices (10 x 10) and on the fixed-base ones without
        their decoupled Shuttle block (7 x 7: D = 1 there adds no root, no negative
        eigenvalue, a factor 1 to det), each case always at its own size.  Returns
        [(rows, result)]."""
        free = self.free if idx is None else self.free[idx]
        if free.all():
            return [(slice(None), fn(D))]
        if not free.any():
            return [(slice(None), fn(D[:, 3:, 3:]))]
        f, x = np.flatnonzero(free), np.flatnonzero(~free)
        return [(f, fn(D[f])), (x, fn(D[x][:, 3:, 3:]))]

    @staticmethod
    def _finite(D):
        bad = ~np.isfinite(D).all(axis=(1, 2))
        if bad.any():
            D[bad] = np.eye(NDOF)
        return bad

    def count(self, idx, omega) -> tuple[np.ndarray, np.ndarray]:
        """Wittrick-Williams count J(omega) = J0 + s{D} (natural frequencies below omega)
        and the pole-free determinant f(omega), each (P,); J = -1 where D is not finite."""
        D, nu, pole = self.matrix(idx, omega)
        bad = self._finite(D)
        s = np.empty(len(omega), dtype=np.int64)
        prod = np.empty(len(omega))
        for rows, lam in self._split(idx, D, np.linalg.eigvalsh):
            s[rows] = np.count_nonzero(lam < 0.0, axis=1)
            prod[rows] = np.prod(lam, axis=1)
        J = members.clamped_count(nu.ravel()).reshape(2, -1).sum(axis=0) + s
        f = prod * pole
        J[bad] = -1
        f[bad] = np.nan
        return J, f

    def det(self, idx, omega) -> np.ndarray:
        """The pole-free determinant f(omega) = det D * prod_m Delta_m, shape (P,)
        (NaN where D is not finite); its sign is (-1)^J(omega)."""
        D, _, pole = self.matrix(idx, omega)
        bad = self._finite(D)
        f = np.empty(len(omega))
        for rows, d in self._split(idx, D, np.linalg.det):
            f[rows] = d
        f *= pole
        f[bad] = np.nan
        return f


#: Position of the 6 distinct entries [d11, d12, d13, d14, d22, d24] in the member's
#: dimensionless 4x4 dynamic stiffness, and their signs (members.dynamic_stiffness)
_ENTRY = np.array([[0, 1, 2, 3], [1, 4, 3, 5], [2, 3, 0, 1], [3, 5, 1, 4]])
_SIGN = np.array([[1.0, 1, 1, 1], [1, 1, -1, 1], [1, -1, 1, -1], [1, 1, -1, 1]])

