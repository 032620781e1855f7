"""Natural frequencies of the full model: counting, bracketing, refinement.

Completeness comes from the Wittrick-Williams count J(omega) (number of natural
frequencies below omega, :meth:`FullModel.count`): bisection on J isolates each
root in a bracket that holds exactly one natural frequency and no member pole,
then :func:`scipy.optimize.brentq` refines it on the eigenvalue of D(omega) that
crosses zero there.  No root can be missed or counted twice.

Near-zero modes (one mechanism mode per unlocked joint, with its residual
stiffness of about 1e-3 N m/rad, and three rigid-body modes for a free base) are
identified by count, the lowest ``n_near_zero(arm)`` roots, and reported apart.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import eigh

from .assembly import FullModel
from .params import ArmModel

__all__ = ["Spectrum", "frequencies", "n_near_zero", "mode_count", "MODELS"]

MODELS = ("full", "paper")
#: Frequencies below this are reported as exactly 0 (rigid-body modes; numerical floor) [rad/s]
OMEGA_FLOOR = 1e-6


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
        ``'full'`` or ``'paper'``.
    count_checked : bool
        True when the Wittrick-Williams count confirmed that omega[i] is the
        (k + i + 1)-th natural frequency.
    warnings : tuple of str
    """

    omega: np.ndarray
    near_zero: np.ndarray
    model: str = "full"
    count_checked: bool = False
    warnings: tuple = field(default_factory=tuple)


def n_near_zero(arm: ArmModel, model: str = "full") -> int:
    """Number of near-zero modes: one per unlocked joint, plus 3 rigid-body modes
    for a free base (2 in the paper model, whose Shuttle has no motion along link 1)."""
    rigid = (3 if model == "full" else 2) if arm.base == "free" else 0
    return int(sum(not b for b in arm.locked)) + rigid


def _check_n(n_modes) -> int:
    if isinstance(n_modes, bool) or not isinstance(n_modes, (int, np.integer)) or not 1 <= n_modes <= 200:
        raise ValueError(f"n_modes must be an integer in [1, 200], got {n_modes!r}")
    return int(n_modes)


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
        if single or hi - lo <= 1e-14 * hi:
            for k in range(c_hi[0] - c_lo[0]):  # (a multiple root if the bracket collapsed)
                out.append((lo, hi, c_lo[0] + k, c_lo[0] - c_lo[1], single))
            continue
        mid = np.sqrt(lo * hi) if hi > 4 * lo else 0.5 * (lo + hi)
        c_mid = fm.count(mid)
        stack.append((mid, hi, c_mid, c_hi))
        stack.append((lo, mid, c_lo, c_mid))


def _refine(fm: FullModel, lo, hi, s_lo, rtol=4 * np.finfo(float).eps) -> float:
    """Root in a bracket holding one natural frequency and no pole: the (s_lo)-th
    eigenvalue of D(omega) (ascending) changes sign there."""
    from scipy.optimize import brentq  # lazily: importing scipy.optimize costs more than scipy.linalg

    f = lambda w: np.linalg.eigvalsh(fm.matrix(w))[s_lo]
    flo, fhi = f(lo), f(hi)
    if flo == 0.0:
        return lo
    if fhi == 0.0 or np.sign(flo) == np.sign(fhi):
        return hi if abs(fhi) < abs(flo) else lo
    return brentq(f, lo, hi, xtol=rtol * lo, rtol=rtol, maxiter=200)


def _near_zero_ritz(fm: FullModel, k: int) -> tuple[np.ndarray, float]:
    """Near-zero frequencies from the quasi-static Rayleigh-Ritz model (static member
    stiffness, consistent mass: exact to O(nu^4), nu ~ 1e-3 for these modes), solved
    shift-inverted; and the Ritz estimate (an upper bound) of the next frequency."""
    K, M = fm.static_matrices()
    s = fm.scale
    K, M = s[:, None] * K * s[None, :], s[:, None] * M * s[None, :]
    shift = 1e-6 * np.trace(K) / np.trace(M)
    mu = eigh(M, K + shift * M, eigvals_only=True)[::-1]  # mu = 1 / (lambda + shift)
    lam = 1.0 / mu - shift
    w = np.sqrt(np.clip(lam, 0.0, None))
    nz = np.where(w[:k] < OMEGA_FLOOR, 0.0, w[:k])
    if fm.free:
        nz[:3] = 0.0  # the planar rigid-body modes, exactly
    return nz, float(w[k]) if k < len(w) else np.inf


def full_roots(arm: ArmModel, n_total: int, fm: FullModel | None = None,
               n_coarse: int = 0) -> tuple[np.ndarray, list]:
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
    """
    fm = fm or FullModel(arm)
    omega = np.zeros(n_total)
    lo, c_lo, start = OMEGA_FLOOR, None, 0
    if n_coarse:
        nz, next_ritz = _near_zero_ritz(fm, n_coarse)
        split = np.sqrt(max(nz[-1], OMEGA_FLOOR) * next_ritz)
        if np.isfinite(split) and split > 100 * max(nz[-1], OMEGA_FLOOR):
            c_split = fm.count(split)
            if c_split[0] == n_coarse:
                lo, c_lo, start = split, c_split, n_coarse
                omega[:n_coarse] = nz
    if c_lo is None:
        c_lo = fm.count(lo)
    hi = 1.0 if lo < 1.0 else 2.0 * lo
    c_hi = fm.count(hi)
    while c_hi[0] < n_total:
        hi *= 4.0
        if hi > 1e12:
            raise RuntimeError("mode count did not reach the requested number of modes below 1e12 rad/s")
        c_hi = fm.count(hi)
    brackets: list = []
    _isolate(fm, lo, hi, c_lo, c_hi, n_total, brackets)
    brackets.sort(key=lambda b: b[2])
    # rigid-body modes of a free base are exactly 0 (their count at the floor can
    # be lost in rounding), and so are reported any other modes below the floor
    below_floor = max(start, min(max(c_lo[0], 3 if fm.free else 0), n_total))
    for b_lo, b_hi, idx, s_lo, single in brackets:
        if idx >= below_floor:
            rtol = 1e-9 if idx < n_coarse else 4 * np.finfo(float).eps
            omega[idx] = _refine(fm, b_lo, b_hi, s_lo, rtol) if single else 0.5 * (b_lo + b_hi)
    return omega, brackets


def frequencies(arm: ArmModel, n_modes: int = 5, model: str = "full") -> Spectrum:
    """First ``n_modes`` flexible natural frequencies and the near-zero modes.

    Parameters
    ----------
    arm : ArmModel
    n_modes : int
        Number of flexible frequencies, 1..200.
    model : {'full', 'paper'}

    Returns
    -------
    Spectrum
    """
    n_modes = _check_n(n_modes)
    if model not in MODELS:
        raise ValueError(f"model must be one of {MODELS}, got {model!r}")
    k = n_near_zero(arm, model)
    if model == "paper":
        from .paper_model import paper_frequencies
        omega, nz = paper_frequencies(arm, n_modes=n_modes)
        return Spectrum(np.asarray(omega), np.asarray(nz), "paper", False, _separation_warning(nz, omega))
    roots, _ = full_roots(arm, k + n_modes, n_coarse=k)
    nz, omega = roots[:k], roots[k:]
    return Spectrum(omega, nz, "full", True, _separation_warning(nz, omega))


def _separation_warning(nz, omega) -> tuple:
    if len(nz) and len(omega) and nz[-1] > 1e-2 * omega[0]:
        return (f"near-zero modes are not well separated from the first flexible mode "
                f"({nz[-1]:.3g} vs {omega[0]:.3g} rad/s): check joints.unlocked_stiffness",)
    return ()
