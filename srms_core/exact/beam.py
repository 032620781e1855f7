"""One exact Euler-Bernoulli member: scaled basis functions, end relations, shapes.

The general solution of EI w'''' = m omega^2 w (paper Eq. 1) is written in the
dimensionless coordinate xi = x / L with nu = k L, k^4 = omega^2 m / EI (Eq. 2).
Two equivalent bases keep every entry O(1) (no overflow or cancellation from
cosh/sinh at large nu, none from cosh - cos at small nu):

- nu >= ``NU_SWITCH``: ``[cos nu xi, sin nu xi, exp(-nu xi), exp(-nu (1 - xi))]``,
  the hyperbolic pair rewritten as exponentials decaying from each end;
- nu < ``NU_SWITCH``: scaled Krylov-Duncan functions ``psi_j = KD_j(nu xi) / nu^j``,
  summed as power series, which tend to ``1, xi, xi^2/2, xi^3/6`` as nu -> 0.

End displacements ``u = [v(0), v'(0), v(L), v'(L)]`` (m, rad) and the loads applied
to the member's ends in the same directions ``f = [EI v'''(0), -EI v''(0),
-EI v'''(L), EI v''(L)]`` (N, N m) give the exact dynamic stiffness f = D(omega) u,
symmetric (virtual work: integrating EI w'''' = m omega^2 w by parts).
"""
from __future__ import annotations

from fractions import Fraction as Fr
from functools import lru_cache
from math import factorial

import numpy as np

from ..model import validation
from ..model.yaml_reader import excerpt

__all__ = ["nu_of", "basis", "basis_derivatives", "dynamic_stiffness", "clamped_count", "end_to_coefficients",
           "evaluate", "NU_SWITCH", "split_stiffness_hat", "split_series", "member_stiffness", "P_HAT", "P_INV"]

_REAL = (int, float, np.integer, np.floating)
#: Basis switch point (dimensionless frequency parameter nu = k L).
NU_SWITCH = 2.0
_N_SERIES = 12  # nu < 2: (4n+j)! grows fast; 12 terms reach 2^48/48! ~ 1e-47
# _SERIES_FACT[n, j] = (4n + j)!
_SERIES_FACT = np.array([[float(factorial(4 * n + j)) for j in range(4)] for n in range(_N_SERIES)])


def nu_of(omega, L, m, EI):
    """Dimensionless frequency parameter nu = k L with k^4 = omega^2 m / EI (Eq. 2).

    ``omega`` [rad/s] is a number or an array, finite and >= 0: anything else is the
    ValueError naming omega (a negative frequency is a caller's error, not |omega|)."""
    if isinstance(omega, _REAL):
        validation.number("omega", omega, 0.0, unit="rad/s")
    else:
        w = validation.floats(omega)
        if w is None or np.any(w < 0.0):
            raise ValueError(f"omega must be finite numbers >= 0 [rad/s], got {excerpt(omega)}")
    return L * np.sqrt(omega) * (m / EI) ** 0.25


def basis(nu, xi, deriv: int = 0) -> np.ndarray:
    """Basis functions and their xi-derivatives.

    Parameters
    ----------
    nu : float or array_like, shape (p,)
        k L, dimensionless: one member frequency, or one per position.
    xi : array_like, shape (p,)
        Positions x / L in [0, 1] (a scalar is broadcast against ``nu``).
    deriv : int
        Order of the derivative with respect to xi (0..4).

    Returns
    -------
    ndarray, shape (p, 4)
        Column j is d^deriv/dxi^deriv of basis function j; row i at (nu[i], xi[i]).
        Each row uses the exponential basis where nu >= ``NU_SWITCH``, else the
        Krylov-Duncan series.
    """
    return basis_derivatives(nu, xi, (deriv,))[:, 0, :]


def basis_derivatives(nu, xi, orders=(0, 1, 2, 3)) -> np.ndarray:
    """Several xi-derivatives of the basis functions at once (each as :func:`basis`).

    Returns
    -------
    ndarray, shape (p, len(orders), 4)
        ``[:, k, j]``: d^orders[k]/dxi^orders[k] of basis function j.
    """
    xi = np.atleast_1d(np.asarray(xi, dtype=float))
    if np.ndim(nu) == 0:  # one frequency: scalar powers (numpy's array power rounds differently)
        nu = float(nu)
        return (_exponential_basis if nu >= NU_SWITCH else _krylov_duncan_basis)(nu, xi, orders)
    nu, xi = np.broadcast_arrays(np.asarray(nu, dtype=float), xi)
    exponential = nu >= NU_SWITCH
    if exponential.all():
        return _exponential_basis(nu, xi, orders)
    if not exponential.any():
        return _krylov_duncan_basis(nu, xi, orders)
    out = np.empty(xi.shape + (len(orders), 4))
    out[exponential] = _exponential_basis(nu[exponential], xi[exponential], orders)
    out[~exponential] = _krylov_duncan_basis(nu[~exponential], xi[~exponential], orders)
    return out


def _exponential_basis(nu, xi: np.ndarray, orders) -> np.ndarray:
    """[cos nu xi, sin nu xi, exp(-nu xi), exp(-nu (1 - xi))] and xi-derivatives, (p, k, 4)."""
    z = nu * xi
    c, s = np.cos(z), np.sin(z)
    e0, e1 = np.exp(-z), np.exp(-nu * (1.0 - xi))
    out = np.empty((xi.size, len(orders), 4))
    for k, deriv in enumerate(orders):
        # d/dxi cos = -nu sin, sin -> nu cos, exp(-nu xi) -> -nu, exp(-nu(1-xi)) -> +nu
        trig = [(c, s), (-s, c), (-c, -s), (s, -c)][deriv % 4]
        f = nu ** deriv
        out[:, k] = np.column_stack([f * trig[0], f * trig[1], f * (-1) ** deriv * e0, f * e1])
    return out


def _krylov_duncan_basis(nu, xi: np.ndarray, orders) -> np.ndarray:
    """psi_j(xi) = sum_n nu^(4n) xi^(4n+j) / (4n+j)! and xi-derivatives, (p, k, 4).

    d/dxi psi_j = psi_{j-1} and d/dxi psi_0 = nu^4 psi_3: so the d-th derivative of
    psi_j is nu^{4 ceil((d-j)/4)} times psi_{(j-d) mod 4}."""
    n = np.arange(_N_SERIES)
    nu4 = nu ** 4
    nu4n = (nu4 ** n)[None, :] if np.ndim(nu4) == 0 else nu4[:, None] ** n[None, :]
    psi = [(nu4n * xi[:, None] ** (4 * n[None, :] + r) / _SERIES_FACT[:, r][None, :]).sum(axis=1)
           for r in range(4)]
    out = np.empty((xi.size, len(orders), 4))
    for k, deriv in enumerate(orders):
        for j in range(4):
            jj = j - deriv
            lift = 0
            while jj < 0:
                jj += 4
                lift += 1
            out[:, k, j] = nu4 ** lift * psi[jj]
    return out


def _end_values(nu: float) -> np.ndarray:
    """V[d, e, j]: d-th xi-derivative (d = 0..3) of basis function j at end e
    (xi = 0, 1); the closed form of :func:`basis` at the ends, for the hot path."""
    V = np.empty((4, 2, 4))
    if nu >= NU_SWITCH:
        c, s, E = np.cos(nu), np.sin(nu), np.exp(-nu)
        trig0 = [(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)]
        trig1 = [(c, s), (-s, c), (-c, -s), (s, -c)]
        for d in range(4):
            f = nu**d
            sg = (-1) ** d
            V[d, 0] = (f * trig0[d][0], f * trig0[d][1], f * sg, f * E)
            V[d, 1] = (f * trig1[d][0], f * trig1[d][1], f * sg * E, f)
        return V
    nu4 = nu**4
    S = (nu4 ** np.arange(_N_SERIES)[:, None] / _SERIES_FACT).sum(axis=0)  # psi_r(1), r = 0..3
    for d in range(4):
        for j in range(4):
            jj, lift = (j - d) % 4, (1 if j < d else 0)
            f = nu4**lift
            V[d, 0, j] = f if jj == 0 else 0.0
            V[d, 1, j] = f * S[jj]
    return V


def _end_matrices(nu: float) -> tuple[np.ndarray, np.ndarray]:
    """Dimensionless end relations: u_hat = B c, f_hat = F c.

    u_hat = [v(0), L v'(0), v(L), L v'(L)];
    f_hat = [L^3/EI f_0, L^2/EI m_0, L^3/EI f_L, L^2/EI m_L].
    """
    V = _end_values(nu)
    B = np.array([V[0, 0], V[1, 0], V[0, 1], V[1, 1]])
    F = np.array([V[3, 0], -V[2, 0], -V[3, 1], V[2, 1]])
    return B, F


def dynamic_stiffness(omega: float, L: float, m: float, EI: float) -> np.ndarray:
    """Exact dynamic stiffness of the member, shape (4, 4), acting on
    ``[v(0) m, v'(0) rad, v(L) m, v'(L) rad]`` -> ``[N, N m, N, N m]``.

    Singular at the clamped-clamped natural frequencies (poles of D).
    """
    B, F = _end_matrices(float(nu_of(omega, L, m, EI)))
    D_hat = np.linalg.solve(B.T, F.T).T  # F B^-1
    S = np.array([1.0, L, 1.0, L])
    D = (EI / L**3) * (S[:, None] * D_hat * S[None, :])
    return 0.5 * (D + D.T)


#: Above this condition number of B, near a clamped-clamped frequency, the closed form
#: of the member stiffness is used where its own rounding bound is smaller.
CLOSED_FORM_KAPPA = 1e3
_EPS = float(np.finfo(float).eps)


def closed_form_stiffness_hat(nu: float) -> tuple[np.ndarray, float]:
    """(D_hat, kappa): F B^-1 in closed form (the classical Euler-Bernoulli dynamic
    stiffness, Delta = 1 - cos nu cosh nu), for 1 <= nu <= 40, and the factor kappa by
    which the rounding of each entry exceeds eps times its magnitude: 3 per product and
    the cancellation (|a| + |b|) / |a + b| of each sum in a numerator, plus
    (1 + 3 |cos nu cosh nu|) / |Delta| of the denominator (not cond(B), whose growth near
    a pole is not the entries' error)."""
    c, sn, C, S = np.cos(nu), np.sin(nu), np.cosh(nu), np.sinh(nu)
    d = 1.0 - c * C

    def term(a, b):  # (a + b, its cancellation factor)
        t = a + b
        return t, (abs(a) + abs(b)) / abs(t) if t != 0.0 else np.inf

    n11, f11 = term(c * S, sn * C)
    n22, f22 = term(sn * C, -c * S)
    n13, f13 = term(S, sn)
    n14, f14 = term(C, -c)
    n24, f24 = term(S, -sn)
    k11, k12, k13 = nu**3 * n11 / d, nu**2 * sn * S / d, nu**3 * n13 / d
    k14, k22, k24 = nu**2 * n14 / d, nu * n22 / d, nu * n24 / d
    D = np.array([[k11, k12, -k13, k14], [k12, k22, -k14, k24],
                  [-k13, -k14, k11, -k12], [k14, k24, -k12, k22]])
    kappa = 3.0 * max(f11, f22, f13, f14, f24) + (1.0 + 3.0 * abs(c * C)) / abs(d) + 8.0
    return D, float(kappa)


def member_stiffness(omega: float, L: float, m: float, EI: float, split: bool = False) -> tuple[np.ndarray, float]:
    """(D, kappa): the member's dynamic stiffness, :func:`dynamic_stiffness` on
    [v(0), v'(0), v(L), v'(L)] or (``split``) ``split_stiffness_hat`` in physical units on
    [v(0), v'(0), w, d], and the 1-norm condition number of the solve that formed it (1 for
    the power series): the factor by which its rounding exceeds eps times its entries."""
    nu = float(nu_of(omega, L, m, EI))
    S = np.array([1.0, L, 1.0, L])
    if split and nu < NU_SWITCH:
        return (EI / L**3) * (S[:, None] * split_stiffness_hat(nu) * S[None, :]), 1.0
    B, F = _end_matrices(nu)
    D_hat = np.linalg.solve(B.T, F.T).T  # F B^-1, as in dynamic_stiffness
    kappa = float(np.linalg.cond(B, 1))
    if not split and kappa > CLOSED_FORM_KAPPA and 1.0 <= nu <= 40.0:
        Dc, kc = closed_form_stiffness_hat(nu)
        if kc < kappa:
            D_hat, kappa = Dc, kc
    if split:
        D_hat = P_HAT.T @ D_hat @ P_HAT
    D = (EI / L**3) * (S[:, None] * D_hat * S[None, :])
    return 0.5 * (D + D.T), kappa


def clamped_count(omega: float, L: float, m: float, EI: float) -> int:
    """Number of clamped-clamped natural frequencies of the member below omega
    (J_m of the Wittrick-Williams algorithm):
    J_m = i - (1 - (-1)^i sgn(1 - cos nu cosh nu)) / 2, i = floor(nu / pi)."""
    nu = float(nu_of(omega, L, m, EI))
    if nu < 4.0:
        # below the first clamped-clamped root (nu = 4.730); 1/cosh nu - cos nu ~ nu^4/6
        # is lost to rounding for nu < 1e-4, where the formula gave -1
        return 0
    i = int(np.floor(nu / np.pi))
    sg = np.sign(1.0 / np.cosh(nu) - np.cos(nu)) if nu < 700 else np.sign(-np.cos(nu))
    return int(i - (1 - (-1) ** i * sg) // 2)


def end_to_coefficients(omega: float, L: float, m: float, EI: float, u_end) -> np.ndarray:
    """Basis coefficients c (4,) of the member shape for end displacements
    ``u_end = [v(0), v'(0), v(L), v'(L)]`` (m, rad)."""
    B, _ = _end_matrices(float(nu_of(omega, L, m, EI)))
    u = np.asarray(u_end, dtype=float) * np.array([1.0, L, 1.0, L])
    return np.linalg.solve(B, u)


def evaluate(omega: float, L: float, m: float, EI: float, coeffs, x, deriv: int = 0) -> np.ndarray:
    """d^deriv v / dx^deriv at positions x (m), shape (p,), for basis coefficients ``coeffs``."""
    nu = float(nu_of(omega, L, m, EI))
    xi = np.asarray(x, dtype=float) / L
    return basis(nu, xi, deriv) @ np.asarray(coeffs) / L**deriv


# -- the member on (rigid motion, deformation) coordinates -----------------------------------
#: P_HAT maps [v(0), L v'(0), w, L d] to u_hat = [v(0), L v'(0), v(L), L v'(L)], with
#: w = v(L) - v(0) - L v'(0) the tip deflection and d = v'(L) - v'(0) the slope change
#: relative to the tangent at x = 0 (the member's rigid motion is the first pair).
P_HAT = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [1.0, 1.0, 1.0, 0.0], [0.0, 1.0, 0.0, 1.0]])
P_INV = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0], [-1.0, -1.0, 1.0, 0.0], [0.0, -1.0, 0.0, 1.0]])
_N_SPLIT = 14  # series terms in t = nu^4 below NU_SWITCH: (16 / 500)^14 ~ 1e-21


def _split_series(n_terms: int = _N_SPLIT) -> np.ndarray:
    """C[k] (4, 4) with P_HAT^T D_hat(nu) P_HAT = sum_k C[k] nu^(4k), exact rationals rounded once.

    From the Krylov-Duncan series of :func:`basis` (every end value a power series in
    t = nu^4 with rational coefficients): D_hat = F B^-1 expanded as a matrix power
    series in Fraction arithmetic.  C[0] is the static (Hermite) stiffness, whose
    rigid-motion rows and columns are exactly zero; -C[1] the consistent mass.  The
    series converges up to the first clamped-clamped root (nu = 4.73, t = 500).
    """

    def zeros():
        return [[[Fr(0)] * 4 for _ in range(4)] for _ in range(n_terms)]

    def end_value(d, e, j):  # series coefficients of V[d, e, j](t)
        r, lift = (j - d) % 4, (1 if j < d else 0)
        out = [Fr(0)] * n_terms
        for n in range(n_terms - lift):
            if e == 0:
                out[lift] = Fr(1) if r == 0 else Fr(0)
                break
            out[n + lift] = Fr(1, factorial(4 * n + r))
        return out

    B, F = zeros(), zeros()
    rows_b = [(0, 0, 1), (1, 0, 1), (0, 1, 1), (1, 1, 1)]
    rows_f = [(3, 0, 1), (2, 0, -1), (3, 1, -1), (2, 1, 1)]
    for i, ((db, eb, sb), (df, ef, sf)) in enumerate(zip(rows_b, rows_f)):
        for j in range(4):
            vb, vf = end_value(db, eb, j), end_value(df, ef, j)
            for k in range(n_terms):
                B[k][i][j] = sb * vb[k]
                F[k][i][j] = sf * vf[k]

    def mul(a, b):
        return [[sum(a[i][k] * b[k][j] for k in range(4)) for j in range(4)] for i in range(4)]

    def inv(a):
        m = [row[:] + [Fr(int(i == j)) for j in range(4)] for i, row in enumerate(a)]
        for c in range(4):
            p = next(r for r in range(c, 4) if m[r][c] != 0)
            m[c], m[p] = m[p], m[c]
            piv = m[c][c]
            m[c] = [v / piv for v in m[c]]
            for r in range(4):
                if r != c and m[r][c] != 0:
                    f = m[r][c]
                    m[r] = [v - f * w for v, w in zip(m[r], m[c])]
        return [row[4:] for row in m]

    x0 = inv(B[0])
    X = [x0]
    for n in range(1, n_terms):
        acc = [[Fr(0)] * 4 for _ in range(4)]
        for k in range(1, n + 1):
            t = mul(B[k], X[n - k])
            acc = [[a + b for a, b in zip(ra, rb)] for ra, rb in zip(acc, t)]
        X.append([[-v for v in row] for row in mul(x0, acc)])
    P = [[Fr(int(v)) for v in row] for row in P_HAT]
    PT = [list(r) for r in zip(*P)]
    out = np.empty((n_terms, 4, 4))
    for n in range(n_terms):
        Dn = [[Fr(0)] * 4 for _ in range(4)]
        for k in range(n + 1):
            t = mul(F[k], X[n - k])
            Dn = [[a + b for a, b in zip(ra, rb)] for ra, rb in zip(Dn, t)]
        C = mul(PT, mul(Dn, P))
        out[n] = [[float(v) for v in row] for row in C]
    return out


@lru_cache(maxsize=1)
def split_series() -> np.ndarray:
    """C (14, 4, 4), computed once: P_HAT^T D_hat(nu) P_HAT = sum_k C[k] nu^(4k) below
    NU_SWITCH; C[0] is the static (Hermite) stiffness, -C[1] the consistent mass."""
    return _split_series()


def split_stiffness_hat(nu: float) -> np.ndarray:
    """Dimensionless dynamic stiffness on ``[v(0), L v'(0), w, L d]`` (see :data:`P_HAT`),
    shape (4, 4), symmetric: ``P_HAT^T D_hat P_HAT`` with ``D_hat`` as in :func:`dynamic_stiffness`.

    Below ``NU_SWITCH`` it is summed from its power series in nu^4, so that every block
    keeps its own relative accuracy: the rigid-motion block is O(nu^4) (the member's
    inertia) and is not lost against the O(1) elastic block however stiff the member.
    """
    if nu < NU_SWITCH:
        t = nu**4
        series = split_series()
        C = series[-1].copy()
        for Ck in series[-2::-1]:
            C = C * t + Ck
        return 0.5 * (C + C.T)
    B, F = _end_matrices(nu)
    D_hat = np.linalg.solve(B.T, F.T).T
    C = P_HAT.T @ D_hat @ P_HAT
    return 0.5 * (C + C.T)
