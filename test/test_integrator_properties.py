"""Properties of the generalised-alpha method (srms_core.sim.integrators) on model
problems (issue 19, item 6): the amplification matrix of its own step on a scalar
oscillator against the closed form of Chung and Hulbert (1993) (spectral radius at
infinity, period and amplitude errors against h omega), and the damped Newton
fallback's acceptance test."""
import math

import numpy as np
import pytest

from srms_core.sim.integrators import GeneralizedAlpha, NewtonFailure


class Oscillator:
    """q'' + omega^2 q = 0 in the integrators' system form."""

    def __init__(self, omega):
        self.w2 = omega * omega

    def residual(self, t, q, qd, qdd):
        return qdd + self.w2 * q

    def jacobian(self, t, q, qd, qdd):
        return np.array([[self.w2]]), np.zeros((1, 1)), np.eye(1)


def amplification(ga, omega, h):
    """The 3 x 3 map (q, q', a) -> (q1, q1', a1) of one step (q'' = -omega^2 q at the
    step ends), column by column from the integrator's own step."""
    sys = Oscillator(omega)
    A = np.zeros((3, 3))
    for j, (q, v, a) in enumerate(np.eye(3)):
        ga.reset_jacobian()
        r = ga.step(sys, 0.0, np.array([q]), np.array([v]), np.array([-omega * omega * q]), np.array([a]), h)
        A[:, j] = [r.q[0], r.qd[0], r.a[0]]
    return A


def chung_hulbert(rho, omega, h):
    """The same map from the published recurrence (Chung and Hulbert 1993, Eqs. 2-4 and
    the optimal parameters, Eqs. 25-26), for M a + K d = 0:
        (1 - am) a1 + am a0 + w^2 ((1 - af) d1 + af d0) = 0,
        d1 = d0 + h v0 + h^2 ((1/2 - beta) a0 + beta a1),  v1 = v0 + h ((1 - gamma) a0 + gamma a1),
    am = (2 rho - 1)/(rho + 1), af = rho/(rho + 1), gamma = 1/2 - am + af,
    beta = (1 - am + af)^2 / 4."""
    am, af = (2 * rho - 1) / (rho + 1), rho / (rho + 1)
    g, b = 0.5 - am + af, 0.25 * (1 - am + af) ** 2
    w2 = omega * omega
    # unknowns (d1, v1, a1): L x1 = R x0
    L = np.array([[1.0, 0.0, -h * h * b], [0.0, 1.0, -h * g], [w2 * (1 - af), 0.0, 1 - am]])
    R = np.array([[1.0, h, h * h * (0.5 - b)], [0.0, 1.0, h * (1 - g)], [-w2 * af, 0.0, -am]])
    return np.linalg.solve(L, R)


def principal(A):
    """(relative period error T_bar / T - 1 per unit omega h, algorithmic damping ratio) of
    the principal (complex) root pair of A."""
    lam = np.linalg.eigvals(A)
    z = lam[np.argmax(np.abs(lam.imag))]
    sigma, phi = math.log(abs(z)), abs(math.atan2(z.imag, z.real))   # z = exp(sigma + i phi)
    omega_bar_h = math.hypot(sigma, phi)
    return phi, -sigma / omega_bar_h


@pytest.mark.parametrize("rho", [0.0, 0.5, 0.8, 0.98, 1.0])
def test_amplification_matrix_is_chung_hulberts(rho):
    ga = GeneralizedAlpha(rho, newton_tol=1e-14)
    for wh in (1e-2, 0.1, 0.5, 1.0, 3.0, 30.0):
        A, C = amplification(ga, 1.0, wh), chung_hulbert(rho, 1.0, wh)
        # achieved 4e-16 .. 6e-13
        assert np.max(np.abs(A - C)) <= 1e-9 * max(1.0, np.max(np.abs(C))), (wh, A, C)
        ea, ec = np.sort_complex(np.linalg.eigvals(A)), np.sort_complex(np.linalg.eigvals(C))
        assert np.max(np.abs(ea - ec)) <= 1e-6, wh
    # the spectral radius at infinity is rho_inf: the three roots approach -rho_inf like
    # (omega h)^(-2/3) (a triple root; achieved at omega h = 1e5: 2.0e-4 above 0.98, 4.6e-4 for 0)
    radius = [np.max(np.abs(np.linalg.eigvals(amplification(ga, 1.0, wh)))) for wh in (1e3, 1e4, 1e5)]
    assert radius[2] == pytest.approx(rho, abs=2e-3)
    assert rho == 1.0 or radius[0] > radius[1] > radius[2] > rho
    # unconditionally stable: no root outside the unit circle (up to the cube root of rounding)
    for wh in np.logspace(-2, 4, 25):
        assert np.max(np.abs(np.linalg.eigvals(amplification(ga, 1.0, wh)))) <= 1.0 + 1e-8


@pytest.mark.parametrize("rho", [0.5, 0.9, 0.98, 1.0])
def test_second_order_errors_are_chung_hulberts(rho):
    """Period error and algorithmic damping of the principal roots against h omega: second
    order (no O(h omega) damping), with Chung and Hulbert's leading constants: for small
    Omega = omega h, Omega_bar / Omega - 1 = -(1/12 + ... ) and xi = c Omega^3 (Eqs. 28-29 in
    their expansion), here taken from the closed-form matrix of the same Omega."""
    ga = GeneralizedAlpha(rho, newton_tol=1e-15)
    for wh in (0.02, 0.05, 0.1):
        phi, xi = principal(amplification(ga, 1.0, wh))
        phi_c, xi_c = principal(chung_hulbert(rho, 1.0, wh))
        period = wh / phi - 1.0                     # T_bar / T - 1
        assert period == pytest.approx(wh / phi_c - 1.0, rel=1e-4, abs=1e-12)
        assert xi == pytest.approx(xi_c, rel=1e-3, abs=1e-12)
        # second order: the period error is O(Omega^2), the damping O(Omega^3)
        assert abs(period) <= 0.2 * wh * wh and abs(xi) <= 0.5 * wh ** 3 + 1e-12
    # the trapezoidal limit (rho 1): period error Omega^2 / 12, no damping
    if rho == 1.0:
        phi, xi = principal(amplification(ga, 1.0, 0.01))
        assert 0.01 / phi - 1.0 == pytest.approx(1e-4 / 12, rel=1e-3) and abs(xi) < 1e-9


class Kinked:
    """R = q'' - c + eps sign(q'' - c - 0.37 eps): no root, |R| >= 0.37 eps; the damped
    Newton method's line search must shrink (the full step overshoots to the other side of
    the kink) and runs out."""

    def __init__(self, c, eps):
        self.c, self.eps = c, eps

    def residual(self, t, q, qd, qdd):
        return qdd - self.c + self.eps * np.sign(qdd - self.c - 0.37 * self.eps)

    def jacobian(self, t, q, qd, qdd):
        return np.zeros((1, 1)), np.zeros((1, 1)), np.eye(1)


class Arctan:
    """R = atan(q'' - c): a root, but full Newton steps from far off diverge (a line search
    is needed)."""

    def __init__(self, c):
        self.c = c

    def residual(self, t, q, qd, qdd):
        return np.arctan(qdd - self.c)

    def jacobian(self, t, q, qd, qdd):
        return np.zeros((1, 1)), np.zeros((1, 1)), np.eye(1) / (1.0 + (qdd - self.c) ** 2)


def test_damped_newton_accepts_on_the_full_correction_only():
    ga = GeneralizedAlpha(0.9)
    h = 1.0
    k = (1 - ga.alpha_f) / (1 - ga.alpha_m)
    scale = max(k * ga.beta, k * ga.gamma) * h * h          # the correction's scale (|q| < 1)
    z = np.zeros(1)
    # a root behind a line search: converges to it (the step's q'' is the root)
    r = ga.step_damped(Arctan(5.0), 0.0, z, z, z, z, h)
    assert r.qdd[0] == pytest.approx(5.0, abs=1e-10)
    # no root, the residual never below eps (corrections of 10 tol): the line search runs out;
    # the shortened step lam |dx| (1/32 of the correction) must not count as converged
    eps = 10.0 * ga.newton_tol / scale
    with pytest.raises(NewtonFailure, match="line search"):
        ga.step_damped(Kinked(0.3, eps), 0.0, z, z, z, z, h)
