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

from math import factorial

import numpy as np

__all__ = ["nu_of", "basis", "dynamic_stiffness", "clamped_count", "end_to_coefficients",
           "evaluate", "NU_SWITCH"]

#: Basis switch point (dimensionless frequency parameter nu = k L).
NU_SWITCH = 2.0
_N_SERIES = 12  # nu < 2: (4n+j)! grows fast; 12 terms reach 2^48/48! ~ 1e-47
# _SERIES_FACT[n, j] = (4n + j)!
_SERIES_FACT = np.array([[float(factorial(4 * n + j)) for j in range(4)] for n in range(_N_SERIES)])


def nu_of(omega, L, m, EI):
    """Dimensionless frequency parameter nu = k L with k^4 = omega^2 m / EI (Eq. 2)."""
    return L * np.sqrt(np.abs(omega)) * (m / EI) ** 0.25


def basis(nu: float, xi, deriv: int = 0) -> np.ndarray:
    """Basis functions and their xi-derivatives.

    Parameters
    ----------
    nu : float
        k L, dimensionless.
    xi : array_like, shape (p,)
        Positions x / L in [0, 1].
    deriv : int
        Order of the derivative with respect to xi (0..4).

    Returns
    -------
    ndarray, shape (p, 4)
        Column j is d^deriv/dxi^deriv of basis function j.
    """
    xi = np.atleast_1d(np.asarray(xi, dtype=float))
    if nu >= NU_SWITCH:
        z = nu * xi
        c, s = np.cos(z), np.sin(z)
        e0, e1 = np.exp(-z), np.exp(-nu * (1.0 - xi))
        # d/dxi cos = -nu sin, sin -> nu cos, exp(-nu xi) -> -nu, exp(-nu(1-xi)) -> +nu
        trig = [(c, s), (-s, c), (-c, -s), (s, -c)][deriv % 4]
        f = nu ** deriv
        return np.column_stack([f * trig[0], f * trig[1], f * (-1) ** deriv * e0, f * e1])
    # psi_j(xi) = sum_n nu^(4n) xi^(4n+j) / (4n+j)!, and d/dxi psi_j = psi_{j-1},
    # d/dxi psi_0 = nu^4 psi_3: so the d-th derivative of psi_j is nu^{4 ceil((d-j)/4)}
    # times psi_{(j-d) mod 4}.
    n = np.arange(_N_SERIES)
    out = np.empty((xi.size, 4))
    nu4 = nu ** 4
    for j in range(4):
        jj = j - deriv
        lift = 0
        while jj < 0:
            jj += 4
            lift += 1
        powers = 4 * n[None, :] + jj
        terms = (nu4 ** n)[None, :] * xi[:, None] ** powers / _SERIES_FACT[:, jj][None, :]
        out[:, j] = nu4 ** lift * terms.sum(axis=1)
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


def clamped_count(omega: float, L: float, m: float, EI: float) -> int:
    """Number of clamped-clamped natural frequencies of the member below omega
    (J_m of the Wittrick-Williams algorithm):
    J_m = i - (1 - (-1)^i sgn(1 - cos nu cosh nu)) / 2, i = floor(nu / pi)."""
    nu = float(nu_of(omega, L, m, EI))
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
