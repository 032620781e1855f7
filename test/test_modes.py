"""Mode shapes: the boundary conditions of the paper hold in every computed mode,
orthogonality (Section 4), polynomial fits (Section 6.2), Link-1 correction (6.4)."""
import numpy as np
import pytest

from srms_core.eigen import MAX_MODES
from srms_core.modes import compute_modes, poly_fit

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
    """Normalised off-diagonal generalised mass <= 1e-8 (the paper's Table 4: 1e-2..1e-5)."""
    assert modeset.orthogonality() <= 1e-8
    M, K = modeset.generalized_matrices()
    assert np.allclose(np.diag(M), 1.0, rtol=1e-12)
    assert np.allclose(np.diag(K), modeset.omega**2, rtol=1e-8)
    off = K - np.diag(np.diag(K))
    assert np.abs(off).max() <= 1e-8 * modeset.omega[-1] ** 2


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


def test_beam_equation_inside_links(modeset):
    """EI w'''' = m omega^2 w (the basis of Eq. 1) at interior points."""
    a = modeset.arm
    for m in (0, 9):
        for link, L, mb, EI in ((1, a.L1, a.m1, a.EI1), (2, a.L2, a.m2, a.EI2)):
            x = np.linspace(0, L, 7)
            w = modeset.link_shape(m, link, x)
            w4 = modeset.link_shape(m, link, x, 4)
            scale = np.abs(EI * w4).max() + mb * modeset.omega[m] ** 2 * np.abs(w).max()
            assert np.allclose(EI * w4, mb * modeset.omega[m] ** 2 * w, atol=1e-9 * scale)


def test_joint_and_payload_boundary_conditions(modeset):
    """Eqs. 5, 11, 16 (joint springs), 18-19 (payload moment and shear), exact form."""
    a = modeset.arm
    lam = a.joint_stiffness - 0.0
    Ig = a.joint_inertia
    n2 = np.array([-np.sin(a.theta[:2].sum()), np.cos(a.theta[:2].sum())])
    n3 = np.array([-np.sin(a.theta.sum()), np.cos(a.theta.sum())])
    for m in range(4):
        w2 = modeset.omega[m] ** 2
        r = modeset.joint_deflection(m)
        k = lam - w2 * Ig
        # joint moments: EI v''(root) = (lambda - omega^2 Ig) r at joints 1, 2; at joint 3 on link 2's tip
        M1 = a.EI1 * modeset.link_shape(m, 1, [0.0], 2)[0]
        M2 = a.EI2 * modeset.link_shape(m, 2, [0.0], 2)[0]
        M3 = a.EI2 * modeset.link_shape(m, 2, [a.L2], 2)[0]
        Mref = max(abs(M1), abs(M2), abs(M3))
        assert M1 == pytest.approx(k[0] * r[0], abs=1e-7 * Mref)
        assert M2 == pytest.approx(k[1] * r[1], abs=1e-7 * Mref)
        assert M3 == pytest.approx(k[2] * r[2], abs=1e-7 * Mref)
        # payload: shear at link 2's tip = Mp omega^2 u_G . n2; moment about O3
        uG = modeset.payload_motion(m)
        V = -a.EI2 * modeset.link_shape(m, 2, [a.L2], 3)[0]
        assert V == pytest.approx(w2 * a.Mp * uG[:2] @ n2, rel=1e-7, abs=1e-9 * abs(V))
        moment = w2 * (a.Ip * uG[2] + a.Mp * (a.L3 + a.a) * uG[:2] @ n3)
        assert k[2] * r[2] == pytest.approx(moment, rel=1e-7, abs=1e-9 * Mref)


def test_tangent_and_paper_shapes(modeset):
    a = modeset.arm
    for m in range(3):
        for link in (1, 2):
            assert abs(modeset.tangent_shape(m, link, [0.0])[0]) < 1e-15
            assert abs(modeset.tangent_shape(m, link, [0.0], 1)[0]) < 1e-12
        # paper's W2: W2(0) = 0 (Eq. 15), W2'(0) = joint-2 deflection (Eq. 16)
        assert abs(modeset.link_shape(m, 2, [0.0], kind="paper")[0]) < 1e-12
        assert modeset.link_shape(m, 2, [0.0], 1, kind="paper")[0] == pytest.approx(
            modeset.joint_deflection(m)[1], rel=1e-9, abs=1e-15)
        # Section 6.4: link 1 relative to the Shuttle: zero at the root, slope = joint deflection
        corr0 = modeset.link1_corrected(m, [0.0])[0]
        slope0 = modeset.link1_corrected(m, [0.0], 1)[0]
        assert abs(corr0) < 1e-12
        expected = modeset.joint_deflection(m)[0] if a.locked[0] else 0.0
        assert slope0 == pytest.approx(expected, rel=1e-9, abs=1e-15)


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
