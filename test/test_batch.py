"""Batched exact frequencies (srms_core.exact.batch) against the scalar solver
(srms_core.exact.eigen), whose own references are the closed-form beam limits and the
independent FEM (test_eigen.py, test_fem_crosscheck.py); closed-form members
against srms_core.exact.beam; the Wittrick-Williams count as the completeness proof."""
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from srms_core.exact import batch, beam, members
from srms_core.exact.system_matrix import FullModel
from srms_core.exact.batch import BatchModel, batch_frequencies
from srms_core.model.cases import CaseSet
from srms_core.exact.eigen import frequencies, mode_count

from strategies import arm_values


def _random_cases(arm, n, seed):
    rng = np.random.default_rng(seed)
    return CaseSet.from_arrays(arm, locked=rng.integers(0, 2, (n, 3)).astype(bool),
                               base_name=np.where(rng.integers(0, 2, n) == 1, "free", "fixed"),
                               theta_deg=rng.uniform(-150, 150, (n, 3)))


# -- closed-form members -------------------------------------------------------------
def test_closed_form_member_equals_basis_solution():
    """members.dynamic_stiffness (closed form, series below nu = 2) against exact/beam.py's
    F B^-1 from the basis functions, nu from 1e-4 to 800 across the switch and the poles."""
    L, m, EI = 6.37, 2.7, 4e6
    nu = np.concatenate([np.geomspace(1e-4, 60, 300), [1.999999, 2.0, 2.000001, 300.0, 800.0]])
    omega = (nu / L) ** 2 * np.sqrt(EI / m)
    closed = members.dynamic_stiffness(omega, L, m, EI)
    worst = max(np.abs(c - beam.dynamic_stiffness(w, L, m, EI)).max() / np.abs(c).max()
                for c, w in zip(closed, omega))
    assert worst < 1e-13  # achieved 2.1e-14 (largest next to a pole)
    np.testing.assert_allclose(members.stiffness_entries(np.array([0.0]))[:, 0], [12, 6, -12, 6, 4, 2])


def test_pole_factor_sign_follows_clamped_count():
    """sign Delta(nu) = (-1)^J0(nu): what makes det D * Delta continuous at the poles;
    J0 equal to beam.clamped_count."""
    nu = np.linspace(1e-3, 60.0, 20001)
    j0 = members.clamped_count(nu)
    assert np.all(np.sign(members.pole_factor(nu)) == (-1.0) ** j0)
    L, m, EI = 7.06, 2.7, 2.1e6
    w = (nu[::50] / L) ** 2 * np.sqrt(EI / m)
    assert [beam.clamped_count(x, L, m, EI) for x in w] == list(j0[::50])
    assert j0[-1] == 18  # roots of cos nu cosh nu = 1 below 60: (k + 1/2) pi, k = 1..18


# -- the batched model ---------------------------------------------------------------------
def test_batched_matrix_equals_scalar_assembly(arm):
    cases = _random_cases(arm, 24, seed=3)
    bm = BatchModel(cases)
    worst = 0.0
    for i in range(len(cases)):
        fm = FullModel(cases.arm(i))
        for w in (0.3, 40.0, 900.0):
            D = bm.matrix(np.array([i]), np.array([w]))[0][0]
            if fm.ndof == 7:  # the fixed base's Shuttle coordinates are decoupled, D = 1
                np.testing.assert_array_equal(D[:3, :3], np.eye(3))
                assert not D[:3, 3:].any()
                D = D[3:, 3:]
            D0 = fm.matrix(w)
            worst = max(worst, np.abs(D - D0).max() / np.abs(D0).max())
    assert worst < 1e-13  # achieved 1.3e-15


def test_ritz_estimates_are_upper_bounds_that_converge(arm):
    cases = _random_cases(arm, 12, seed=4)
    bm = BatchModel(cases)
    r1, r3 = bm.ritz(1), bm.ritz(3)
    for i in range(len(cases)):
        spec = frequencies(cases.arm(i), 4)
        exact = np.concatenate([spec.near_zero, spec.omega])
        k = len(spec.near_zero)
        n = min(len(exact), 7 if cases.arm(i).base == "fixed" else 10)
        assert np.all(r1[i, k:n] >= exact[k:n] * (1 - 1e-12))
        assert np.all(r3[i, k:n] >= exact[k:n] * (1 - 1e-12))
        assert np.all(r3[i, k:n] - exact[k:n] <= r1[i, k:n] - exact[k:n] + 1e-12 * exact[k:n])


# -- batched equals scalar ----------------------------------------------------------------
@pytest.mark.parametrize("n_modes", [1, 5])
def test_random_batch_equals_scalar_without_fallback(arm, n_modes):
    cases = _random_cases(arm, 120, seed=n_modes)
    res = batch_frequencies(cases, n_modes, fallback=False)
    assert res.n_fallback == 0 and res.checked.all()
    ref = np.array([frequencies(cases.arm(i), n_modes).omega for i in range(len(cases))])
    # achieved 6.7e-14 (fundamentals), 6.1e-12 (5 modes: the scalar's eigenvalue
    # refinement is noisy at that level in the higher modes; the determinant is smooth)
    assert np.max(np.abs(res.omega / ref - 1)) < 1e-10
    np.testing.assert_array_equal(res.n_near_zero, [len(frequencies(cases.arm(i), 1).near_zero)
                                                    for i in range(len(cases))])


_case = arm_values(joints=True)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(values=st.lists(_case, min_size=1, max_size=6))
def test_property_random_parameters_batched_equals_scalar_no_missed_root(arm, values):
    """Random parameter sets and angles: every root the batch returns is where the
    scalar model's own count steps (k + i below, k + i + 1 above: none missed, none
    duplicated), and equals the scalar solver's."""
    arms = [arm.with_values(v) for v in values]
    res = batch_frequencies(arms, 4, fallback=False)
    assert res.n_fallback == 0
    for a, w, k in zip(arms, res.omega, res.n_near_zero):
        np.testing.assert_allclose(w, frequencies(a, 4).omega, rtol=1e-10, atol=0)
        for i, x in enumerate(w):
            assert mode_count(a, x * (1 - 1e-7)) == k + i
            assert mode_count(a, x * (1 + 1e-7)) == k + i + 1


def test_each_case_is_independent_of_its_batch(arm):
    """A case's result does not depend on the other cases or the batch size (bitwise):
    what makes any split of a study into chunks give the same numbers."""
    cases = _random_cases(arm, 40, seed=7)
    whole = batch_frequencies(cases, 3).omega
    parts = np.vstack([batch_frequencies(cases.subset(slice(a, a + 7)), 3).omega for a in range(0, 40, 7)])
    np.testing.assert_array_equal(whole, parts)
    alone = batch_frequencies(cases.subset([11]), 3).omega[0]
    np.testing.assert_array_equal(alone, whole[11])


def test_ritz_size_changes_the_work_not_the_result(arm):
    cases = _random_cases(arm, 30, seed=8)
    a = batch_frequencies(cases, 5, n_elements=1)
    b = batch_frequencies(cases, 5, n_elements=4)
    assert np.max(np.abs(a.omega / b.omega - 1)) < 1e-12  # achieved 1.6e-15
    assert b.stats["determinants"] < a.stats["determinants"]  # tighter brackets, fewer steps


# -- the fallback is counted, never silent ------------------------------------------------------
def test_failed_count_check_falls_back_to_scalar_and_is_counted(arm, monkeypatch):
    """Corrupt the count of two cases: their check fails, the scalar solver gives their
    rows, and they are reported; with fallback=False their rows are NaN, unchecked."""
    cases = _random_cases(arm, 10, seed=9)
    good = batch_frequencies(cases, 2)
    corrupt = {3, 7}
    real = BatchModel.count

    def count(self, idx, omega):
        J, f = real(self, idx, omega)
        rows = np.arange(self.n) if idx is None else np.asarray(idx)
        J[np.isin(self.case_of[rows], list(corrupt))] += 1
        return J, f

    orig_take = BatchModel.take

    def take(self, rows):
        out = orig_take(self, rows)
        out.case_of = getattr(self, "case_of", np.arange(self.n))[rows]
        return out

    monkeypatch.setattr(BatchModel, "count", count)
    monkeypatch.setattr(BatchModel, "take", take)
    res = batch_frequencies(cases, 2)
    assert res.n_fallback == 2 and set(np.flatnonzero(res.fallback)) == corrupt
    assert res.checked.all()
    np.testing.assert_allclose(res.omega, good.omega, rtol=1e-10)
    raw = batch_frequencies(cases, 2, fallback=False)
    assert np.isnan(raw.omega[sorted(corrupt)]).all() and not raw.checked[sorted(corrupt)].any()
    assert raw.checked.sum() == 8


# -- input validation ---------------------------------------------------------------------------
@pytest.mark.parametrize("column, value, fragment", [
    ("payload__mass", [3e4, np.nan, 3e4], "payload.mass in row 1 must be a finite number in (0, inf)"),
    ("link2__length", [7.0, 7.0, -1.0], "link2.length in row 2"),
    ("theta_deg", [[0, 0, 0], [0, 400, 0], [0, 0, 0]], "configuration.theta_deg in row 1 must be 3 finite"),
    ("base_name", ["fixed", "floating", "free"], "configuration.base in row 1 must be one of 'fixed', 'free'"),
    ("payload__mass", [3e4, 3e4], "has 2 rows, expected 3"),
])
def test_bad_case_arrays_name_the_parameter_and_row(arm, column, value, fragment):
    cols = {"locked": np.ones((3, 3), dtype=bool), column: value}
    with pytest.raises(ValueError) as e:
        CaseSet.from_arrays(arm, n=3, **cols)
    assert fragment in str(e.value)


def test_unknown_column_and_bad_n_modes(arm):
    with pytest.raises(ValueError, match="unknown parameter.*payload.weight"):
        CaseSet.from_arrays(arm, payload__weight=[1.0])
    with pytest.raises(ValueError, match=r"n_modes must be a finite integer in \[1, 200\]"):
        batch_frequencies([arm], 0)
    with pytest.raises(ValueError, match="at least one"):
        batch_frequencies([], 1)


def test_module_exposes_documented_names():
    assert set(batch.__all__) >= {"BatchResult", "batch_frequencies", "BatchModel"}


def test_table1_report_goes_through_the_batch_and_equals_scalar(arm, monkeypatch):
    from srms_core import api, parse_joints
    from srms_core.model import paper_tables
    calls = []
    real = batch.batch_frequencies
    monkeypatch.setattr(batch, "batch_frequencies", lambda c, n, **k: calls.append(len(c)) or real(c, n, **k))
    rep = api.table1_report("full", arm)
    assert calls == [16 + len(paper_tables.TABLE2) + len(paper_tables.TABLE3)]  # one batch
    assert [(r["joints"], r["base"]) for r in rep["table1"]] == [(j, b) for j in paper_tables.TABLE1
                                                                  for b in ("free", "fixed")]
    for row in rep["table1"]:
        case = arm.with_configuration(locked=parse_joints(row["joints"]), base=row["base"], theta_deg=(90, 0, 0))
        assert abs(row["omega_rad_s"] / frequencies(case, 1).omega[0] - 1) < 1e-12  # achieved 1.3e-13
        assert row["paper_rad_s"] == paper_tables.TABLE1[row["joints"]][0 if row["base"] == "free" else 1]
    for row in rep["table2"]:
        case = arm.with_configuration(locked=(True, False, True), base="fixed", theta_deg=(90, row["theta2_deg"], 0))
        assert abs(row["omega_det_rad_s"] / frequencies(case, 1).omega[0] - 1) < 1e-12
        assert (row["paper_det_rad_s"], row["paper_lag_rad_s"]) == paper_tables.TABLE2[row["theta2_deg"]]
    for row in rep["table3"]:
        case = arm.with_configuration(locked=(True, True, False), base="fixed", theta_deg=(90, 0, row["theta3_deg"]))
        assert abs(row["omega_det_rad_s"] / frequencies(case, 1).omega[0] - 1) < 1e-12
        assert (row["paper_det_rad_s"], row["paper_lag_rad_s"]) == paper_tables.TABLE3[row["theta3_deg"]]


def test_cold_batched_call_imports_no_scipy_optimize():
    """Lazy imports: importing srms_core and a batched solve pull in numpy and
    scipy.linalg only (scipy.optimize costs more than both: bench_batch.py's cold start)."""
    import subprocess
    import sys
    code = ("import sys; from srms_core import default_model; from srms_core.exact.batch import batch_frequencies; "
            "import srms_core.__main__, srms_core.api; batch_frequencies([default_model()], 5); "
            "print(sorted(m for m in sys.modules if m.startswith('scipy.optimize')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"


def test_wrong_starting_brackets_are_repaired_by_the_count(arm, monkeypatch):
    """Brackets placed wholly above or below their root (as a poor estimate would): the
    count moves, widens and bisects them until each holds its root alone."""
    cases = _random_cases(arm, 40, seed=12)
    ref = np.array([frequencies(cases.arm(i), 4).omega for i in range(len(cases))])
    real = batch._initial_brackets

    def shifted(bm, n_modes, n_elements):
        case, j, lo, hi, delta = real(bm, n_modes, n_elements)
        up = np.arange(len(j)) % 2 == 0
        lo, hi = np.where(up, 1.5 * lo, 0.3 * lo), np.where(up, 1.6 * hi, 0.35 * hi)
        return case, j, lo, hi, np.full(len(j), 1e-3)

    monkeypatch.setattr(batch, "_initial_brackets", shifted)
    res = batch_frequencies(cases, 4, fallback=False)
    assert res.n_fallback == 0
    assert np.max(np.abs(res.omega / ref - 1)) < 1e-10  # achieved 2.5e-12 (the scalar's noise)
    assert res.stats["counts"] > 4 * 2 * len(cases)


def test_report_evidence_sweeps_through_the_batch_equal_scalar(arm):
    from srms_core import parse_joints
    from srms_core.api.reproduction import evidence
    ev = evidence(arm)
    for j, (free, fixed) in ev["free_minus_fixed"].items():
        for base, w in (("free", free), ("fixed", fixed)):
            ref = frequencies(arm.with_configuration(locked=parse_joints(j), base=base), 1).omega[0]
            assert abs(w / ref - 1) < 1e-12
    for j, sweep in ev["mass_per_length_sweep"].items():
        for mb, w in sweep:
            case = arm.with_configuration(locked=parse_joints(j)).with_values(
                {"link1.mass_per_length": mb, "link2.mass_per_length": mb})
            assert abs(w / frequencies(case, 1).omega[0] - 1) < 1e-12
