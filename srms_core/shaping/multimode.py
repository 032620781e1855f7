"""Simultaneous multi-mode ZV / ZVD shapers: one impulse train solving every mode's conditions
at once (the direct solution of Hyde & Seering, "Using input command pre-shaping to suppress
multiple mode vibration", IEEE ICRA 1991), instead of the convolution of single-mode shapers,
whose duration is the sum of the modes' durations.

Conditions (linear in the amplitudes A_j >= 0, sum A_j = 1, times t_j in [0, D]); for each
mode (omega, zeta), s = zeta omega + i omega_d, omega_d = omega sqrt(1 - zeta^2):

    ZV :  sum_j A_j exp(s (t_j - D)) = 0                (V = 0; Singer & Seering 1990, Eq. 3)
    ZVD:  also sum_j A_j (t_j / D) exp(s (t_j - D)) = 0  (dV/domega = 0)

(the factor exp(-s D) and 1/D scale the rows and do not change the zeros).  On a grid of times
over [0, D] this is a linear programme (scipy.optimize.linprog, HiGHS); the objective is the
train's mean delay sum A_j t_j.  D is bisected between two bounds: below, the largest of the
single-mode durations (T_d/2 for ZV, T_d for ZVD: with B_j = A_j exp(zeta omega t_j) >= 0 and
theta_j = omega_d t_j, ZV's Im sum B_j exp(i theta_j) = 0 has only the solution at theta = 0, pi
when theta <= pi, and ZVD's Im sum B_j (theta_j - pi) exp(i theta_j) = 0 only the single-mode
ZVD when theta <= 2 pi, every term being <= 0: a positive multi-mode ZVD is longer than one
period of its lowest mode unless the other modes happen to be cancelled by that mode's ZVD);
above, the convolution's duration (its impulse times are on the grid, so it is feasible there).
The LP's impulses (grid neighbours merged) are then polished by Gauss-Newton (minimum-norm
steps) on times and amplitudes until the conditions hold to :data:`POLISH_TOL`.  If the LP or
the polish fails, the convolution is returned and the result says so.

Bands (``bands``): V <= vmax at given frequencies, as the linear inequalities
Re(exp(-i phi_p) S(omega)) <= vmax cos(pi / P) for P = :data:`BAND_DIRECTIONS` directions (the
regular P-gon inside the circle of radius vmax; Singhose et al.'s LP formulation of
insensitive shapers); the polish keeps only the equalities, so the caller checks V after it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..model.validation import choice, number
from .shapers import MERGE_TIME, Shaper, convolve, single_mode

__all__ = ["MultiModeResult", "simultaneous_shaper", "mode_conditions", "duration_bound", "lp_shaper",
           "MULTI_KINDS", "POLISH_TOL", "GRID_PER_PERIOD", "MAX_GRID", "BISECT_REL",
           "BAND_DIRECTIONS"]

#: Kinds whose conditions are linear in the amplitudes.
MULTI_KINDS = ("zv", "zvd")
#: The conditions (dimensionless rows above) hold to this after the polish.
POLISH_TOL = 1e-11
#: Grid points per damped period of the highest mode ...
GRID_PER_PERIOD = 24
#: ... at most this many (the polish moves the times off the grid).
MAX_GRID = 6000
#: Bisection of D stops when the bracket is below this fraction of D.
BISECT_REL = 1e-3
#: Directions of the polygon that bounds V over a band.
BAND_DIRECTIONS = 8


@dataclass(frozen=True)
class MultiModeResult:
    """shaper; simultaneous (False: the convolution, fallback); lower_bound [s] (no positive
    train is shorter); convolution_duration [s]; conditions: largest |condition| achieved; note."""

    shaper: Shaper
    simultaneous: bool
    lower_bound: float
    convolution_duration: float
    conditions: float
    note: str = ""


def _modes(designed):
    out = []
    for k, (kind, omega, zeta) in enumerate(designed):
        choice(f"multi-mode shaper kind of mode {k + 1}", kind, MULTI_KINDS)
        w = number(f"multi-mode omega of mode {k + 1}", omega, 0.0, 1e9, low_open=True, unit="rad/s")
        z = number(f"multi-mode zeta of mode {k + 1}", zeta, 0.0, 1.0, high_open=True, unit="1")
        out.append((kind, w, z))
    if not out:
        raise ValueError("multi-mode shaper: needs at least one mode")
    return out


def duration_bound(designed) -> float:
    """The shortest a positive train meeting every condition of ``designed`` [(kind, omega,
    zeta)] can be [s]: the largest single-mode duration (module docstring)."""
    return max((0.5 if k == "zv" else 1.0) * 2.0 * math.pi / (w * math.sqrt(1.0 - z * z))
               for k, w, z in _modes(designed))


def _rows(times, designed, D):
    """Complex condition rows (n_conditions, n_times) and their time derivatives."""
    t = np.asarray(times, float)
    rows, drows = [], []
    for kind, w, z in designed:
        s = complex(z * w, w * math.sqrt(1.0 - z * z))
        e = np.exp(s * (t - D))
        rows.append(e)
        drows.append(s * e)
        if kind == "zvd":
            rows.append(t / D * e)
            drows.append(e / D + t / D * s * e)
    return np.array(rows), np.array(drows)


def mode_conditions(times, amplitudes, designed, D=None) -> np.ndarray:
    """The conditions (complex, one per ZV mode, two per ZVD mode) of an impulse train; scaled
    by exp(-s D) and 1/D, D the last time unless given."""
    t = np.asarray(times, float)
    D = float(t[-1]) if D is None else D
    rows, _ = _rows(t, list(designed), D if D > 0 else 1.0)
    return rows @ np.asarray(amplitudes, float)


def _band_rows(t, bands, D):
    """Inequalities V <= vmax at each band frequency: Re(exp(-i phi_p) S) <= vmax cos(pi / P) for
    P = BAND_DIRECTIONS directions phi_p (the regular P-gon inside the circle |S| = vmax)."""
    phi = 2.0 * np.pi * np.arange(BAND_DIRECTIONS) / BAND_DIRECTIONS
    rows, rhs = [], []
    for omegas, zeta, vmax in bands:
        for w in np.atleast_1d(omegas):
            g = _rows(t, [("zv", float(w), zeta)], D)[0][0]
            rows.append(np.cos(phi)[:, None] * g.real + np.sin(phi)[:, None] * g.imag)
            rhs.append(np.full(BAND_DIRECTIONS, vmax * math.cos(math.pi / BAND_DIRECTIONS)))
    return np.vstack(rows), np.concatenate(rhs)


def lp_shaper(designed, D: float, extra_times=(), merge: bool = True, bands=()):
    """(times, amplitudes) of the LP on the grid over [0, D] (plus ``extra_times``), or None if
    infeasible; ``merge``: grid neighbours merged into one impulse (amplitude-weighted time);
    ``bands``: [(omegas [rad/s], zeta, vmax)], V <= vmax at those frequencies as well."""
    designed = _modes(designed)
    w_top = max(w * math.sqrt(1.0 - z * z) for _, w, z in designed)
    n = int(min(max(math.ceil(D * w_top / (2.0 * math.pi) * GRID_PER_PERIOD), 64), MAX_GRID))
    extra = [x for x in extra_times if 0.0 <= x <= D]
    t = np.unique(np.concatenate([np.linspace(0.0, D, n + 1), extra]))
    rows, _ = _rows(t, designed, D)
    A_eq = np.vstack([np.ones_like(t), rows.real, rows.imag])
    b_eq = np.zeros(A_eq.shape[0])
    b_eq[0] = 1.0
    import scipy.optimize        # deferred (test/test_architecture.py DEFERRED: start-up time)
    A_ub, b_ub = _band_rows(t, bands, D) if bands else (None, None)
    res = scipy.optimize.linprog(t / D, A_ub=A_ub, b_ub=b_ub, A_eq=A_eq, b_eq=b_eq, bounds=(0.0, None),
                                 method="highs")
    if res.status != 0:
        return None
    keep = res.x > 1e-12
    tt, aa = t[keep], res.x[keep]
    if merge:      # one impulse between two grid points
        groups = np.cumsum(np.concatenate([[True], np.diff(tt) > 1.5 * D / n])) - 1
        aa, tt = np.bincount(groups, weights=aa), np.bincount(groups, weights=aa * tt) / np.bincount(groups, weights=aa)
    return tt - tt[0], aa / aa.sum()      # a shift of every time keeps every condition zero


def _residuals(t, a, designed, D):
    rows, drows = _rows(t, designed, D)
    f = rows @ a
    return np.concatenate([f.real, f.imag, [a.sum() - 1.0]]), rows, drows


def _polish(times, amps, designed, D, iterations=40):
    """Gauss-Newton with minimum-norm steps (halved until the conditions decrease with positive
    amplitudes and increasing times) on (t_2.., A): the conditions and sum A = 1; None if it
    does not reach POLISH_TOL."""
    t, a = np.array(times, float), np.array(amps, float)
    m = len(t)
    F, rows, drows = _residuals(t, a, designed, D)
    for _ in range(iterations):
        if np.max(np.abs(F)) < POLISH_TOL:
            return t, a
        Jt = drows * a                                  # d f / d t_j
        J = np.vstack([np.hstack([Jt.real[:, 1:], rows.real]), np.hstack([Jt.imag[:, 1:], rows.imag]),
                       np.concatenate([np.zeros(m - 1), np.ones(m)])])
        dx = np.linalg.lstsq(J, -F, rcond=None)[0]
        for _ in range(12):
            tn, an = t.copy(), a + dx[m - 1:]
            tn[1:] += dx[:m - 1]
            if np.all(an > 0) and np.all(np.diff(tn) > MERGE_TIME):
                Fn, rn, dn = _residuals(tn, an, designed, D)
                if np.max(np.abs(Fn)) < np.max(np.abs(F)):
                    t, a, F, rows, drows = tn, an, Fn, rn, dn
                    break
            dx = 0.5 * dx
        else:
            return None
    return (t, a) if np.max(np.abs(F)) < POLISH_TOL else None


def simultaneous_shaper(designed, max_duration: float | None = None, bands=()) -> MultiModeResult:
    """The shortest simultaneous ZV/ZVD train for ``designed`` [(kind 'zv'/'zvd', omega
    [rad/s], zeta)] (a Shaper's ``designed``), D bisected up to ``max_duration`` [s] (default:
    the convolution's duration); the convolution if that fails (``simultaneous`` False).
    ``bands``: [(omegas, zeta, vmax)], also V <= vmax at those frequencies (on the LP's grid;
    the polish keeps the equalities only, so check V after it)."""
    designed = _modes(designed)
    conv = convolve(*[single_mode(k, w, z) for k, w, z in designed])
    lo = bound = duration_bound(designed)          # lo moves up in the bisection, bound does not
    hi = conv.duration if max_duration is None else min(
        number("max_duration", max_duration, 0.0, 1e9, low_open=True, unit="s"), conv.duration)

    def fallback(note):
        c = np.abs(mode_conditions(conv.times, conv.amplitudes, designed)).max()
        return MultiModeResult(conv, False, bound, conv.duration, float(c), note)

    if len(designed) == 1:
        return fallback("one mode: the single-mode shaper")
    if hi < lo * (1.0 - 1e-12):
        return fallback(f"max_duration {hi:.6g} s is below the shortest possible {lo:.6g} s")
    best = lp_shaper(designed, hi, conv.times, bands=bands)
    if best is None:
        return fallback(f"no simultaneous train within {hi:.6g} s (LP infeasible); the convolution")
    best_D = hi
    first = lp_shaper(designed, lo, conv.times, bands=bands)
    if first is not None:
        best, best_D = first, lo
    else:
        while hi - lo > BISECT_REL * hi:
            mid = 0.5 * (lo + hi)
            got = lp_shaper(designed, mid, conv.times, bands=bands)
            if got is None:
                lo = mid
            else:
                best, best_D, hi = got, mid, mid
    pol = _polish(*best, designed, best_D)
    if pol is None:          # polish the LP's own impulses, neighbours not merged
        pol = _polish(*lp_shaper(designed, best_D, conv.times, merge=False, bands=bands), designed, best_D)
    if pol is None:
        return fallback(f"the LP train within {best_D:.6g} s did not polish to {POLISH_TOL:g}; the convolution")
    t, a = pol
    c = float(np.abs(mode_conditions(t, a, designed, best_D)).max())
    return MultiModeResult(Shaper(t, a, tuple(designed)), True, bound, conv.duration, c,
                           f"simultaneous: {t[-1]:.6g} s against the convolution's {conv.duration:.6g} s")
