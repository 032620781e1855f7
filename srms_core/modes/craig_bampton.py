"""Component shapes of one link for the reduced dynamics: a Craig-Bampton basis
with static correction, in the link's tangent frame (Section 6.3).

In the tangent frame a link is clamped at its root joint's output (w(0) = w'(0)
= 0); what deforms it are the loads at its tip (the force and moment that the
bodies beyond it exert: joint torques, the payload's inertia) and the inertia of
its own mass.  A basis that spans these loads quasi-statically and the link's
own vibration below a cut-off frequency is (Craig and Bampton, AIAA J. 6 (1968)
1313, with the residual static correction of the truncated modes):

1. **constraint shapes**: the static deflection under a unit tip displacement and
   a unit tip rotation (the Hermite cubics; they carry the tip-force and
   tip-moment interface loads exactly);
2. **fixed-interface modes**: the link's own clamped-clamped modes (tip held)
   below ``max_frequency``;
3. **residual static correction**: the clamped-clamped static deflection under
   the link's rigid-body inertia loads, uniform (translation) and linear
   (rotation about the root), minus their share in the kept fixed-interface
   modes: the quasi-static deflection of every fixed-interface mode above the
   cut-off.

Every shape has w(0) = w'(0) = 0; the constraint shapes are normalised by their
tip value (1 m, 1 rad), the others to a largest deflection of 1 m.  For the
shipped data set the lightest fixed-interface mode lies at 396 rad/s (link 2),
so below that cut-off each link carries the 4 polynomial shapes of degree <= 5.
"""
from __future__ import annotations

import math

import numpy as np
from numpy.polynomial import Polynomial

from ..model.arm import ArmModel
from ..model.validation import number
from .ritz_basis import ModeBasis, Shape

__all__ = ["constraint_shapes", "fixed_interface_beta", "fixed_interface_modes", "residual_shapes",
           "craig_bampton_basis", "DEFAULT_MAX_FREQUENCY"]

#: Default cut-off [rad/s] of the kept dynamics (fixed-interface modes, resolved band):
#: above the slew dynamics and the shoulder-rotor mode of the shipped data set
#: (0.17-1.1 rad/s and 23.1 rad/s), below its joint-spring modes (60-99 rad/s, kept
#: quasi-static: resolving them once a brake or a step excites them costs 10x the
#: steps; ``max_frequency=150`` puts the cut-off in the gap below 233 rad/s).
DEFAULT_MAX_FREQUENCY = 30.0


def constraint_shapes(L: float) -> list[Shape]:
    """Static shapes of a root-clamped link of length L [m] under a unit tip
    displacement (w(L) = 1, w'(L) = 0) and a unit tip rotation (w(L) = 0, w'(L) = 1)."""
    xi = Polynomial([0.0, 1.0 / L])
    disp = 3.0 * xi**2 - 2.0 * xi**3
    rot = L * (xi**3 - xi**2)
    return [Shape(poly=disp, label="tip_deflection"), Shape(poly=rot, label="tip_rotation")]


def fixed_interface_beta(n: int) -> np.ndarray:
    """First n roots of cos(beta) cosh(beta) = 1, beta > 0 (clamped-clamped beam), shape (n,).

    Newton's method on cos b - 1/cosh b (the same roots, bounded) from (r + 1/2) pi,
    where the slope is -+1 and the root lies within 2 exp(-(r + 1/2) pi): quadratic
    convergence, at most 4 iterations for r <= 200.  Not scipy.optimize.brentq (as
    before): importing scipy.optimize took 0.18 s of the CLI simulation's start-up
    (1.34 -> 1.16 s, best of 5), and nothing else on the simulation's path needs it."""
    out = []
    for r in range(1, n + 1):
        b = (r + 0.5) * math.pi
        for _ in range(50):
            f = math.cos(b) - 1.0 / math.cosh(b)
            df = -math.sin(b) + math.tanh(b) / math.cosh(b)
            step = f / df
            b -= step
            if abs(step) <= 4e-16 * b:
                break
        else:
            raise RuntimeError(f"fixed_interface_beta: root {r} did not converge")
        out.append(b)
    return np.array(out)


def _clamped_clamped_func(L: float, beta: float):
    """Clamped-clamped beam function of wavenumber beta / L, overflow-free:
    cosh - cos - sigma (sinh - sin) with sigma = (cosh b - cos b) / (sinh b - sin b),
    written with decaying exponentials, normalised to a largest value of 1."""
    b = beta
    # sigma - 1 = (e^-b - cos b + sin b) / (sinh b - sin b), accurate for large b
    den = math.sinh(b) - math.sin(b)
    s_minus_1 = (math.exp(-b) - math.cos(b) + math.sin(b)) / den
    sigma = 1.0 + s_minus_1

    def raw(x, deriv=0):
        xi = np.asarray(x, dtype=float) / L
        k = (b / L) ** deriv
        # cosh - sigma sinh = 1/2 [(1 - sigma) e^{b xi} + (1 + sigma) e^{-b xi}];
        # (1 - sigma) e^{b xi} = -s_minus_1 e^{b xi}, bounded since s_minus_1 ~ e^{-b}
        grow = -0.5 * s_minus_1 * np.exp(b * xi)
        decay = 0.5 * (1.0 + sigma) * np.exp(-b * xi) * (-1.0) ** deriv
        c, s = np.cos(b * xi), np.sin(b * xi)
        trig = [(-c + sigma * s), (s + sigma * c), (c - sigma * s), (-s - sigma * c)][deriv % 4]
        return k * (grow + decay + trig)

    xs = np.linspace(0.0, L, 2001)
    scale = 1.0 / np.max(np.abs(raw(xs)))
    return lambda x, deriv=0: scale * raw(x, deriv)


def fixed_interface_modes(L: float, m: float, EI: float, max_frequency: float) -> tuple[list[Shape], np.ndarray]:
    """Clamped-clamped modes of a link below ``max_frequency`` [rad/s].

    Returns
    -------
    (shapes, omega (k,) [rad/s])
    """
    c = math.sqrt(EI / m) / L**2
    n = 0
    while ((n + 1.5) * math.pi) ** 2 * c < max_frequency:
        n += 1
    n += 1                                     # one more candidate: keep only those below the cut-off
    beta = fixed_interface_beta(n)
    omega = beta**2 * c
    keep = omega < max_frequency
    shapes = [Shape(func=_clamped_clamped_func(L, float(b)), label=f"fixed_interface{r + 1}")
              for r, b in enumerate(beta[keep])]
    return shapes, omega[keep]


def _static_clamped_clamped(L: float, load: Polynomial) -> Polynomial:
    """Deflection of a clamped-clamped beam (EI = 1) under distributed load p(x):
    w'''' = p, w(0) = w'(0) = w(L) = w'(L) = 0."""
    w = load.integ(4)                           # particular solution, w(0)=w'(0)=w''(0)=w'''(0)=0
    # add c2 x^2 + c3 x^3 so that w(L) = w'(L) = 0
    A = np.array([[L**2, L**3], [2 * L, 3 * L**2]])
    c2, c3 = np.linalg.solve(A, [-w(L), -w.deriv()(L)])
    return w + Polynomial([0.0, 0.0, c2, c3])


def residual_shapes(L: float, m: float, kept: list[Shape]) -> list[Shape]:
    """Static correction of the truncated fixed-interface modes: the clamped-clamped
    deflections under a uniform and a linear (x / L) load, M-orthogonalised to the
    ``kept`` fixed-interface modes (mass m [kg/m]), normalised to a largest value 1."""
    out = []
    xs = np.linspace(0.0, L, 2001)
    xg, wg = np.polynomial.legendre.leggauss(96)
    x, w = 0.5 * L * (xg + 1.0), 0.5 * L * wg
    for label, load in (("inertia_uniform", Polynomial([1.0])), ("inertia_linear", Polynomial([0.0, 1.0 / L]))):
        p = _static_clamped_clamped(L, load)
        p = p / np.max(np.abs(p(xs)))
        if not kept:
            out.append(Shape(poly=p, label=label))
            continue
        phis = [(s, m * np.sum(w * s(x) * s(x))) for s in kept]
        coef = [m * np.sum(w * s(x) * p(x)) / g for s, g in phis]

        def func(xx, deriv=0, p=p, coef=coef):
            xx = np.asarray(xx, dtype=float)
            v = p.deriv(deriv)(xx) if deriv else p(xx)
            for (s, _), c in zip(phis, coef):
                v = v - c * s(xx, deriv)
            return v

        scale = 1.0 / np.max(np.abs(func(xs)))
        out.append(Shape(func=lambda xx, deriv=0, f=func, k=scale: k * f(xx, deriv), label=label))
    return out


def craig_bampton_basis(arm: ArmModel, max_frequency: float = DEFAULT_MAX_FREQUENCY,
                        residual: bool = True) -> ModeBasis:
    """The Craig-Bampton basis of both links (see the module docstring).

    Parameters
    ----------
    arm : ArmModel
        Link parameters (the configuration does not enter: the basis serves every
        brake state and joint angle).
    max_frequency : float > 0 [rad/s]
        Fixed-interface modes below it are kept, the others only quasi-statically.
    residual : bool
        Include the residual static correction (default True).

    Returns
    -------
    ModeBasis (source ``'craig-bampton'``); ``omega_ref`` holds the kept
    fixed-interface frequencies [rad/s], link 1 first.
    """
    max_frequency = number("max_frequency", max_frequency, 0.0, low_open=True, unit="rad/s")
    shapes, labels, omegas = ([], []), [], []
    for link, (L, m, EI) in ((1, (arm.L1, arm.m1, arm.EI1)), (2, (arm.L2, arm.m2, arm.EI2))):
        fi, om = fixed_interface_modes(L, m, EI, float(max_frequency))
        group = constraint_shapes(L) + fi + (residual_shapes(L, m, fi) if residual else [])
        for s in group:
            s.label = f"link{link}.{s.label}"
            labels.append(s.label)
        shapes[link - 1].extend(group)
        omegas.extend(om)
    return ModeBasis(tuple(map(tuple, shapes)), tuple(labels), np.array(omegas, dtype=float), "craig-bampton",
                     tuple(arm.theta_deg), tuple(arm.locked), arm.base, 0.0)
