"""Exact frequencies of the full model: independent closed forms, the paper's
tables (regression checks of the calibrated data set, and a validation on entries it
was not fitted to), completeness checked by counts independent of the solver's own
(sign changes of the frequency determinant, a finite-element model), reciprocity of
the member stiffness, and monotonicity over random models."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st, HealthCheck
from scipy.optimize import brentq

import fem_reference as fem
from conftest import beam_limit
from srms_core.exact import beam
from srms_core.model import paper_tables
from srms_core import parse_joints
from srms_core.exact.system_matrix import FullModel
from srms_core.exact.eigen import frequencies

from strategies import arm_values

# Tolerances, each near what is achieved:
TOL_SYMMETRY = 4e-15      # member stiffness from its shapes, asymmetry: achieved 6.7e-16
TOL_DYNAMIC = 1e-11       # ... against beam.dynamic_stiffness: 8e-16, 2.5e-12 at the pole nu = 4.73
TOL_STATIC = 1e-14        # ... against K - omega^2 M at nu = 0.05: 1.1e-15
TOL_FE_RANDOM = 5e-9      # random models against the FE reference: 8.3e-10 over 120 examples


def _beam_roots(f, n):
    """First n roots x > 0.5 of f by sign change on a fine grid and brentq."""
    grid = np.linspace(0.5, (n + 2) * np.pi, 40 * n + 400)
    vals = f(grid)
    out = [brentq(f, a, b, xtol=1e-15, rtol=1e-15)
           for a, b, fa, fb in zip(grid[:-1], grid[1:], vals[:-1], vals[1:]) if fa * fb < 0]
    return np.array(out[:n])


# Frequency equations of a uniform beam, scaled to stay O(1) at large x.
CLAMPED_FREE = lambda x: 1 / np.cosh(x) + np.cos(x)      # 1 + cos x cosh x = 0
PINNED_FREE = lambda x: np.sin(x) - np.cos(x) * np.tanh(x)  # tan x = tanh x
FREE_FREE = lambda x: 1 / np.cosh(x) - np.cos(x)         # cos x cosh x = 1


@pytest.mark.parametrize("case, equation, cfg, n_zero", [
    ("clamped-free", CLAMPED_FREE, {}, 0),
    ("pinned-free", PINNED_FREE, {"locked": (False, True, True)}, 1),
    ("free-free", FREE_FREE, {"base": "free"}, 3),
])
def test_first_20_frequencies_match_uniform_beam_to_1e_8(arm, case, equation, cfg, n_zero):
    """The arm reduced to one uniform beam (equal links, negligible payload and Shuttle):
    the joint springs' compliance is extrapolated away (omega = omega_inf + c / lambda),
    leaving the solver's own error, compared with the beam's closed-form roots."""
    results = []
    for lam in (1e11, 2e11):
        limit, L = beam_limit(arm)
        limit = limit.with_values({"joints.locked_stiffness": (lam,) * 3,
                                   "joints.unlocked_stiffness": (1e-9,) * 3}).with_configuration(**cfg)
        spec = frequencies(limit, 20)
        assert len(spec.near_zero) == n_zero
        results.append(spec.omega)
    omega_inf = 2 * results[1] - results[0]
    exact = _beam_roots(equation, 20) ** 2 * np.sqrt(limit.EI1 / (limit.m1 * L**4))
    assert np.max(np.abs(omega_inf / exact - 1)) < 1e-8


def _within_rounding(model, printed, rel=0.0):
    """|model - printed| within the printed value's 0.005 rounding plus ``rel`` of it."""
    return abs(model - printed) <= rel * printed + paper_tables.ROUNDING


# Regression checks of the calibrated data set: L3, EI1, EI2 and m_b of
# srms_core/data/default.yaml were fitted to exactly these entries (fixed-base Table 1
# for 0-1-1, 1-0-1, 1-1-0, 1-1-1 and Table 2's sweep; msg_docs/dataset.md,
# srms_core/data/measured_table1.yaml), so agreement here shows that the data set and
# the solver still reproduce the fit, not that the model is validated.  Achieved:
# |model - printed| <= 0.0031 in Table 1 (0-1-1: 0.8269 vs 0.83; tolerance: the rounding
# 0.005), 0.0057 in Table 2 (30 deg: 0.9857 vs 0.98, the fit's worst entry; tolerance:
# the rounding plus 0.1 %, 0.0060).
@pytest.mark.parametrize("joints", ["0-1-1", "1-0-1", "1-1-0", "1-1-1"])
def test_regression_of_the_calibrated_data_set_table1_fixed_base(arm, joints):
    case = arm.with_configuration(locked=parse_joints(joints), base="fixed", theta_deg=(90, 0, 0))
    omega = frequencies(case, 1).omega[0]
    assert _within_rounding(omega, paper_tables.TABLE1[joints][1])


@pytest.mark.parametrize("theta2", sorted(paper_tables.TABLE2))
def test_regression_of_the_calibrated_data_set_table2_sweep(arm, theta2):
    case = arm.with_configuration(locked=(True, False, True), base="fixed", theta_deg=(90, theta2, 0))
    assert _within_rounding(frequencies(case, 1).omega[0], paper_tables.TABLE2[theta2][0], rel=0.001)


def test_calibration_validated_on_entries_it_was_not_fitted_to(arm):
    """Validation of the data set's calibration on printed entries that were not used in
    the fit (the fit used the fixed-base Table 1 entries of 0-1-1, 1-0-1, 1-1-0, 1-1-1 and
    Table 2): Table 1 free base 1-0-1 (1.05; model 1.0530) and Table 3 at theta3 = 90 deg
    (0.27; model 0.2696), each within the paper's two-decimal rounding (0.005); Table 1
    free base 0-1-1 (0.84; model 0.8343, 0.0057 off) within the rounding plus 0.1 %.

    Not usable as validation, because the paper's entries are inconsistent: the free-base
    values of 0-0-0, 0-0-1, 0-1-0, 1-0-0 lie below their fixed-base ones (impossible by
    eigenvalue interlacing); 1-1-1 free (0.31) is matched neither by this model (0.300)
    nor by the paper's own equations (0.240); 1-1-0 free (0.46) depends on the paper's
    Shuttle equations (Eqs. 8-9, no motion of O1 along link 1: 0.4667; the 3-DOF Shuttle
    gives 0.5175); Table 3 at 30 and 60 deg resist any consistent parameter set
    (docs/reproduction.md).  Table 3 at 0 deg is the fitted 1-1-0 fixed-base case."""
    free = lambda j: arm.with_configuration(locked=parse_joints(j), base="free", theta_deg=(90, 0, 0))  # noqa: E731
    wrist = arm.with_configuration(locked=parse_joints("1-1-0"), base="fixed", theta_deg=(90, 0, 90))
    assert _within_rounding(frequencies(free("1-0-1"), 1).omega[0], paper_tables.TABLE1["1-0-1"][0])
    assert _within_rounding(frequencies(wrist, 1).omega[0], paper_tables.TABLE3[90.0][0])
    assert _within_rounding(frequencies(free("0-1-1"), 1).omega[0], paper_tables.TABLE1["0-1-1"][0], rel=0.001)


@pytest.mark.parametrize("joints", list(paper_tables.TABLE1))
def test_free_base_fundamental_not_below_fixed_base(arm, joints):
    """Eigenvalue interlacing: fixing the base adds constraints, so the first flexible
    free-base frequency cannot lie below the fixed-base one (cf. docs/reproduction.md)."""
    lk = parse_joints(joints)
    free = frequencies(arm.with_configuration(locked=lk, base="free"), 1).omega[0]
    fixed = frequencies(arm.with_configuration(locked=lk, base="fixed"), 1).omega[0]
    assert free >= fixed * (1 - 1e-12)


def _expected_near_zero(case):
    """One mechanism mode per unlocked joint, three planar rigid-body modes for a free base."""
    return sum(not b for b in case.locked) + (3 if case.base == "free" else 0)


def _frequency_determinant(case, omegas):
    """det D(omega) times each member's 1/cosh(nu) - cos(nu) (the sign of its clamped-
    clamped frequency equation 1 - cos nu cosh nu): D's entries have that denominator, so
    the product stays finite through the members' poles and changes sign only at the
    natural frequencies -- a count that uses neither the eigenvalue count nor J0."""
    fm = FullModel(case)
    out = np.empty(len(omegas))
    for i, w in enumerate(omegas):
        f = np.linalg.det(fm.matrix(w))
        for L, m, EI in ((case.L1, case.m1, case.EI1), (case.L2, case.m2, case.EI2)):
            nu = beam.nu_of(w, L, m, EI)
            f *= 1.0 / np.cosh(nu) - np.cos(nu)
        out[i] = f
    return out


def test_roots_are_the_sign_changes_of_a_brute_force_determinant_scan(arm):
    """Completeness without the solver's count: on a grid of 500 points per decade from
    between the near-zero modes and the first flexible one to just above the 12th, the
    frequency determinant changes sign exactly 12 times, once in the grid cell of each
    computed root (the closest roots are 5 % apart, 10 cells)."""
    for cfg in ({}, {"base": "free", "locked": (False, True, False)}, {"theta_deg": (30, 120, -60)}):
        case = arm.with_configuration(**cfg)
        spec = frequencies(case, 12)
        assert len(spec.near_zero) == _expected_near_zero(case)
        lo = np.sqrt(max(spec.near_zero.max(initial=0.0), 1e-6) * spec.omega[0])
        hi = 1.001 * spec.omega[-1]
        grid = np.geomspace(lo, hi, int(500 * np.log10(hi / lo)) + 2)
        f = _frequency_determinant(case, grid)
        cells = np.nonzero(np.sign(f[:-1]) != np.sign(f[1:]))[0]
        assert len(cells) == 12, (cfg, len(cells))
        np.testing.assert_array_equal(np.searchsorted(grid, spec.omega) - 1, cells)


def test_singular_at_the_roots(arm):
    case = arm.with_configuration(base="free", theta_deg=(70, 20, 40))
    fm = FullModel(case)
    for w in frequencies(case, 5).omega:
        sv = np.linalg.svd(fm.matrix(w), compute_uv=False)
        assert sv[-1] < 1e-9 * sv[0]


@pytest.mark.parametrize("nu", [0.05, 1.9, 2.1, 4.73, 7.0, 40.0])   # both bases, near a pole
def test_member_stiffness_is_reciprocal_before_symmetrisation(nu):
    """beam.dynamic_stiffness returns (D + D^T) / 2, so its symmetry proves nothing.  Here
    each column is the end loads [EI v3(0), -EI v2(0), -EI v3(L), EI v2(L)] (vk: the k-th
    derivative) of the exact shape of a unit end displacement, from the shape's own
    derivatives: reciprocity (Maxwell-Betti) makes the matrix symmetric, and it must equal
    dynamic_stiffness; at nu = 0.05 it must also be the static stiffness minus omega^2
    times the consistent mass (Hermite elements, test/fem_reference.py) to O(nu^8)."""
    L, m, EI = 6.37, 2.7, 4e6
    omega = (nu / L) ** 2 * np.sqrt(EI / m)
    D = np.empty((4, 4))
    for j in range(4):
        c = beam.end_to_coefficients(omega, L, m, EI, np.eye(4)[j])
        d3_0, d2_0, d3_L, d2_L = (beam.evaluate(omega, L, m, EI, c, [x], k)[0]
                                  for x, k in ((0.0, 3), (0.0, 2), (L, 3), (L, 2)))
        D[:, j] = EI * np.array([d3_0, -d2_0, -d3_L, d2_L])
    scale = np.abs(D).max()
    assert np.abs(D - D.T).max() <= TOL_SYMMETRY * scale
    assert np.abs(D - beam.dynamic_stiffness(omega, L, m, EI)).max() <= TOL_DYNAMIC * scale
    if nu < 0.1:
        K, M = fem.beam_element(EI, m, L)
        assert np.abs(D - (K - omega ** 2 * M)).max() <= TOL_STATIC * scale


# -- property-based: random valid models and angles ---------------------------------
models = arm_values(joints=False)
STIFFNESSES = ["link1.flexural_rigidity", "link2.flexural_rigidity", "joints.locked_stiffness"]
MASSES = ["link1.mass_per_length", "link2.mass_per_length", "payload.mass", "payload.inertia",
          "shuttle.mass", "shuttle.inertia", "joints.gear_inertia"]


def _scaled(case, name, factor):
    v = case.values[name]
    return case.with_values({name: tuple(x * factor for x in v) if isinstance(v, tuple) else v * factor})


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(values=models, which=st.integers(0, len(STIFFNESSES) + len(MASSES) - 1))
def test_random_models_complete_count_and_monotone(arm, values, which):
    case = arm.with_values(values)
    spec = frequencies(case, 4)
    assert len(spec.near_zero) == _expected_near_zero(case)
    # no missed or duplicated roots: one-to-one with an independent finite-element model
    # (test/fem_reference.py, 12/24/48 elements per link, Richardson-extrapolated), whose
    # near-zero modes are split off at the gap below the first flexible frequency
    gap = np.sqrt(max(spec.near_zero.max(initial=0.0), 1e-6) * spec.omega[0])
    ref = fem.fem_flexible_extrapolated(case, 4, threshold=gap)
    assert np.abs(spec.omega / ref - 1).max() <= TOL_FE_RANDOM
    # Rayleigh: stiffer -> no frequency decreases; heavier -> none increases
    names = STIFFNESSES + MASSES
    name = names[which]
    other = frequencies(_scaled(case, name, 1.3), 4).omega
    if name in STIFFNESSES:
        assert np.all(other >= spec.omega * (1 - 1e-9))
    else:
        assert np.all(other <= spec.omega * (1 + 1e-9))


@pytest.mark.parametrize("bad, fragment", [(0, "n_modes"), (2.5, "n_modes"), (True, "n_modes"), (500, "[1, 200]")])
def test_bad_n_modes(arm, bad, fragment):
    with pytest.raises(ValueError, match="n_modes") as e:
        frequencies(arm, bad)
    assert fragment in str(e.value)


@pytest.mark.parametrize("model", ["full", "paper"])
def test_a_non_arm_is_named(model):
    from srms_core.exact.spectra import frequencies as either
    for bad in ("x", None, {"link1.length": 1.0}):
        with pytest.raises(ValueError, match=r"^arm must be an instance of ArmModel"):
            either(bad, 3, model)


def test_the_api_chooses_the_model(arm):
    """srms_core.frequencies (the API) dispatches; eigen.frequencies is the full model only."""
    from srms_core import frequencies as api_frequencies
    from srms_core.exact.paper_model import paper_frequencies
    with pytest.raises(ValueError, match="model must be one of full, paper"):
        api_frequencies(arm, 1, model="exact")
    with pytest.raises(TypeError):
        frequencies(arm, 1, "paper")
    paper = api_frequencies(arm, 2, model="paper")
    assert paper.model == "paper" and not paper.count_checked
    np.testing.assert_array_equal(paper.omega, paper_frequencies(arm, 2)[0])
    full = api_frequencies(arm, 2)
    assert full.model == "full" and np.array_equal(full.omega, frequencies(arm, 2).omega)


# -- no silent degradation: every unrefined root is reported ------------------------
class _OneEigenvalue:
    """A stand-in model whose dynamic stiffness is the 1x1 matrix [f(omega)]."""

    def __init__(self, f):
        self.f = f

    def matrix(self, omega):
        return np.array([[self.f(omega)]])


def test_refine_reports_a_bracket_without_sign_change():
    from srms_core.exact.eigen import _refine
    w, refined = _refine(_OneEigenvalue(lambda w: w - 3.0), 1.0, 5.0, 0)
    assert refined and w == pytest.approx(3.0, rel=1e-15)
    w, refined = _refine(_OneEigenvalue(lambda w: (w - 3.0) ** 2 + 1e-3), 1.0, 3.5, 0)
    assert not refined and w == 3.5          # the end where |f| is smaller, flagged


def test_near_zero_mode_is_refined_where_the_default_coordinates_lose_its_sign(arm):
    """A case of the wide sweep (test/certify_sweep.py, seed 1, case 71, rounded): on the
    default coordinates the mechanism mode's eigenvalue has no sign change in its bracket
    [1e-6, 3.2e-5] rad/s, and the bracket end 3.16e-5 rad/s was reported without a word
    (25 times the true value, and with a false 'not well separated' warning).  Now it is
    refined on another coordinate variant.  FE reference (test/fem_reference.py, 16
    elements per link): 1.27446e-6 rad/s (1.27411e-6 on another numpy/LAPACK build);
    achieved 1.27417e-6.  The FE carries rounding noise of about 2e-4 here (1.27429e-6,
    1.27446e-6, 1.27420e-6 at 8, 16, 32 elements: omega^2 = 1.6e-12 beside joint
    stiffnesses of 6e10 N m/rad), hence 5e-4; the bug it guards against was 25x."""
    import fem_reference as fem
    case = arm.with_values({
        "link1.length": 0.0277, "link2.length": 191.4, "link1.flexural_rigidity": 5.86e5,
        "link2.flexural_rigidity": 7.47, "link1.mass_per_length": 0.988, "link2.mass_per_length": 0.666,
        "end_effector.length": 0.986, "payload.mass": 54.1, "payload.inertia": 4.27e-4, "payload.offset": 129.6,
        "shuttle.offset": 105.9, "shuttle.mass": 4289.0, "shuttle.inertia": 7335.0,
        "joints.locked_stiffness": (6611.0, 5.91e10, 13393.0), "joints.unlocked_stiffness": (1.14e-5, 2.54e-6, 2.69e-3),
        "joints.gear_inertia": (0.148, 5527.0, 0.0142), "configuration.locked": (True, False, True),
        "configuration.base": "free", "configuration.theta_deg": (-21.8, 104.1, -124.4)})
    spec = frequencies(case, 4)
    assert spec.count_checked and not spec.warnings, spec.warnings
    ref = np.sort(fem.fem_frequencies(case, 16))[:4]
    assert spec.near_zero[3] == pytest.approx(ref[3], rel=5e-4)


def test_roots_without_sign_change_are_in_the_warnings(arm, monkeypatch):
    """Fault injection: every eigenvalue the refinement sees is shifted positive (the count
    is not), so no bracket has a sign change; each root falls back to a bracket end,
    which the warnings name, and the count check then fails (count_checked false)."""
    from srms_core.modes.shapes import compute_modes
    real = FullModel.matrix
    monkeypatch.setattr(FullModel, "matrix",
                        lambda self, w: real(self, w) + 1e3 * np.abs(real(self, w)).max() * np.eye(self.ndof))
    for result in (frequencies(arm, 2), compute_modes(arm, 2)):
        notes = [w for w in result.warnings if "reported unrefined" in w]
        assert len(notes) == 2 and all("does not change sign" in w for w in notes), result.warnings
        assert not result.count_checked


def test_a_collapsed_bracket_is_in_the_warnings(arm, monkeypatch):
    """Fault injection: the bisection's count is made to step by two at the second root (a
    double root), so that bracket collapses and its midpoint is reported for both roots:
    the warnings say so, and the count check of the first one fails."""
    from srms_core.exact.certify import Counter
    w = frequencies(arm, 2).omega
    real = Counter.count

    def merged(self, omega):
        J, J0 = real(self, omega)
        return (J - 1, J0) if w[0] <= omega < w[1] else (J, J0)

    monkeypatch.setattr(Counter, "count", merged)
    spec = frequencies(arm, 2)
    notes = [m for m in spec.warnings if "collapsed" in m]
    assert len(notes) == 2 and not spec.count_checked, spec.warnings
    np.testing.assert_allclose(spec.omega, [w[1], w[1]], rtol=1e-13)


@pytest.mark.parametrize("bad", [-1.0, -1e-300, float("nan"), float("inf"), True, "1", np.array([1.0, -2.0])])
def test_nu_of_rejects_a_negative_or_non_finite_frequency(bad):
    """nu = k L of Eq. 2 took |omega| without a word; a negative omega is a caller's error."""
    from srms_core.exact import beam
    with pytest.raises(ValueError, match=r"^omega must be (a )?finite numbers? >= 0 \[rad/s\]"):
        beam.nu_of(bad, 6.37, 2.7, 4e6)
    assert beam.nu_of(0.0, 6.37, 2.7, 4e6) == 0.0
    np.testing.assert_allclose(beam.nu_of(np.array([0.0, 4.0]), 1.0, 1.0, 1.0), [0.0, 2.0], rtol=1e-15)
