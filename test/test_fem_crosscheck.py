"""Independent FEM reference (test/fem_reference.py) against the exact solver.

Part 1 checks the FEM on its own: element assembly against closed-form beam
frequencies, h^4 convergence and Richardson extrapolation, kinematics (rigid
motions carry the right mass and inertia), rigid-body and mechanism modes, and
two closed-form arm cases (rigid links on one joint spring, fixed and free base).

Part 2 compares the exact dynamic-stiffness solver ``srms_core.exact.eigen.frequencies``
with the extrapolated FEM: first 10 flexible frequencies to <= 1e-8 relative in
several configurations of both bases (achieved 2.1e-9, 2.3e-9 over the random ones; the
FEM's own extrapolation error is about 2e-9), FEM upper bounds, and the near-zero modes.
"""
from __future__ import annotations

import os
import sys

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import fem_reference as fem  # noqa: E402

from srms_core import default_model  # noqa: E402

# cantilever (clamped-free) and free-free beam roots beta_n L
CANTILEVER_BETA_L = (1.8751040687119611, 4.6940911329741745, 7.8547574382376126)
FREE_FREE_BETA_L = (4.7300407448627040, 7.8532046240958376)


def _arm(locked=(True, True, True), base="fixed", theta_deg=(90.0, 0.0, 0.0), **values):
    arm = default_model().with_configuration(locked=tuple(bool(x) for x in locked),
                                             base=base, theta_deg=theta_deg)
    return arm.with_values(values) if values else arm


# ===========================================================================
# Part 1: the FEM on its own
# ===========================================================================
def _cantilever(EI, m, L, n):
    K, M = fem.beam_matrices(EI, m, L, n)
    return fem.generalized_frequencies(K[2:, 2:], M[2:, 2:])   # clamp v(0), v'(0)


def test_cantilever_matches_closed_form():
    EI, m, L = 4.0e6, 2.7, 6.37
    exact = np.array(CANTILEVER_BETA_L) ** 2 * np.sqrt(EI / (m * L**4))
    w16 = _cantilever(EI, m, L, 16)[:3]
    # h^4 error of Hermite cubics, from above
    assert np.all(w16 >= exact)
    np.testing.assert_allclose(w16[:2], exact[:2], rtol=1e-5)
    # Richardson extrapolation (h^4 and h^6 removed) over 8, 16, 32 elements
    w = [_cantilever(EI, m, L, n)[:3] for n in (8, 16, 32)]
    r1 = [(16 * w[i + 1] - w[i]) / 15 for i in range(2)]
    r2 = (64 * r1[1] - r1[0]) / 63
    np.testing.assert_allclose(r2, exact, rtol=1e-9)


def test_cantilever_convergence_order_is_four():
    EI, m, L = 2.0, 3.0, 1.5
    exact = np.array(CANTILEVER_BETA_L) ** 2 * np.sqrt(EI / (m * L**4))
    err = [(_cantilever(EI, m, L, n)[:3] / exact - 1) for n in (4, 8, 16)]
    order = np.log2(err[1] / err[2])
    assert np.all(err[2] > 0)
    np.testing.assert_allclose(order, 4.0, atol=0.1)


def test_free_free_beam_has_two_rigid_modes():
    EI, m, L = 2.1e6, 2.7, 7.06
    K, M = fem.beam_matrices(EI, m, L, 24)
    w = fem.generalized_frequencies(K, M)
    exact = np.array(FREE_FREE_BETA_L) ** 2 * np.sqrt(EI / (m * L**4))
    assert np.all(w[:2] < 1e-6 * exact[0])
    np.testing.assert_allclose(w[2:4], exact, rtol=1e-5)


@pytest.mark.parametrize("base", ["fixed", "free"])
def test_relative_coordinate_stiffness_equals_literal_TtKT(base):
    """K (assembled on relative coordinates) is exactly T^T K_all T."""
    a = fem.assemble(_arm((True, False, True), base, (60.0, 45.0, -30.0)), 3)
    K_naive = a.naive_stiffness()
    assert np.max(np.abs(K_naive - a.K)) <= 1e-9 * np.max(np.abs(a.K))
    assert a.K.shape == (len(a.q_names),) * 2
    assert len(a.q_names) == (10 if base == "free" else 7) + 4 * (a.n - 1)


def test_rigid_motions_carry_total_mass_and_inertia():
    arm = _arm((False, True, False), "free", (120.0, -60.0, 90.0))
    a = fem.assemble(arm, 4)
    qx, qy, qr = (a.rigid_motion(1, 0, 0), a.rigid_motion(0, 1, 0), a.rigid_motion(0, 0, 1))
    # independent closed forms (points measured from O1; links are mass lines)
    al = np.cumsum(arm.theta)
    e = [np.array([np.cos(t), np.sin(t)]) for t in al]
    O2 = arm.L1 * e[0]
    O3 = O2 + arm.L2 * e[1]
    G = O3 + (arm.L3 + arm.a) * e[2]
    mass = arm.Ms + arm.m1 * arm.L1 + arm.m2 * arm.L2 + arm.Mp
    first = (arm.Ms * np.array([arm.dy, 0.0]) + arm.m1 * arm.L1 * (0.5 * arm.L1 * e[0])
             + arm.m2 * arm.L2 * (O2 + 0.5 * arm.L2 * e[1]) + arm.Mp * G)

    def line(m, L, O, ei):
        return m * (L * O @ O + L**2 * O @ ei + L**3 / 3)

    J_O1 = (arm.Is + arm.Ms * arm.dy**2 + line(arm.m1, arm.L1, np.zeros(2), e[0])
            + line(arm.m2, arm.L2, O2, e[1]) + arm.Mp * G @ G + arm.Ip)
    M = a.M
    np.testing.assert_allclose([qx @ M @ qx, qy @ M @ qy, qx @ M @ qy], [mass, mass, 0.0],
                               rtol=1e-12, atol=1e-9 * mass)
    np.testing.assert_allclose([qx @ M @ qr, qy @ M @ qr], [-first[1], first[0]], rtol=1e-11)
    np.testing.assert_allclose(qr @ M @ qr, J_O1, rtol=1e-12)
    # rigid motions store no energy (also in the literal T^T K_all T)
    Kn = a.naive_stiffness()
    for q in (qx, qy, qr):
        assert np.all(a.K @ q == 0.0)
        assert np.linalg.norm(Kn @ q) <= 1e-12 * np.linalg.norm(Kn) * np.linalg.norm(q)


@pytest.mark.parametrize("theta", [(90.0, 0.0, 0.0), (0.0, 180.0, 0.0), (120.0, -60.0, 90.0)])
def test_free_base_all_locked_has_exactly_three_rigid_modes(theta):
    w = fem.fem_frequencies(_arm((True, True, True), "free", theta), 8)
    assert np.all(w[:3] <= 1e-6 * w[3])
    assert w[3] > fem.NEAR_ZERO_THRESHOLD


@pytest.mark.parametrize("base", ["fixed", "free"])
@pytest.mark.parametrize("locked", [(a, b, c) for a in (True, False) for b in (True, False)
                                    for c in (True, False)])
def test_near_zero_count(locked, base):
    arm = _arm(locked, base, (75.0, 40.0, -20.0))
    nz, flex = fem.split_near_zero(fem.fem_frequencies(arm, 4))
    assert len(nz) == fem.expected_near_zero(arm) == sum(not x for x in locked) + 3 * (base == "free")
    assert flex[0] > 100 * max(nz.max(initial=0.0), 1e-4)


def test_fixed_base_spectrum_does_not_depend_on_theta1():
    """No gravity: turning the whole arm about the clamped shoulder changes nothing."""
    ref_nz, ref = fem.fem_flexible(_arm((True, False, True), "fixed", (0.0, 30.0, -45.0)), 10, 6)
    for t1 in (37.0, 90.0, -150.0):
        nz, w = fem.fem_flexible(_arm((True, False, True), "fixed", (t1, 30.0, -45.0)), 10, 6)
        np.testing.assert_allclose(w, ref, rtol=1e-9)
        np.testing.assert_allclose(nz, ref_nz, rtol=1e-5)   # mechanism mode ~1.7e-5 rad/s


def _rigid_arm_about_O1(arm):
    """Mass, centre of mass and inertia about O1 of links + payload as one rigid body."""
    al = np.cumsum(arm.theta)
    e = [np.array([np.cos(t), np.sin(t)]) for t in al]
    O2 = arm.L1 * e[0]
    O3 = O2 + arm.L2 * e[1]
    G = O3 + (arm.L3 + arm.a) * e[2]
    m = arm.m1 * arm.L1 + arm.m2 * arm.L2 + arm.Mp
    c = (arm.m1 * arm.L1 * 0.5 * arm.L1 * e[0] + arm.m2 * arm.L2 * (O2 + 0.5 * arm.L2 * e[1])
         + arm.Mp * G) / m
    J = (arm.m1 * arm.L1**3 / 3 + arm.m2 * (arm.L2 * O2 @ O2 + arm.L2**2 * O2 @ e[1] + arm.L2**3 / 3)
         + arm.Mp * G @ G + arm.Ip)
    return m, c, J


_STIFF = {"link1.flexural_rigidity": 1e13, "link2.flexural_rigidity": 1e13,
          "joints.locked_stiffness": (1e12, 1e12, 1e12),
          "joints.unlocked_stiffness": (1e3, 1e-3, 1e-3)}


def test_rigid_arm_on_shoulder_spring_fixed_base():
    """Rigid links, joints 2-3 rigid, joint 1 a spring lambda with gear inertia Ig:
    omega^2 = lambda / (J_O1 + Ig)."""
    arm = _arm((False, True, True), "fixed", (70.0, 35.0, -50.0), **_STIFF)
    _, _, J = _rigid_arm_about_O1(arm)
    lam, Ig = arm.joint_stiffness[0], arm.joint_inertia[0]
    assert Ig > 0
    w = fem.fem_frequencies(arm, 2)
    np.testing.assert_allclose(w[0], np.sqrt(lam / (J + Ig)), rtol=1e-8)
    assert w[1] > 1e3 * w[0]


def test_rigid_arm_on_shoulder_spring_free_base():
    """Shuttle (a) and rigid arm (b) hinged at O1, free-floating, zero momentum:
    kinetic energy 1/2 [J_a wa^2 + J_b wb^2 + mu |wa z x d_a - wb z x d_b|^2 + Ig (wb - wa)^2]
    with mu = m_a m_b / (m_a + m_b), d = CM - O1; spring 1/2 lambda (phi_b - phi_a)^2."""
    arm = _arm((False, True, True), "free", (70.0, 35.0, -50.0), **_STIFF)
    mb, cb, Jb_O = _rigid_arm_about_O1(arm)
    Jb = Jb_O - mb * cb @ cb
    ma, da, Ja = arm.Ms, np.array([arm.dy, 0.0]), arm.Is
    mu = ma * mb / (ma + mb)
    Ig, lam = arm.joint_inertia[0], arm.joint_stiffness[0]
    M2 = np.array([[Ja + mu * da @ da + Ig, -mu * da @ cb - Ig],
                   [-mu * da @ cb - Ig, Jb + mu * cb @ cb + Ig]])
    v = np.array([1.0, -1.0])
    omega = np.sqrt(lam * v @ np.linalg.solve(M2, v))
    w = fem.fem_frequencies(arm, 2)
    assert np.all(w[:3] < 1e-5 * omega)   # rigid-body modes (floor ~sqrt(eps * shift) ~ 2e-8)
    np.testing.assert_allclose(w[3], omega, rtol=1e-8)
    assert w[4] > 1e3 * w[3]


def test_nested_meshes_converge_monotonically_from_above():
    arm = _arm((True, False, True), "free", (90.0, 30.0, 0.0))
    w = [fem.fem_flexible(arm, 10, n)[1] for n in (6, 12, 24)]
    assert np.all(w[0] >= w[1] * (1 - 1e-12)) and np.all(w[1] >= w[2] * (1 - 1e-12))
    ratio = (w[0] - w[1])[4:] / (w[1] - w[2])[4:]        # clean h^4 regime of the higher modes
    assert np.all((12 < ratio) & (ratio < 20))


def test_extrapolation_reaches_1e_7():
    """Default extrapolation (12, 24, 48) against a finer one (16, 32, 64)."""
    for arm in (_arm((False, False, False), "fixed", (90.0, 0.0, 0.0)),
                _arm((True, True, False), "free", (120.0, -60.0, 90.0))):
        w, est = fem.fem_flexible_extrapolated(arm, 10, return_error=True)
        ref = fem.fem_flexible_extrapolated(arm, 10, n_elements=16, levels=3)
        assert np.max(np.abs(w / ref - 1)) <= 1e-8
        assert np.max(est / w) <= 1e-6   # conservative (bounds the 2-level value)


# ===========================================================================
# Part 2: FEM against the exact solver
# ===========================================================================
from srms_core.exact.eigen import frequencies  # noqa: E402

CONFIGS = [
    ((True, True, True), "fixed", (90.0, 0.0, 0.0)),       # default 1-1-1
    ((True, False, True), "free", (90.0, 30.0, 0.0)),
    ((False, True, True), "fixed", (60.0, 45.0, -30.0)),
    ((True, True, False), "free", (120.0, -60.0, 90.0)),
    ((False, False, False), "fixed", (90.0, 0.0, 0.0)),
    ((False, False, False), "free", (45.0, 90.0, -45.0)),
    ((True, True, True), "free", (0.0, 180.0, 0.0)),        # folded arm
]
N_MODES = 10


def _ids(c):
    return f"{'-'.join('1' if x else '0' for x in c[0])}-{c[1]}-{'_'.join(f'{t:g}' for t in c[2])}"


def _compare(arm, rtol=1e-8):
    spec = frequencies(arm, n_modes=N_MODES)
    ref = fem.fem_flexible_extrapolated(arm, N_MODES)
    assert spec.omega.shape == (N_MODES,)
    assert np.all(np.diff(spec.omega) > 0)
    rel = np.abs(spec.omega / ref - 1)
    assert rel.max() <= rtol, f"max rel diff {rel.max():.2e} (mode {rel.argmax() + 1}): {spec.omega} vs {ref}"
    return spec


@pytest.mark.parametrize("config", CONFIGS, ids=_ids)
def test_exact_matches_fem_first_10_flexible(config):
    _compare(_arm(*config))


@pytest.mark.parametrize("config", CONFIGS, ids=_ids)
def test_exact_below_fem_upper_bound(config):
    """Rayleigh-Ritz: every FEM frequency bounds the exact one from above."""
    arm = _arm(*config)
    spec = frequencies(arm, n_modes=N_MODES)
    _, w12 = fem.fem_flexible(arm, N_MODES, 12)
    assert np.all(spec.omega <= w12 * (1 + 1e-12))


@pytest.mark.parametrize("config", CONFIGS, ids=_ids)
def test_near_zero_modes(config):
    arm = _arm(*config)
    spec = frequencies(arm, n_modes=N_MODES)
    expected = sum(not x for x in arm.locked) + (3 if arm.base == "free" else 0)
    fem_nz, _ = fem.split_near_zero(fem.fem_frequencies(arm, 24))
    assert len(spec.near_zero) == expected == len(fem_nz)
    assert np.all(spec.near_zero < fem.NEAR_ZERO_THRESHOLD) and spec.omega[0] > fem.NEAR_ZERO_THRESHOLD
    # same mechanism frequencies (~1e-5 .. 1e-3 rad/s); rigid-body modes ~0
    np.testing.assert_allclose(np.sort(spec.near_zero), fem_nz, rtol=2e-5, atol=1e-6)   # achieved 5.7e-6


@settings(max_examples=10, deadline=None, derandomize=True)
@given(locked=st.tuples(st.booleans(), st.booleans(), st.booleans()),
       base=st.sampled_from(["fixed", "free"]),
       theta=st.tuples(*(st.floats(-180.0, 180.0, allow_nan=False),) * 3))
def test_exact_matches_fem_random_configurations(locked, base, theta):
    _compare(_arm(locked, base, theta))
