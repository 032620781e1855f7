"""Mode shapes: the physical boundary conditions hold in every computed mode (each side
from the shapes' derivatives and the bodies' motions), the beam equation in weak form
from the sampled shapes, mass normalisation and orthogonality (Section 4) from the
energies with an independent quadrature, the documented sign, polynomial fits
(Section 6.2), Link-1 correction (6.4)."""
import numpy as np
import pytest
from numpy.polynomial import Polynomial

from srms_core.exact.eigen import MAX_MODES
from srms_core.modes.shapes import compute_modes, poly_fit

CONFIGS = [
    {},
    {"base": "free"},
    {"locked": (True, False, True), "base": "free", "theta_deg": (90, 30, 0)},
    {"locked": (False, True, True), "theta_deg": (60, 45, -30)},
    {"locked": (True, True, False), "base": "free", "theta_deg": (120, -60, 90)},
]


def energy_matrices(ms, n=None, panels=16, points=24):
    """Generalised mass and stiffness of the first n modes, each (n, n), from the physics
    and the public readouts only: kinetic energy of the payload (Mp, Ip), the Shuttle
    (Ms, Is), the links' rigid axial translation (m L), the gear inertias on the joint
    deflections and int m v_m v_n dx; strain energy of the joint springs and
    int EI v_m'' v_n'' dx.  The integrals use a composite Gauss-Legendre rule (``panels``
    panels of ``points`` points per link), independent of the solver's rule."""
    a = ms.arm
    n = len(ms) if n is None else n
    xg, wg = np.polynomial.legendre.leggauss(points)
    M, K = np.zeros((n, n)), np.zeros((n, n))
    P = np.array([ms.payload_motion(i) for i in range(n)])
    S = np.array([ms.shuttle_motion(i) for i in range(n)])
    A = np.array([ms.axial_translation(i) for i in range(n)])
    R = np.array([ms.joint_deflection(i) for i in range(n)])
    M += (P * [a.Mp, a.Mp, a.Ip]) @ P.T + (S * [a.Ms, a.Ms, a.Is]) @ S.T
    M += (A * [a.m1 * a.L1, a.m2 * a.L2]) @ A.T + (R * a.joint_inertia) @ R.T
    K += (R * a.joint_stiffness) @ R.T
    for link, L, mb, EI in ((1, a.L1, a.m1, a.EI1), (2, a.L2, a.m2, a.EI2)):
        edges = np.linspace(0.0, L, panels + 1)
        h = np.diff(edges)[:, None]
        x = (edges[:-1, None] + 0.5 * h * (xg[None, :] + 1.0)).ravel()
        w = (0.5 * h * wg[None, :]).ravel()
        V = np.array([ms.link_shape(i, link, x) for i in range(n)])
        C = np.array([ms.link_shape(i, link, x, 2) for i in range(n)])
        M += mb * (V * w) @ V.T
        K += EI * (C * w) @ C.T
    return M, K


def normalised_off_diagonal(M):
    d = np.sqrt(np.diag(M))
    R = np.abs(M) / np.outer(d, d)
    np.fill_diagonal(R, 0.0)
    return R.max()


@pytest.fixture(scope="module", params=range(len(CONFIGS)))
def modeset(request, arm):
    return compute_modes(arm.with_configuration(**CONFIGS[request.param]), 10)


def test_orthogonality_10_modes(modeset):
    """Mass normalisation and orthogonality (Section 4, Eq. 26), checked with the energies
    of :func:`energy_matrices` (public readouts, a composite rule independent of the
    solver's quadrature); the paper's Table 4 reaches 1e-2..1e-5.  Achieved over the five
    configurations: diag(M) - 1 5.3e-15, normalised off-diagonal M 2.8e-13, diag(K) /
    omega^2 - 1 5e-14, off-diagonal K 1.1e-13 omega_10^2; the solver's own matrices equal
    these to 1e-14."""
    assert modeset.orthogonality() <= 1e-12
    M, K = energy_matrices(modeset)
    assert np.abs(np.diag(M) - 1.0).max() <= 2e-14
    assert normalised_off_diagonal(M) <= 1e-12
    assert np.abs(np.diag(K) / modeset.omega**2 - 1.0).max() <= 2e-13
    assert np.abs(K - np.diag(np.diag(K))).max() <= 5e-13 * modeset.omega[-1] ** 2
    Ms, Ks = modeset.generalized_matrices()
    assert np.abs(Ms - M).max() <= 5e-14 and np.abs(Ks - K).max() <= 5e-14 * modeset.omega[-1] ** 2


def test_sign_convention_payload_centre_along_n3(modeset):
    """Documented sign of every mode: the payload centre G moves along +n3 (the end-effector
    normal); where that component vanishes, the link-2 tip along +n2 (module docstring)."""
    a = modeset.arm
    n3 = np.array([-np.sin(a.theta.sum()), np.cos(a.theta.sum())])
    for m in range(len(modeset)):
        g = modeset.payload_motion(m)[:2] @ n3
        tip = modeset.link_shape(m, 2, [a.L2])[0]
        assert g > 0.0 or (abs(g) <= 1e-9 * abs(tip) and tip > 0.0), (m, g, tip)


def test_generalised_mass_exact_at_the_largest_mode_count(arm):
    """At MAX_MODES (200) modes, wavenumbers up to nu = 352 per link: the shapes are mass-
    normalised and orthogonal, checked with an independent composite rule (16 x 24 points
    per link; with the fixed 160-point rule of old, the diagonal was off by 0.23 and
    orthogonality() reported 0.27).  Achieved: diagonal 5.5e-13 (2.7e-14 with 32 x 32
    points), off-diagonal 2.2e-9, stiffness diagonal 6.5e-13."""
    ms = compute_modes(arm, MAX_MODES)
    assert ms.count_checked, ms.warnings
    assert ms.orthogonality() <= 1e-8
    M, K = energy_matrices(ms)
    assert np.abs(np.diag(M) - 1.0).max() <= 1e-12
    assert normalised_off_diagonal(M) <= 1e-8
    assert np.abs(np.diag(K) / ms.omega**2 - 1.0).max() <= 2e-12


def beam_equation_residual(ms, m, link, omega, panels=8, points=32):
    """Largest relative residual of EI v'''' = m_b omega^2 v (Eq. 1) in weak form,
    int v (EI phi'''' - m_b omega^2 phi) dx = 0 for phi = (x (1 - x/L))^4 (x/L)^j, j = 0..3
    (phi and its first three derivatives vanish at both ends), from the shape's sampled
    values only -- not from its fourth derivative, which satisfies the equation for any
    coefficients by construction.  The shape's cubic Taylor part at x = 0 (from its
    derivatives there) is taken out of the phi'''' integral, where it integrates to zero
    exactly, to keep the rigid motion of the low modes from cancelling in rounding."""
    a = ms.arm
    L, mb, EI = (a.L1, a.m1, a.EI1) if link == 1 else (a.L2, a.m2, a.EI2)
    xg, wg = np.polynomial.legendre.leggauss(points)
    edges = np.linspace(0.0, L, panels + 1)
    h = np.diff(edges)[:, None]
    x = (edges[:-1, None] + 0.5 * h * (xg[None, :] + 1.0)).ravel()
    wq = (0.5 * h * wg[None, :]).ravel()
    v = ms.link_shape(m, link, x)
    d0 = [ms.link_shape(m, link, [0.0], d)[0] for d in range(4)]
    cubic = d0[0] + d0[1] * x + d0[2] * x ** 2 / 2 + d0[3] * x ** 3 / 6
    worst = 0.0
    for j in range(4):
        phi = Polynomial([0.0, 1.0, -1.0 / L]) ** 4 * Polynomial([0.0, 1.0 / L]) ** j
        elastic = np.sum(wq * (v - cubic) * EI * phi.deriv(4)(x))
        inertia = np.sum(wq * v * mb * omega ** 2 * phi(x))
        worst = max(worst, abs(elastic - inertia) / (abs(elastic) + abs(inertia)))
    return worst


def test_beam_equation_inside_links(modeset):
    """The sampled shapes satisfy the beam equation at their frequency (achieved <= 7.1e-9,
    mode 1 of 1-1-1, whose link deflection is small beside its rigid motion), and the
    check can fail: with omega off by 1e-3 the residual is 1.0e-3 in every case."""
    for m in (0, 9):
        for link in (1, 2):
            w = modeset.omega[m]
            assert beam_equation_residual(modeset, m, link, w) <= 2e-8
            assert beam_equation_residual(modeset, m, link, w * (1 + 1e-3)) >= 5e-4


def _unit(angle):
    return np.array([np.cos(angle), np.sin(angle)]), np.array([-np.sin(angle), np.cos(angle)])


def test_joint_and_payload_boundary_conditions(modeset):
    """The physical boundary conditions, each side from the shapes' own derivatives and the
    bodies' motions (no joint deflection taken from the solver's coordinates): relative
    rotations r1 = v1'(0) - phi_S, r2 = v2'(0) - v1'(L1), r3 = phi_P - v2'(L2); joint
    moments (lambda - omega^2 Ig) r (Eqs. 5, 11, 16, 22-24), the same on both sides of
    joint 2; payload shear and moment about O3 (Eqs. 18-19); the joints' translations
    (O1 with the Shuttle, O2 and O3 shared by both sides, G rigid with the end effector).
    Achieved (relative): kinematics 9.6e-13, moments 2.5e-13, shear 4.4e-14."""
    a = modeset.arm
    lam, Ig = a.joint_stiffness, a.joint_inertia
    e1, n1 = _unit(a.theta[0])
    e2, n2 = _unit(a.theta[:2].sum())
    _, n3 = _unit(a.theta.sum())
    for m in range(4):
        w2 = modeset.omega[m] ** 2
        k = lam - w2 * Ig
        v = lambda link, x, d=0: modeset.link_shape(m, link, [x], d)[0]  # noqa: E731
        X, Y, phi_S = modeset.shuttle_motion(m)
        uG, phi_P = modeset.payload_motion(m)[:2], modeset.payload_motion(m)[2]
        s1, s2 = modeset.axial_translation(m)
        o3 = modeset.o3_translation(m)
        # kinematics: O1 moves with the Shuttle (CM at dy on its axis); O2, O3 continuous
        uO1 = np.array([X, Y - a.dy * phi_S])
        scale = max(abs(v(1, a.L1)), abs(v(2, a.L2)), np.linalg.norm(uG))
        assert abs(v(1, 0.0) - n1 @ uO1) <= 5e-12 * scale and abs(s1 - e1 @ uO1) <= 5e-12 * scale
        assert np.linalg.norm(s1 * e1 + v(1, a.L1) * n1 - s2 * e2 - v(2, 0.0) * n2) <= 5e-12 * scale
        assert np.linalg.norm(o3 - s2 * e2 - v(2, a.L2) * n2) <= 5e-12 * scale
        assert np.linalg.norm(uG - o3 - phi_P * (a.L3 + a.a) * n3) <= 5e-12 * scale
        # moments: spring (and gear inertia) on the relative rotations
        r = np.array([v(1, 0.0, 1) - phi_S, v(2, 0.0, 1) - v(1, a.L1, 1), phi_P - v(2, a.L2, 1)])
        moments = np.array([a.EI1 * v(1, 0.0, 2), a.EI1 * v(1, a.L1, 2), a.EI2 * v(2, 0.0, 2), a.EI2 * v(2, a.L2, 2)])
        ref = np.abs(moments).max()
        np.testing.assert_allclose(moments, k[[0, 1, 1, 2]] * r[[0, 1, 1, 2]], rtol=0, atol=1e-12 * ref)
        # payload: shear at link 2's tip = Mp omega^2 u_G . n2; moment about O3
        V = -a.EI2 * v(2, a.L2, 3)
        assert abs(V - w2 * a.Mp * uG @ n2) <= 2e-13 * abs(V)
        assert abs(k[2] * r[2] - w2 * (a.Ip * phi_P + a.Mp * (a.L3 + a.a) * uG @ n3)) <= 1e-12 * ref
        assert np.allclose(modeset.joint_deflection(m), r, rtol=0, atol=1e-12 * np.abs(r).max())


def test_tangent_paper_and_corrected_shapes_meet_the_joint_conditions(modeset):
    """Each shape family against a physical boundary condition from its own derivatives:
    the paper's W2 (tangent frame of link 1's tip) satisfies Eq. 16/24, EI2 W2''(0) =
    (lambda2 - omega^2 Ig2) W2'(0); link 1 relative to the Shuttle (Section 6.4) satisfies
    Eq. 5, EI1 W1''(0) = lambda1 W1'(0), for a locked joint 1; the tangent shape of link 2
    carries the wrist moment (lambda3 - omega^2 Ig3) r3 and the payload shear at its tip.  Achieved
    (relative to the largest joint moment / the shear): 8e-15, 1.7e-14, 4.4e-14."""
    a = modeset.arm
    lam, Ig = a.joint_stiffness, a.joint_inertia
    _, n2 = _unit(a.theta[:2].sum())
    for m in range(3):
        w2 = modeset.omega[m] ** 2
        ref = max(abs(a.EI1 * modeset.link_shape(m, 1, [0.0], 2)[0]), abs(a.EI2 * modeset.link_shape(m, 2, [0.0], 2)[0]),
                  abs(a.EI2 * modeset.link_shape(m, 2, [a.L2], 2)[0]))
        W2 = lambda d: modeset.link_shape(m, 2, [0.0], d, kind="paper")[0]  # noqa: E731
        assert abs(a.EI2 * W2(2) - (lam[1] - w2 * Ig[1]) * W2(1)) <= 1e-13 * ref
        if a.locked[0]:
            c1, c2 = (modeset.link1_corrected(m, [0.0], d)[0] for d in (1, 2))
            assert abs(a.EI1 * c2 - lam[0] * c1) <= 1e-13 * ref
        r3 = modeset.payload_motion(m)[2] - modeset.link_shape(m, 2, [a.L2], 1)[0]
        t2, t3 = (modeset.tangent_shape(m, 2, [a.L2], d)[0] for d in (2, 3))
        assert abs(a.EI2 * t2 - (lam[2] - w2 * Ig[2]) * r3) <= 2e-13 * ref
        shear = w2 * a.Mp * modeset.payload_motion(m)[:2] @ n2
        assert abs(-a.EI2 * t3 - shear) <= 2e-13 * abs(shear)


@pytest.mark.parametrize("tol", [1e-2, 1e-3, 1e-5])
def test_polynomial_fit_is_lowest_degree_meeting_tolerance(modeset, tol):
    a = modeset.arm
    for m in (0, 2):
        for link, L in ((1, a.L1), (2, a.L2)):
            poly, dev = modeset.poly(m, link, tol)
            x = np.linspace(0, L, 2001)
            w = modeset.tangent_shape(m, link, x)
            measured = np.abs(poly(x) - w).max() / np.abs(w).max()
            assert measured <= tol * 1.05 and dev <= tol
            assert poly.coef[0] == 0 and poly.coef[1] == 0
            if poly.degree() > 2:  # one degree less cannot meet the tolerance
                _, worse = poly_fit(x, w, tol, 2, max_degree=poly.degree() - 1)
                assert worse > tol


def test_bad_inputs(arm):
    ms = compute_modes(arm, 2)
    with pytest.raises(ValueError, match=r"link must be a finite integer in \[1, 2\]"):
        ms.link_shape(0, 3, [0.0])
    with pytest.raises(ValueError, match="mode index"):
        ms.link_shape(5, 1, [0.0])
    with pytest.raises(ValueError, match="kind must be one of"):
        ms.link_shape(0, 1, [0.0], kind="global")
    with pytest.raises(ValueError, match=r"tolerance must be a finite number in \(0, 1\)"):
        ms.poly(0, 1, tol=float("nan"))
    with pytest.raises(ValueError, match="n_modes"):
        compute_modes(arm, -1)
