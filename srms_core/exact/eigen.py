"""Natural frequencies of the full model: counting, bracketing, refinement.

Completeness comes from the Wittrick-Williams count J(omega) (number of natural
frequencies below omega, :meth:`FullModel.count`): bisection on J isolates each
root in a bracket that holds exactly one natural frequency and no member pole,
then :func:`scipy.optimize.brentq` refines it on the eigenvalue of D(omega) that
crosses zero there.  No root can be missed or counted twice.

Near-zero modes (one mechanism mode per unlocked joint, with its residual
stiffness of about 1e-3 N m/rad, and three rigid-body modes for a free base) are
identified by count, the lowest ``n_near_zero(arm)`` roots, and reported apart.

This is the full model only; the API (:func:`srms_core.api.frequencies`) chooses
between it and the paper's determinant (:mod:`srms_core.exact.paper_model`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import eigh

from ..model import validation
from ..model.arm import ArmModel
from ..model.validation import MAX_MODES
from .certify import TIME_LIMIT, VARIANTS, Counter, NumericalError, blame, domain_warnings
from .system_matrix import FullModel

__all__ = ["Spectrum", "frequencies", "n_near_zero", "mode_count", "check_n_modes", "separation_warnings",
           "MAX_MODES"]

#: Frequencies below this are reported as exactly 0 (rigid-body modes; numerical floor) [rad/s]
OMEGA_FLOOR = 1e-6
#: Planar rigid-body modes of a free base (two translations and a rotation).
RIGID_BODY_MODES = 3
#: A bracket narrower than this (relative) has collapsed: ~50 eps, the resolution of omega.
COLLAPSED_BRACKET = 1e-14
#: Brackets wider than this ratio are split at their geometric mean, narrower ones at the middle.
GEOMETRIC_SPLIT = 4.0
#: Relative tolerance of the refinement of a flexible root: 4 eps, the resolution of omega.
ROOT_RTOL = 4 * np.finfo(float).eps
#: Relative tolerance of a near-zero root (their conditioning limits them to ~1e-6 anyway).
NEAR_ZERO_RTOL = 1e-9
#: Iteration bound of brentq (it converges in far fewer at these tolerances).
BRENT_MAXITER = 200
#: Shift of the quasi-static Ritz pencil, relative to its mean eigenvalue trace(K) / trace(M).
RITZ_SHIFT = 1e-6
#: The near-zero modes are taken from the Ritz model only when the next frequency lies at
#: least this factor above them (else every root is bracketed from the floor).
RITZ_SEPARATION = 100.0
#: First upper end of the search [rad/s], its growth factor, and where the search gives up.
SEARCH_START, SEARCH_GROWTH, SEARCH_LIMIT = 1.0, 4.0, 1e20
#: Estimated relative root error above which the root is refined again on another coordinate
#: variant, and the factor by which that variant's estimate must be smaller (msg_docs/model.md).
REREFINE_ERROR, REREFINE_GAIN = 1e-11, 0.1
#: Near-zero modes above this fraction of the first flexible frequency are "not well separated".
SEPARATION_RATIO = 1e-2


@dataclass(frozen=True)
class Spectrum:
    """Result of a frequency computation.

    Attributes
    ----------
    omega : ndarray, shape (n,)
        First n flexible natural frequencies, ascending [rad/s].
    near_zero : ndarray, shape (k,)
        Mechanism and rigid-body frequencies [rad/s] (0.0 below ``OMEGA_FLOOR``).
    model : str
        ``'full'`` (this module) or ``'paper'`` (:func:`srms_core.api.frequencies`).
    count_checked : bool
        True when the Wittrick-Williams count confirmed that omega[i] is the
        (k + i + 1)-th natural frequency to within ``certify.DELTA`` (1e-8 relative),
        with every sign of the count beyond its rounding bound, and the parameters are
        in the declared domain (:data:`srms_core.exact.certify.DOMAIN`).
    warnings : tuple of str
        Why a result is not certified, each root reported unrefined (it may still be
        certified by the count), and near-zero modes too close to the first flexible one.
    """

    omega: np.ndarray
    near_zero: np.ndarray
    model: str = "full"
    count_checked: bool = False
    warnings: tuple = field(default_factory=tuple)


def n_near_zero(arm: ArmModel) -> int:
    """Number of near-zero modes of the full model: one per unlocked joint, plus 3
    rigid-body modes for a free base."""
    rigid = RIGID_BODY_MODES if arm.base == "free" else 0
    return int(sum(not b for b in arm.locked)) + rigid


def check_n_modes(n_modes) -> int:
    """``n_modes`` as an int in [1, MAX_MODES], or the ValueError naming it."""
    return validation.integer("n_modes", n_modes, 1, MAX_MODES)


def mode_count(arm: ArmModel, omega: float) -> int:
    """Number of natural frequencies (near-zero ones included) below omega [rad/s]."""
    return FullModel(arm).count(float(omega))[0]


def _isolate(fm: FullModel, lo, hi, c_lo, c_hi, want, out):
    """Split (lo, hi] until every root with index <= want sits alone in a pole-free bracket.

    c_lo, c_hi are (J, J0) at the ends; appends (lo, hi, index, s(lo), single) per root,
    index 0-based, s(lo) the negative-eigenvalue count of D at lo, single False for a
    bracket that collapsed on a multiple root (or a root at a member pole).
    """
    stack = [(lo, hi, c_lo, c_hi)]
    while stack:
        lo, hi, c_lo, c_hi = stack.pop()
        if c_lo[0] >= want or c_hi[0] == c_lo[0]:
            continue
        single = c_hi[0] - c_lo[0] == 1 and c_hi[1] == c_lo[1]
        if single or hi - lo <= COLLAPSED_BRACKET * hi:
            for k in range(c_hi[0] - c_lo[0]):  # (a multiple root if the bracket collapsed)
                out.append((lo, hi, c_lo[0] + k, c_lo[0] - c_lo[1], single))
            continue
        mid = np.sqrt(lo * hi) if hi > GEOMETRIC_SPLIT * lo else 0.5 * (lo + hi)
        c_mid = fm.count(mid)
        if not c_lo[0] <= c_mid[0] <= c_hi[0] and hasattr(fm, "note_non_monotone"):
            fm.note_non_monotone()
        stack.append((mid, hi, c_mid, c_hi))
        stack.append((lo, mid, c_lo, c_mid))


def _refine(fm: FullModel, lo, hi, s_lo, rtol=ROOT_RTOL) -> tuple[float, bool]:
    """(root, refined) in a bracket holding one natural frequency and no pole: the
    (s_lo)-th eigenvalue of D(omega) (ascending) changes sign there.

    ``refined`` is False when that eigenvalue has the same sign at both ends (rounding
    against the count): the end where it is smaller in magnitude is returned, and the
    caller reports it (:func:`full_roots`)."""
    from scipy.optimize import brentq  # lazily: importing scipy.optimize costs more than scipy.linalg

    f = lambda w: np.linalg.eigvalsh(fm.matrix(w))[s_lo]
    flo, fhi = f(lo), f(hi)
    if flo == 0.0:
        return lo, True
    if fhi == 0.0:
        return hi, True
    if np.sign(flo) == np.sign(fhi):
        return (hi if abs(fhi) < abs(flo) else lo), False
    return brentq(f, lo, hi, xtol=rtol * lo, rtol=rtol, maxiter=BRENT_MAXITER), True


def _near_zero_ritz(fm: FullModel, k: int, alt: FullModel | None = None) -> tuple[np.ndarray | None, float]:
    """Near-zero frequencies from the quasi-static Rayleigh-Ritz model (static member
    stiffness, consistent mass: exact to O(nu^4), nu ~ 1e-3 for these modes), solved
    shift-inverted; and the Ritz estimate (an upper bound) of the next frequency.

    On ``fm`` (fixed scaling), else on ``alt`` (a coordinate variant, unit diagonal mass)
    where the shifted pencil is not numerically positive definite; (None, inf) when
    neither is (the caller then brackets every root from the floor)."""
    for model in (fm, alt):
        if model is None:
            continue
        K, M = model.static_matrices()
        s = model.scale if model.relative is None else 1.0 / np.sqrt(np.diag(M))
        K, M = s[:, None] * K * s[None, :], s[:, None] * M * s[None, :]
        shift = RITZ_SHIFT * np.trace(K) / np.trace(M)
        try:
            mu = eigh(M, K + shift * M, eigvals_only=True)[::-1]  # mu = 1 / (lambda + shift)
        except (np.linalg.LinAlgError, ValueError):
            continue
        break
    else:
        return None, np.inf
    lam = 1.0 / mu - shift
    w = np.sqrt(np.clip(lam, 0.0, None))
    nz = np.where(w[:k] < OMEGA_FLOOR, 0.0, w[:k])
    if fm.free:
        nz[:RIGID_BODY_MODES] = 0.0  # the planar rigid-body modes, exactly
    return nz, float(w[k]) if k < len(w) else np.inf


def full_roots(arm: ArmModel, n_total: int, fm: FullModel | None = None,
               n_coarse: int = 0, counter: Counter | None = None) -> tuple[np.ndarray, list, list]:
    """The lowest n_total natural frequencies of the full model (near-zero ones included).

    The lowest ``n_coarse`` (the near-zero modes, whose conditioning limits them to
    about 1e-6 relative anyway) come from the quasi-static Ritz model when the mode
    count confirms that exactly n_coarse frequencies lie below the first flexible one;
    otherwise every root is bracketed from the floor.

    Returns
    -------
    omega : ndarray, shape (n_total,)
        Ascending [rad/s].
    brackets : list of (lo, hi, index, s_lo, single)
        The isolating brackets of the roots found by counting (index 0-based).
    notes : list of str
        One per root reported unrefined: the midpoint of a bracket that collapsed (a
        multiple root, or a root at a member's clamped-clamped frequency) or a bracket end
        where the crossing eigenvalue did not change sign.  Whether such a root is still
        certified is decided by the count check, as for every root.

    Counts come from ``counter`` (:class:`srms_core.exact.certify.Counter`, built if not
    given), whose signs are checked; every flexible root is then checked against the
    count (:meth:`Counter.check_root`) and, where that fails, refined again on the other
    coordinate variants.  What failed is in ``counter.cert``; non-finite matrices and
    the time bound raise :class:`srms_core.exact.certify.NumericalError`.
    """
    fm = fm or FullModel(arm)
    counter = counter or Counter(arm, fm)
    fm_default, fm = fm, counter
    omega = np.zeros(n_total)
    lo, c_lo, start = OMEGA_FLOOR, None, 0
    if n_coarse:
        nz, next_ritz = _near_zero_ritz(fm_default, n_coarse, counter.model(counter.primary))
        split = np.sqrt(max(nz[-1], OMEGA_FLOOR) * next_ritz) if nz is not None else np.inf
        if np.isfinite(split) and split > RITZ_SEPARATION * max(nz[-1], OMEGA_FLOOR):
            c_split = fm.count(split)
            if c_split[0] == n_coarse and counter.count_ex(split)[2]:
                lo, c_lo, start = split, c_split, n_coarse
                omega[:n_coarse] = nz
    if c_lo is None:
        c_lo = fm.count(lo)
    hi = SEARCH_START if lo < SEARCH_START else 2.0 * lo
    c_hi = fm.count(hi)
    while c_hi[0] < n_total:
        hi *= SEARCH_GROWTH
        if hi > SEARCH_LIMIT:
            raise NumericalError(f"the mode count did not reach {n_total} modes below {SEARCH_LIMIT:g} rad/s"
                                 f"{blame(arm)}")
        c_hi = fm.count(hi)
    brackets: list = []
    _isolate(fm, lo, hi, c_lo, c_hi, n_total, brackets)
    brackets.sort(key=lambda b: b[2])
    # rigid-body modes of a free base are exactly 0 (their count at the floor can
    # be lost in rounding), and so are reported any other modes below the floor
    rigid = RIGID_BODY_MODES if fm.free else 0
    below_floor = max(start, min(max(c_lo[0], rigid), n_total))
    if below_floor > max(n_coarse, rigid):
        counter.cert.failures.append(f"{below_floor - max(n_coarse, rigid)} flexible mode(s) "
                                     f"below {OMEGA_FLOOR:g} rad/s reported as 0")
    notes: list = []
    for b_lo, b_hi, idx, s_lo, single in brackets:
        if idx < below_floor:
            continue
        rtol = NEAR_ZERO_RTOL if idx < n_coarse else ROOT_RTOL
        if single:
            for key in [counter.primary] + VARIANTS[1:3]:  # a sign change lost in rounding: the next variant
                omega[idx], refined = _refine(counter.model(key), b_lo, b_hi, s_lo, rtol)
                if refined:
                    break
        else:
            omega[idx], refined = 0.5 * (b_lo + b_hi), False
        if idx >= n_coarse:
            refined = _certify(counter, omega, idx, (b_lo, b_hi, s_lo, single), rtol, n_coarse, refined)
        if not refined:
            label = f"flexible mode {idx - n_coarse + 1}" if idx >= n_coarse else f"near-zero mode {idx + 1}"
            why = (f"the crossing eigenvalue does not change sign in its bracket [{b_lo:.9g}, {b_hi:.9g}] rad/s, "
                   "the bracket end") if single else \
                ("its bracket collapsed (a multiple root, or a root at a clamped-clamped frequency of a member), "
                 "the midpoint")
            notes.append(f"{label}: {why} {omega[idx]:.9g} rad/s is reported unrefined")
    if len(brackets) < n_total - below_floor:
        counter.cert.failures.append(f"{n_total - below_floor - len(brackets)} root(s) not isolated by the count")
    return omega, brackets, notes


def _certify(counter: Counter, omega, idx, bracket, rtol, n_coarse, refined: bool) -> bool:
    """Check root idx against the count; where that fails, refine it again on the
    coordinate variants (in the order of certify.VARIANTS) until one passes.  Returns
    whether the root finally kept was refined (``refined``: the first one was)."""
    b_lo, b_hi, s_lo, single = bracket
    tried = {counter.primary}
    if single:  # refine again where another coordinate variant is much better conditioned
        err0 = counter.root_error(counter.primary, omega[idx], s_lo)
        if err0 > REREFINE_ERROR:
            errs = {key: counter.root_error(key, omega[idx], s_lo) for key in VARIANTS[1:3]}
            best = min(errs, key=errs.get)
            if errs[best] < REREFINE_GAIN * err0:
                omega[idx], refined = _refine(counter.model(best), b_lo, b_hi, s_lo, rtol)
                tried.add(best)
    ok, key, reason = counter.check_root(omega[idx], idx)
    for cand in [key] + VARIANTS[:3]:
        if ok or not single:
            break
        if cand in tried:
            continue
        tried.add(cand)
        w, w_refined = _refine(counter.model(cand), b_lo, b_hi, s_lo, rtol)
        ok, key2, reason2 = counter.check_root(w, idx)
        if ok:
            omega[idx], key, refined = w, key2, w_refined
        else:
            reason = reason2
    if ok:
        counter.cert.variant[idx] = key
    else:
        counter.cert.failures.append(f"flexible mode {idx - n_coarse + 1}: {reason}")
    return refined


def frequencies(arm: ArmModel, n_modes: int = 5, *, time_limit: float = TIME_LIMIT) -> Spectrum:
    """First ``n_modes`` flexible natural frequencies of the full model and its near-zero modes.

    Parameters
    ----------
    arm : ArmModel
    n_modes : int
        Number of flexible frequencies, 1..MAX_MODES (200).
    time_limit : float
        Bound on the computation [s] (:class:`srms_core.exact.certify.NumericalError` beyond).

    Returns
    -------
    Spectrum
        ``count_checked`` only when every check of :mod:`srms_core.exact.certify` passed and
        the parameters lie in its declared domain; otherwise ``warnings`` say why.
        ``warnings`` also name every root reported unrefined (:func:`full_roots`).
    """
    n_modes = check_n_modes(n_modes)
    k = n_near_zero(arm)
    counter = Counter(arm, time_limit=time_limit)
    with np.errstate(all="ignore"), counter.linalg_errors():  # overflow: NumericalError
        roots, _, notes = full_roots(arm, k + n_modes, n_coarse=k, counter=counter)
    nz, omega = roots[:k], roots[k:]
    flags = domain_warnings(arm) + counter.cert.messages()
    return Spectrum(omega, nz, "full", not flags, tuple(flags + notes) + separation_warnings(nz, omega))


def separation_warnings(near_zero, omega) -> tuple:
    """The warning (a 1-tuple) when the near-zero modes [rad/s] come within SEPARATION_RATIO
    of the first flexible frequency ``omega[0]`` [rad/s], else ()."""
    if len(near_zero) and len(omega) and near_zero[-1] > SEPARATION_RATIO * omega[0]:
        return (f"near-zero modes are not well separated from the first flexible mode "
                f"({near_zero[-1]:.3g} vs {omega[0]:.3g} rad/s): check joints.unlocked_stiffness",)
    return ()
