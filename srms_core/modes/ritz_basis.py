"""The Ritz basis of the reduced model: the assumed tangent shapes of the links
(Section 6), w_i(x) = sum_k eta_ik phi_ik(x) with phi(0) = phi'(0) = 0 at the
link's root joint output (Section 6.3).

Three sources (:data:`SHAPE_SOURCES`, :func:`mode_basis`): polynomial fits of the
exact modes (Section 6.2), the exact modes' trigonometric/hyperbolic shapes
themselves, or the classical clamped-free beam functions (the assumed modes the
paper contrasts with, Section 6.1).  The Craig-Bampton component shapes are in
:mod:`srms_core.modes.craig_bampton`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.polynomial import Polynomial

from ..model.arm import ArmModel
from ..model.validation import choice, integer, number
from .shapes import compute_modes

__all__ = ["Shape", "ModeBasis", "mode_basis", "clamped_free_basis", "clamped_free_beta", "SHAPE_SOURCES"]

#: How the mode shapes of a basis are represented (see :func:`mode_basis`).
SHAPE_SOURCES = ("poly", "exact", "clamped-free")
#: Most shapes per link a basis takes: a bound on the input, the same as the simulator's
#: ``modes_per_link`` (srms_core.sim.simulator).
MAX_MODES_PER_LINK = 40


class Shape:
    """One tangent shape phi(x) of a link, w(0) = w'(0) = 0 [m per unit modal coordinate].

    Parameters
    ----------
    func : callable ``func(x, deriv) -> ndarray``, optional
        Evaluates d^deriv phi / dx^deriv at positions x (p,) [m].
    poly : numpy.polynomial.Polynomial, optional
        The shape as a polynomial in x [m] (then integrals are exact).
    label : str
    """

    def __init__(self, func=None, poly: Polynomial | None = None, label: str = ""):
        if (func is None) == (poly is None):
            raise ValueError("Shape needs exactly one of func or poly")
        self.poly = poly
        self._func = func
        self.label = label

    def __call__(self, x, deriv: int = 0) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if self.poly is not None:
            return self.poly.deriv(deriv)(x) if deriv else self.poly(x)
        return np.asarray(self._func(x, deriv), dtype=float)


@dataclass(frozen=True)
class ModeBasis:
    """The assumed shapes of both links for one mode set.

    Attributes
    ----------
    shapes : (tuple[Shape, ...], tuple[Shape, ...])
        Tangent shapes of link 1 and link 2 (n1 and n2 of them).
    labels : tuple[str, ...]
        One label per modal coordinate, link 1 first (``'link1.mode1'``...).
    omega_ref : ndarray, shape (k,)
        Frequencies [rad/s] of the system modes the shapes were taken from (exact
        modes) or of the shapes themselves (clamped-free); informative.
    source : str
        ``'poly'``, ``'exact'`` or ``'clamped-free'``.
    modes_at_deg : tuple of 3 floats
        Joint angles [deg] at which the mode set was computed.
    locked, base
        Brake states and base of the mode set's configuration.
    max_deviation : float
        Largest relative deviation of the polynomial fits (0 for exact shapes).
    """

    shapes: tuple
    labels: tuple
    omega_ref: np.ndarray
    source: str
    modes_at_deg: tuple = (90.0, 0.0, 0.0)
    locked: tuple = (True, True, True)
    base: str = "fixed"
    max_deviation: float = 0.0

    @property
    def n_per_link(self) -> tuple[int, int]:
        """Number of shapes on link 1 and link 2."""
        return len(self.shapes[0]), len(self.shapes[1])


def mode_basis(arm: ArmModel, modes_per_link: int = 1, source: str = "poly", tol: float = 1e-3,
               mode_set=None) -> ModeBasis:
    """Mode shapes of the exact modal analysis at the arm's configuration.

    Link i gets the tangent shapes (relative to its root joint output, Section 6.3)
    of the first ``modes_per_link`` exact modes of the full model.

    Parameters
    ----------
    arm : ArmModel
        Parameters and the configuration (angles, brakes, base) of the mode set.
    modes_per_link : int, 1..40
    source : {'poly', 'exact', 'clamped-free'}
        ``'poly'``: polynomial fits of the exact shapes with max relative deviation
        ``tol`` (Section 6.2); ``'exact'``: the trigonometric/hyperbolic shapes
        themselves; ``'clamped-free'``: clamped-free beam functions (assumed modes,
        independent of the configuration; ``tol`` unused).
    tol : float in (0, 1)
        Polynomial tolerance.
    mode_set : srms_core.modes.shapes.ModeSet, optional
        Precomputed exact modes at ``arm`` (at least ``modes_per_link`` of them).

    Returns
    -------
    ModeBasis
    """
    n = integer("modes_per_link", modes_per_link, 1, MAX_MODES_PER_LINK)
    choice("source", source, SHAPE_SOURCES)
    if source == "clamped-free":
        return clamped_free_basis(arm, n)
    number("tol", tol, 0.0, 1.0, low_open=True, high_open=True)
    if mode_set is None:
        mode_set = compute_modes(arm, n)
    if len(mode_set.omega) < n:
        raise ValueError(f"mode_set holds {len(mode_set.omega)} modes, modes_per_link={n} needs {n}")
    shapes, labels, dev = ([], []), [], 0.0
    for link in (1, 2):
        for m in range(n):
            label = f"link{link}.mode{m + 1}"
            if source == "poly":
                p, d = mode_set.poly(m, link, tol)
                dev = max(dev, float(d))
                shapes[link - 1].append(Shape(poly=p, label=label))
            else:
                shapes[link - 1].append(Shape(func=_tangent_func(mode_set, m, link), label=label))
            labels.append(label)
    return ModeBasis(tuple(map(tuple, shapes)), tuple(labels), np.array(mode_set.omega[:n], dtype=float),
                     source, tuple(arm.theta_deg), tuple(arm.locked), arm.base, dev)


def _tangent_func(ms, m, link):
    return lambda x, deriv=0: ms.tangent_shape(m, link, np.atleast_1d(x), deriv)


def clamped_free_beta(n: int) -> np.ndarray:
    """First n roots beta_r of cos(beta) cosh(beta) = -1 (clamped-free beam), shape (n,)."""
    from scipy.optimize import brentq
    f = lambda b: math.cos(b) + 1.0 / math.cosh(b)  # same roots, bounded
    out = []
    for r in range(1, n + 1):
        guess = (r - 0.5) * math.pi
        out.append(brentq(f, guess - 1.0, guess + 1.0, xtol=1e-15, rtol=1e-15))
    return np.array(out)


def _clamped_free_func(L: float, beta: float):
    """Clamped-free beam function phi(x) = cosh - cos - sigma (sinh - sin) of beta x / L,
    normalised to phi(L) = 2 (its classical value), in the overflow-free form
    ((1 - sigma)/2) e^{b xi} + ((1 + sigma)/2) e^{-b xi} - cos(b xi) + sigma sin(b xi)."""
    b = beta
    den = math.sinh(b) + math.sin(b)
    one_minus_sigma = (math.sin(b) - math.cos(b) - math.exp(-b)) / den
    sigma = 1.0 - one_minus_sigma
    # e^{b xi} / den evaluated as e^{b (xi - 1)} * (e^b / den) without overflow
    eb_over_den = 2.0 / (1.0 - math.exp(-2.0 * b) + 2.0 * math.sin(b) * math.exp(-b))

    def func(x, deriv=0):
        xi = np.asarray(x, dtype=float) / L
        k = (b / L) ** deriv
        grow = 0.5 * math.sin(b) - 0.5 * math.cos(b) - 0.5 * math.exp(-b)
        # (1 - sigma)/2 e^{b xi} = grow * e^{b(xi-1)} * eb_over_den
        t1 = grow * eb_over_den * np.exp(b * (xi - 1.0))
        t2 = 0.5 * (1.0 + sigma) * np.exp(-b * xi) * (-1.0) ** deriv
        c, s = np.cos(b * xi), np.sin(b * xi)
        # derivatives of -cos and +sigma sin cycle with period 4
        trig = [(-c + sigma * s), (s + sigma * c), (c - sigma * s), (-s - sigma * c)][deriv % 4]
        return k * (t1 + t2 + trig)

    return func


def clamped_free_basis(arm: ArmModel, n_per_link: int) -> ModeBasis:
    """Assumed-modes basis: the first n clamped-free beam functions of each link
    (the classical choice the paper contrasts with, Section 6.1), phi(L) = 2.

    Parameters
    ----------
    arm : ArmModel
    n_per_link : int, 1..40

    Returns
    -------
    ModeBasis (source ``'clamped-free'``); ``omega_ref`` holds the clamped-free
    frequencies of link 1 then link 2 [rad/s].
    """
    n = integer("n_per_link", n_per_link, 1, MAX_MODES_PER_LINK)
    beta = clamped_free_beta(n)
    shapes, labels, om = ([], []), [], []
    for link, (L, m, EI) in ((1, (arm.L1, arm.m1, arm.EI1)), (2, (arm.L2, arm.m2, arm.EI2))):
        for r in range(n):
            label = f"link{link}.cf{r + 1}"
            shapes[link - 1].append(Shape(func=_clamped_free_func(L, float(beta[r])), label=label))
            labels.append(label)
            om.append((beta[r] / L) ** 2 * math.sqrt(EI / m))
    return ModeBasis(tuple(map(tuple, shapes)), tuple(labels), np.array(om), "clamped-free",
                     tuple(arm.theta_deg), tuple(arm.locked), arm.base, 0.0)
