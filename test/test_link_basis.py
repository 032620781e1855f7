"""Craig-Bampton link basis (srms_core.modes.craig_bampton) against independent references:
the Hermite finite elements of test/fem_reference.py for the link alone, and the
exact modal analysis for the assembled reduced model."""
import numpy as np
import pytest
import scipy.linalg
import scipy.optimize

import srms_core
from srms_core.exact.eigen import frequencies
from srms_core.modes.craig_bampton import craig_bampton_basis, fixed_interface_beta, fixed_interface_modes, residual_shapes
from srms_core.reduced.tangent_model import ReducedModel

from fem_reference import beam_matrices

ARM = srms_core.default_model()
L, M_B, EI = ARM.L2, ARM.m2, ARM.EI2


def _clamped_clamped_fem(n=64):
    K, M = beam_matrices(EI, M_B, L, n)
    inner = np.arange(2, 2 * n)                       # drop v, v' at both ends
    return K[np.ix_(inner, inner)], M[np.ix_(inner, inner)], np.linspace(0.0, L, n + 1)


def test_clamped_clamped_wavenumbers_are_the_roots_of_the_frequency_equation():
    """fixed_interface_beta (Newton) against scipy's brentq on brackets around (r + 1/2) pi,
    and the first three against the tabulated 4.7300407449, 7.8532046241, 10.9956078380
    (Blevins, Formulas for natural frequency and mode shape, Table 8-1)."""
    beta = fixed_interface_beta(60)
    f = lambda b: np.cos(b) - 1.0 / np.cosh(b)
    ref = np.array([scipy.optimize.brentq(f, (r + 0.5) * np.pi - 0.5, (r + 0.5) * np.pi + 0.5, xtol=1e-15, rtol=1e-15)
                    for r in range(1, 61)])
    assert np.max(np.abs(beta / ref - 1.0)) <= 1e-15                   # achieved 2.2e-16
    assert beta[:3] == pytest.approx([4.7300407449, 7.8532046241, 10.9956078380], abs=1e-10)


def test_fixed_interface_modes_are_the_clamped_clamped_modes():
    K, M, _ = _clamped_clamped_fem()
    fem = np.sqrt(scipy.linalg.eigh(K, M, eigvals_only=True)[:3])
    shapes, omega = fixed_interface_modes(L, M_B, EI, 1.05 * fem[2])
    assert len(shapes) == 3
    assert np.allclose(omega, fem, rtol=1e-6)                     # the FEM's own error: 2e-8, 2e-7, 6e-7
    x = np.linspace(0.0, L, 7)
    for sh in shapes:                                             # clamped at both ends
        assert np.allclose(sh(x[[0, -1]]), 0.0, atol=1e-12) and np.allclose(sh(x[[0, -1]], 1), 0.0, atol=1e-11)


def test_residual_shapes_are_the_static_deflections_under_body_loads():
    K, M, nodes = _clamped_clamped_fem()
    n = len(nodes) - 1
    h = L / n
    for shape, load in zip(residual_shapes(L, M_B, []), (lambda x: np.ones_like(x), lambda x: x / L)):
        # consistent load vector of p(x) on Hermite elements, by 4-point Gauss per element
        xg, wg = np.polynomial.legendre.leggauss(4)
        f = np.zeros(2 * (n + 1))
        for e in range(n):
            s = 0.5 * (xg + 1.0)
            N = np.array([1 - 3 * s**2 + 2 * s**3, h * (s - 2 * s**2 + s**3), 3 * s**2 - 2 * s**3, h * (s**3 - s**2)])
            f[2 * e:2 * e + 4] += N @ (0.5 * h * wg * load(nodes[e] + s * h))
        u = np.linalg.solve(K, f[2:2 * n])
        w = np.concatenate([[0.0], u[0::2], [0.0]])
        mine = shape(nodes)
        assert np.allclose(mine / np.max(np.abs(mine)), w / np.max(np.abs(w)), atol=1e-9)  # nodally exact FEM


CASES = [(lk, b) for lk in ("1-1-1", "0-1-1", "1-0-1", "1-1-0", "0-0-1", "0-0-0") for b in ("fixed", "free")]


@pytest.mark.parametrize("joints,base", CASES)
def test_reduced_model_has_the_exact_frequencies_below_the_cut_off(joints, base):
    arm = ARM.with_configuration(locked=srms_core.parse_joints(joints), base=base)
    basis = craig_bampton_basis(arm, 30.0)
    assert basis.n_per_link == (4, 4) and len(basis.omega_ref) == 0   # links' own modes lie above 396 rad/s
    w, _, _ = ReducedModel(arm, basis).eigen()
    exact = frequencies(arm, 3).omega
    err = np.abs(w[:3] / exact - 1.0)
    # below the cut-off and a little above: achieved <= 8e-8 (the 0-1-1 rotor mode at
    # 23.1 rad/s: 8e-9); 66-93 rad/s: <= 1.1e-5 (quasi-static correction only)
    assert np.all(err[exact < 35.0] < 1e-7), err
    assert np.all(err[exact < 100.0] < 3e-5), err


def test_basis_converges_with_the_cut_off_for_heavy_links():
    """Links of 300 kg/m against a 3 t payload: their own modes fall below the cut-off,
    join the basis, and the error of the coupled modes below it falls."""
    arm = ARM.with_values({"link1.mass_per_length": 300.0, "link2.mass_per_length": 300.0,
                           "payload.mass": 3000.0}).with_configuration(locked=(False, True, True))
    exact = frequencies(arm, 8).omega
    worst = []
    for cut in (20.0, 60.0, 150.0, 400.0):
        b = craig_bampton_basis(arm, cut)
        w, _, _ = ReducedModel(arm, b).eigen()
        k = int(np.count_nonzero(exact < 60.0))                  # the same modes for every cut-off
        worst.append(np.max(np.abs(w[:k] / exact[:k] - 1.0)))
        assert len(b.omega_ref) == sum(int(np.count_nonzero(
            fixed_interface_modes(Lk, 300.0, EIk, cut)[1] < cut)) for Lk, EIk in ((arm.L1, arm.EI1), (arm.L2, arm.EI2)))
    assert worst[0] > 1e-4 and worst[-1] < 1e-6                  # achieved 4.5e-4 .. 2.3e-7
    assert all(a >= b for a, b in zip(worst, worst[1:]))


def test_bad_cut_off():
    for bad in (0.0, -1.0, float("nan"), "30", True):
        with pytest.raises(ValueError, match="max_frequency"):
            craig_bampton_basis(ARM, bad)
