"""Reduced tangent-frame model (srms_core.modes.ritz_basis, shape_integrals, inertia_expansion,
chain_kinematics, reduced_model; api.lagrange): shapes, integrals, mass matrix and
velocity terms, linearisation (Eq. 28) against the exact modal analysis, Tables 2-3,
convergence, the foreshortened kinematics and the analytic Jacobian, bad inputs."""
import dataclasses
import json
import math

import numpy as np
import pytest

import srms_core
from srms_core.exact.eigen import frequencies
from srms_core.modes.craig_bampton import craig_bampton_basis
from srms_core.api import lagrange_report, omega_lag
from srms_core.modes.ritz_basis import clamped_free_basis, clamped_free_beta, mode_basis
from srms_core.reduced.tangent_model import ReducedModel
from srms_core.reduced.shape_integrals import LinkIntegrals

ARM = srms_core.default_model()
CONFIGS = [((True, True, True), "fixed"), ((True, True, True), "free"), ((True, False, True), "fixed"),
           ((True, False, True), "free"), ((True, True, False), "fixed"), ((False, True, True), "free")]


def _model(locked=(True, False, True), base="free", n=1, source="poly", theta_deg=None):
    arm = ARM.with_configuration(locked=locked, base=base, theta_deg=theta_deg)
    return ReducedModel(arm, mode_basis(arm, n, source))


# -- shapes and integrals ------------------------------------------------------------
def test_clamped_free_functions_satisfy_their_boundary_conditions():
    beta = clamped_free_beta(6)
    assert np.allclose(np.cos(beta) * np.cosh(beta), -1.0, atol=1e-9 * np.cosh(beta))
    b = clamped_free_basis(ARM, 6)
    L = ARM.L1
    for sh in b.shapes[0]:
        assert abs(sh(np.array([0.0]))[0]) < 1e-12 and abs(sh(np.array([0.0]), 1)[0]) < 1e-12
        scale = np.max(np.abs(sh(np.linspace(0, L, 200), 2)))
        assert abs(sh(np.array([L]), 2)[0]) < 1e-9 * scale          # no moment at the free end
        assert abs(sh(np.array([L]), 3)[0]) < 1e-8 * scale * 50 / L  # no shear
        assert abs(abs(sh(np.array([L]))[0]) - 2.0) < 1e-9
    ints = LinkIntegrals.compute(b.shapes[0], L, ARM.m1, ARM.EI1)
    G = ints.S[2:, 2:]
    off = G - np.diag(np.diag(G))
    assert np.max(np.abs(off)) < 1e-9 * np.max(np.diag(G))           # orthogonal
    # generalised stiffness / mass = clamped-free frequencies squared
    assert np.allclose(np.sqrt(np.diag(ints.K) / np.diag(G)), b.omega_ref[:6], rtol=1e-9)


def test_polynomial_integrals_are_exact():
    b = mode_basis(ARM, 2, "poly")
    exact = LinkIntegrals.compute(b.shapes[1], ARM.L2, ARM.m2, ARM.EI2)
    gauss = LinkIntegrals.compute(b.shapes[1], ARM.L2, ARM.m2, ARM.EI2, quadrature=40)
    for a, g in ((exact.S, gauss.S), (exact.K, gauss.K), (exact.first, gauss.first)):
        assert np.allclose(a, g, rtol=1e-12, atol=1e-12 * np.max(np.abs(a)))
    for sh in b.shapes[0] + b.shapes[1]:
        c = sh.poly.coef
        assert abs(c[0]) < 1e-15 and abs(c[1]) < 1e-15                 # w(0) = w'(0) = 0


# -- mass matrix, velocity terms, momentum ---------------------------------------------
@pytest.mark.parametrize("base,n", [("fixed", 1), ("free", 1), ("free", 2)])
def test_expansion_equals_jacobian_form_and_christoffel(base, n):
    m = _model(base=base, n=n)
    rng = np.random.default_rng(7)
    q = m.q_reference() + 0.4 * rng.normal(size=m.nq)
    qd = rng.normal(size=m.nq)
    M, h = m.mass_and_bias(q, qd)
    Md, hd = m.mass_and_bias_direct(q, qd)
    assert np.allclose(M, Md, rtol=0, atol=1e-13 * np.abs(Md).max())
    assert np.allclose(h, hd, rtol=0, atol=1e-12 * np.abs(hd).max())
    assert np.allclose(M, M.T) and np.all(np.linalg.eigvalsh(M) > 0)
    # Christoffel form from finite-difference dM/dq (Eq. 27: d/dt dT/dq' - dT/dq)
    eps = 1e-6
    dM = np.empty((m.nq, m.nq, m.nq))
    for k in range(m.nq):
        e = np.zeros(m.nq)
        e[k] = eps
        dM[:, :, k] = (m.mass_matrix(q + e) - m.mass_matrix(q - e)) / (2 * eps)
    hc = np.einsum("ijk,j,k->i", dM, qd, qd) - 0.5 * np.einsum("jki,j,k->i", dM, qd, qd)
    assert np.max(np.abs(hc - h)) < 1e-7 * np.max(np.abs(h))


@pytest.mark.parametrize("base", ["fixed", "free"])
@pytest.mark.parametrize("foreshortening", [False, True])
def test_inertia_forces_and_their_jacobian(base, foreshortening):
    """The expansion (with the extended coordinates of foreshortening) equals the
    body-point Jacobian form, and its analytic derivatives equal central differences."""
    arm = ARM.with_configuration(locked=(False, True, True), base=base)
    m = ReducedModel(arm, craig_bampton_basis(arm), foreshortening=foreshortening)
    rng = np.random.default_rng(11)
    q = m.q_reference() + 0.3 * rng.normal(size=m.nq)
    qd, qdd = rng.normal(size=m.nq), rng.normal(size=m.nq)
    M, F, Kq, Cq = m.inertial_residual(q, qd, qdd)
    Md, hd = m.mass_and_bias_direct(q, qd)
    assert np.allclose(M, Md, rtol=0, atol=1e-14 * np.abs(Md).max())          # achieved 4e-16
    assert np.allclose(F, Md @ qdd + hd, rtol=0, atol=1e-14 * np.abs(F).max())
    eps = 1e-6
    I = np.eye(m.nq)
    res = m.inertial_residual
    Kfd = np.array([(res(q + eps * I[k], qd, qdd, False)[1] - res(q - eps * I[k], qd, qdd, False)[1])
                    / (2 * eps) for k in range(m.nq)]).T
    Cfd = np.array([(res(q, qd + eps * I[k], qdd, False)[1] - res(q, qd - eps * I[k], qdd, False)[1])
                    / (2 * eps) for k in range(m.nq)]).T
    assert np.max(np.abs(Kq - Kfd)) < 1e-8 * np.abs(Kfd).max()                 # achieved <= 9e-10
    assert np.max(np.abs(Cq - Cfd)) < 1e-8 * np.abs(Cfd).max()


def test_foreshortening_moves_the_tip_inward_by_the_arc_length_it_takes():
    """A bent link keeps its length: the tip's axial shortening is 1/2 int w'^2 dx,
    computed here by quadrature of the deflected shape itself."""
    arm = ARM.with_configuration(theta_deg=(0.0, 0.0, 0.0))
    m = ReducedModel(arm, craig_bampton_basis(arm), foreshortening=True)
    q = m.q_reference(np.zeros(3))
    q[m.layout.eta1] = [0.3, -0.02, 0.05, 0.01]             # a visible bend of link 1 (m, rad)
    x = np.linspace(0.0, arm.L1, 20001)
    w1 = sum(c * sh(x, 1) for c, sh in zip(q[m.layout.eta1], m.basis.shapes[0]))
    short = 0.5 * np.trapezoid(w1**2, x)
    tipw = sum(c * sh(np.array([arm.L1]))[0] for c, sh in zip(q[m.layout.eta1], m.basis.shapes[0]))
    O2 = m.kinematics(q)["G"][0] - (arm.L2 + arm.L3 + arm.a) * np.array([math.cos(q[4] * 0 + m.g2 @ q),
                                                                      math.sin(m.g2 @ q)])
    assert O2 == pytest.approx([arm.L1 - short, tipw], rel=0, abs=1e-9)
    rigid = ReducedModel(arm, craig_bampton_basis(arm), foreshortening=False)
    O2r = rigid.kinematics(q)["G"][0] - (arm.L2 + arm.L3 + arm.a) * np.array([math.cos(rigid.g2 @ q),
                                                                            math.sin(rigid.g2 @ q)])
    assert O2r == pytest.approx([arm.L1, tipw], rel=0, abs=1e-12)


def test_momentum_matches_the_noether_charges():
    m = _model(base="free", n=2)
    rng = np.random.default_rng(3)
    q = m.q_reference() + 0.3 * rng.normal(size=m.nq)
    qd = rng.normal(size=m.nq)
    P, H = m.momentum(q, qd)
    p = m.mass_matrix(q) @ qd                      # generalised momenta
    assert np.allclose(P, p[:2], rtol=1e-12)
    assert math.isclose(H, p[2] + q[0] * p[1] - q[1] * p[0], rel_tol=1e-12)
    # the charge rows that the free-base integration and the sample projection solve with
    assert np.allclose(m.charge_matrix(q) @ qd, [P[0], P[1], H], rtol=1e-12, atol=0.0)


def test_kinetic_energy_of_a_rigid_rotation_about_the_shoulder():
    m = _model(locked=(True, True, True), base="fixed")
    q = m.q_reference()
    qd = np.zeros(m.nq)
    qd[m.layout.theta[0]] = 1.0
    a = ARM
    L, c = a.L1 + a.L2, a.L3 + a.a
    I = a.m1 * a.L1**3 / 3 + a.m2 * (a.L2**3 / 3 + a.L2**2 * a.L1 + a.L2 * a.L1**2) + a.Mp * (L + c)**2 + a.Ip
    assert math.isclose(0.5 * qd @ m.mass_matrix(q) @ qd, 0.5 * I, rel_tol=1e-12)


def test_new_integrals_build_a_new_consistent_model_and_leave_the_old_one():
    """ReducedModel is immutable: other shape integrals (here a coarse 4-point quadrature
    of clamped-free shapes, K off by 2 %) give a new model whose every matrix follows
    them; the former set_integrals replaced i1, i2 and g_i in place and left K, M_const
    and the expansion of the old integrals."""
    arm = ARM.with_configuration(locked=(True, False, True), base="free")
    basis = clamped_free_basis(arm, 2)
    m = ReducedModel(arm, basis)
    K0 = m.K.copy()
    coarse = (LinkIntegrals.compute(basis.shapes[0], arm.L1, arm.m1, arm.EI1, quadrature=4),
              LinkIntegrals.compute(basis.shapes[1], arm.L2, arm.m2, arm.EI2, quadrature=4))
    new = m.with_integrals(*coarse)
    ref = ReducedModel(arm, basis, quadrature=4)                  # the integrals computed inside
    assert new is not m and new.i1 is coarse[0] and not hasattr(m, "set_integrals")
    assert np.abs(ref.K - m.K).max() > 1e-2 * np.abs(m.K).max()   # the test can tell them apart (2.1 %)
    rng = np.random.default_rng(2)
    q, qd = m.q_reference() + 0.3 * rng.normal(size=m.nq), rng.normal(size=m.nq)
    np.testing.assert_array_equal(new.K, ref.K)
    for a, r in zip(new.mass_and_bias(q, qd), ref.mass_and_bias(q, qd)):
        np.testing.assert_array_equal(a, r)
    np.testing.assert_array_equal(new.eigen()[0], ref.eigen()[0])
    np.testing.assert_array_equal(m.K, K0)                        # the old model keeps its own
    np.testing.assert_array_equal(m.mass_matrix(q), ReducedModel(arm, basis).mass_matrix(q))
    # tip slopes: the angles, the expansion and the Jacobian form all follow the new ones
    slope = dataclasses.replace(m.i1, tip_slope=m.i1.tip_slope + 0.01)
    bent = m.with_integrals(slope, m.i2)
    lay = bent.layout
    alpha2 = q[2] + q[lay.theta[0]] + q[lay.theta[1]] + (m.i1.tip_slope + 0.01) @ q[lay.eta1]   # by hand
    assert bent.points(q)["alpha"][1] == pytest.approx(alpha2, rel=1e-14)
    M, h = bent.mass_and_bias(q, qd)
    Md, hd = bent.mass_and_bias_direct(q, qd)
    assert np.allclose(M, Md, rtol=0, atol=1e-13 * np.abs(Md).max())           # achieved 2e-16 (h: 5e-16)
    assert np.allclose(h, hd, rtol=0, atol=1e-12 * np.abs(hd).max())
    with pytest.raises(ValueError, match="integrals must be 2 LinkIntegrals"):
        ReducedModel(arm, basis, integrals=(m.i1,))


# -- linearisation (Eq. 28) ------------------------------------------------------------
@pytest.mark.parametrize("locked,base", CONFIGS)
def test_omega_lag_equals_exact_fundamental_at_reference(locked, base):
    arm = ARM.with_configuration(locked=locked, base=base)
    exact = frequencies(arm, 1).omega[0]
    w_exact_shapes, _, _ = ReducedModel(arm, mode_basis(arm, 1, "exact")).eigen()
    w_tight_poly, _, _ = ReducedModel(arm, mode_basis(arm, 1, "poly", tol=1e-9)).eigen()
    assert abs(w_exact_shapes[0] / exact - 1) <= 1e-6
    assert abs(w_tight_poly[0] / exact - 1) <= 1e-6


def test_near_zero_modes_are_reported_apart():
    w, nz = omega_lag(ARM.with_configuration(locked=(True, False, True), base="free"))
    assert len(nz) == 4 and np.all(nz < 1e-3) and w[0] > 0.5


# paper Table 2 (fixed base, 1-0-1, theta3 = 0) and Table 3 (1-1-0, theta2 = 0); mode
# sets at theta2 = theta3 = 0
TABLE2 = {0: 1.02, 30: 0.98, 60: 0.82, 90: 0.73}
TABLE3 = {0: 0.40, 30: 0.34, 60: 0.29, 90: 0.27}


#: entries off by more than the paper's rounding (0.005 rad/s), with the data set's known gap
#: (msg_docs/dataset.md; omega_det shares it): relative bound, achieved in the comment
OFF_ROUNDING = {(1, 30): 0.01,        # Table 2 at 30 deg: +0.58 %
                (2, 30): 0.035}       # Table 3 at 30 deg: +3.13 %


@pytest.mark.parametrize("table,locked,axis", [(TABLE2, (True, False, True), 1), (TABLE3, (True, True, False), 2)])
def test_tables_2_and_3(table, locked, axis):
    """Regression check of the calibrated data set (Table 2's angles were used in the fit)
    and of the tangent-frame claim: one mode set serves all angles."""
    arm = ARM.with_configuration(locked=locked, base="fixed")
    for ang, paper in table.items():
        th = [90.0, 0.0, 0.0]
        th[axis] = ang
        w, _ = omega_lag(arm, (90, 0, 0), th, 1)
        det = frequencies(arm.with_configuration(theta_deg=th), 1).omega[0]
        # omega_Lag = omega_det with the modes of (90, 0, 0): achieved 2.5e-7 at most (Table 2 at 60 deg)
        assert abs(w[0] / det - 1) < 1e-6, (ang, w[0], det)
        # against the paper's printed omega_Lag (two decimals): within its rounding, or the known gap
        if (axis, ang) in OFF_ROUNDING:
            assert 0.005 < abs(w[0] - paper) and abs(w[0] / paper - 1) < OFF_ROUNDING[axis, ang], (ang, w[0], paper)
        else:
            assert abs(w[0] - paper) <= 0.005, (ang, w[0], paper)


def test_more_modes_per_link_converge_to_exact_frequencies():
    arm = ARM.with_configuration(locked=(True, True, True), theta_deg=(90, 60, 30))
    exact = frequencies(arm, 2).omega
    errs = []
    for n in (1, 2, 3):
        w, _ = omega_lag(arm, (90, 0, 0), None, n, source="exact")
        errs.append(np.abs(w[:2] / exact - 1))
    errs = np.array(errs)
    assert errs[0, 0] > 1e-4 and errs[0, 1] > 1e-2          # one mode set from another configuration
    assert np.all(errs[1:] < 1e-7)                           # two modes per link: converged
    assert np.all(errs[1] <= errs[0])
    # assumed clamped-free modes converge too, slowly and from above (Ritz)
    cf = [ReducedModel(arm, clamped_free_basis(arm, n)).eigen(arm.theta)[0][0] for n in (1, 2, 4, 8)]
    assert np.all(np.diff(cf) < 0) and cf[-1] > exact[0] and cf[-1] / exact[0] - 1 < 0.01


# -- report and bad inputs ---------------------------------------------------------------
def test_lagrange_report_is_json_ready():
    rep = lagrange_report(ARM.with_configuration(locked=(True, False, True)), (90, 0, 0), (90, 60, 0))
    json.dumps(rep)
    assert rep["schema"] == "srms.lagrange/1"
    assert abs(rep["omega_rad_s"][0] - 0.8177) < 1e-3
    assert rep["inputs"]["theta_deg"] == [90.0, 60.0, 0.0] and rep["inputs"]["modes_at_deg"] == [90.0, 0.0, 0.0]
    assert rep["modal_labels"] == ["link1.mode1", "link2.mode1"]


@pytest.mark.parametrize("kwargs,match", [
    ({"modes_per_link": 0}, "modes_per_link"), ({"modes_per_link": 2.5}, "modes_per_link"),
    ({"theta_deg": (90, 0)}, "theta_deg"), ({"theta_deg": (90, float("nan"), 0)}, r"theta_deg\[1\]"),
    ({"modes_at_deg": (90, 0, 400)}, r"modes_at_deg\[2\]"), ({"source": "fem"}, "source"),
    ({"tol": 0.0}, "tol"), ({"theta_deg": "90 0 0"}, "theta_deg"),
])
def test_bad_inputs_name_the_parameter(kwargs, match):
    with pytest.raises(ValueError, match=match):
        lagrange_report(ARM, **kwargs)


def test_bad_basis_inputs():
    with pytest.raises(ValueError, match="n_per_link"):
        clamped_free_basis(ARM, 0)


def test_point_jacobian_takes_only_the_payload_centre():
    with pytest.raises(ValueError, match=r"^point must be one of G, got 'ee'"):
        _model().point_jacobian(_model().q_reference(), "ee")
