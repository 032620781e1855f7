"""Mode shapes (Section 3), Link-1 correction (Section 6.4), generalised mass and
stiffness (Section 4, Table 4) and polynomial modes (Section 6.2).

A mode is the null vector q of the full model's dynamic stiffness at a natural
frequency, expanded into each link's exact shape.  Shapes are **mass-normalised**
(generalised mass 1: the kinetic energy of every body and link in the mode is
half the squared modal velocity), and signed so that the payload centre G
moves in +n3 (end-effector normal) direction; where that vanishes, the link-2 tip.

Shape families, for link i at x in [0, L_i] (m per unit modal coordinate):

- ``absolute``: v_i(x), the displacement along the undeformed link normal n_i in
  the inertial frame (link 1: the paper's W_1, which carries the Shuttle motion).
- ``paper``: the paper's W_i: W_1 = v_1; W_2 = v_2 - v_2(0) - psi_1(L1) x, the
  deflection in the tangent frame of link 1's tip (so W_2(0) = 0, Eq. 15, and
  W_2'(0) is the joint-2 deflection of Eq. 16).
- ``tangent``: w_i(x) = v_i(x) - v_i(0) - v_i'(0) x, the deflection relative to the
  tangent at the link's root joint output (w(0) = w'(0) = 0); the reduced model
  uses these, its joint angles carrying the joint deflections.
- :meth:`ModeSet.link1_corrected`: Section 6.4, link 1 relative to the Shuttle.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.polynomial import Polynomial
from numpy.polynomial import polynomial as P

from ..exact import beam
from ..exact.certify import TIME_LIMIT, Counter, domain_warnings
from ..exact.eigen import check_n_modes, full_roots, n_near_zero
from ..exact.system_matrix import FullModel
from ..model import validation
from ..model.arm import ArmModel

__all__ = ["ModeSet", "compute_modes", "poly_fit", "gauss_rule", "SHAPE_KINDS"]

SHAPE_KINDS = ("absolute", "paper", "tangent")
#: Gauss-Legendre points per link for the generalised mass and stiffness: at least this
#: many, exact to rounding for shapes up to nu = k L ~ 240 (measured: the integrals of
#: products of two shapes converge once the rule has about 0.6 nu points) ...
GAUSS_MIN_POINTS = 160
#: ... and above that GAUSS_POINTS_PER_NU * nu + 32, in steps of 32 (a margin over 0.6 nu).
GAUSS_POINTS_PER_NU = 0.75


@lru_cache(maxsize=16)
def _gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.polynomial.legendre.leggauss(n)


def gauss_rule(nu_max: float) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Legendre nodes and weights on [-1, 1], shape (n,) each, enough to integrate the
    product of two member shapes (or of their derivatives) of wavenumber up to ``nu_max``
    (= k L, dimensionless) to rounding: n = GAUSS_MIN_POINTS, or more for large nu_max."""
    n = max(GAUSS_MIN_POINTS, 32 * math.ceil((GAUSS_POINTS_PER_NU * nu_max + 32) / 32))
    return _gauss_legendre(n)


@dataclass(frozen=True)
class _Mode:
    omega: float
    q: np.ndarray          # (ndof,) physical coordinates, mass-normalised
    coeffs: tuple          # basis coefficients of link 1 and link 2, each (4,)
    ends: tuple            # [v(0), v'(0), v(L), v'(L)] of link 1 and link 2


class ModeSet:
    """The first n flexible modes of the full model at one configuration.

    Attributes
    ----------
    arm : ArmModel
    omega : ndarray, shape (n,)
        Natural frequencies [rad/s].
    near_zero : ndarray, shape (k,)
        Near-zero (mechanism, rigid-body) frequencies [rad/s], not included.
    count_checked : bool
        Frequencies certified (as :class:`srms_core.exact.eigen.Spectrum`), every root refined
        (an unrefined one, e.g. a multiple root, leaves its shape undetermined) and the
        shapes orthogonal to 1e-8 (set by :func:`compute_modes`).
    warnings : tuple of str
        What was not certified, and why.
    """

    def __init__(self, arm: ArmModel, modes: list, near_zero: np.ndarray, fm: FullModel):
        self.arm = arm
        self._modes = modes
        self._fm = fm
        self.omega = np.array([m.omega for m in modes])
        self.near_zero = near_zero
        self.count_checked = False
        self.warnings: tuple = ()

    def __len__(self):
        return len(self._modes)

    def _link(self, link: int):
        validation.integer("link", link, 1, 2)
        a = self.arm
        return (a.L1, a.m1, a.EI1) if link == 1 else (a.L2, a.m2, a.EI2)

    def _mode(self, m: int) -> _Mode:
        return self._modes[validation.integer("mode index", m, 0, len(self._modes) - 1)]

    def q(self, m: int) -> np.ndarray:
        """Independent coordinates of mode m (see :mod:`srms_core.exact.system_matrix`), shape (ndof,)."""
        return self._mode(m).q.copy()

    def link_shape(self, m: int, link: int, x, deriv: int = 0, kind: str = "absolute") -> np.ndarray:
        """Shape of link ``link`` in mode ``m`` at positions x (m), d^deriv/dx^deriv.

        Parameters
        ----------
        m : int
            Mode index, 0-based.
        link : {1, 2}
        x : array_like, shape (p,)
            Positions along the link from its root joint [m].
        deriv : int, 0..4
        kind : {'absolute', 'paper', 'tangent'}
            See the module docstring.

        Returns
        -------
        ndarray, shape (p,)
        """
        validation.choice("kind", kind, SHAPE_KINDS)
        md = self._mode(m)
        L, mb, EI = self._link(link)
        x = np.atleast_1d(np.asarray(x, dtype=float))
        v = beam.evaluate(md.omega, L, mb, EI, md.coeffs[link - 1], x, deriv)
        if kind == "absolute" or (kind == "paper" and link == 1):
            return v
        if kind == "paper":
            v0, slope = md.ends[1][0], md.ends[0][3]  # v2(0); psi1(L1)
        else:
            v0, slope = md.ends[link - 1][0], md.ends[link - 1][1]
        return v - _line(v0, slope, x, deriv)

    def tangent_shape(self, m: int, link: int, x, deriv: int = 0) -> np.ndarray:
        """Deflection of the link relative to the tangent at its root, w(0) = w'(0) = 0
        [m per unit modal coordinate], shape (p,)."""
        return self.link_shape(m, link, x, deriv, kind="tangent")

    def joint_deflection(self, m: int) -> np.ndarray:
        """Relative joint rotations r1, r2, r3 of mode m (rad per unit modal coordinate);
        r1 is the paper's Delta_theta_1 (Eq. 5), r3 its Delta_theta_3 (Eq. 11)."""
        return self._fm.maps.joints @ self._mode(m).q

    def shuttle_motion(self, m: int) -> np.ndarray:
        """(X, Y, phi_S) of the Shuttle centre of mass in mode m (zeros for a fixed base)."""
        return self._fm.maps.shuttle @ self._mode(m).q

    def payload_motion(self, m: int) -> np.ndarray:
        """(u_G x, u_G y, phi_P): payload centre displacement [m] and rotation [rad] in mode m."""
        return self._fm.maps.payload @ self._mode(m).q

    def axial_translation(self, m: int) -> np.ndarray:
        """(s1, s2): rigid translation of each inextensible link along its axis [m] in mode m."""
        return self._fm.maps.axial @ self._mode(m).q

    def o3_translation(self, m: int) -> np.ndarray:
        """Displacement (x, y) of the wrist joint O3 [m] in mode m."""
        return self._fm.maps.o3 @ self._mode(m).q

    def link1_corrected(self, m: int, x, deriv: int = 0) -> np.ndarray:
        """Section 6.4: link 1's deflection relative to the Shuttle,
        W1_corr(x) = W1(x) - W1(0) - phi_S x, with phi_S = W1'(0) - Delta_theta1 the
        Shuttle's modal rotation (Eq. 5: Delta_theta1 = EI1 W1''(0) / lambda1).

        The paper prints W1 - W1(0) + Delta_theta1 x; subtracting the rigid rotation
        of the Shuttle frame, W1'(0) - Delta_theta1, is what "relative to the Shuttle"
        requires (the two agree where W1'(0) = 0). For an unlocked joint 1 the
        Delta_theta1 term is waived (Section 6.4), which leaves the tangent shape.
        """
        md = self._mode(m)
        x = np.atleast_1d(np.asarray(x, dtype=float))
        L, mb, EI = self._link(1)
        v = beam.evaluate(md.omega, L, mb, EI, md.coeffs[0], x, deriv)
        dtheta1 = self.joint_deflection(m)[0] if self.arm.locked[0] else 0.0
        return v - _line(md.ends[0][0], md.ends[0][1] - dtheta1, x, deriv)

    # -- Section 4: orthogonality -------------------------------------------------
    def generalized_matrices(self, n: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Generalised mass and stiffness matrices of the first n modes, each (n, n).

        M_mn = sum_links int m_b v_m v_n dx + q_m^T M_c q_n (axial link translation,
        Shuttle, payload, gear inertias); K_mn = sum_links int EI v_m'' v_n'' dx +
        q_m^T K_c q_n (joint springs). For exact modes M is the identity and K is
        diag(omega^2) up to rounding (the paper's Eq. 26 / Table 4). The integrals are
        Gauss-Legendre rules sized from the highest mode's wavenumber (:func:`gauss_rule`),
        exact to rounding for any number of modes.
        """
        n = len(self) if n is None else validation.integer("n", n, 1, len(self))
        Q = np.array([md.q for md in self._modes[:n]])
        M = Q @ self._fm.M_c @ Q.T
        K = Q @ self._fm.K_c @ Q.T
        for link in (1, 2):
            L, mb, EI = self._link(link)
            gl_x, gl_w = gauss_rule(float(beam.nu_of(self._modes[n - 1].omega, L, mb, EI)))
            x = 0.5 * L * (gl_x + 1.0)
            w = 0.5 * L * gl_w
            V = np.array([self.link_shape(i, link, x) for i in range(n)])
            C = np.array([self.link_shape(i, link, x, 2) for i in range(n)])
            M += mb * (V * w) @ V.T
            K += EI * (C * w) @ C.T
        return M, K

    def orthogonality(self, n: int | None = None) -> float:
        """max_{m != n} |M_mn| / sqrt(M_mm M_nn) of the generalised mass matrix."""
        M, _ = self.generalized_matrices(n)
        d = np.sqrt(np.diag(M))
        R = np.abs(M) / np.outer(d, d)
        np.fill_diagonal(R, 0.0)
        return float(R.max())

    # -- Section 6.2: polynomial modes ---------------------------------------------
    def poly(self, m: int, link: int, tol: float = 1e-3, kind: str = "tangent",
             max_degree: int = 24) -> tuple[Polynomial, float]:
        """Lowest-degree polynomial W_app(x) = sum_n a_n x^n of a link shape meeting
        max |W_app - W| <= tol * max |W| on [0, L] (Section 6.2).

        The tangent shape has w(0) = w'(0) = 0, so its fit starts at x^2; the other
        kinds start at x^1 (paper) or x^0 (absolute).

        Returns
        -------
        (numpy.polynomial.Polynomial in x [m], achieved max relative deviation)
        """
        L = self._link(link)[0]
        x = L * 0.5 * (1 - np.cos(np.linspace(0.0, np.pi, 801)))  # Chebyshev-spaced
        y = self.link_shape(m, link, x, kind=kind)
        start = {"tangent": 2, "paper": 1 if link == 2 else 0, "absolute": 0}[kind]
        return poly_fit(x, y, tol, start, max_degree)


def _line(v0, slope, x, deriv):
    if deriv == 0:
        return v0 + slope * x
    if deriv == 1:
        return np.full_like(x, slope)
    return np.zeros_like(x)


def poly_fit(x, y, tol: float = 1e-3, min_power: int = 0, max_degree: int = 24) -> tuple[Polynomial, float]:
    """Least-squares fit with powers min_power..N of x, raising N until the max
    relative deviation max|fit - y| / max|y| is <= tol.

    Parameters
    ----------
    x, y : array_like, shape (p,)
    tol : float
        Allowed max relative deviation, in (0, 1).
    min_power : int
        Lowest power kept (2 for shapes with w(0) = w'(0) = 0).

    Returns
    -------
    (Polynomial, float) : the fit in x and the deviation achieved.
    """
    tol = validation.number("tolerance", tol, 0.0, 1.0, low_open=True, high_open=True)
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    scale_x = np.max(np.abs(x)) or 1.0
    ymax = np.max(np.abs(y)) or 1.0
    xi = x / scale_x
    best = None
    for N in range(max(min_power, 1), max_degree + 1):
        V = P.polyvander(xi, N)[:, min_power:]
        c, *_ = np.linalg.lstsq(V, y, rcond=None)
        dev = float(np.max(np.abs(V @ c - y)) / ymax)
        best = (N, c, dev)
        if dev <= tol:
            break
    N, c, dev = best
    full = np.zeros(N + 1)
    full[min_power:] = c / scale_x ** np.arange(min_power, N + 1)
    return Polynomial(full), dev


def compute_modes(arm: ArmModel, n_modes: int = 3, time_limit: float = TIME_LIMIT) -> ModeSet:
    """Exact flexible modes of the full model at the arm's configuration.

    Parameters
    ----------
    arm : ArmModel
        Parameters and configuration (the modes are those of its brakes, base and angles).
    n_modes : int
        How many flexible modes, at most :data:`srms_core.exact.eigen.MAX_MODES` (200).
    time_limit : float
        Bound on the computation of frequencies and shapes [s].

    Returns
    -------
    ModeSet
        With ``count_checked`` (frequencies certified and refined, parameters in the
        declared domain, orthogonality <= 1e-8) and ``warnings`` saying what failed.
    """
    n_modes = check_n_modes(n_modes)
    counter = Counter(arm, time_limit=time_limit)
    fm = counter.fm
    k = n_near_zero(arm)
    with np.errstate(all="ignore"), counter.linalg_errors():
        roots, _, notes = full_roots(arm, k + n_modes, fm, n_coarse=k, counter=counter)
        # each null vector on the coordinate variant whose count certified its frequency
        modes = [_null_mode(fm, w, counter.null_vector(w)[0]) for w in roots[k:]]
        ms = ModeSet(arm, modes, roots[:k], fm)
        ms.warnings = tuple(domain_warnings(arm) + counter.cert.messages() + notes + _shape_warnings(ms))
    ms.count_checked = not ms.warnings
    return ms


#: Largest normalised off-diagonal generalised mass of a certified mode set.
ORTHOGONALITY_TOL = 1e-8


def _shape_warnings(ms: ModeSet) -> list[str]:
    """Orthogonality of the modes (generalised mass) and finiteness of the shapes."""
    if not all(np.all(np.isfinite(md.q)) for md in ms._modes):
        return ["a mode shape is not finite: mode shapes are not certified"]
    ortho = ms.orthogonality()
    if not ortho <= ORTHOGONALITY_TOL:
        return [f"orthogonality of the mode shapes is {ortho:.2e} (> {ORTHOGONALITY_TOL:g}): "
                "mode shapes are not certified"]
    return []


def _null_mode(fm: FullModel, omega: float, q: np.ndarray | None = None) -> _Mode:
    """Mode at a natural frequency: null vector of D(omega) (Section 3), normalised;
    ``q`` (on the documented coordinates) if already known."""
    if q is None:
        lam, vec = np.linalg.eigh(fm.matrix(omega))
        q = fm.unscale(vec[:, np.argmin(np.abs(lam))], omega)
    arm = fm.arm
    links = ((arm.L1, arm.m1, arm.EI1), (arm.L2, arm.m2, arm.EI2))
    ends = [fm.maps.beam1 @ q, fm.maps.beam2 @ q]
    coeffs = [beam.end_to_coefficients(omega, *p, e) for p, e in zip(links, ends)]
    # generalised mass of this mode
    mass = q @ fm.M_c @ q
    for (L, mb, EI), c in zip(links, coeffs):
        gl_x, gl_w = gauss_rule(float(beam.nu_of(omega, L, mb, EI)))
        x = 0.5 * L * (gl_x + 1.0)
        v = beam.evaluate(omega, L, mb, EI, c, x)
        mass += mb * np.sum(0.5 * L * gl_w * v * v)
    s = 1.0 / np.sqrt(mass)
    # sign: payload centre along +n3 (else the link-2 tip along +n2)
    n3 = np.array([-np.sin(arm.theta.sum()), np.cos(arm.theta.sum())])
    g = n3 @ fm.maps.payload[:2] @ q
    ref = g if abs(g) > 1e-9 * np.max(np.abs(ends[1])) else ends[1][2]
    s = s if ref >= 0 else -s
    return _Mode(float(omega), q * s, tuple(c * s for c in coeffs), tuple(e * s for e in ends))
