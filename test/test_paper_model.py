"""The paper's determinant (srms_core.exact.paper_model): published values, each row
against the boundary condition it claims, and limits with independent closed
forms / a small FE reference.  Everything compared is computed here."""
import math

import numpy as np
import pytest
from scipy import linalg, optimize

from srms_core import default_model, parse_joints
from srms_core.model.paper_tables import TABLE1, TABLE2, TABLE3, ROUNDING
from srms_core.exact.paper_model import NEAR_ZERO_RAD_S, paper_coefficients, paper_frequencies, paper_matrix, paper_mode, w_rows

ARM = default_model()


def table_tol(ref, rel=0.0):
    """Printed two-decimal values: half a unit of rounding plus ``rel`` of the value."""
    return ROUNDING + rel * ref


def case(joints, base, theta=(90.0, 0.0, 0.0), arm=ARM):
    return arm.with_configuration(locked=parse_joints(joints), base=base, theta_deg=theta)


# ---------------------------------------------------------------------------
# published values.  Regression checks of the calibrated data set: the fixed-base
# Table 1 entries of 0-1-1, 1-0-1, 1-1-0, 1-1-1 and Table 2 are the ones the data set
# was fitted to (msg_docs/dataset.md; the fit used the full model, whose frequencies
# these are within 3e-4), so agreement is no validation.  Validation of the
# calibration: the free-base entries and Table 3, not used in the fit.
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("joints", ["0-1-1", "1-0-1", "1-1-0", "1-1-1"])
def test_regression_of_the_calibrated_data_set_table1_fixed_base(joints):
    """Within the rounding (achieved 0.0030, 0-1-1)."""
    ref = TABLE1[joints][1]
    w, _ = paper_frequencies(case(joints, "fixed"), n_modes=1)
    assert abs(w[0] - ref) <= table_tol(ref), (joints, w[0], ref)


@pytest.mark.parametrize("joints", ["0-1-1", "1-0-1", "1-1-0"])
def test_validation_table1_free_base_entries_that_a_consistent_model_can_match(joints):
    """Not fitted: within the rounding plus 0.5 % (achieved 0.0055, 0.0043, 0.0067 =
    0.7, 0.4, 1.4 %).  The other free-base entries are inconsistent in the paper (below
    their fixed-base values, or 1-1-1: 0.31 against 0.24 from the paper's own equations)."""
    ref = TABLE1[joints][0]
    w, _ = paper_frequencies(case(joints, "free"), n_modes=1)
    assert abs(w[0] - ref) <= table_tol(ref, 0.005), (joints, w[0], ref)


def test_free_base_fundamental_not_below_fixed_base_one():
    # interlacing: holding the base adds constraints (at theta = (90, 0, 0) the
    # paper model is an exact Lagrangian system, see the FE test below); the
    # paper's 0-0-0, 0-0-1, 0-1-0, 1-0-0 entries violate this
    for joints in TABLE1:
        wf, _ = paper_frequencies(case(joints, "free"), n_modes=1)
        wx, _ = paper_frequencies(case(joints, "fixed"), n_modes=1)
        assert wf[0] >= wx[0] * (1 - 1e-9), joints


@pytest.mark.parametrize("theta2", sorted(TABLE2))
def test_regression_of_the_calibrated_data_set_table2_theta2_sweep(theta2):
    """Within the rounding plus 0.1 % (achieved 0.0059 at 30 deg, the fit's worst entry)."""
    ref = TABLE2[theta2][0]
    w, _ = paper_frequencies(case("1-0-1", "fixed", (90.0, theta2, 0.0)), n_modes=1)
    assert abs(w[0] - ref) <= table_tol(ref, 0.001), (theta2, w[0], ref)


@pytest.mark.parametrize("theta3", sorted(TABLE3))
def test_validation_table3_theta3_sweep(theta3):
    """Not fitted (except 0 deg, the 1-1-0 fixed-base case of Table 1): within the rounding
    (achieved 0.0045 at 90 deg).  The paper's own equations reproduce the 30 and 60 deg
    entries, which the full model does not (docs/reproduction.md)."""
    ref = TABLE3[theta3][0]
    w, _ = paper_frequencies(case("1-1-0", "fixed", (90.0, 0.0, theta3)), n_modes=1)
    assert abs(w[0] - ref) <= table_tol(ref), (theta3, w[0], ref)


# ---------------------------------------------------------------------------
# rows: against the printed Eq. 21 (typos corrected, each marked)
# ---------------------------------------------------------------------------
def eq21(arm, w, lam1, lam2, lam3):
    """The paper's 7x7 elements d_ij (Eq. 21; columns A1 B1 C1 D1 A2 B2 C2 with
    D2 = -B2), typed from the paper.  'TYPO' marks a corrected element."""
    k1 = math.sqrt(w) * (arm.m1 / arm.EI1) ** 0.25
    k2 = math.sqrt(w) * (arm.m2 / arm.EI2) ** 0.25
    EI1, EI2, Mp, Ip, Ms, Is, dy = arm.EI1, arm.EI2, arm.Mp, arm.Ip, arm.Ms, arm.Is, arm.dy
    aL3, M2 = arm.a + arm.L3, arm.m2 * arm.L2
    t1, t2, t3 = arm.theta
    cos = math.cos
    S1, C1, Sh1, Ch1 = math.sin(k1 * arm.L1), cos(k1 * arm.L1), math.sinh(k1 * arm.L1), math.cosh(k1 * arm.L1)
    S2, C2, Sh2, Ch2 = math.sin(k2 * arm.L2), cos(k2 * arm.L2), math.sinh(k2 * arm.L2), math.cosh(k2 * arm.L2)
    R = arm.L2 + aL3 * cos(t3)
    w2 = w * w
    J = Is + dy ** 2 * Ms
    P = S2 + Sh2 + EI2 * k2 * (C2 + Ch2) / lam3
    d = np.zeros((7, 7))
    d[0, 0] = d[0, 2] = k1 * J * w2
    d[0, 1] = EI1 * k1 ** 2 * (-1 + J * w2 / lam1) + w2 * dy * Ms * cos(t1)
    d[0, 3] = EI1 * k1 ** 2 * (1 - J * w2 / lam1) + w2 * dy * Ms * cos(t1)
    d[1, 0] = EI1 * k1 ** 3 + w2 * k1 * dy * Ms * cos(t1)
    d[1, 1] = w2 * Ms * (1 + k1 ** 2 * dy * EI1 * cos(t1) / lam1)
    d[1, 2] = -EI1 * k1 ** 3 + w2 * k1 * dy * Ms * cos(t1)
    d[1, 3] = w2 * Ms * (1 - k1 ** 2 * dy * EI1 * cos(t1) / lam1)
    d[2, 0] = k1 * (Ip + Mp * R ** 2) * w2 * C1 + S1 * (EI1 * k1 ** 2 + Mp * R * w2 * cos(t2))
    d[2, 1] = C1 * (Mp * w2 * cos(t2) * R + EI1 * k1 ** 2) - w2 * Ip * k1 * S1 - w2 * Mp * k1 * R ** 2 * S1
    d[2, 2] = k1 * (Ip + Mp * R ** 2) * w2 * Ch1 - Sh1 * (EI1 * k1 ** 2 - Mp * R * w2 * cos(t2))
    d[2, 3] = Ch1 * (Mp * w2 * cos(t2) * R - EI1 * k1 ** 2) + w2 * Ip * k1 * Sh1 + w2 * Mp * k1 * R ** 2 * Sh1
    d[2, 4] = (w2 * (Mp * R * S2 + Ip * k2 * C2)
               + w2 * (-Ip * k2 ** 2 * EI2 * S2 / lam3 + k2 * aL3 * Mp * cos(t3) * R * (C2 - EI2 * k2 * S2 / lam3)))
    d[2, 5] = w2 * Mp * R * (C2 - Ch2) - w2 * Ip * k2 * P - w2 * Mp * k2 * cos(t3) * aL3 * R * P
    d[2, 6] = (w2 * (Mp * R * Sh2 + Ip * k2 * Ch2)
               + w2 * (Ip * k2 ** 2 * EI2 * Sh2 / lam3 + k2 * aL3 * Mp * cos(t3) * R * (Ch2 + EI2 * k2 * Sh2 / lam3)))
    d[3, 0] = k1 * C1 * (-EI1 * k1 ** 2 + Mp * w2 * cos(t2) * R) + (Mp + M2) * w2 * S1
    # TYPO d42: printed with a stray "+ (Mp + M2) w^2 Sh1" and without the factor S1
    d[3, 1] = w2 * (Mp + M2) * C1 + EI1 * k1 ** 3 * S1 - k1 * Mp * w2 * cos(t2) * R * S1
    d[3, 2] = k1 * Ch1 * (EI1 * k1 ** 2 + Mp * w2 * cos(t2) * R) + (Mp + M2) * w2 * Sh1
    d[3, 3] = w2 * (Mp + M2) * Ch1 + EI1 * k1 ** 3 * Sh1 + k1 * Mp * w2 * cos(t2) * R * Sh1
    d[3, 4] = (w2 / (k2 * lam3) * (-k2 ** 2 * aL3 * Mp * cos(t2 + t3) * (-lam3 * C2 + EI2 * k2 * S2))
               + w2 * cos(t2) * Mp * S2)
    d[3, 5] = w2 * Mp * cos(t2) * (C2 - Ch2) - w2 * k2 * aL3 * Mp * cos(t2 + t3) * P
    d[3, 6] = (w2 / (k2 * lam3) * (k2 ** 2 * aL3 * Mp * cos(t2 + t3) * (lam3 * Ch2 + EI2 * k2 * Sh2))
               + w2 * cos(t2) * Mp * Sh2)
    d[4, 4] = d[4, 6] = k2 * lam2
    d[4, 5] = 2 * EI2 * k2 ** 2
    # TYPO d61, d63: stray factor C1 on the (a + L3) Mp cos(t2 + t3) term
    d[5, 0] = w2 * (Ip * k1 * C1 + k1 * aL3 * Mp * C1 * cos(t3) * R) + w2 * aL3 * Mp * cos(t2 + t3) * S1
    d[5, 1] = w2 * (aL3 * Mp * C1 * cos(t2 + t3) - Ip * k1 * S1) - w2 * k1 * aL3 * Mp * cos(t3) * R * S1
    d[5, 2] = w2 * (Ip * k1 * Ch1 + k1 * aL3 * Mp * Ch1 * cos(t3) * R) + w2 * aL3 * Mp * cos(t2 + t3) * Sh1
    # TYPO d64: C1 printed for Ch1
    d[5, 3] = w2 * (aL3 * Mp * Ch1 * cos(t2 + t3) + Ip * k1 * Sh1) + w2 * k1 * aL3 * Mp * cos(t3) * R * Sh1
    d[5, 4] = (EI2 * k2 ** 2 * S2 + w2 * (aL3 * Mp * cos(t3) * S2 + Ip * k2 * (C2 - EI2 * k2 * S2 / lam3))
               + k2 * aL3 ** 2 * Mp * w2 * (C2 - EI2 * k2 * S2 / lam3))
    # TYPO d66: the Ip and (a + L3)^2 Mp terms are printed with "+"
    d[5, 5] = (EI2 * k2 ** 2 * (C2 + Ch2) + w2 * aL3 * Mp * cos(t3) * (C2 - Ch2) - w2 * Ip * k2 * P
               - k2 * aL3 ** 2 * Mp * w2 * P)
    d[5, 6] = (w2 * (aL3 * Mp * cos(t3) * Sh2 + Ip * k2 * (Ch2 + EI2 * k2 * Sh2 / lam3)) - EI2 * k2 ** 2 * Sh2
               + k2 * aL3 ** 2 * Mp * w2 * (Ch2 + EI2 * k2 * Sh2 / lam3))
    d[6, 0] = Mp * w2 * (k1 * C1 * R + cos(t2) * S1)
    d[6, 1] = Mp * w2 * (-k1 * R * S1 + cos(t2) * C1)
    # TYPO d73: C1 printed for Ch1
    d[6, 2] = Mp * w2 * (k1 * Ch1 * R + cos(t2) * Sh1)
    d[6, 3] = Mp * w2 * (k1 * R * Sh1 + cos(t2) * Ch1)
    d[6, 4] = -EI2 * k2 ** 3 * C2 + Mp * w2 * (S2 + k2 * aL3 * cos(t3) * (C2 - EI2 * k2 * S2 / lam3))
    d[6, 5] = EI2 * k2 ** 3 * (S2 - Sh2) + Mp * w2 * (C2 - Ch2 - k2 * aL3 * cos(t3) * P)
    d[6, 6] = EI2 * k2 ** 3 * Ch2 + Mp * w2 * (Sh2 + k2 * aL3 * cos(t3) * (Ch2 + EI2 * k2 * Sh2 / lam3))
    return d, k1, k2


def seven_by_seven(arm, w):
    """This module's matrix in the paper's basis, reduced with D2 = -B2 (Eq. 15)."""
    A = paper_matrix(arm, w, basis="paper", scaled=False)
    np.testing.assert_allclose(A[7], [0, 0, 0, 0, 0, 1, 0, 1], atol=0)   # Eq. 15: B2 + D2 = 0
    M = A[:7, :7].copy()
    M[:, 5] -= A[:7, 7]
    return M


@pytest.mark.parametrize("theta", [(60.0, 30.0, 20.0), (90.0, 0.0, 0.0), (120.0, -45.0, 70.0)])
@pytest.mark.parametrize("w", [0.3, 2.0])
def test_rows_match_printed_eq21_locked_free_base(theta, w):
    arm = case("1-1-1", "free", theta)
    lam = arm.joint_stiffness
    d, _, _ = eq21(arm, w, *lam)
    M = seven_by_seven(arm, w)
    scale = np.abs(d).max(axis=1, keepdims=True)
    np.testing.assert_allclose(M / scale, d / scale, rtol=0, atol=1e-11)


def test_rows_match_eqs_23_and_25_for_unlocked_joints():
    arm = case("0-0-1", "free", (90.0, 25.0, 40.0))
    w = 0.8
    lam = arm.joint_stiffness
    d, k1, k2 = eq21(arm, w, 1.0, 1.0, lam[2])
    Ig1, Ig2 = arm.values["joints.gear_inertia"][:2]
    d[0, :] = 0.0
    d[0, 0] = d[0, 2] = Ig1 * k1 * w * w                     # Eq. 23
    d[0, 3] = arm.EI1 * k1 ** 2
    d[0, 1] = -d[0, 3]
    d[4, 4] = d[4, 6] = -Ig2 * k2 * w * w + lam[1] * k2       # Eq. 25, residual stiffness kept
    M = seven_by_seven(arm, w)
    scale = np.abs(d).max(axis=1, keepdims=True)
    np.testing.assert_allclose(M / scale, d / scale, rtol=0, atol=1e-11)


# ---------------------------------------------------------------------------
# rows: a found mode satisfies every physical equation (evaluated here from
# A..D with numpy's sin/cos/sinh/cosh) and the beam equation (finite differences)
# ---------------------------------------------------------------------------
def shape(c, k, x, der):
    """d^der/dx^der of A sin + B cos + C sinh + D cosh (Eq. 1)."""
    A, B, C, D = c
    s, co, sh, ch = math.sin(k * x), math.cos(k * x), math.sinh(k * x), math.cosh(k * x)
    trig = [(A * s + B * co), (A * co - B * s), (-A * s - B * co), (-A * co + B * s)][der]
    hyp = [(C * sh + D * ch), (C * ch + D * sh)][der % 2]
    return k ** der * (trig + hyp)


def rel_residual(lhs, rhs):
    return abs(lhs - rhs) / max(abs(lhs), abs(rhs), 1e-300)


@pytest.mark.parametrize("joints,base,theta", [
    ("1-1-1", "free", (60.0, 30.0, 20.0)),
    ("1-1-1", "fixed", (90.0, 50.0, -30.0)),
    ("1-0-1", "fixed", (90.0, 0.0, 0.0)),
])
def test_mode_satisfies_each_boundary_condition(joints, base, theta):
    arm = case(joints, base, theta)
    w0, _ = paper_frequencies(arm, n_modes=2)
    for w in w0:
        m = paper_mode(arm, w)
        assert m["singular_ratio"] < 1e-8 and m["nullity"] == 1
        c1, c2 = m["link1"]["paper_coefficients"], m["link2"]["paper_coefficients"]
        k1 = math.sqrt(w) * (arm.m1 / arm.EI1) ** 0.25
        k2 = math.sqrt(w) * (arm.m2 / arm.EI2) ** 0.25
        L1, L2 = arm.L1, arm.L2
        W1 = lambda x, n: shape(c1, k1, x, n)  # noqa: E731
        W2 = lambda x, n: shape(c2, k2, x, n)  # noqa: E731
        # the shapes returned agree with Eq. 1 from the returned A..D
        for x in (0.0, 0.3 * L1, L1):
            for n in range(4):
                assert abs(m["link1"]["W"](x, n) - W1(x, n)) <= 1e-9 * max(1.0, abs(W1(x, n)))
        lam, Ig = arm.joint_stiffness, arm.joint_inertia
        t1, t2, t3 = arm.theta
        cos = math.cos
        EI1, EI2, Mp, Ip, Ms, Is, dy = arm.EI1, arm.EI2, arm.Mp, arm.Ip, arm.Ms, arm.Is, arm.dy
        aL3, w2 = arm.L3 + arm.a, w * w
        R = L2 + aL3 * cos(t3)
        dth3 = EI2 * W2(L2, 2) / lam[2]                                        # Eq. 11
        phi = W1(L1, 1) + W2(L2, 1) + dth3                                     # Eq. 10
        u1M = W1(L1, 0) * cos(t2) + W2(L2, 0) + W1(L1, 1) * R + (W2(L2, 1) + dth3) * aL3 * cos(t3)  # Eq. 12
        u2M = (W1(L1, 0) * cos(t2 + t3) + (W2(L2, 1) + dth3) * aL3
               + (W2(L2, 0) + W1(L1, 1) * R) * cos(t3))                          # Eq. 17
        res = {}
        if base == "free":
            dth1 = EI1 * W1(0, 2) / lam[0]                                     # Eq. 5
            res[8] = rel_residual(EI1 * W1(0, 2), -Is * w2 * (W1(0, 1) - dth1)
                                  - dy * Ms * w2 * (W1(0, 0) * cos(t1) + dy * (W1(0, 1) - dth1)))
            res[9] = rel_residual(EI1 * W1(0, 3), Ms * w2 * (W1(0, 0) + dy * (W1(0, 1) - dth1) * cos(t1)))
        else:
            res["W1(0)"] = abs(W1(0, 0)) / abs(W1(L1, 0))
            res["joint1"] = rel_residual(EI1 * W1(0, 2), (lam[0] - Ig[0] * w2) * W1(0, 1))
        res[13] = rel_residual(EI1 * W1(L1, 2), Ip * w2 * phi + Mp * w2 * u1M * R)
        res[14] = rel_residual(-EI1 * W1(L1, 3), (Mp + arm.m2 * L2) * w2 * W1(L1, 0)
                               + Mp * w2 * (W2(L2, 1) + dth3) * aL3 * cos(t2 + t3)
                               + Mp * w2 * (W2(L2, 0) + W1(L1, 1) * R) * cos(t2))
        res[15] = abs(W2(0, 0)) / max(abs(W2(L2, 0)), abs(W1(L1, 0)))
        res[16] = rel_residual(EI2 * W2(0, 2), (lam[1] - Ig[1] * w2) * W2(0, 1))  # Eq. 16 / 24
        res[18] = rel_residual(EI2 * W2(L2, 2), Ip * w2 * phi + Mp * w2 * u2M * aL3)
        res[19] = rel_residual(-EI2 * W2(L2, 3), Mp * w2 * u1M)
        bad = {k: v for k, v in res.items() if not v < 5e-10}          # achieved 5.1e-11
        assert not bad, (w, bad)
        # the beam equation EI W'''' = m omega^2 W, by central differences of the returned shape
        for link, L, EI, mb in ((1, L1, EI1, arm.m1), (2, L2, EI2, arm.m2)):
            Wf = m[f"link{link}"]["W"]
            h = L / 40
            x = np.linspace(2 * h, L - 2 * h, 7)
            d4 = (Wf(x - 2 * h) - 4 * Wf(x - h) + 6 * Wf(x) - 4 * Wf(x + h) + Wf(x + 2 * h)) / h ** 4
            ref = mb * w2 / EI * Wf(x)
            scale = np.abs(Wf(x)).max() * mb * w2 / EI + 1e-3 * np.abs(Wf(x, 2)).max() / L ** 2
            assert np.abs(d4 - ref).max() <= 1e-3 * scale    # achieved 3e-4 (h^2 of the differences)


def test_w_rows_and_coefficient_conversion_are_consistent():
    arm = case("1-1-1", "fixed")
    rng = np.random.default_rng(1)
    for w in (1e-4, 0.5, 30.0, 3000.0):        # both bases (k L switches at beam.NU_SWITCH = 2)
        c = rng.normal(size=8)
        p = paper_coefficients(arm, w, c)
        for link, L in ((1, arm.L1), (2, arm.L2)):
            for x in (0.0, 0.4 * L, L):
                got = w_rows(arm, w, link, x) @ c
                want = w_rows(arm, w, link, x, basis="paper") @ p
                np.testing.assert_allclose(got, want, rtol=1e-8, atol=1e-10 * np.abs(want).max())


# ---------------------------------------------------------------------------
# limits with independent references
# ---------------------------------------------------------------------------
def hermite(EI, m, h):
    K = EI / h ** 3 * np.array([[12, 6 * h, -12, 6 * h], [6 * h, 4 * h * h, -6 * h, 2 * h * h],
                                [-12, -6 * h, 12, -6 * h], [6 * h, 2 * h * h, -6 * h, 4 * h * h]])
    M = m * h / 420 * np.array([[156, 22 * h, 54, -13 * h], [22 * h, 4 * h * h, 13 * h, -3 * h * h],
                                [54, 13 * h, 156, -22 * h], [-13 * h, -3 * h * h, -22 * h, 4 * h * h]])
    return K, M


def straight_arm_fe(arm, n1=40):
    """FE reference for the straight arm (theta2 = theta3 = 0) with a massless
    link 2 -- the limit in which the paper's equations are exact (no integral
    terms; all projections exact): link 1 with n1 Hermite elements, link 2 one
    exact massless element, joint springs and gear inertias on the relative
    rotations, rigid payload at O3, fixed base or the paper's Shuttle (O1 moves
    along n1 only, CM at Delta_y on the Shuttle axis).  Massless DOFs condensed."""
    lam, Ig = arm.joint_stiffness, arm.joint_inertia
    nd = 2 * (n1 + 1) + 5
    K, M = np.zeros((nd, nd)), np.zeros((nd, nd))
    ke, me = hermite(arm.EI1, arm.m1, arm.L1 / n1)
    for e in range(n1):
        ix = np.ix_(range(2 * e, 2 * e + 4), range(2 * e, 2 * e + 4))
        K[ix] += ke
        M[ix] += me
    wO2, thA = 2 * n1, 2 * n1 + 1
    thB, wO3, thC, phiP, phiS = range(2 * (n1 + 1), nd)
    ix = np.ix_([wO2, thB, wO3, thC], [wO2, thB, wO3, thC])
    K[ix] += hermite(arm.EI2, 0.0, arm.L2)[0]

    def joint(i, j, k, inertia):
        ix = np.ix_([i, j], [i, j])
        K[ix] += k * np.array([[1, -1], [-1, 1]])
        M[ix] += inertia * np.array([[1, -1], [-1, 1]])

    joint(thA, thB, lam[1], Ig[1])
    joint(thC, phiP, lam[2], 0.0)
    d3 = arm.L3 + arm.a
    M[np.ix_([wO3, phiP], [wO3, phiP])] += [[arm.Mp, arm.Mp * d3], [arm.Mp * d3, arm.Mp * d3 ** 2 + arm.Ip]]
    keep = list(range(nd))
    if arm.base == "fixed":
        K[1, 1] += lam[0]
        M[1, 1] += Ig[0]
        keep = [i for i in keep if i not in (0, phiS)]
    else:
        joint(1, phiS, lam[0] if arm.locked[0] else 0.0, 0.0)
        M[1, 1] += Ig[0]                      # Eq. 22: Ig1 on the root slope
        c = arm.Ms * arm.dy * math.cos(arm.theta[0])
        M[np.ix_([0, phiS], [0, phiS])] += [[arm.Ms, c], [c, arm.Is + arm.Ms * arm.dy ** 2]]
    K, M = K[np.ix_(keep, keep)], M[np.ix_(keep, keep)]
    s = np.diag(M) == 0
    Kc = K[np.ix_(~s, ~s)] - K[np.ix_(~s, s)] @ np.linalg.solve(K[np.ix_(s, s)], K[np.ix_(s, ~s)])
    ev = linalg.eigh(Kc, M[np.ix_(~s, ~s)], eigvals_only=True)
    return np.sqrt(np.clip(ev, 0.0, None))


@pytest.mark.parametrize("joints,base,theta1", [
    ("1-1-1", "fixed", 90.0), ("1-1-1", "free", 60.0), ("1-0-1", "fixed", 90.0), ("1-1-0", "free", 90.0),
    ("0-1-1", "free", 120.0), ("0-0-0", "fixed", 90.0),
])
def test_flexible_straight_arm_against_fe(joints, base, theta1):
    arm = case(joints, base, (theta1, 0.0, 0.0), ARM.with_values({"link2.mass_per_length": 1e-9}))
    w, _ = paper_frequencies(arm, n_modes=3)
    fe = straight_arm_fe(arm)
    fe = fe[fe > NEAR_ZERO_RAD_S][:3]          # FE near-zero modes are below its rounding level
    np.testing.assert_allclose(w, fe, rtol=2e-6)                        # achieved 5e-7 (the FE's 40 elements)


def rigid_arm(arm):
    """Closed form for rigid, massless links: payload (and Shuttle) on the joint
    springs.  Fixed base: q = (psi1, r2, r3); free base (the paper's Shuttle):
    q = (X, phiS, psi1, r2, r3), X = translation of O1 along n1, psi1 = absolute
    rotation of link 1, r2, r3 relative joint rotations; Ig1 on psi1 (Eq. 22),
    Ig2 on r2 (Eq. 24).  Returns sqrt of the eigenvalues of (K, M)."""
    t1, t2, t3 = arm.theta
    a1, a2, a3 = t1, t1 + t2, t1 + t2 + t3
    e = lambda a: np.array([math.cos(a), math.sin(a)])  # noqa: E731
    O2 = arm.L1 * e(a1)
    O3 = O2 + arm.L2 * e(a2)
    G = O3 + (arm.L3 + arm.a) * e(a3)
    zx = lambda r: np.array([-r[1], r[0]])  # noqa: E731   z cross r
    cols = [zx(G), zx(G - O2), zx(G - O3)]  # u_G per unit psi1, r2, r3
    lam, Ig = arm.joint_stiffness, arm.joint_inertia
    if arm.base == "fixed":
        JG = np.column_stack(cols)
        Jphi = np.ones(3)
        M = arm.Mp * JG.T @ JG + arm.Ip * np.outer(Jphi, Jphi) + np.diag([Ig[0], Ig[1], 0.0])
        K = np.diag(lam)
    else:
        n1 = np.array([-math.sin(a1), math.cos(a1)])
        JG = np.column_stack([n1, np.zeros(2)] + cols)
        Jphi = np.array([0.0, 0.0, 1.0, 1.0, 1.0])
        JS = np.column_stack([n1, zx(np.array([arm.dy, 0.0])), np.zeros(2), np.zeros(2), np.zeros(2)])
        M = (arm.Mp * JG.T @ JG + arm.Ip * np.outer(Jphi, Jphi) + arm.Ms * JS.T @ JS
             + np.diag([0.0, arm.Is, Ig[0], Ig[1], 0.0]))
        K = np.zeros((5, 5))
        l1 = lam[0] if arm.locked[0] else 0.0     # the model's lambda1 -> 0 for an unlocked joint 1
        K[1:3, 1:3] = l1 * np.array([[1, -1], [-1, 1]])
        K[3, 3], K[4, 4] = lam[1], lam[2]
    ev = linalg.eigh(K, M, eigvals_only=True)
    return np.sqrt(np.clip(ev, 0.0, None))


@pytest.mark.parametrize("joints,base,theta", [
    ("1-1-1", "fixed", (90.0, 45.0, 0.0)), ("1-1-1", "free", (60.0, 30.0, 0.0)),
    ("1-0-1", "fixed", (90.0, 60.0, 0.0)), ("0-1-0", "fixed", (90.0, -30.0, 0.0)),
    ("1-1-0", "free", (75.0, 20.0, 0.0)), ("0-1-1", "free", (90.0, 40.0, 0.0)),
])
def test_rigid_links_limit_against_closed_form(joints, base, theta):
    # links massless and very stiff, theta3 = 0: the paper's equations are exact here
    arm = case(joints, base, theta, ARM.with_values({
        "link1.mass_per_length": 1e-9, "link2.mass_per_length": 1e-9,
        "link1.flexural_rigidity": 1e14, "link2.flexural_rigidity": 1e14}))
    ref = rigid_arm(arm)
    ref_nz, ref_flex = ref[ref < NEAR_ZERO_RAD_S], ref[ref >= NEAR_ZERO_RAD_S]
    w, nz = paper_frequencies(arm, n_modes=len(ref_flex), omega_max=50.0)
    np.testing.assert_allclose(w, ref_flex, rtol=1e-7)                  # achieved 2.2e-8
    assert len(nz) == len(ref_nz) == sum(not b for b in arm.locked) + (2 if base == "free" else 0)
    # modes at exactly zero frequency (rigid-body; Shuttle mechanism with lambda1 -> 0)
    assert np.count_nonzero(nz == 0.0) == np.count_nonzero(ref_nz < 1e-6)
    np.testing.assert_allclose(nz[nz > 0.0], ref_nz[ref_nz >= 1e-6], rtol=1e-6)   # achieved 2.1e-7


def test_cantilever_limit():
    # joint 1 clamped, link 2 massless, payload negligible: link 1 is a clamped-free beam
    arm = case("1-1-1", "fixed", (90.0, 0.0, 0.0), ARM.with_values({
        "joints.locked_stiffness": [1e16, 1e6, 1e6], "link2.mass_per_length": 1e-9,
        "payload.mass": 1e-9, "payload.inertia": 1e-9}))
    beta = [optimize.brentq(lambda b: 1 + math.cos(b) * math.cosh(b), lo, lo + 2) for lo in (1.0, 4.0, 7.0)]
    ref = np.array(beta) ** 2 * math.sqrt(arm.EI1 / (arm.m1 * arm.L1 ** 4))
    w, nz = paper_frequencies(arm, n_modes=3)
    assert abs(beta[0] - 1.8751040687) < 1e-9
    np.testing.assert_allclose(w, ref, rtol=1e-7)                       # achieved 2.6e-8
    assert len(nz) == 0


# ---------------------------------------------------------------------------
# API
# ---------------------------------------------------------------------------
def test_matrix_is_singular_at_a_root_and_regular_elsewhere():
    arm = case("1-1-1", "fixed")
    w, _ = paper_frequencies(arm, n_modes=1)
    A = paper_matrix(arm, w[0])
    assert A.shape == (8, 8)
    s = np.linalg.svd(A, compute_uv=False)
    assert s[-1] < 1e-8 * s[0]
    s2 = np.linalg.svd(paper_matrix(arm, 1.1 * w[0]), compute_uv=False)
    assert s2[-1] > 1e-4 * s2[0]
    m = paper_mode(arm, w[0])
    assert max(np.abs(m["link1"]["w"]).max(), np.abs(m["link2"]["w"]).max()) == pytest.approx(1.0)
    assert m["delta_theta3"] == pytest.approx(arm.EI2 * m["link2"]["W"](arm.L2, 2) / arm.joint_stiffness[2])


def test_omega_max_limits_the_search():
    arm = case("1-1-1", "fixed")
    w, _ = paper_frequencies(arm, n_modes=5, omega_max=2.0)
    assert len(w) == 2 and np.all(w < 2.0)


@pytest.mark.parametrize("bad", [0, -1, 1.5, True, "3", None])
def test_n_modes_validation(bad):
    with pytest.raises(ValueError, match="n_modes"):
        paper_frequencies(ARM, n_modes=bad)


@pytest.mark.parametrize("bad", [0.0, -1.0, float("nan"), float("inf"), "1"])
def test_omega_validation(bad):
    with pytest.raises(ValueError, match="omega"):
        paper_matrix(ARM, bad)
    with pytest.raises(ValueError, match="omega_max"):
        paper_frequencies(ARM, 1, omega_max=bad)


def test_scaled_determinant_has_the_sign_of_the_paper_determinant():
    # the basis change and the equilibration only multiply det[d_ij] (Eq. 4) by
    # positive factors: the sign changes scanned are the paper's
    from srms_core.exact.paper_model import paper_determinant
    arm = case("1-0-1", "free", (70.0, 20.0, 10.0))
    omegas = np.geomspace(0.05, 400.0, 60)       # k L from ~0.05 to ~5 (both bases)
    det, _ = paper_determinant(arm, omegas)
    ref = [np.linalg.det(paper_matrix(arm, w, basis="paper", scaled=False)) for w in omegas]
    assert np.array_equal(np.sign(det), np.sign(ref))
    assert len(np.unique(np.sign(det))) == 2
