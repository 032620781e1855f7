"""Reduced flexible dynamics in the tangent frame: Lagrange's equations (Eq. 27)
with a few mode shapes per link (Section 6), and their linearisation (Eq. 28).

Generalised coordinates (``q``, SI units, radians)::

    free base : q = [X, Y, phi, theta1, theta2, theta3, eta1 (n1), eta2 (n2)]
    fixed base: q = [           theta1, theta2, theta3, eta1 (n1), eta2 (n2)]

``(X, Y, phi)`` is the Shuttle pose (its centre of mass CM_S and attitude) in the
inertial frame of ``msg_docs/model.md`` (fixed base: CM_S at (dy, 0), phi = 0,
O1 at the origin).  ``theta_j`` are the joint angles (relative rotations across
the joints, so a locked joint's spring deflection lives in theta_j) and
``eta_i`` the modal coordinates of link i.

Kinematics (Section 6.3, tangent frame: every body relative to the previous one)
------------------------------------------------------------------------------
With E(a) = (cos a, sin a), N(a) = (-sin a, cos a) and the link deflection
w_i(x) = sum_k eta_ik phi_ik(x) measured in the frame of the link's root joint
output (phi(0) = phi'(0) = 0, the *tangent shapes*)::

    alpha1 = phi + theta1                         (link-1 root tangent)
    alpha2 = alpha1 + w1'(L1) + theta2            (link-2 root tangent)
    alpha3 = alpha2 + w2'(L2) + theta3            (end effector and payload)
    O1 = (X, Y) - dy E(phi)
    r1(x) = O1 + x E(alpha1) + w1(x) N(alpha1),   O2 = r1(L1)
    r2(x) = O2 + x E(alpha2) + w2(x) N(alpha2),   O3 = r2(L2)
    G = O3 + (L3 + a) E(alpha3),   end-effector tip = O3 + L3 E(alpha3)

Kept: large rotations of every frame, the elastic deflection and the elastic tip
rotation w_i'(L_i) that turns the downstream bodies (exactly, the alpha_i are
linear in q).  Neglected: the axial foreshortening of the links,
-1/2 int w'^2 dx (second order in the deflection; it would add geometric
stiffening proportional to the slew rate squared), and the rotary inertia of the
beam cross-sections (Euler-Bernoulli).  Within these kinematics T and V below are
exact, so the equations of motion conserve energy and momentum exactly; about a
configuration at rest they reduce to the linear ``full`` model of
``msg_docs/model.md`` (the Ritz subspace contains the exact mode when the shapes
are its tangent shapes).

Energies (Eq. 27)
-----------------
T = 1/2 sum_i int m_i |r_i'|^2 dx + 1/2 Mp |G'|^2 + 1/2 Ip alpha3'^2
    + 1/2 Ms |(X', Y')|^2 + 1/2 Is phi'^2 + 1/2 sum_j Ig_j theta_j'^2 (unlocked joints)
V = 1/2 sum_i EI_i int w_i''^2 dx + 1/2 sum_j lambda_j (theta_j - theta_held_j)^2

Every velocity is linear in q' with a configuration-dependent Jacobian; a link
point's velocity is ``sum_a c_a(x) u_a`` with the basis c = [1, x, phi_1..phi_n],
so T needs only the shape integrals S_ab = m int c_a c_b dx, precomputed once
per mode set (exactly, by numpy.polynomial, for polynomial shapes).  Lagrange's
equations (Eq. 27) read

    M(q) q'' + h(q, q') + K (q - q_held) = Q.

Two evaluations, equal to rounding (``test/test_reduced.py``):

* the fast path, :class:`InertiaExpansion`: M(q) = M_c + sum_t f_t(q) M_t exactly,
  f_t = 1, cos or sin of an angle difference times 1, eta_k or eta_k eta_l, with
  constant matrices M_t enumerated once per mode set; h from the Christoffel form
  with the analytic dM/dq = sum_t M_t grad f_t.  One right-hand side is a few
  small numpy operations (no shape evaluation, no quadrature);
* the reference, the Jacobian (Kane) form M = J^T J, h = J^T (J' q'), the rows of J
  being the mass-weighted (Cholesky factor of S) body-point Jacobians and J' q'
  their velocity-product accelerations, derived by hand
  (:meth:`ReducedModel.mass_and_bias_direct`).

Joint torques act equal and opposite on the two bodies a joint connects: their
generalised force is tau_j on theta_j, internal for the free base.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from numpy.polynomial import Polynomial

from . import kernels
from .params import ArmModel

__all__ = [
    "Shape", "ModeBasis", "LinkIntegrals", "ReducedModel", "InertiaExpansion",
    "mode_basis", "clamped_free_basis", "clamped_free_beta",
    "omega_lag", "lagrange_report", "SHAPE_SOURCES",
]

#: How the mode shapes of a basis are represented (see :func:`mode_basis`).
SHAPE_SOURCES = ("poly", "exact", "clamped-free")

_GL_N = 96  # Gauss-Legendre points for non-polynomial shapes (exact for degree <= 191)


# ---------------------------------------------------------------------------
# Shapes and shape integrals
# ---------------------------------------------------------------------------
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


def _check_count(name: str, value, high: int = 40) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 1 <= value <= high:
        raise ValueError(f"{name} must be an integer in [1, {high}], got {value!r}")
    return int(value)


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
    mode_set : srms_core.modes.ModeSet, optional
        Precomputed exact modes at ``arm`` (at least ``modes_per_link`` of them).

    Returns
    -------
    ModeBasis
    """
    n = _check_count("modes_per_link", modes_per_link)
    if source not in SHAPE_SOURCES:
        raise ValueError(f"source must be one of {SHAPE_SOURCES}, got {source!r}")
    if source == "clamped-free":
        return clamped_free_basis(arm, n)
    if not (isinstance(tol, (int, float)) and math.isfinite(tol) and 0.0 < tol < 1.0):
        raise ValueError(f"tol must be a number in (0, 1), got {tol!r}")
    if mode_set is None:
        from .modes import compute_modes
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
    n = _check_count("n_per_link", n_per_link)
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
        (default 96) points."""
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
            xg, wg = np.polynomial.legendre.leggauss(quadrature or _GL_N)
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


# ---------------------------------------------------------------------------
# Exact expansion of the mass matrix (the fast path)
# ---------------------------------------------------------------------------
class InertiaExpansion:
    """M(q) = M_const + sum_t f_t(q) M_t, exactly, with f_t = trig_t * mono_t.

    Every body-point velocity is a sum of terms ``(unit vector E or N of one of the
    angles [0, phi, alpha1, alpha2, alpha3]) x (a row of q') x (1 or one eta)``, so
    |v|^2 needs only 1, cos and sin of angle differences times 1, eta_k or
    eta_k eta_l.  This class enumerates those terms once (symbolically, with the
    shape integrals S as weights) and stores one constant matrix M_t per feature.
    Then (Christoffel form of Eq. 27, with dM/dq = sum_t M_t grad f_t)

        h = sum_t (grad f_t . q') M_t q' - 1/2 sum_t (q'^T M_t q') grad f_t.

    Parameters
    ----------
    model : ReducedModel
    """

    def __init__(self, model: "ReducedModel"):
        lay, arm, nq = model.layout, model.arm, model.nq
        fs = model.foreshortening
        nqe = nq + (2 if fs else 0)                 # + the tip shortenings u1, u2 (foreshortening)
        I = np.eye(nqe)

        def pad(r):
            return np.concatenate([r, np.zeros(nqe - nq)])

        g1, g2, g3 = pad(model.g1), pad(model.g2), pad(model.g3)
        G = np.zeros((5, nqe))                      # angle rows: 0 (inertial x axis), phi, alpha1..3
        if model.free:
            G[1, 2] = 1.0
        G[2], G[3], G[4] = g1, g2, g3
        zq = np.concatenate([lay.eta1, lay.eta2] + ([np.array([nq, nq + 1])] if fs else []))  # q index of z[1:]
        zof = {int(j): r + 1 for r, j in enumerate(zq)}
        acc: dict = {}

        def add(w, p, q):
            (ap, kp, rp, zp), (aq, kq, rq, zq_) = p, q
            if ap == aq:
                if kp != kq:
                    return                           # E . N of one angle = 0
                key, sgn = ("1",), 1.0
            else:
                lo, hi = min(ap, aq), max(ap, aq)
                if kp == kq:
                    key, sgn = ("c", lo, hi), 1.0    # E_p.E_q = N_p.N_q = cos(a_p - a_q)
                else:                                # E_p.N_q = sin(a_p - a_q) = -N_p.E_q
                    sgn = (1.0 if kp == "E" else -1.0) * (1.0 if ap == lo else -1.0)
                    key = ("s", lo, hi)
            k = (key, tuple(sorted((zp, zq_))))
            acc[k] = acc.get(k, 0.0) + (w * sgn) * np.outer(rp, rq)

        def scaled(terms, s):
            return [(a, k, s * r, z) for (a, k, r, z) in terms]

        def merge(terms):
            out: dict = {}
            for a, k, r, z in terms:
                out[(a, k, z)] = out.get((a, k, z), 0.0) + r
            return [(a, k, r, z) for (a, k, z), r in out.items() if np.any(r)]

        if model.free:
            O = [(0, "E", I[0], 0), (0, "N", I[1], 0), (1, "N", -arm.dy * I[2], 0)]
        else:
            O = []
        for li, (ang, g, idx, ints) in enumerate(((2, g1, lay.eta1, model.i1), (3, g2, lay.eta2, model.i2))):
            u = [O, [(ang, "N", g, 0)]]
            for j in idx:
                u.append([(ang, "N", I[j], 0), (ang, "E", -g, zof[int(j)])])
            for a in range(len(u)):
                for b in range(len(u)):
                    if ints.S[a, b] != 0.0:
                        for p in u[a]:
                            for q in u[b]:
                                add(ints.S[a, b], p, q)
            O = merge([t for a in range(len(u)) for t in scaled(u[a], ints.tip[a])])
            if fs:
                # tip at (L - u) E + w(L) N: velocity -u' E - u alpha' N (the link's own
                # mass points are not shortened: see ReducedModel)
                ui = nq + li
                O = merge(O + [(ang, "E", -I[ui], 0), (ang, "N", -g, zof[ui])])
        Gp = merge(O + [(4, "N", model.c * g3, 0)])
        for p in Gp:
            for q in Gp:
                add(arm.Mp, p, q)

        keys = [k for k, v in acc.items() if np.max(np.abs(v)) > 0.0]
        pairs = sorted({k[0][1:] for k in keys if k[0][0] != "1"})
        npair = len(pairs)

        def trig_index(tk):               # layout of the trig vector: [1, cos(pairs), sin(pairs)]
            if tk[0] == "1":
                return 0
            return 1 + pairs.index(tk[1:]) + (npair if tk[0] == "s" else 0)

        mono_keys = sorted({k[1] for k in keys})
        self.n_features = len(keys)
        self.Mt = np.array([0.5 * (acc[k] + acc[k].T) for k in keys])          # (nt, nq, nq)
        self.Mflat = self.Mt.reshape(len(keys), -1)
        self.ti = np.array([trig_index(k[0]) for k in keys], dtype=int)
        self.mi = np.array([mono_keys.index(k[1]) for k in keys], dtype=int)
        lo = np.array([p[0] for p in pairs], dtype=int).reshape(-1)
        hi = np.array([p[1] for p in pairs], dtype=int).reshape(-1)
        self.Gpair = (G[lo] - G[hi]).reshape(npair, nqe)    # d(a_lo - a_hi)/dq
        self._trig_kind = np.array([0] + [1] * npair + [2] * npair)       # 1, cos, sin
        # monomials z_r z_s with z = [1, eta...]
        zr = np.array([k[0] for k in mono_keys], dtype=int)
        zs = np.array([k[1] for k in mono_keys], dtype=int)
        self._zr, self._zs = zr, zs
        self._zq = zq.astype(int)
        Mc = np.zeros((nqe, nqe))
        Mc[:nq, :nq] = model.M_const
        self.M_const = Mc
        self.nqe = nqe
        self.view = self.restrict(None, None)

    def restrict(self, T=None, q0=None) -> "ExpansionView":
        """The expansion in coordinates x with q = q0 + T x (T (nq, nx), q0 (nq,));
        None: x = q."""
        return ExpansionView(self, T, q0)

    def mass_matrix(self, q) -> np.ndarray:
        """M(q), shape (nq, nq)."""
        return self.view.mass_matrix(q)

    def mass_and_bias(self, q, qd):
        """(M (nq, nq), h (nq,), Mq (nt, nq), F (nt, nq)) at (q, q'): Mq_t = M_t q',
        F = grad f."""
        return self.view.mass_and_bias(q, qd)


class ExpansionView:
    """:class:`InertiaExpansion` in affine coordinates q = q0 + T x (precomputed once,
    so that one evaluation costs a few small numpy operations).

    Attributes
    ----------
    Mt : ndarray (nt, nx, nx)  T^T M_t T
    Mflat : ndarray (nt, nx*nx)
    M_const : ndarray (nx, nx)
    """

    def __init__(self, ex: InertiaExpansion, T=None, q0=None):
        nq = ex.M_const.shape[0]
        T = np.eye(nq) if T is None else np.asarray(T, dtype=float)
        q0 = np.zeros(nq) if q0 is None else np.asarray(q0, dtype=float)
        nx = T.shape[1]
        self.nx = nx
        self.T = T
        self.Mt = np.einsum("ia,tij,jb->tab", T, ex.Mt, T)
        self.Mflat = self.Mt.reshape(len(self.Mt), -1)
        self.M_const = T.T @ ex.M_const @ T
        self.d0 = ex.Gpair @ q0                       # angle differences at x = 0
        self.Gp = ex.Gpair @ T
        self.Tz = T[ex._zq]                           # eta = Tz x (q0 has no eta part)
        self.e0 = q0[ex._zq]
        Dz = np.vstack([np.zeros((1, nx)), self.Tz])  # d z / dx, z = [1, eta]
        z0 = np.concatenate([[1.0], self.e0])
        ti, mi = ex.ti, ex.mi
        nt = len(ti)
        R_t, S_t = ex._zr[mi], ex._zs[mi]
        # per feature t: trig_t = cos(A_t . x + b_t) (cos, sin = cos(. - pi/2), 1 = cos 0),
        # d trig_t / dx = cos(A_t . x + b_t + pi/2) A_t;  z_r, z_s affine in x
        kind = ex._trig_kind[ti]
        GT = np.vstack([np.zeros((1, nx)), self.Gp, self.Gp])[ti]           # (nt, nx)
        b = np.concatenate([[0.0], self.d0, self.d0])[ti] - np.where(kind == 2, 0.5 * np.pi, 0.0)
        self._Ac = np.vstack([GT, GT, GT])                                  # phases [d/dx, value, value]
        self._bc = np.concatenate([b + 0.5 * np.pi, b, b])
        self._Az = np.vstack([Dz[R_t], Dz[S_t]])
        self._bz = np.concatenate([z0[R_t], z0[S_t]])
        self._stack = np.ascontiguousarray(np.stack([GT, Dz[R_t], Dz[S_t]], axis=1))  # (nt, 3, nx)
        self._GT, self._Ar, self._As = GT, np.ascontiguousarray(Dz[R_t]), np.ascontiguousarray(Dz[S_t])
        self._Mt2 = self.Mt.reshape(-1, nx)
        self._nt = nt

    def features(self, x) -> tuple[np.ndarray, np.ndarray]:
        """(f (nt,), df/dx (nt, nx)) at x."""
        nt = self._nt
        c = np.cos(self._bc + self._Ac @ x)           # [d trig, trig, trig]
        z = self._bz + self._Az @ x                   # [z_r, z_s]
        zr, zs = z[:nt], z[nt:]
        mm = zr * zs
        # F = d trig * mono * GT + trig * z_s * dz_r + trig * z_r * dz_s
        W = (c * np.concatenate((mm, zs, zr))).reshape(3, nt).T
        F = np.matmul(W[:, None, :], self._stack)[:, 0, :]
        return c[nt:2 * nt] * mm, F

    def mass_matrix(self, x) -> np.ndarray:
        """M_x(x) = T^T M(q) T, shape (nx, nx)."""
        f, _ = self.features(np.asarray(x, dtype=float))
        return self.M_const + (f @ self.Mflat).reshape(self.nx, self.nx)

    def mass_and_bias(self, x, xd):
        """(M (nx, nx), h (nx,), Mq (nt, nx), F (nt, nx)) at (x, x'): h = T^T h(q, q'),
        Mq_t = M_t x', F = df/dx (Christoffel form, see InertiaExpansion)."""
        f, F = self.features(x)
        M = self.M_const + (f @ self.Mflat).reshape(self.nx, self.nx)
        Mq = (self._Mt2 @ xd).reshape(-1, self.nx)
        h = (F @ xd) @ Mq - 0.5 * (Mq @ xd) @ F
        return M, h, Mq, F


    def inertia(self, x, xd, xdd, tangent: bool = True):
        """Inertia forces and their exact derivatives at (x, x', x'').

        Returns
        -------
        M : ndarray (nx, nx)
        F : ndarray (nx,)
            M x'' + h(x, x'): the left-hand side of Lagrange's equations (Eq. 27)
            without the potential and applied forces.
        dF_dx, dF_dxd : ndarray (nx, nx) or None
            d F / d x (incl. dM/dx x'' and the velocity terms' configuration
            dependence, from the analytic Hessians of the features) and d F / d x'.
        """
        nt, nx = self._nt, self.nx
        c = np.cos(self._bc + self._Ac @ x)           # [d trig, trig, trig]
        z = self._bz + self._Az @ x                   # [z_r, z_s]
        dtrig, trig = c[:nt], c[nt:2 * nt]
        zr, zs = z[:nt], z[nt:]
        mm = zr * zs
        W = (c * np.concatenate((mm, zs, zr))).reshape(3, nt).T
        Fg = np.matmul(W[:, None, :], self._stack)[:, 0, :]            # grad f (nt, nx)
        f = trig * mm
        M = self.M_const + (f @ self.Mflat).reshape(nx, nx)
        Mv = (self._Mt2 @ xd).reshape(nt, nx)                          # rows M_t x'
        Fv = Fg @ xd
        vMv = Mv @ xd
        F = M @ xdd + Fv @ Mv - 0.5 * vMv @ Fg
        if not tangent:
            return M, F, None, None
        A, Ar, As = self._GT, self._Ar, self._As
        Ma = (self._Mt2 @ xdd).reshape(nt, nx)
        dF_dxd = Mv.T @ Fg + (Fv @ self.Mflat).reshape(nx, nx) - Fg.T @ Mv
        # Hessian of f_t = trig_t z_r z_s: -trig mm A A' + dtrig (A g' + g A') + trig (ar as' + as ar')
        g = zs[:, None] * Ar + zr[:, None] * As
        Av, arv, asv = A @ xd, Ar @ xd, As @ xd
        gv = zs * arv + zr * asv
        Hv = ((-trig * mm * Av)[:, None] * A + dtrig[:, None] * (A * gv[:, None] + g * Av[:, None])
              + trig[:, None] * (Ar * asv[:, None] + As * arv[:, None]))
        w = -0.5 * vMv
        wd, wt = w * dtrig, w * trig
        AwdG = (A * wd[:, None]).T @ g
        ArwtAs = (Ar * wt[:, None]).T @ As
        SH = (A * (-wt * mm)[:, None]).T @ A + AwdG + AwdG.T + ArwtAs + ArwtAs.T
        dF_dx = Ma.T @ Fg + Mv.T @ Hv + SH
        return M, F, dF_dx, dF_dxd

# ---------------------------------------------------------------------------
# The model
# ---------------------------------------------------------------------------
def _E(a):
    return np.array([math.cos(a), math.sin(a)])


def _N(a):
    return np.array([-math.sin(a), math.cos(a)])


@dataclass(frozen=True)
class _Layout:
    nq: int
    nb: int                 # 3 for the free base, else 0
    theta: np.ndarray       # (3,) indices of the joint angles in q
    eta1: np.ndarray        # (n1,)
    eta2: np.ndarray        # (n2,)


class ReducedModel:
    """Tangent-frame Lagrange model (Eq. 27) of one arm configuration and mode set.

    The brake states, the base and all parameters come from ``arm``; the joint
    angles of ``arm`` are only the default linearisation point.  Immutable: a
    change of the brakes builds a new model (see :mod:`srms_core.joints`).

    Parameters
    ----------
    arm : ArmModel
    basis : ModeBasis
        Tangent shapes of both links (from :func:`mode_basis` or
        :func:`clamped_free_basis`).
    quadrature : int, optional
        Force Gauss quadrature with this many points for the shape integrals even
        for polynomial shapes (default: exact polynomial integrals).
    foreshortening : bool
        Include the second-order axial shortening of each bent link at its tip,
        s_i = 1/2 int_0^L w_i'^2 dx = 1/2 eta_i^T D_i eta_i: the tip sits at
        (L_i - s_i) E_i + w_i(L_i) N_i, so the bodies beyond it (the next link,
        the payload) move closer as the link bends.  This is the geometric
        nonlinearity of an inextensible link: it couples bending to the axial
        motion of the payload (geometric stiffening).  The links' own mass points
        are not shortened (their share of the kinetic energy, m_b L against the
        payload, is about 1e-3 for the shipped data set).

    Attributes
    ----------
    nq : int
        Number of generalised coordinates (fixed base 3 + n1 + n2, free base 6 + n1 + n2).
    layout : indices of theta / eta in q
    K : ndarray, shape (nq, nq)
        Constant stiffness (joint springs on theta, modal stiffness on eta).
    """

    def __init__(self, arm: ArmModel, basis: ModeBasis, quadrature: int | None = None,
                 foreshortening: bool = False):
        self.arm = arm
        self.basis = basis
        self.foreshortening = bool(foreshortening)
        self.free = arm.base == "free"
        n1, n2 = basis.n_per_link
        nb = 3 if self.free else 0
        nq = nb + 3 + n1 + n2
        th = nb + np.arange(3)
        e1 = nb + 3 + np.arange(n1)
        e2 = nb + 3 + n1 + np.arange(n2)
        self.layout = _Layout(nq, nb, th, e1, e2)
        self.nq = nq
        self.n_modal = n1 + n2
        self.c = arm.L3 + arm.a
        self.quadrature = quadrature
        self.set_integrals(
            LinkIntegrals.compute(basis.shapes[0], arm.L1, arm.m1, arm.EI1, quadrature),
            LinkIntegrals.compute(basis.shapes[1], arm.L2, arm.m2, arm.EI2, quadrature))
        self.lam = np.asarray(arm.joint_stiffness, dtype=float)
        self.Ig = np.asarray(arm.joint_inertia, dtype=float)
        # constant mass: Shuttle, gear inertias on relative joint rates, payload rotation
        Mc = np.zeros((nq, nq))
        if self.free:
            Mc[0, 0] = Mc[1, 1] = arm.Ms
            Mc[2, 2] = arm.Is
        Mc[th, th] += self.Ig
        Mc += arm.Ip * np.outer(self.g3, self.g3)
        self.M_const = Mc
        K = np.zeros((nq, nq))
        K[th, th] = self.lam
        K[np.ix_(e1, e1)] = self.i1.K
        K[np.ix_(e2, e2)] = self.i2.K
        self.K = K
        self.expansion = InertiaExpansion(self)
        self._view = self.expansion.view
        self._sparse = None
        if kernels.AVAILABLE:
            short = (e1, e2, self.i1.D, self.i2.D) if self.foreshortening else None
            self._sparse = kernels.SparseExpansion(self._view, self.expansion, short)

    def set_integrals(self, i1: LinkIntegrals, i2: LinkIntegrals) -> None:
        """Install shape integrals (and the angle gradients that depend on the tip slopes)."""
        lay = self.layout
        self.i1, self.i2 = i1, i2
        g1 = np.zeros(lay.nq)
        if self.free:
            g1[2] = 1.0
        g1[lay.theta[0]] = 1.0
        g2 = g1.copy()
        g2[lay.theta[1]] = 1.0
        g2[lay.eta1] = i1.tip_slope
        g3 = g2.copy()
        g3[lay.theta[2]] = 1.0
        g3[lay.eta2] = i2.tip_slope
        # alpha_i = g_i . q exactly (absolute angles are linear in q)
        self.g1, self.g2, self.g3 = g1, g2, g3

    # -- state helpers ---------------------------------------------------------
    def q_reference(self, theta=None) -> np.ndarray:
        """Coordinates at rest: joint angles ``theta`` (3,) [rad] (default the arm's),
        no deflection, Shuttle CM at (dy, 0) with attitude 0. Shape (nq,)."""
        q = np.zeros(self.nq)
        if self.free:
            q[0] = self.arm.dy
        q[self.layout.theta] = self.arm.theta if theta is None else theta
        return q

    # -- kinematics --------------------------------------------------------------
    def _link(self, A0, b0, p0, alpha, omega, g, eta, etad, idx, ints):
        """Jacobian rows of one link's velocity basis vectors u_a (basis [1, x, phi_k])."""
        nq = self.nq
        E, N = _E(alpha), _N(alpha)
        n = len(eta)
        A = np.zeros((n + 2, 2, nq))
        A[0] = A0
        A[1] = np.outer(N, g)
        A[2:] = -eta[:, None, None] * np.outer(E, g)[None]
        A[2 + np.arange(n), :, idx] += N  # fancy index: (n, 2)
        b = np.empty((n + 2, 2))
        b[0] = b0
        b[1] = -omega * omega * E
        b[2:] = -(omega * omega) * eta[:, None] * N - (2.0 * omega) * etad[:, None] * E
        P = np.empty((n + 2, 2))       # position vectors: r(x) = sum_a c_a(x) P_a
        P[0] = p0
        P[1] = E
        P[2:] = eta[:, None] * N
        return A, b, P

    def _shorten(self, A, b, p, alpha, omega, g, eta, etad, idx, D):
        """The link tip moved by -s E (s = 1/2 eta^T D eta): position, velocity
        Jacobian (-E (D eta)^T - s N g^T) and velocity-product acceleration
        (-(eta'^T D eta') E - 2 s' alpha' N + s alpha'^2 E)."""
        E, N = _E(alpha), _N(alpha)
        De = D @ eta
        sh, shd = 0.5 * eta @ De, De @ etad
        Js = np.zeros(self.nq)
        Js[idx] = De
        A = A - np.outer(E, Js) - sh * np.outer(N, g)
        b = b - (etad @ D @ etad) * E - 2.0 * shd * omega * N + sh * omega * omega * E
        return A, b, p - sh * E

    def _chain(self, q, qd):
        """All body-point Jacobians at (q, q')."""
        lay, arm = self.layout, self.arm
        nq = self.nq
        A0 = np.zeros((2, nq))
        if self.free:
            phi, phid = q[2], qd[2]
            Ep, Np = _E(phi), _N(phi)
            A0[0, 0] = A0[1, 1] = 1.0
            A0[:, 2] = -arm.dy * Np
            b0 = arm.dy * phid * phid * Ep
            p0 = q[:2] - arm.dy * Ep
        else:
            b0 = np.zeros(2)
            p0 = np.zeros(2)
        e1, e2 = q[lay.eta1], q[lay.eta2]
        e1d, e2d = qd[lay.eta1], qd[lay.eta2]
        a1, a2, a3 = self.g1 @ q, self.g2 @ q, self.g3 @ q
        w1, w2, w3 = self.g1 @ qd, self.g2 @ qd, self.g3 @ qd
        A1, b1, P1 = self._link(A0, b0, p0, a1, w1, self.g1, e1, e1d, lay.eta1, self.i1)
        t1 = self.i1.tip
        A02, b02, p02 = np.tensordot(t1, A1, 1), t1 @ b1, t1 @ P1
        if self.foreshortening:
            A02, b02, p02 = self._shorten(A02, b02, p02, a1, w1, self.g1, e1, e1d, lay.eta1, self.i1.D)
        A2, b2, P2 = self._link(A02, b02, p02, a2, w2, self.g2, e2, e2d, lay.eta2, self.i2)
        t2 = self.i2.tip
        A03, b03, p03 = np.tensordot(t2, A2, 1), t2 @ b2, t2 @ P2
        if self.foreshortening:
            A03, b03, p03 = self._shorten(A03, b03, p03, a2, w2, self.g2, e2, e2d, lay.eta2, self.i2.D)
        E3, N3 = _E(a3), _N(a3)
        AG = A03 + self.c * np.outer(N3, self.g3)
        bG = b03 - self.c * w3 * w3 * E3
        pG = p03 + self.c * E3
        return (A1, b1, P1), (A2, b2, P2), (AG, bG, pG), (A03, p03, E3)

    def _rows(self, q, qd):
        """Mass-weighted Jacobian J (r, nq) and velocity-product accelerations (r,)."""
        (A1, b1, _), (A2, b2, _), (AG, bG, _), _ = self._chain(q, qd)
        R1, R2 = self.i1.R, self.i2.R
        n1, n2 = len(b1), len(b2)
        sq = math.sqrt(self.arm.Mp)
        J = np.concatenate([(R1 @ A1.reshape(n1, -1)).reshape(2 * n1, -1),
                            (R2 @ A2.reshape(n2, -1)).reshape(2 * n2, -1), sq * AG])
        bJ = np.concatenate([(R1 @ b1).ravel(), (R2 @ b2).ravel(), sq * bG])
        return J, bJ

    # -- dynamics ----------------------------------------------------------------
    def mass_matrix(self, q) -> np.ndarray:
        """M(q), shape (nq, nq) [kg, kg m, kg m^2 ...]: T = 1/2 q'^T M q'."""
        q = np.asarray(q, dtype=float)
        return self.inertia(q, np.zeros(self.nq), np.zeros(self.nq), tangent=False)[0]

    def mass_and_bias(self, q, qd) -> tuple[np.ndarray, np.ndarray]:
        """(M(q) (nq, nq), h(q, q') (nq,)): h holds the velocity-dependent generalised
        inertia forces (centrifugal, Coriolis) of Eq. 27, d/dt dT/dq' - dT/dq = M q'' + h."""
        M, F, _, _ = self.inertia(np.asarray(q, float), np.asarray(qd, float), np.zeros(self.nq), tangent=False)
        return M, F

    def inertia(self, q, qd, qdd, tangent: bool = True):
        """Inertia forces of Lagrange's equations (Eq. 27) and their exact derivatives.

        Parameters
        ----------
        q, qd, qdd : ndarray, shape (nq,)

        Returns
        -------
        M : ndarray (nq, nq)
        F : ndarray (nq,)       M(q) q'' + h(q, q')
        dF_dq, dF_dqd : ndarray (nq, nq) or None (``tangent=False``)

        With foreshortening the expansion lives in the extended coordinates
        [q, u1, u2] with u_i = s_i(eta_i) = 1/2 eta_i^T D_i eta_i; the forces in q
        follow by the chain rule through J = d[q, u]/dq (linear in eta).
        """
        if self._sparse is not None:
            return self._sparse.inertia(q, qd, qdd, tangent)
        view = self._view
        if not self.foreshortening:
            return view.inertia(q, qd, qdd, tangent)
        lay, nq = self.layout, self.nq
        D1, D2 = self.i1.D, self.i2.D
        i1, i2 = lay.eta1, lay.eta2
        e1, e2 = q[i1], q[i2]
        v1, v2 = qd[i1], qd[i2]
        De1, De2 = D1 @ e1, D2 @ e2
        Dv1, Dv2 = D1 @ v1, D2 @ v2
        qe = np.concatenate([q, [0.5 * e1 @ De1, 0.5 * e2 @ De2]])
        ve = np.concatenate([qd, [De1 @ v1, De2 @ v2]])
        ae = np.concatenate([qdd, [De1 @ qdd[i1] + v1 @ Dv1, De2 @ qdd[i2] + v2 @ Dv2]])
        Me, Fe, Ke, Ce = view.inertia(qe, ve, ae, tangent)
        # J = d[q, u]/dq = [I; Ds], Ds (2, nq): rows D_i eta_i on the eta_i columns
        Ds = np.zeros((2, nq))
        Ds[0, i1], Ds[1, i2] = De1, De2
        Mqu, Muu = Me[:nq, nq:], Me[nq:, nq:]
        MquDs = Mqu @ Ds
        M = Me[:nq, :nq] + MquDs + MquDs.T + Ds.T @ Muu @ Ds
        F = Fe[:nq] + Ds.T @ Fe[nq:]
        if not tangent:
            return M, F, None, None

        def rows(a, b):                               # (2, nq): rows a on eta1, b on eta2
            r = np.zeros((2, nq))
            r[0, i1], r[1, i2] = a, b
            return r

        Z = rows(Dv1, Dv2)                            # d(u')/dq
        Y = rows(D1 @ qdd[i1], D2 @ qdd[i2])          # d(u'')/dq
        X = 2.0 * Z                                   # d(u'')/dq'
        KeJ = Ke[:, :nq] + Ke[:, nq:] @ Ds            # Ke J       (nq + 2, nq)
        CeJ = Ce[:, :nq] + Ce[:, nq:] @ Ds
        inner_q = KeJ + Ce[:, nq:] @ Z + Me[:, nq:] @ Y
        inner_v = CeJ + Me[:, nq:] @ X
        dF_dq = inner_q[:nq] + Ds.T @ inner_q[nq:]
        dF_dq[np.ix_(i1, i1)] += Fe[nq] * D1
        dF_dq[np.ix_(i2, i2)] += Fe[nq + 1] * D2
        dF_dqd = inner_v[:nq] + Ds.T @ inner_v[nq:]
        return M, F, dF_dq, dF_dqd

    def mass_and_bias_direct(self, q, qd) -> tuple[np.ndarray, np.ndarray]:
        """Reference evaluation of (M, h) from the body-point Jacobians,
        M = J^T J + M_const, h = J^T (J' q') (slower; used to check the expansion)."""
        J, bJ = self._rows(np.asarray(q, float), np.asarray(qd, float))
        return J.T @ J + self.M_const, J.T @ bJ

    def spring_force(self, q, theta_held) -> np.ndarray:
        """dV/dq (nq,): joint springs about ``theta_held`` (3,) [rad] and link strain."""
        lay = self.layout
        f = self.K @ q
        f[lay.theta] -= self.lam * np.asarray(theta_held, dtype=float)
        return f

    def accelerations(self, q, qd, tau, theta_held, C=None) -> np.ndarray:
        """q'' (nq,) from M q'' = Q - h - dV/dq - C q'.

        Parameters
        ----------
        q, qd : ndarray, shape (nq,)
        tau : ndarray, shape (3,)
            Joint torques [N m], positive in the sense of theta_j, acting equal and
            opposite on the two bodies of joint j.
        theta_held : ndarray, shape (3,)
            Spring reference angles [rad].
        C : ndarray, shape (nq, nq), optional
            Damping matrix [N m s per unit].
        """
        M, h = self.mass_and_bias(q, qd)
        f = -h - self.spring_force(q, theta_held)
        f[self.layout.theta] += tau
        if C is not None:
            f -= C @ qd
        return scipy.linalg.solve(M, f, assume_a="pos", check_finite=False)

    # -- observables ----------------------------------------------------------------
    def energy(self, q, qd, theta_held) -> tuple[float, float]:
        """(kinetic, potential) energy [J]."""
        M = self.mass_matrix(q)
        lay = self.layout
        T = 0.5 * qd @ M @ qd
        dth = q[lay.theta] - np.asarray(theta_held)
        V = 0.5 * dth @ (self.lam * dth)
        V += 0.5 * q[lay.eta1] @ self.i1.K @ q[lay.eta1] + 0.5 * q[lay.eta2] @ self.i2.K @ q[lay.eta2]
        return float(T), float(V)

    def momentum(self, q, qd) -> tuple[np.ndarray, float]:
        """Linear momentum (2,) [kg m/s] and angular momentum [kg m^2/s] about the
        inertial origin (O1's reference position), summed body by body (Shuttle,
        links, payload; the gear inertias act on relative rotations and carry none)."""
        q, qd = np.asarray(q, float), np.asarray(qd, float)
        (A1, _, P1), (A2, _, P2), (AG, _, pG), _ = self._chain(q, qd)
        arm = self.arm
        P = np.zeros(2)
        H = 0.0
        for A, Pp, ints in ((A1, P1, self.i1), (A2, P2, self.i2)):
            u = A @ qd                       # (na, 2)
            P += ints.first @ u
            H += float(np.sum(ints.S * _cross(Pp[:, None, :], u[None, :, :])))
        vG = AG @ qd
        P += arm.Mp * vG
        H += arm.Mp * _cross(pG, vG) + arm.Ip * (self.g3 @ qd)
        if self.free:
            vS = qd[:2]
            P += arm.Ms * vS
            H += arm.Ms * _cross(q[:2], vS) + arm.Is * qd[2]
        return P, float(H)

    def charge_matrix(self, q) -> np.ndarray:
        """C (3, nq) with [P_x, P_y, H] = C q' (free base): the Noether charges of the
        translations and of the rotation about the inertial origin,
        P = p_(X, Y), H = p_phi + X p_Y - Y p_X with p = M(q) q'."""
        if not self.free:
            raise ValueError("charge_matrix needs the free base")
        M = self.mass_matrix(q)
        return np.vstack([M[0], M[1], M[2] + q[0] * M[1] - q[1] * M[0]])

    def points(self, q) -> dict:
        """Positions (2,) [m] of O1, O2, O3, the end-effector tip ('ee') and G, and the
        absolute angles alpha1..3 [rad], at q."""
        q = np.asarray(q, float)
        (_, _, P1), (_, _, P2), (_, _, pG), (_, p03, E3) = self._chain(q, np.zeros(self.nq))
        return {"O1": P1[0], "O2": self.i1.tip @ P1, "O3": p03, "ee": p03 + self.arm.L3 * E3, "G": pG,
                "alpha": np.array([self.g1 @ q, self.g2 @ q, self.g3 @ q])}

    def point_jacobian(self, q, point: str = "G") -> np.ndarray:
        """Velocity Jacobian (2, nq) of the payload centre ``'G'`` at q."""
        if point != "G":
            raise ValueError(f"point must be 'G', got {point!r}")
        q = np.asarray(q, float)
        return self._chain(q, np.zeros(self.nq))[2][0]

    def point_hessian_force(self, q, point: str, force) -> np.ndarray:
        """d(J_P(q)^T F)/dq (nq, nq) for a constant force F (2,) [N] at the point
        (central differences of the analytic Jacobian; used by statics only)."""
        q = np.asarray(q, float)
        H = np.empty((self.nq, self.nq))
        for k in range(self.nq):
            e = np.zeros(self.nq)
            e[k] = 1e-7 * max(1.0, abs(q[k]))
            H[:, k] = (self.point_jacobian(q + e, point).T @ force
                       - self.point_jacobian(q - e, point).T @ force) / (2 * e[k])
        return 0.5 * (H + H.T)

    def kinematics(self, Q) -> dict:
        """Positions (n, 2) [m] of the end-effector tip ('ee') and the payload centre
        ('G'), and of the same points of the rigid arm at the same joint angles and
        Shuttle pose ('ee_rigid', 'G_rigid'), for n coordinate vectors Q (n, nq)."""
        Q = np.atleast_2d(np.asarray(Q, float))
        lay, arm = self.layout, self.arm
        al = Q @ np.vstack([self.g1, self.g2, self.g3]).T
        n = len(Q)
        if self.free:
            phi = Q[:, 2]
            O1 = Q[:, :2] - arm.dy * np.column_stack([np.cos(phi), np.sin(phi)])
        else:
            phi = np.zeros(n)
            O1 = np.zeros((n, 2))

        def E(a):
            return np.column_stack([np.cos(a), np.sin(a)])

        def N(a):
            return np.column_stack([-np.sin(a), np.cos(a)])

        e1, e2 = Q[:, lay.eta1], Q[:, lay.eta2]
        w1, w2 = e1 @ self.i1.tip[2:], e2 @ self.i2.tip[2:]
        if self.foreshortening:
            s1 = 0.5 * np.einsum("ni,ij,nj->n", e1, self.i1.D, e1)
            s2 = 0.5 * np.einsum("ni,ij,nj->n", e2, self.i2.D, e2)
        else:
            s1 = s2 = np.zeros(n)
        O2 = O1 + (arm.L1 - s1)[:, None] * E(al[:, 0]) + w1[:, None] * N(al[:, 0])
        O3 = O2 + (arm.L2 - s2)[:, None] * E(al[:, 1]) + w2[:, None] * N(al[:, 1])
        th = Q[:, lay.theta]
        r1 = phi + th[:, 0]
        r2 = r1 + th[:, 1]
        r3 = r2 + th[:, 2]
        O3r = O1 + arm.L1 * E(r1) + arm.L2 * E(r2)
        return {"ee": O3 + arm.L3 * E(al[:, 2]), "G": O3 + self.c * E(al[:, 2]),
                "ee_rigid": O3r + arm.L3 * E(r3), "G_rigid": O3r + self.c * E(r3)}

    def deflection_jacobian(self, q, n_gauss: int = 24) -> tuple[np.ndarray, np.ndarray]:
        """Velocity of the arm's mass points per unit modal rate, and their weights.

        Rows: Gauss points of link 1 and link 2 (x and y), the payload centre G
        (x, y) and the payload rotation; columns: the modal coordinates (link 1
        first). Weights: the mass of each Gauss segment, Mp, Ip. Evaluated at q
        (joint angles and base pose as given).

        Returns
        -------
        (A (r, k), w (r,))
        """
        q = np.asarray(q, dtype=float)
        qd = np.zeros(self.nq)
        (A1, _, _), (A2, _, _), (AG, _, _), _ = self._chain(q, qd)
        xg, wg = np.polynomial.legendre.leggauss(n_gauss)
        idx = np.concatenate([self.layout.eta1, self.layout.eta2])
        rows, wts = [], []
        for A, shapes, L, m in ((A1, self.basis.shapes[0], self.arm.L1, self.arm.m1),
                                (A2, self.basis.shapes[1], self.arm.L2, self.arm.m2)):
            x, w = 0.5 * L * (xg + 1.0), 0.5 * L * wg
            Cx = np.vstack([np.ones_like(x), x] + [sh(x) for sh in shapes])      # (na, p)
            V = np.einsum("ap,aiq->piq", Cx, A[:, :, idx])                       # (p, 2, k)
            rows.append(V.reshape(-1, len(idx)))
            wts.append(np.repeat(m * w, 2))
        rows += [AG[:, idx], self.g3[idx][None, :]]
        wts += [np.full(2, self.arm.Mp), np.array([self.arm.Ip])]
        return np.vstack(rows), np.concatenate(wts)

    # -- linearisation (Eq. 28) --------------------------------------------------
    def linearise(self, theta=None) -> tuple[np.ndarray, np.ndarray]:
        """(K, M) about rest at joint angles ``theta`` (3,) [rad], each (nq, nq).

        At rest the velocity terms vanish and the held angles equal theta, so the
        linear equations are M(q0) q'' + K q = 0.
        """
        return self.K.copy(), self.mass_matrix(self.q_reference(theta))

    def n_near_zero(self) -> int:
        """Rigid-body (3 for the free base) plus mechanism modes (one per unlocked joint)."""
        return (3 if self.free else 0) + int(np.count_nonzero(~np.asarray(self.arm.locked)))

    def eigen(self, theta=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Solve |K - omega^2 M| = 0 (Eq. 28) at joint angles ``theta`` (3,) [rad].

        Returns
        -------
        omega : ndarray, shape (nq - k,)  flexible frequencies [rad/s], ascending
        near_zero : ndarray, shape (k,)   rigid-body / mechanism frequencies [rad/s]
        vectors : ndarray, shape (nq, nq) M-normalised eigenvectors, columns, ascending
        """
        K, M = self.linearise(theta)
        lam, vec = scipy.linalg.eigh(K, M)
        w = np.sqrt(np.clip(lam, 0.0, None))
        k = self.n_near_zero()
        return w[k:], w[:k], vec


def _cross(a, b):
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


# ---------------------------------------------------------------------------
# Reports
# ---------------------------------------------------------------------------
def _theta3(value, name) -> tuple:
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 3:
        raise ValueError(f"{name} must be 3 finite angles in [-360, 360] deg, got {value!r}")
    out = []
    for i, v in enumerate(value):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                or not math.isfinite(v) or abs(v) > 360.0:
            raise ValueError(f"{name}[{i}] must be a finite angle in [-360, 360] deg, got {v!r}")
        out.append(float(v))
    return tuple(out)


def omega_lag(arm: ArmModel, modes_at_deg=(90.0, 0.0, 0.0), theta_deg=None, modes_per_link: int = 1,
              source: str = "poly", tol: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies of the linearised reduced model (Eq. 28).

    The mode set is computed at ``arm`` with joint angles ``modes_at_deg`` (3,) [deg]
    and the model is linearised at ``theta_deg`` (3,) [deg] (default: the arm's).

    Returns
    -------
    (omega (nq - k,), near_zero (k,)) [rad/s]
    """
    modes_at = _theta3(modes_at_deg, "modes_at_deg")
    theta = _theta3(arm.theta_deg if theta_deg is None else theta_deg, "theta_deg")
    basis = mode_basis(arm.with_configuration(theta_deg=modes_at), modes_per_link, source, tol)
    model = ReducedModel(arm, basis)
    w, nz, _ = model.eigen(np.radians(theta))
    return w, nz


def lagrange_report(arm: ArmModel, modes_at_deg=(90.0, 0.0, 0.0), theta_deg=None,
                    modes_per_link: int = 1, source: str = "poly", tol: float = 1e-3) -> dict:
    """JSON-ready frequencies of the linearised tangent-frame model (Eq. 28), schema
    ``srms.lagrange/1``.

    Parameters
    ----------
    arm : ArmModel
        Parameters, brakes and base (its angles are the default ``theta_deg``).
    modes_at_deg : 3 floats [deg]
        Joint angles at which the exact mode set is computed (default 90 0 0).
    theta_deg : 3 floats [deg], optional
        Joint angles of the linearisation.
    modes_per_link : int, 1..40
    source : {'poly', 'exact', 'clamped-free'}
    tol : float in (0, 1)
        Polynomial tolerance (Section 6.2).

    Returns
    -------
    dict with ``omega_rad_s`` (flexible frequencies, ascending), ``near_zero_rad_s``,
    ``modal_labels``, ``polynomial_max_deviation``, ``mode_set_omega_rad_s``,
    ``warnings`` (parameters outside the certified domain) and ``inputs``.
    """
    modes_at = _theta3(modes_at_deg, "modes_at_deg")
    theta = _theta3(arm.theta_deg if theta_deg is None else theta_deg, "theta_deg")
    basis = mode_basis(arm.with_configuration(theta_deg=modes_at), modes_per_link, source, tol)
    model = ReducedModel(arm, basis)
    w, nz, _ = model.eigen(np.radians(theta))
    return {
        "schema": "srms.lagrange/1",
        "inputs": {"joints": arm.joints_label, "base": arm.base, "theta_deg": list(theta),
                   "modes_at_deg": list(modes_at), "modes_per_link": int(modes_per_link),
                   "source": source, "tolerance": float(tol), "params": arm.to_nested()},
        "omega_rad_s": [float(v) for v in w],
        "near_zero_rad_s": [float(v) for v in nz],
        "modal_labels": list(basis.labels),
        "mode_set_omega_rad_s": [float(v) for v in basis.omega_ref],
        "polynomial_max_deviation": float(basis.max_deviation),
        "warnings": _domain_warnings(arm),
    }


def _domain_warnings(arm) -> list[str]:
    """Parameters outside the certified domain of the exact solver (srms_core.certify),
    which the mode sets and the reduced model come from."""
    from .certify import domain_warnings
    return list(domain_warnings(arm))
