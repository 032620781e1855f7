"""Exact frequencies of the full model: independent closed forms, the paper's
tables, completeness of the root count, and monotonicity over random models."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st, HealthCheck
from scipy.optimize import brentq

from conftest import beam_limit
from srms_core import paper_data, parse_joints
from srms_core.assembly import FullModel
from srms_core.eigen import frequencies, mode_count, n_near_zero

from strategies import arm_values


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


def _within_rounding(model, printed, rel=0.01):
    """|model - printed| within 1 % of the printed value plus its 0.005 rounding."""
    return abs(model - printed) <= rel * printed + paper_data.ROUNDING


@pytest.mark.parametrize("joints", ["0-1-1", "1-0-1", "1-1-0", "1-1-1"])
def test_table1_fixed_base_low_frequency_entries(arm, joints):
    case = arm.with_configuration(locked=parse_joints(joints), base="fixed", theta_deg=(90, 0, 0))
    omega = frequencies(case, 1).omega[0]
    assert _within_rounding(omega, paper_data.TABLE1[joints][1])


@pytest.mark.parametrize("theta2", sorted(paper_data.TABLE2))
def test_table2_sweep(arm, theta2):
    case = arm.with_configuration(locked=(True, False, True), base="fixed", theta_deg=(90, theta2, 0))
    assert _within_rounding(frequencies(case, 1).omega[0], paper_data.TABLE2[theta2][0])


@pytest.mark.parametrize("joints", list(paper_data.TABLE1))
def test_free_base_fundamental_not_below_fixed_base(arm, joints):
    """Eigenvalue interlacing: fixing the base adds constraints, so the first flexible
    free-base frequency cannot lie below the fixed-base one (cf. docs/reproduction.md)."""
    lk = parse_joints(joints)
    free = frequencies(arm.with_configuration(locked=lk, base="free"), 1).omega[0]
    fixed = frequencies(arm.with_configuration(locked=lk, base="fixed"), 1).omega[0]
    assert free >= fixed * (1 - 1e-12)


def test_each_root_is_where_the_count_steps(arm):
    for cfg in ({}, {"base": "free", "locked": (False, True, False)}, {"theta_deg": (30, 120, -60)}):
        case = arm.with_configuration(**cfg)
        spec = frequencies(case, 12)
        k = len(spec.near_zero)
        assert k == n_near_zero(case)
        assert np.all(np.diff(spec.omega) > 0)
        for i, w in enumerate(spec.omega):
            assert mode_count(case, w * (1 - 1e-7)) == k + i
            assert mode_count(case, w * (1 + 1e-7)) == k + i + 1


def test_dynamic_stiffness_is_symmetric_and_singular_at_roots(arm):
    case = arm.with_configuration(base="free", theta_deg=(70, 20, 40))
    fm = FullModel(case)
    for w in frequencies(case, 5).omega:
        D = fm.matrix(w)
        assert np.allclose(D, D.T, rtol=0, atol=1e-12 * np.abs(D).max())
        sv = np.linalg.svd(D, compute_uv=False)
        assert sv[-1] < 1e-9 * sv[0]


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
    k = len(spec.near_zero)
    assert k == n_near_zero(case)
    # no missed or duplicated roots: the count steps by one at each root
    assert np.all(np.diff(spec.omega) > 0)
    for i, w in enumerate(spec.omega):
        assert mode_count(case, w * (1 - 1e-6)) == k + i
        assert mode_count(case, w * (1 + 1e-6)) == k + i + 1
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


def test_the_api_chooses_the_model(arm):
    """srms_core.frequencies (the API) dispatches; eigen.frequencies is the full model only."""
    from srms_core import frequencies as api_frequencies
    from srms_core.paper_model import paper_frequencies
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
    from srms_core.eigen import _refine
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
    elements per link): 1.27411e-6 rad/s; achieved 1.27417e-6 (4.4e-5)."""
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
    assert spec.near_zero[3] == pytest.approx(ref[3], rel=1e-4)


def test_roots_without_sign_change_are_in_the_warnings(arm, monkeypatch):
    """Fault injection: every eigenvalue the refinement sees is shifted positive (the count
    is not), so no bracket has a sign change; each root falls back to a bracket end,
    which the warnings name, and the count check then fails (count_checked false)."""
    from srms_core.modes import compute_modes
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
    from srms_core.certify import Counter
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
    from srms_core import beam
    with pytest.raises(ValueError, match=r"^omega must be (a )?finite numbers? >= 0 \[rad/s\]"):
        beam.nu_of(bad, 6.37, 2.7, 4e6)
    assert beam.nu_of(0.0, 6.37, 2.7, 4e6) == 0.0
    np.testing.assert_allclose(beam.nu_of(np.array([0.0, 4.0]), 1.0, 1.0, 1.0), [0.0, 2.0], rtol=1e-15)
