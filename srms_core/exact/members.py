"""Closed-form exact member stiffness, vectorised over many members at once.

For the Euler-Bernoulli member of :mod:`srms_core.exact.beam` (paper Eqs. 1-2:
W = A sin kx + B cos kx + C sinh kx + D cosh kx, k^4 = omega^2 m / EI, nu = k L)
the dynamic stiffness, on ``[v(0), v'(0), v(L), v'(L)]`` in the sign convention of
:func:`srms_core.exact.beam.dynamic_stiffness`, is the classical closed form

    D = EI/L^3 / Delta * [[ nu^3 (c S + s C),  nu^2 L s S,         -nu^3 (s + S),    nu^2 L (C - c)],
                          [        .,          nu L^2 (s C - c S), -nu^2 L (C - c),  nu L^2 (S - s)],
                          [        .,                 .,            nu^3 (c S + s C), -nu^2 L s S   ],
                          [        .,                 .,                  .,          nu L^2 (s C - c S)]]

with c, s = cos nu, sin nu; C, S = cosh nu, sinh nu; Delta = 1 - c C, whose zeros
are the clamped-clamped frequencies (the poles of D).  Every entry is kept O(1):

- nu < ``NU_SERIES``: each numerator and Delta as nu^p times a power series in
  nu^4 (no cancellation as nu -> 0, where D tends to the static Hermite stiffness);
- otherwise: numerators and Delta divided by cosh nu (no overflow).

:func:`pole_factor` is Delta / (nu^4 cosh nu) > 0 below the first pole; it changes
sign at each pole exactly as det D does, so det D times the pole factors of all
members is continuous in omega and changes sign only at natural frequencies.
"""
from __future__ import annotations

from math import factorial

import numpy as np

__all__ = ["nu_of", "stiffness_entries", "dynamic_stiffness", "pole_factor", "clamped_count",
           "NU_SERIES"]

#: Below this nu the series forms are used.
NU_SERIES = 2.0
_N = 10  # terms in nu^4: the last, 2 * 64^9 / 39! ~ 1e-30, is far below rounding at nu = 2


def _series(base: float, offset: int, scale: float) -> np.ndarray:
    """Coefficients (ascending in x = nu^4) of sum_n scale * base^n x^n / (4n + offset)!."""
    return np.array([scale * base**n / factorial(4 * n + offset) for n in range(_N)])


# Series in x = nu^4 (identities of products of circular and hyperbolic functions):
#   1 - c C       = nu^4 sum 4 (-4)^n x^n / (4n+4)!
#   c S + s C     = nu   sum 2 (-4)^n x^n / (4n+1)!
#   s S           = nu^2 sum 2 (-4)^n x^n / (4n+2)!
#   s C - c S     = nu^3 sum 4 (-4)^n x^n / (4n+3)!
#   s + S         = nu   sum 2 x^n / (4n+1)!
#   C - c         = nu^2 sum 2 x^n / (4n+2)!
#   S - s         = nu^3 sum 2 x^n / (4n+3)!
_SER_DELTA = _series(-4.0, 4, 4.0)
_SER = {
    "cS+sC": _series(-4.0, 1, 2.0),
    "sS": _series(-4.0, 2, 2.0),
    "sC-cS": _series(-4.0, 3, 4.0),
    "s+S": _series(1.0, 1, 2.0),
    "C-c": _series(1.0, 2, 2.0),
    "S-s": _series(1.0, 3, 2.0),
}


def nu_of(omega, L, m, EI):
    """nu = k L with k^4 = omega^2 m / EI (paper Eq. 2), elementwise."""
    return L * np.sqrt(np.abs(omega)) * (m / EI) ** 0.25


#: rows: the seven series above (Delta first), columns: powers x^0 .. x^(_N - 1)
_SERIES = np.array([_SER_DELTA] + [_SER[k] for k in ("cS+sC", "sS", "sC-cS", "s+S", "C-c", "S-s")])


def entries_and_pole(nu) -> tuple[np.ndarray, np.ndarray]:
    """Dimensionless stiffness entries and pole factor in one pass.

    Parameters
    ----------
    nu : array_like, shape (p,)
        k L >= 0.

    Returns
    -------
    entries : ndarray, shape (6, p)
        ``[d11, d12, d13, d14, d22, d24]``: with EI/L^3 and the lengths of
        :func:`dynamic_stiffness` they give the whole symmetric matrix
        (d33 = d11, d34 = -d12, d44 = d22, d23 = -d14).  Static limit
        ``[12, 6, -12, 6, 4, 2]``.
    pole : ndarray, shape (p,)
        :func:`pole_factor`.
    """
    nu = np.asarray(nu, dtype=float).ravel()
    out = np.empty((6, nu.size))
    pole = np.empty(nu.size)
    small = nu < NU_SERIES
    if small.all():
        _series_part(nu, out, pole)
    elif not small.any():
        _closed_part(nu, out, pole)
    else:
        o, p = np.empty((6, small.sum())), np.empty(small.sum())
        _series_part(nu[small], o, p)
        out[:, small], pole[small] = o, p
        o, p = np.empty((6, nu.size - len(p))), np.empty(nu.size - len(p))
        _closed_part(nu[~small], o, p)
        out[:, ~small], pole[~small] = o, p
    return out, pole


def _series_part(nu, out, pole):
    # all seven series at once: Vandermonde in x = nu^4 times the coefficient table
    S = np.vander(nu**4, _N, increasing=True) @ _SERIES.T  # (p, 7)
    den = S[:, 0]
    # [d11, d12, d13, d14, d22, d24] = [cS+sC, sS, -(s+S), C-c, sC-cS, S-s] / Delta, nu powers cancelled
    np.divide(S[:, [1, 2, 4, 5, 3, 6]].T, den, out=out)
    out[2] *= -1.0
    pole[:] = den / np.cosh(nu)


def _closed_part(v, out, pole):
    c, s = np.cos(v), np.sin(v)
    e = np.exp(-2.0 * v)
    th = (1.0 - e) / (1.0 + e)
    sech = 2.0 * np.exp(-v) / (1.0 + e)
    den = sech - c
    v2, v3 = v * v, v * v * v
    out[0] = v3 * (c * th + s)
    out[1] = v2 * (s * th)
    out[2] = -v3 * (s * sech + th)
    out[3] = v2 * (1.0 - c * sech)
    out[4] = v * (s - c * th)
    out[5] = v * (th - s * sech)
    out /= den
    pole[:] = den / (v2 * v2)


def stiffness_entries(nu) -> np.ndarray:
    """Dimensionless entries ``[d11, d12, d13, d14, d22, d24]``, shape (6,) + nu.shape
    (see :func:`entries_and_pole`)."""
    nu = np.asarray(nu, dtype=float)
    return entries_and_pole(nu)[0].reshape((6,) + nu.shape)


def dynamic_stiffness(omega, L, m, EI) -> np.ndarray:
    """Member dynamic stiffness, shape (p, 4, 4), on ``[v(0) m, v'(0) rad, v(L) m, v'(L) rad]``.

    All arguments broadcast to shape (p,) [rad/s, m, kg/m, N m^2].
    """
    omega, L, m, EI = np.broadcast_arrays(*(np.atleast_1d(np.asarray(a, dtype=float))
                                           for a in (omega, L, m, EI)))
    d11, d12, d13, d14, d22, d24 = stiffness_entries(nu_of(omega, L, m, EI))
    f = EI / L**3
    D = np.empty(omega.shape + (4, 4))
    rows = ((d11, L * d12, d13, L * d14),
            (L * d12, L * L * d22, -L * d14, L * L * d24),
            (d13, -L * d14, d11, -L * d12),
            (L * d14, L * L * d24, -L * d12, L * L * d22))
    for i, row in enumerate(rows):
        for j, v in enumerate(row):
            D[..., i, j] = f * v
    return D


def pole_factor(nu) -> np.ndarray:
    """Delta(nu) / (nu^4 cosh nu) with Delta = 1 - cos nu cosh nu, shape of ``nu``.

    Positive from nu = 0 (limit 1/6) to the first clamped-clamped pole, with a
    simple zero at each pole; O(nu^-4) for large nu.
    """
    nu = np.asarray(nu, dtype=float)
    return entries_and_pole(nu)[1].reshape(nu.shape)


def clamped_count(nu) -> np.ndarray:
    """Clamped-clamped frequencies of each member below nu (Wittrick-Williams J_m),
    elementwise: J_m = i - (1 - (-1)^i sgn(1 - cos nu cosh nu)) / 2, i = floor(nu / pi)."""
    nu = np.asarray(nu, dtype=float)
    i = np.floor(nu / np.pi).astype(np.int64)
    sech = 2.0 * np.exp(-nu) / (1.0 + np.exp(-2.0 * nu))
    sg = np.sign(sech - np.cos(nu)).astype(np.int64)
    parity = 1 - 2 * (i & 1)
    return i - (1 - parity * sg) // 2
