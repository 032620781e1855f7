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
