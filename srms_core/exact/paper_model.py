"""The paper model (``model=paper``): natural frequencies and mode shapes of the
paper's coefficient determinant (Eq. 4).

Wiedemann et al., J. Sound Vib. 307 (2007) 265-279, Section 2.  The 8x8 system of
Eq. 3, its rows, basis and sign conventions are built in
:mod:`srms_core.exact.paper_determinant` (re-exported here); this module finds its zeros
(sign changes of the scaled determinant on a log grid, refined with brentq, with
the smallest singular value as a second indicator for root pairs and double
roots) and the mode shape at a zero (its null vector).
"""
from __future__ import annotations

import math

import numpy as np
from scipy import optimize

from ..model import validation
from ..model.arm import ArmModel
from . import beam
from .paper_determinant import (
    ROW_EQUATIONS,
    link_nu,
    paper_coefficients,
    paper_determinant,
    paper_matrix,
    paper_null_vector,
    w_rows,
)

__all__ = [
    "paper_matrix", "paper_determinant", "paper_frequencies", "paper_mode",
    "paper_coefficients", "w_rows", "NEAR_ZERO_RAD_S", "ROW_EQUATIONS",
]

#: Roots below this frequency are near-zero (mechanism) modes, reported apart [rad/s]: the
#: 1e-3 N m/rad residual stiffness of an unlocked joint puts them near 1e-5..1e-3 rad/s,
#: the lowest flexible frequency of the paper's cases is 0.17 rad/s.
NEAR_ZERO_RAD_S = 1e-2
#: Lowest frequency scanned for near-zero roots [rad/s].
OMEGA_SCAN_MIN = 1e-7
#: Highest frequency searched when ``omega_max`` is None [rad/s].
OMEGA_SEARCH_CAP = 1e6
#: Grid densities of the scans (points per decade); roots closer than one grid cell are
#: found by the singular-value minima of :func:`_roots_in`.
_PTS_NEAR_ZERO = 40
_PTS_MAIN = 300
#: First upper end of the search above NEAR_ZERO_RAD_S [rad/s], and its growth factor (decades).
SEARCH_START, SEARCH_GROWTH = 10.0, 10.0
#: Relative tolerances of brentq on the determinant (~5 eps and ~20 eps: the resolution of omega).
ROOT_XTOL, ROOT_RTOL = 1e-15, 4e-15
#: Iteration bound of brentq (it converges in far fewer at these tolerances).
BRENT_MAXITER = 200
#: A sign change is a root only where the smallest singular value drops below this fraction
#: of its value at the grid points (a pole or a jump of the determinant does not), or below
#: SMIN_ROOT outright; a minimum below SMIN_DOUBLE without a sign change is a double root.
SMIN_DROP, SMIN_ROOT, SMIN_DOUBLE = 1e-5, 1e-12, 1e-10
#: Relative x-tolerance of the search for a minimum of the smallest singular value.
SMIN_XATOL = 1e-12


# ----------------------------------------------------------------------------
# roots
# ----------------------------------------------------------------------------
def _f(arm, w):
    return float(paper_determinant(arm, w)[0][0])


def _smin(arm, w):
    return float(paper_determinant(arm, w)[1][0])


def _roots_in(arm: ArmModel, lo: float, hi: float, pts_per_decade: int) -> list:
    """All roots of the signed determinant in (lo, hi]: sign changes on a log grid,
    refined with brentq; minima of the smallest singular value without a sign
    change are examined for root pairs inside one grid cell; candidates whose
    smallest singular value is not small (a pole or a jump) are rejected."""
    n = max(int(math.ceil(pts_per_decade * math.log10(hi / lo))), 2) + 1
    grid = np.geomspace(lo, hi, n)
    det, smin = paper_determinant(arm, grid)
    sgn = np.sign(det)
    roots = []

    def accept(r, a, b):
        # a true root makes the scaled matrix singular; a pole or jump does not
        return _smin(arm, r) <= SMIN_DROP * max(smin[a], smin[b], 1e-300) or _smin(arm, r) < SMIN_ROOT

    for i in range(n - 1):
        if sgn[i] == 0.0:
            roots.append(grid[i])
        elif sgn[i] * sgn[i + 1] < 0:
            r = optimize.brentq(lambda w: _f(arm, w), grid[i], grid[i + 1], xtol=ROOT_XTOL * grid[i], rtol=ROOT_RTOL,
                                maxiter=BRENT_MAXITER)
            if accept(r, i, i + 1):
                roots.append(r)
    # second indicator: smallest singular value, local minima without a sign change
    for i in range(1, n - 1):
        if not (smin[i] < smin[i - 1] and smin[i] < smin[i + 1]):
            continue
        if sgn[i - 1] != sgn[i] or sgn[i] != sgn[i + 1]:
            continue                               # next to a root already bracketed
        res = optimize.minimize_scalar(lambda w: _smin(arm, w), bounds=(grid[i - 1], grid[i + 1]),
                                       method="bounded", options={"xatol": SMIN_XATOL * grid[i]})
        wm = float(res.x)
        fm = _f(arm, wm)
        if np.sign(fm) != sgn[i]:                  # two roots in the cell pair
            for a, b in ((grid[i - 1], wm), (wm, grid[i + 1])):
                roots.append(optimize.brentq(lambda w: _f(arm, w), a, b, xtol=ROOT_XTOL * a, rtol=ROOT_RTOL))
        elif res.fun < SMIN_DOUBLE:                # a double root
            roots.extend([wm, wm])
    return sorted(roots)


def _n_zero_modes(arm: ArmModel) -> int:
    """Modes at exactly omega = 0 in this formulation: free base: translation
    along n1 and rotation of the whole system; with joint 1 unlocked also the
    Shuttle-rotation mechanism (eliminated from the 8x8 with lambda1 -> 0)."""
    if arm.base != "free":
        return 0
    return 2 + (0 if arm.locked[0] else 1)


def paper_frequencies(arm: ArmModel, n_modes: int = 5, omega_max: float | None = None):
    """Natural frequencies of the paper's determinant (Eq. 4).

    Parameters
    ----------
    arm : ArmModel
    n_modes : int
        Number of flexible frequencies wanted (positive).
    omega_max : float or None
        Upper end of the search [rad/s]; None extends the search (up to
        ``OMEGA_SEARCH_CAP``) until ``n_modes`` roots above ``NEAR_ZERO_RAD_S``
        are found.

    Returns
    -------
    omega : ndarray (n,)
        The first n <= n_modes roots above ``NEAR_ZERO_RAD_S`` [rad/s], ascending
        (fewer than n_modes only if omega_max or the cap is reached).
    near_zero : ndarray (k,)
        Mechanism modes below ``NEAR_ZERO_RAD_S`` (unlocked joints' residual
        stiffness), and 0.0 for each mode at exactly zero frequency
        (free base: see :func:`_n_zero_modes`), ascending.
    """
    validation.instance("arm", arm, ArmModel)
    n_modes = validation.integer("n_modes", n_modes, 1)
    if omega_max is not None:  # above the near-zero limit
        omega_max = validation.number("omega_max", omega_max, NEAR_ZERO_RAD_S, low_open=True, unit="rad/s")
    nz = _roots_in(arm, OMEGA_SCAN_MIN, NEAR_ZERO_RAD_S, _PTS_NEAR_ZERO)
    near_zero = np.array(sorted([0.0] * _n_zero_modes(arm) + nz))
    found = []
    lo = NEAR_ZERO_RAD_S
    hi = omega_max if omega_max is not None else SEARCH_START
    while True:
        found += _roots_in(arm, lo, hi, _PTS_MAIN)
        if len(found) >= n_modes or omega_max is not None or hi >= OMEGA_SEARCH_CAP:
            break
        lo, hi = hi, min(hi * SEARCH_GROWTH, OMEGA_SEARCH_CAP)
    return np.array(found[:n_modes]), near_zero


# ----------------------------------------------------------------------------
# mode shapes
# ----------------------------------------------------------------------------
def paper_mode(arm: ArmModel, omega: float, n_samples: int = 101) -> dict:
    """Mode shape at a root ``omega`` [rad/s] from the null vector of the scaled matrix.

    Returns a dict with
      ``omega``; ``coefficients`` (8,) in the scaled basis; ``paper_coefficients``
      (8,) A1..D2 of Eq. 1; ``link1`` / ``link2``: dicts with ``coefficients`` (4,),
      ``paper_coefficients`` (4,), ``basis`` ('krylov-duncan' or 'exponential'),
      ``W`` (callable W(x, deriv=0), vectorised), ``x`` and ``w`` (samples);
      ``delta_theta1`` (Eq. 5, free base locked joint 1; else None),
      ``shuttle_rotation`` (free base; else 0), ``delta_theta3`` (Eq. 11),
      ``payload_rotation`` (Eq. 10); ``singular_ratio`` (smallest / second
      smallest singular value: small at a root) and ``nullity``.
    Normalisation: the largest |W| over both links' samples is 1, and positive.
    """
    validation.instance("arm", arm, ArmModel)
    w = validation.number("omega", omega, 0.0, low_open=True, unit="rad/s")
    validation.integer("n_samples", n_samples, 2)
    z, s, nullity = paper_null_vector(arm, w)        # (8 basis coefficients, Delta_theta3)
    kl = {1: (float(link_nu(arm, w, 1)), arm.L1), 2: (float(link_nu(arm, w, 2)), arm.L2)}
    # normalise: largest sampled |W| = +1
    peak = 0.0
    for link, (nu, L) in kl.items():
        x = np.linspace(0.0, L, n_samples)
        vals = beam.basis(nu, x / L) @ z[4 * (link - 1):4 * link]
        j = int(np.argmax(np.abs(vals)))
        if abs(vals[j]) > abs(peak):
            peak = vals[j]
    z = z / peak
    c = z[:8]
    out = {"omega": w, "coefficients": c, "paper_coefficients": paper_coefficients(arm, w, c),
           "singular_ratio": float(s[-1] / s[-2]), "nullity": nullity}
    for link, (nu, L) in kl.items():
        ci = c[4 * (link - 1):4 * link]

        def W(x, deriv=0, _nu=nu, _L=L, _c=ci):
            validation.integer("deriv", deriv, 0, 3)
            xa = np.atleast_1d(np.asarray(x, dtype=float))
            v = beam.basis(_nu, xa / _L, deriv) @ _c / _L ** deriv
            return v if np.ndim(x) else float(v[0])

        x = np.linspace(0.0, L, n_samples)
        out[f"link{link}"] = {"coefficients": ci,
                              "paper_coefficients": out["paper_coefficients"][4 * (link - 1):4 * link],
                              "basis": "krylov-duncan" if nu < beam.NU_SWITCH else "exponential",
                              "W": W, "x": x, "w": W(x)}
    # derived quantities
    rows = {(l, xx): w_rows(arm, w, l, xx) @ c for l, xx in ((1, 0.0), (1, arm.L1), (2, 0.0), (2, arm.L2))}
    lam = arm.joint_stiffness
    dth3 = float(z[8])                               # Eq. 11 (= EI2 W2''(L2) / lambda3)
    out["delta_theta3"] = dth3
    out["payload_rotation"] = float(rows[(1, arm.L1)][1] + rows[(2, arm.L2)][1] + dth3)
    if arm.base == "free" and arm.locked[0]:
        dth1 = arm.EI1 * rows[(1, 0.0)][2] / lam[0]
        out["delta_theta1"] = float(dth1)
        out["shuttle_rotation"] = float(rows[(1, 0.0)][1] - dth1)
    elif arm.base == "free":
        out["delta_theta1"] = None
        out["shuttle_rotation"] = float(-arm.Ms * arm.dy * math.cos(arm.theta[0])
                                        / (arm.Is + arm.Ms * arm.dy ** 2) * rows[(1, 0.0)][0])
    else:
        out["delta_theta1"] = None
        out["shuttle_rotation"] = 0.0
    return out

