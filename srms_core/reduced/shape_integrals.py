"""Shape integrals of one link: the constant mass, momentum, tip and stiffness
integrals of its Ritz basis c = [1, x, phi_1..phi_n] (Section 6), computed once per
mode set, so that the kinetic and potential energies of Eq. 27 need no quadrature
during a simulation (exactly, by numpy.polynomial, for polynomial shapes).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.polynomial import Polynomial

__all__ = ["LinkIntegrals", "GAUSS_POINTS"]

#: Gauss-Legendre points for non-polynomial shapes (exact for degree <= 191).
GAUSS_POINTS = 96


@dataclass(frozen=True)
class LinkIntegrals:
    """Shape integrals of one link (basis c = [1, x, phi_1..phi_n]), computed once.

    Attributes
    ----------
    S : ndarray, shape (n+2, n+2)
        m int_0^L c_a c_b dx [kg, kg m, ...]: the link's mass distribution.
    R : ndarray, shape (n+2, n+2)
        Upper Cholesky factor, S = R^T R.
    first : ndarray, shape (n+2,)
        m int_0^L c_a dx (momentum).
    tip : ndarray, shape (n+2,)
        c_a(L) = [1, L, phi_k(L)] (the tip point).
    tip_slope : ndarray, shape (n,)
        phi_k'(L) (elastic rotation of the tip frame).
    K : ndarray, shape (n, n)
        EI int_0^L phi_k'' phi_l'' dx [N m per unit^2]: modal stiffness.
    D : ndarray, shape (n, n)
        int_0^L phi_k' phi_l' dx [1]: the tip's axial shortening is
        s(L) = 1/2 eta^T D eta (foreshortening of an inextensible link).
    """

    S: np.ndarray
    R: np.ndarray
    first: np.ndarray
    tip: np.ndarray
    tip_slope: np.ndarray
    K: np.ndarray
    D: np.ndarray

    @classmethod
    def compute(cls, shapes, L: float, m: float, EI: float, quadrature: int | None = None) -> "LinkIntegrals":
        """Integrals of ``shapes`` on [0, L]: exact (numpy.polynomial) when every shape is a
        polynomial and ``quadrature`` is None, else Gauss-Legendre with ``quadrature``
        (default :data:`GAUSS_POINTS`) points."""
        n = len(shapes)
        if quadrature is None and all(s.poly is not None for s in shapes):
            basis = [Polynomial([1.0]), Polynomial([0.0, 1.0])] + [s.poly for s in shapes]
            S = np.empty((n + 2, n + 2))
            for a in range(n + 2):
                for b in range(a, n + 2):
                    S[a, b] = S[b, a] = m * _pint(basis[a] * basis[b], L)
            first = np.array([m * _pint(p, L) for p in basis])
            d2 = [s.poly.deriv(2) for s in shapes]
            K = np.array([[EI * _pint(d2[k] * d2[l], L) for l in range(n)] for k in range(n)])
            d1 = [s.poly.deriv(1) for s in shapes]
            D = np.array([[_pint(d1[k] * d1[l], L) for l in range(n)] for k in range(n)])
        else:
            xg, wg = np.polynomial.legendre.leggauss(quadrature or GAUSS_POINTS)
            x, w = 0.5 * L * (xg + 1.0), 0.5 * L * wg
            C = np.vstack([np.ones_like(x), x] + [s(x) for s in shapes])
            D2 = np.vstack([s(x, 2) for s in shapes])
            D1 = np.vstack([s(x, 1) for s in shapes])
            S = m * (C * w) @ C.T
            first = m * C @ w
            K = EI * (D2 * w) @ D2.T
            D = (D1 * w) @ D1.T
        tip = np.concatenate([[1.0, L], [float(s(np.array([L]))[0]) for s in shapes]])
        slope = np.array([float(s(np.array([L]), 1)[0]) for s in shapes])
        R = scipy.linalg.cholesky(S, lower=False)
        return cls(S, R, first, tip, slope, 0.5 * (K + K.T), 0.5 * (D + D.T))


def _pint(p: Polynomial, L: float) -> float:
    """int_0^L p(x) dx, exactly."""
    P = p.integ()
    return float(P(L) - P(0.0))
