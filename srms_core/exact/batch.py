"""Batched exact natural frequencies of many configurations at once.

The full model of :mod:`srms_core.exact.system_matrix` (the same independent coordinates,
maps and congruence scaling), built for B cases as arrays and solved together:

1. **Starting estimates**: the quasi-static Rayleigh-Ritz model (static member
   stiffness, consistent mass: Hermite cubics) of every case, one batched
   symmetric eigenproblem.  Each of its frequencies is an upper bound of the
   exact one of the same index (Poincare separation), so ``hi = r_j (1 + 1e-9)``
   and ``lo = r_j (1 - delta_j)`` bracket root j when the estimate is good.
2. **Completeness, per case and root**: the Wittrick-Williams count
   ``J(omega) = J0(omega) + s{D(omega)}`` (:meth:`srms_core.exact.system_matrix.FullModel.count`)
   at both ends of every bracket; the brackets are widened or bisected on the
   count until ``J(lo) = j`` and ``J(hi) = j + 1``: then root j, and only it,
   lies inside, and no root is missed or counted twice.
3. **Refinement**: Chandrupatla's bracketing method (inverse quadratic interpolation,
   bisection when that is unsafe) on the pole-free determinant
   ``f(omega) = det D(omega) * prod_m Delta_m(omega)`` (``Delta_m`` the members'
   clamped-clamped factor, :func:`srms_core.exact.members.pole_factor`), whose sign is
   ``(-1)^J``: one LU determinant per step, all roots of all cases at once.

A case whose count check or refinement fails is solved again by the scalar
solver (:func:`srms_core.exact.eigen.frequencies`), and counted in
:attr:`BatchResult.fallback`; nothing is dropped silently.

The batch's matrices, counts and determinants: :class:`srms_core.exact.batch_matrix.BatchModel`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..model.cases import CaseSet
from ..model.validation import MAX_MODES, integer
from . import members
from .batch_matrix import BatchModel
from .eigen import frequencies

__all__ = ["BatchResult", "batch_frequencies", "BatchModel", "ritz_elements", "MAX_RITZ_ELEMENTS"]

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
