"""Batched exact natural frequencies of many configurations at once.

The full model of :mod:`srms_core.assembly` (the same independent coordinates,
maps and congruence scaling), built for B cases as arrays and solved together:

1. **Starting estimates**: the quasi-static Rayleigh-Ritz model (static member
   stiffness, consistent mass: Hermite cubics) of every case, one batched
   symmetric eigenproblem.  Each of its frequencies is an upper bound of the
   exact one of the same index (Poincare separation), so ``hi = r_j (1 + 1e-9)``
   and ``lo = r_j (1 - delta_j)`` bracket root j when the estimate is good.
2. **Completeness, per case and root**: the Wittrick-Williams count
   ``J(omega) = J0(omega) + s{D(omega)}`` (:meth:`srms_core.assembly.FullModel.count`)
   at both ends of every bracket; the brackets are widened or bisected on the
   count until ``J(lo) = j`` and ``J(hi) = j + 1``: then root j, and only it,
   lies inside, and no root is missed or counted twice.
3. **Refinement**: Chandrupatla's bracketing method (inverse quadratic interpolation,
   bisection when that is unsafe) on the pole-free determinant
   ``f(omega) = det D(omega) * prod_m Delta_m(omega)`` (``Delta_m`` the members'
   clamped-clamped factor, :func:`srms_core.members.pole_factor`), whose sign is
   ``(-1)^J``: one LU determinant per step, all roots of all cases at once.

A case whose count check or refinement fails is solved again by the scalar
solver (:func:`srms_core.eigen.frequencies`), and counted in
:attr:`BatchResult.fallback`; nothing is dropped silently.

The fixed base is embedded in the free base's 10 coordinates with the Shuttle's
three coordinates decoupled (D = identity there: no root, no negative eigenvalue),
so every case is assembled at the same size; its counts, determinants and Ritz
eigenvalues are taken on the 7 x 7 block that remains.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from . import members
from .cases import CaseSet
from .validation import MAX_MODES, integer

__all__ = ["BatchResult", "batch_frequencies", "BatchModel"]

NDOF = 10
#: Coordinates that are rotations (scaled by the reference length, as in assembly.FullModel)
_ROT = (2, 3, 5, 6, 8, 9)
#: Relative margin above a Rayleigh-Ritz estimate (it is an upper bound up to rounding)
_HI_MARGIN = 1e-9
#: Relative bracket width at which the refinement stops (the scalar brentq's 4 eps)
_RTOL = 4 * np.finfo(float).eps
_MAX_ISOLATE = 80
_MAX_REFINE = 60
#: Most Hermite elements per link of the starting Ritz model (ritz_elements gives
#: 50 for MAX_MODES; more only adds work)
MAX_RITZ_ELEMENTS = 64


@dataclass(frozen=True)
class BatchResult:
    """Natural frequencies of a batch of cases.

    Attributes
    ----------
    omega : ndarray, shape (B, N)
        First N flexible natural frequencies of each case, ascending [rad/s].
    checked : ndarray, shape (B,), bool
        Completeness proven by the Wittrick-Williams count (by the batched
        solver, or by the scalar solver for a fallback case).
    fallback : ndarray, shape (B,), bool
        The batched check failed for this case and the scalar solver gave its row.
    n_near_zero : ndarray, shape (B,), int
        Near-zero (mechanism, rigid-body) modes below omega[:, 0].
    stats : dict
        Work done: ``counts`` (eigenvalue counts evaluated), ``determinants``; and
        ``errors`` {case: message} for a fallback case that the scalar solver could not
        solve either (its row NaN, ``checked`` False).
    """

    omega: np.ndarray
    checked: np.ndarray
    fallback: np.ndarray
    n_near_zero: np.ndarray
    stats: dict = field(default_factory=dict)

    @property
    def n_fallback(self) -> int:
        """Number of cases solved by the scalar fallback."""
        return int(np.count_nonzero(self.fallback))


def _unit(angle):
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c, s], axis=-1), np.stack([-s, c], axis=-1)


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
        e1, n1 = _unit(th[:, 0])
        e2, n2 = _unit(th[:, 0] + th[:, 1])
        _, n3 = _unit(th.sum(axis=1))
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


class _Work:
    """A task-aligned model that is compacted as tasks finish (fewer rows to gather)."""

    def __init__(self, bm: BatchModel, case: np.ndarray):
        self.model = bm.take(case)
        self.pos = np.arange(len(case))  # task -> row of self.model (-1: dropped)

    def rows(self, act: np.ndarray):
        """Model rows of the active tasks ``act`` (None when they are all rows, in order)."""
        if len(act) < 0.5 * self.model.n:
            self.model = self.model.take(self.pos[act])
            self.pos = np.full(len(self.pos), -1)
            self.pos[act] = np.arange(len(act))
        r = self.pos[act]
        return None if len(r) == self.model.n else r

    def count(self, act, omega):
        rows = self.rows(act)
        return self.model.count(rows, omega)

    def det(self, act, omega):
        rows = self.rows(act)
        return self.model.det(rows, omega)


def ritz_elements(n_modes: int) -> int:
    """Hermite elements per link of the starting Ritz model for ``n_modes`` flexible modes
    (enough estimates for the highest index, k + n_modes <= 6 + n_modes, and a few
    percent accuracy for the fifth)."""
    if n_modes <= 2:
        return 1
    if n_modes <= 5:
        return 2
    if n_modes <= 8:
        return 3
    return max(4, -(-n_modes // 4))


def _initial_brackets(bm: BatchModel, n_modes: int, n_elements: int):
    """Tasks (one per case and mode): case, global root index j (near-zero modes
    counted), and starting brackets (lo, hi) with their widening step delta."""
    r = bm.ritz(n_elements)
    B = bm.n
    case = np.repeat(np.arange(B), n_modes)
    j = bm.k[case] + np.tile(np.arange(n_modes), B)
    est = np.full(case.shape, np.nan)
    inside = j < r.shape[1]
    est[inside] = r[case[inside], j[inside]]
    est[~np.isfinite(est)] = np.nan
    # relative error of the Ritz estimate against x = nu / n_elements (the larger nu of
    # the two links): measured below 1e-5 x^4 (x < 0.2), 1.2e-4 x^4 (x < 0.7) and
    # 9e-4 x^4 over random cases with 1-4 elements; delta is about 3 times that envelope
    lk = bm.links[case]
    x = np.maximum(members.nu_of(est, lk[:, 0, 0], lk[:, 0, 1], lk[:, 0, 2]),
                   members.nu_of(est, lk[:, 1, 0], lk[:, 1, 1], lk[:, 1, 2])) / n_elements
    delta = np.clip(3e-3 * x**4 * np.minimum(1.0, x * x), 1e-10, 0.5)
    # no estimate (beyond the Ritz model's size): search upwards from the highest one
    top = np.nanmax(np.where(np.isfinite(r), r, np.nan), axis=1)[case]
    none = np.isnan(est)
    hi = np.where(none, 2.0 * top, est * (1.0 + _HI_MARGIN))
    lo = np.where(none, top * (1.0 + _HI_MARGIN), est * (1.0 - delta))
    delta = np.where(none, 1.0, delta)
    return case, j, lo, hi, delta


def _isolate(work: _Work, j, lo, hi, delta, stats):
    """Move, widen or bisect each bracket on the count until J(lo) = j, J(hi) = j + 1.

    Returns f(lo), f(hi) and ok (T,); lo and hi are updated in place."""
    all_ = np.arange(len(j))
    J_lo, f_lo = work.count(all_, lo)
    J_hi, f_hi = work.count(all_, hi)
    stats["counts"] += 2 * len(j)
    ok = np.zeros(len(j), dtype=bool)
    for _ in range(_MAX_ISOLATE):
        ok |= (J_lo == j) & (J_hi == j + 1)
        # a bracket of root j that collapsed (a multiple root), or a pole hit
        stuck = (hi - lo <= 1e-14 * hi) & (J_lo <= j) & (J_hi > j) | (J_lo < 0) | (J_hi < 0)
        todo = np.flatnonzero(~ok & ~stuck)
        if not len(todo):
            break
        jt, l, h = j[todo], lo[todo], hi[todo]
        below = J_lo[todo] > jt        # root j lies below lo: move the bracket down
        above = J_hi[todo] <= jt       # root j lies above hi: move it up
        split = ~below & ~above        # several roots inside: bisect
        d = np.where(split, delta[todo], np.minimum(8.0 * delta[todo], 1.0))
        delta[todo] = d
        new = np.where(below, l * np.maximum(0.5, 1.0 - d), h * (1.0 + d))
        new = np.where(split, np.where(h > 4.0 * l, np.sqrt(l * h), 0.5 * (l + h)), new)
        Jn, fn = work.count(todo, new)
        stats["counts"] += len(todo)
        # the new point is lo if J(new) <= j, else hi; the other end is the old point that
        # still brackets root j from its side, or the new point again while the bracket moves
        Jl, Jh, fl, fh = J_lo[todo], J_hi[todo], f_lo[todo], f_hi[todo]
        as_lo = Jn <= jt
        lo_kept = above & ~as_lo | split & ~as_lo  # lo stays an old end: h (moved up past it) or l
        lo_old = np.where(above, h, l)
        lo[todo] = np.where(lo_kept, lo_old, new)
        J_lo[todo] = np.where(lo_kept, np.where(above, Jh, Jl), Jn)
        f_lo[todo] = np.where(lo_kept, np.where(above, fh, fl), fn)
        hi_kept = below & as_lo | split & as_lo    # hi stays an old end: l (moved down past it) or h
        hi[todo] = np.where(hi_kept, np.where(below, l, h), new)
        J_hi[todo] = np.where(hi_kept, np.where(below, Jl, Jh), Jn)
        f_hi[todo] = np.where(hi_kept, np.where(below, fl, fh), fn)
    # f has the sign (-1)^J: a mismatch means the count or f is not to be trusted
    even = 1 - 2 * (j & 1)
    ok &= (np.sign(f_lo) == even) & (np.sign(f_hi) == -even)
    return f_lo, f_hi, ok


def _refine(work: _Work, a, b, fa, fb, stats):
    """Chandrupatla's bracketing method (inverse quadratic interpolation, bisection when
    that is not safe) on f in the brackets (a, b), f(a) f(b) < 0, all tasks at once; the
    first step is the regula falsi point.  Stops when the bracket is below 2 * 4 eps |x|
    (brentq's ``rtol`` in the scalar solver) or f = 0.

    Returns the roots and a convergence flag, each (T,)."""
    n = len(a)
    # a: newest point, b: the other end of the bracket, c: the previous a
    x_b, f_b = a.copy(), fa.copy()
    x_a, f_a = b.copy(), fb.copy()
    x_c, f_c = x_a.copy(), f_a.copy()
    t = np.clip(f_a / (f_a - f_b), 0.0, 1.0)  # regula falsi, measured from a
    root = np.full(n, np.nan)
    done = np.zeros(n, dtype=bool)
    conv = np.zeros(n, dtype=bool)
    for _ in range(_MAX_REFINE):
        act = np.flatnonzero(~done)
        if not len(act):
            break
        A, Bx, C = x_a[act], x_b[act], x_c[act]
        FA, FB, FC, T = f_a[act], f_b[act], f_c[act], t[act]
        tl0 = np.minimum(0.5, 2 * _RTOL * np.maximum(np.abs(A), np.abs(Bx)) / np.abs(Bx - A))
        xt = A + np.clip(T, tl0, 1 - tl0) * (Bx - A)
        ft = work.det(act, xt)
        stats["determinants"] += len(act)
        same = np.sign(ft) == np.sign(FA)
        C, FC = np.where(same, A, Bx), np.where(same, FA, FB)
        Bx, FB = np.where(same, Bx, A), np.where(same, FB, FA)
        A, FA = xt, ft
        small_a = np.abs(FA) < np.abs(FB)
        xm, fm = np.where(small_a, A, Bx), np.where(small_a, FA, FB)
        tl = 2 * _RTOL * np.abs(xm) / np.abs(Bx - C)
        finite = np.isfinite(ft)
        fin = (fm == 0) | (tl > 0.5)
        with np.errstate(divide="ignore", invalid="ignore"):
            xi = (A - Bx) / (C - Bx)
            phi = (FA - FB) / (FC - FB)
            iqi = (phi * phi < xi) & ((1 - phi) ** 2 < 1 - xi)
            tq = FA / (FB - FA) * FC / (FB - FC) + (C - A) / (Bx - A) * FA / (FC - FA) * FB / (FC - FB)
        T = np.where(iqi & np.isfinite(tq), tq, 0.5)
        tlc = np.minimum(tl, 0.5)
        T = np.clip(T, tlc, 1 - tlc)
        x_a[act], x_b[act], x_c[act] = A, Bx, C
        f_a[act], f_b[act], f_c[act], t[act] = FA, FB, FC, T
        root[act] = xm
        done[act] = fin | ~finite
        conv[act] = fin & finite
    return root, conv


def batch_frequencies(cases, n_modes: int = 5, fallback: bool = True,
                      n_elements: int | None = None) -> BatchResult:
    """First ``n_modes`` flexible natural frequencies of every case, batched.

    Parameters
    ----------
    cases : CaseSet or sequence of ArmModel
        B configurations (any mix of lock patterns, bases, angles, parameters).
    n_modes : int
        Flexible frequencies per case, 1..MAX_MODES (200).
    fallback : bool
        Solve cases whose batched check fails with the scalar solver (default).
        With False their rows are NaN and ``checked`` is False.
    n_elements : int, optional
        Hermite elements per link of the starting Ritz model (default
        :func:`ritz_elements`); it changes the work, not the result.

    Returns
    -------
    BatchResult
    """
    n_modes = integer("n_modes", n_modes, 1, MAX_MODES)
    cs = cases if isinstance(cases, CaseSet) else CaseSet.from_arms(cases)
    ne = ritz_elements(n_modes) if n_elements is None else integer("n_elements", n_elements, 1, MAX_RITZ_ELEMENTS)
    bm = BatchModel(cs)
    stats = {"counts": 0, "determinants": 0}
    case, j, lo, hi, delta = _initial_brackets(bm, n_modes, ne)
    work = _Work(bm, case)
    flo, fhi, ok = _isolate(work, j, lo, hi, delta, stats)
    root = np.full(len(case), np.nan)
    good = np.flatnonzero(ok)
    work = _Work(bm, case[good])
    r, conv = _refine(work, lo[good], hi[good], flo[good], fhi[good], stats)
    root[good] = r
    ok[good] &= conv
    omega = root.reshape(bm.n, n_modes)
    case_ok = ok.reshape(bm.n, n_modes).all(axis=1)
    failed = np.flatnonzero(~case_ok)
    checked = case_ok.copy()
    omega[failed] = np.nan
    if fallback:
        from .eigen import frequencies
        errors = {}
        for i in failed:
            try:
                omega[i] = frequencies(cs.arm(int(i)), n_modes).omega
                checked[i] = True
            except (RuntimeError, ValueError, np.linalg.LinAlgError) as e:  # the scalar solver's own limits
                errors[int(i)] = f"scalar solver failed: {e}"
        if errors:
            stats["errors"] = errors
    return BatchResult(omega, checked, ~case_ok, bm.k.copy(), stats)
