"""The reduced tangent-frame model (srms_core.reduced.tangent_model: mass_matrix, forcing,
linearise; Eq. 27-28) against an independent symbolic derivation of the same arm
(test/symbolic_oracle.py: sympy.physics.mechanics.LagrangesMethod, one mode per
link, every shape integral by sympy integration of the project's shape polynomials).

The project's own second evaluation (mass_and_bias_direct) shares its shape
integrals with the fast path; this one shares nothing but the parameters and the
shape polynomials' coefficients.  Planted: m int x phi dx of one link 1e-9 too
large in srms_core/reduced/shape_integrals.py fails both tests here (M off by 2.3e-13, its
linearisation by 5.2e-14) and no test of test_reduced.py or test_kernels.py (their
frequency and quadrature checks see it from 1e-7 on); m int phi^2 dx doubled fails
here at 1.6e-4 while the expansion-against-Jacobian tests of test_reduced.py pass."""
import numpy as np
import pytest

pytest.importorskip("sympy", reason="sympy not installed (the 'test' extra): the symbolic oracle needs it")

import srms_core  # noqa: E402
from srms_core.modes.ritz_basis import mode_basis  # noqa: E402
from srms_core.reduced.tangent_model import ReducedModel  # noqa: E402
from symbolic_oracle import symbolic_arm  # noqa: E402

ARM = srms_core.default_model()
#: (brakes, base, foreshortening): every gear inertia and both spring kinds appear
CASES = [((False, True, False), "fixed", False), ((False, True, False), "fixed", True),
         ((True, False, True), "free", True)]
N_STATES = 6


def _params(arm):
    return dict(L1=arm.L1, m1=arm.m1, EI1=arm.EI1, L2=arm.L2, m2=arm.m2, EI2=arm.EI2, L3=arm.L3, a=arm.a,
                Mp=arm.Mp, Ip=arm.Ip, Ms=arm.Ms, Is=arm.Is, dy=arm.dy, lam=arm.joint_stiffness, Ig=arm.joint_inertia)


@pytest.fixture(scope="module", params=CASES, ids=lambda c: f"{c[1]}-{'1' if c[2] else '0'}shortening")
def pair(request):
    locked, base, shortening = request.param
    arm = ARM.with_configuration(locked=locked, base=base)
    basis = mode_basis(arm, 1, "poly")
    model = ReducedModel(arm, basis, foreshortening=shortening)
    oracle = symbolic_arm(_params(arm), basis.shapes[0][0].poly.coef, basis.shapes[1][0].poly.coef,
                          base == "free", shortening)
    lay = model.layout
    # the oracle's order [X, Y, phi,] theta1..3, eta1, eta2 as indices into the model's q
    perm = np.concatenate([np.arange(lay.nb), lay.theta, lay.eta1, lay.eta2])
    assert oracle.names == (["X", "Y", "phi"] if model.free else []) + ["theta1", "theta2", "theta3", "eta1", "eta2"]
    return model, oracle, perm


def _states(model, seed):
    """Seeded states with large motions: any joint angles and Shuttle attitude, tip
    deflections ~0.5 m (elastic tip rotations ~0.1 rad), rates ~0.3 rad/s, ~0.5 m/s."""
    rng = np.random.default_rng(seed)
    lay, nq = model.layout, model.nq
    tip = np.concatenate([model.i1.tip[2:], model.i2.tip[2:]])      # phi_i(L_i) [m per unit]
    ie = np.concatenate([lay.eta1, lay.eta2])
    for _ in range(N_STATES):
        q = model.q_reference() + np.concatenate([5.0 * rng.normal(size=lay.nb), np.zeros(nq - lay.nb)])
        if model.free:
            q[2] = rng.uniform(-np.pi, np.pi)
        q[lay.theta] = rng.uniform(-np.pi, np.pi, 3)
        q[ie] = 0.5 * rng.normal(size=2) / tip
        qd = 0.3 * rng.normal(size=nq)
        qd[ie] = 0.5 * rng.normal(size=2) / tip
        yield q, qd, rng.uniform(-np.pi, np.pi, 3), 1e4 * rng.normal(size=3)


def _scaled(model, oracle, perm, q, qd, held, tau):
    """(M, forcing, h) of both, in the oracle's order, in the coordinates of unit mass
    diagonal (q_k sqrt(M_kk)): M_ij / sqrt(M_ii M_jj), f_i / sqrt(M_ii)."""
    Mo = oracle.mass_matrix(q[perm])
    d = 1.0 / np.sqrt(np.diag(Mo))
    Fo = oracle.forcing(q[perm], qd[perm], held, tau)
    ho = oracle.bias(q[perm], qd[perm])
    M = model.mass_matrix(q)[np.ix_(perm, perm)]
    F = model.forcing(q, qd, 2.5, lambda t, th, thd: tau * t / 2.5, held)[perm]   # tau(t) at t = 2.5 s
    h = model.mass_and_bias(q, qd)[1][perm]
    return (d[:, None] * M * d, d[:, None] * Mo * d), (d * F, d * Fo), (d * h, d * ho)


def test_mass_matrix_forcing_and_bias_equal_the_symbolic_lagrange_equations(pair):
    """At 6 seeded states per case (joint torques at t = 2.5 s from a callable): M to
    5e-15 of the unit diagonal, forcing and h to 5e-15 of their largest scaled
    component (achieved over the cases: M 1.8e-15, forcing 9.5e-16, h 1.9e-15: the
    rounding of two double-precision evaluations of the same exact function)."""
    model, oracle, perm = pair
    worst = np.zeros(3)
    for q, qd, held, tau in _states(model, 17):
        for k, (a, b) in enumerate(_scaled(model, oracle, perm, q, qd, held, tau)):
            err = np.max(np.abs(a - b)) / (1.0 if k == 0 else np.max(np.abs(b)))
            worst[k] = max(worst[k], err)
    assert np.all(worst < 5e-15), worst


def test_linearisation_and_shape_integrals_equal_the_symbolic_ones(pair):
    """linearise (Eq. 28): K is d^2V/dq^2 of the oracle and M its M(q0) at rest; the
    project's stiffness, shortening, tip and tip-slope integrals equal sympy's
    (achieved 4.4e-16 relative)."""
    model, oracle, perm = pair
    K, M = model.linearise()
    Ko = oracle.stiffness()
    assert np.array_equal(np.diag(K[np.ix_(perm, perm)]) != 0, np.diag(Ko) != 0)
    assert np.allclose(K[np.ix_(perm, perm)], Ko, rtol=1e-14, atol=1e-14 * np.abs(Ko).max())  # achieved 6e-20
    Mo = oracle.mass_matrix(model.q_reference()[perm])
    d = 1.0 / np.sqrt(np.diag(Mo))
    assert np.max(np.abs(d[:, None] * (M[np.ix_(perm, perm)] - Mo) * d)) < 2e-15          # achieved 3.1e-16
    for ints, sym in zip((model.i1, model.i2), oracle.shape_integrals):
        assert ints.K[0, 0] == pytest.approx(float(sym["K"]), rel=2e-15)
        assert ints.D[0, 0] == pytest.approx(float(sym["D"]), rel=2e-15)
        assert ints.tip[2] == pytest.approx(float(sym["tip"]), rel=2e-15)
        assert ints.tip_slope[0] == pytest.approx(float(sym["tip_slope"]), rel=2e-15)
