"""Calibration: the data-set calibration of msg_docs/dataset.md reproduced from
the paper's printed values, synthetic self-consistency, identifiability flags, the
JSON report and the params file, and every kind of bad input.

Each fit costs tens to hundreds of frequency evaluations (~3 ms per configuration),
so the fits are computed once per module and shared.
"""
import json
import math

import numpy as np
import pytest

from srms_core import load_params, parse_joints
from srms_core.api.calibration import calibration_report, calibration_text, run_calibration, write_params
from srms_core.studies.calibration import DEFAULT_SIGMA_RAD_S, Measurement, calibrate, example_measurements_path, fittable_names, load_measurements, parse_measurements
from srms_core.exact.eigen import frequencies
from srms_core.model import paper_tables

L3, EI1, EI2 = "end_effector.length", "link1.flexural_rigidity", "link2.flexural_rigidity"
MB_TIED = "link1.mass_per_length=link2.mass_per_length"
NAMES = [L3, EI1, EI2]

# Tolerance of the data-set recovery, in fitted 1-sigma.  The data set's values are
# rounded (L3 to 0.1 m, EI to 0.1e6 N m^2): rounding alone moves them by up to
# 0.64, 0.47 and 0.40 sigma from an optimum, and they were fitted jointly with m_b
# (freeing m_b moves EI1, EI2 by 0.5 and 0.4 sigma).  Measured: -0.53, -0.08, +0.49.  2 sigma covers that; a fit stuck near its
# +-30 % start is 7-15 sigma away and fails.
K_SIGMA = 2.0


@pytest.fixture(scope="module")
def cases():
    return load_measurements(example_measurements_path())


@pytest.fixture(scope="module")
def dataset():
    return load_params()


def _perturbed(arm, factor):
    return arm.with_values({n: arm.values[n] * factor for n in NAMES})


@pytest.fixture(scope="module")
def fit_up(dataset, cases):
    """From +30 %, default 3 starts."""
    return calibrate(_perturbed(dataset, 1.3), cases, NAMES)


@pytest.fixture(scope="module")
def fit_down(dataset, cases):
    """From -30 %, one start (the perturbed values themselves)."""
    return calibrate(_perturbed(dataset, 0.7), cases, NAMES, starts=1)


@pytest.fixture(scope="module")
def fit_mb(dataset, cases):
    """L3, EI1, EI2 from +30 % and m_b (tied, both links) from the data set's 2.7 kg/m."""
    return calibrate(_perturbed(dataset, 1.3), cases, NAMES + [MB_TIED], starts=1)


# -- the measurement file ------------------------------------------------------
def test_example_file_holds_the_papers_fixed_base_entries_once(cases):
    t1 = {(c.joints, c.theta_deg): c.omega_rad_s for c in cases}
    for j in ("0-1-1", "1-0-1", "1-1-0", "1-1-1"):
        assert t1[(j, (90.0, 0.0, 0.0))] == paper_tables.TABLE1[j][1]
    for th2, (det, _) in paper_tables.TABLE2.items():
        assert t1[("1-0-1", (90.0, th2, 0.0))] == det
    assert len(cases) == 7 and len({c.configuration for c in cases}) == 7  # 1-0-1 at 0 deg once
    assert all(c.base == "fixed" and c.mode == 1 and c.sigma_rad_s == 0.005 for c in cases)


def test_sigma_default_weight_and_file_default():
    base = {"joints": "1-0-1", "base": "fixed", "theta_deg": [90, 0, 0], "mode": 1, "omega_rad_s": 1.0}
    (c,) = parse_measurements([base])
    assert c.sigma_rad_s == DEFAULT_SIGMA_RAD_S
    (c,) = parse_measurements({"sigma_rad_s": 0.01, "cases": [dict(base, weight=4.0)]})
    assert c.sigma_rad_s == pytest.approx(0.005)  # weight w: sigma = default / sqrt(w)
    (c,) = parse_measurements({"sigma_rad_s": 0.01, "cases": [dict(base, sigma_rad_s=0.002)]})
    assert c.sigma_rad_s == 0.002


# -- the data-set calibration (msg_docs/dataset.md), acceptance of issue 5 --------------------
@pytest.mark.parametrize("which", ["fit_up", "fit_down"])
def test_recovers_dataset_from_plus_minus_30_percent(which, request, dataset):
    res = request.getfixturevalue(which)
    assert res.success
    for j, name in enumerate(NAMES):
        truth = dataset.values[name]
        assert abs(res.values[j] - truth) <= K_SIGMA * res.sigma[j], (name, res.values[j], res.sigma[j])
        assert res.start[j] != pytest.approx(truth, rel=0.2)  # it really started 30 % away
    assert res.identifiable.all() and res.rank == 3
    assert np.all(res.relative_sigma < 0.07)  # achieved 0.040, 0.026, 0.058 (the uncertainty itself: below)
    # the data set reproduces the entries within rounding, so the misfit is about sigma
    assert res.chi2 < 2 * res.dof and np.all(np.abs(res.normalized_residuals) < 2)


def test_both_directions_and_all_starts_reach_one_optimum(fit_up, fit_down):
    np.testing.assert_allclose(fit_up.values, fit_down.values, rtol=1e-7)  # achieved 1.9e-8
    assert len(fit_up.starts) == 3 and len(fit_down.starts) == 1
    costs = [s["cost"] for s in fit_up.starts]
    assert fit_up.cost == min(costs)
    assert max(costs) == pytest.approx(min(costs), rel=1e-10)  # achieved 1.8e-12


def _weighted_jacobian(arm, cases, names, values, h=1e-4):
    """d r_i / d p_j of the weighted log residuals r_i = ln(omega_i) / (sigma_i / omega_meas_i)
    in the parameters' own units, by central differences (relative step h) of the scalar
    solver called directly: independent of the fit's coordinates, its evaluator and its
    own (in-coordinates, step 1e-5) Jacobian."""
    def omega(v):
        a = arm.with_values(dict(zip(names, v)))
        return np.array([frequencies(a.with_configuration(locked=parse_joints(c.joints), base=c.base,
                                                          theta_deg=c.theta_deg), c.mode).omega[c.mode - 1]
                         for c in cases])
    rel_sigma = np.array([c.sigma_rad_s / c.omega_rad_s for c in cases])
    J = np.empty((len(cases), len(names)))
    for j in range(len(names)):
        up, down = np.array(values, float), np.array(values, float)
        up[j] *= 1 + h
        down[j] *= 1 - h
        J[:, j] = (np.log(omega(up)) - np.log(omega(down))) / (2 * h * values[j]) / rel_sigma
    return J


def test_uncertainties_equal_an_independent_linearised_covariance(fit_up, cases):
    """sigma = sqrt(diag((J^T W J)^-1)) with the stated measurement sigmas (W), J by
    central differences of the scalar solver in the parameters' units: the reported
    1-sigma, its relative value and the correlation agree to 1e-6 (achieved 1e-8, the
    difference quotients' truncation); a sigma off by a factor 2 fails by 50 %."""
    J = _weighted_jacobian(fit_up.arm, cases, NAMES, fit_up.values)
    cov = np.linalg.inv(J.T @ J)
    sigma = np.sqrt(np.diag(cov))
    np.testing.assert_allclose(fit_up.sigma, sigma, rtol=1e-6)
    np.testing.assert_allclose(fit_up.relative_sigma, sigma / fit_up.values, rtol=1e-6)
    np.testing.assert_allclose(fit_up.covariance, cov, rtol=3e-6)
    np.testing.assert_allclose(fit_up.correlation, cov / np.outer(sigma, sigma), atol=1e-6)
    # not rescaled by the misfit; sigma_scaled is, by sqrt(chi2 / dof) when that exceeds 1
    assert fit_up.chi2 / fit_up.dof < 1.0 and np.array_equal(fit_up.sigma_scaled, fit_up.sigma)


def test_mass_per_length_tied_is_weakly_identified(fit_mb, dataset):
    j = fit_mb.names.index(MB_TIED)
    assert not fit_mb.identifiable[j]
    assert any("weakly identified" in f for f in fit_mb.flags[j])
    assert fit_mb.relative_sigma[j] > 1.0  # msg_docs/dataset.md: 2 to 15 kg/m fit about equally
    # the tie sets both links
    assert fit_mb.arm.m1 == fit_mb.arm.m2 == pytest.approx(fit_mb.values[j])
    # L3, EI1, EI2 stay identified and consistent with the data set
    for k, name in enumerate(NAMES):
        assert fit_mb.identifiable[k]
        assert abs(fit_mb.values[k] - dataset.values[name]) <= K_SIGMA * fit_mb.sigma[k]
    # m_b trades off against EI (frequency ~ sqrt(EI / m)): positive correlation
    assert fit_mb.correlation[j, NAMES.index(EI1)] > 0.5


# -- synthetic self-consistency --------------------------------------------------
def test_synthetic_exact_data_recovered_to_high_precision(dataset):
    truth = dataset.with_values({L3: 2.3, EI1: 3.1e6, EI2: 2.6e6,
                                 "joints.locked_stiffness": (1e6, 1e6, 3.0e5)})
    configs = [("1-1-1", "fixed", (90, 0, 0)), ("1-0-1", "fixed", (90, 45, 0)),
               ("1-1-0", "fixed", (90, 0, 30)), ("0-1-1", "free", (90, 0, 0))]
    rel_sigma = 1e-9
    cases = []
    for joints, base, theta in configs:
        arm = truth.with_configuration(locked=parse_joints(joints), base=base, theta_deg=theta)
        w = frequencies(arm, 2).omega
        for mode in (1, 2):
            cases.append(Measurement(joints, base, theta, mode, float(w[mode - 1]),
                                     sigma_rad_s=rel_sigma * float(w[mode - 1])))
    names = NAMES + ["joints.locked_stiffness[2]"]
    start = truth.with_values({L3: 2.3 * 0.8, EI1: 3.1e6 * 1.25, EI2: 2.6e6 * 0.8,
                               "joints.locked_stiffness": (1e6, 1e6, 3.0e5 * 1.25)})
    res = calibrate(start, cases, names, starts=1)
    want = np.array([2.3, 3.1e6, 2.6e6, 3.0e5])
    np.testing.assert_allclose(res.values, want, rtol=1e-12)  # achieved 2.0e-14
    assert np.all(np.abs(res.values - want) <= 3 * res.sigma + 1e-12 * want)
    assert np.all(res.relative_sigma < 2e-8) and res.identifiable.all()  # achieved 5.5e-9 (data sigma 1e-9)
    assert res.arm.values["joints.locked_stiffness"][:2] == (1e6, 1e6)  # only element [2] fitted
    assert res.chi2 < 1e-8  # achieved 5.9e-11 (the solver's rounding against a 1e-9 sigma)


def test_paper_model_fit_agrees_with_full_model(dataset, cases):
    """The paper's determinant (slower, ~50 ms per configuration) gives the same EI2."""
    sub = [c for c in cases if c.joints == "1-0-1"][:2]
    full = calibrate(dataset, sub, [EI2], starts=1)
    paper = calibrate(dataset, sub, [EI2], model="paper", starts=1)
    assert paper.model == "paper" and paper.values[0] == pytest.approx(full.values[0], rel=3e-3)


def test_rank_deficient_parameter_is_flagged(dataset, cases):
    """A fixed base does not feel the Shuttle: its mass has a zero Jacobian column."""
    res = calibrate(dataset, cases[:3], [EI1, "shuttle.mass"], starts=1)
    assert res.rank == 1
    assert res.identifiable.tolist() == [True, False]
    assert any("rank-deficient" in f for f in res.flags[1])
    assert math.isinf(res.sigma[1])
    rep = calibration_report(dataset, cases[:3], [EI1, "shuttle.mass"], result=res)
    assert rep["parameters"][1]["sigma"] is None and rep["weakly_identified"] == ["shuttle.mass"]
    json.dumps(rep, allow_nan=False)


# -- report, params file, CLI entry --------------------------------------------
def test_report_is_json_ready_and_consistent(fit_up, dataset, cases):
    arm0 = _perturbed(dataset, 1.3)
    rep = calibration_report(arm0, cases, NAMES, result=fit_up)
    text = json.dumps(rep, allow_nan=False)
    rep = json.loads(text)
    assert rep["schema"] == "srms.calibration/1"
    assert rep["inputs"]["fit"] == NAMES and len(rep["inputs"]["measurements"]) == 7
    assert rep["inputs"]["params"]["end_effector"]["length"] == pytest.approx(2.6)
    assert [p["name"] for p in rep["parameters"]] == NAMES
    p = rep["parameters"][0]
    assert p["value"] == rep["params"]["end_effector"]["length"]
    assert p["relative_sigma"] == pytest.approx(p["sigma"] / p["value"], rel=1e-12)
    assert p["log_scale"] and p["bounds"] == pytest.approx([2.6e-3, 2.6e3])
    corr = np.array(rep["correlation"]["matrix"])
    assert corr.shape == (3, 3) and np.allclose(corr, corr.T) and np.allclose(np.diag(corr), 1)
    assert rep["correlation"]["names"] == NAMES
    assert rep["identifiable"] is True and rep["weakly_identified"] == []
    r = rep["residuals"][0]
    assert r["omega_model_rad_s"] - r["omega_rad_s"] == pytest.approx(r["residual_rad_s"])
    assert rep["cost"] == pytest.approx(0.5 * sum(c["normalized_residual"] ** 2 for c in rep["residuals"]))
    assert rep["dof"] == 4 and rep["reduced_chi2"] == pytest.approx(rep["chi2"] / 4)
    assert "end_effector.length" in calibration_text(rep)


def test_write_params_round_trip(tmp_path, fit_up):
    path = tmp_path / "fitted.yaml"
    write_params(path, fit_up.arm)
    back = load_params(path)
    assert back.values == fit_up.arm.values
    with pytest.raises(ValueError, match="cannot write params file"):
        write_params(tmp_path / "no" / "such" / "dir.yaml", fit_up.arm)


def test_run_calibration_writes_output(tmp_path):
    meas = tmp_path / "m.yaml"
    meas.write_text("cases:\n"
                    "  - {joints: 1-1-1, base: fixed, theta_deg: [90, 0, 0], mode: 1, omega_rad_s: 0.18}\n"
                    "  - {joints: 1-0-1, base: fixed, theta_deg: [90, 0, 0], mode: 1, omega_rad_s: 1.02}\n")
    out = tmp_path / "fitted.yaml"
    rep = run_calibration(None, meas, [EI2], output=out, starts=1)
    assert rep["output"] == str(out)
    assert load_params(out).EI2 == pytest.approx(rep["parameters"][0]["value"])


def test_same_configuration_solved_once_for_two_modes(dataset):
    w = frequencies(dataset, 2).omega
    cases = [Measurement("1-1-1", "fixed", (90, 0, 0), m, float(w[m - 1]), 1e-6 * float(w[m - 1]))
             for m in (1, 2)]
    res = calibrate(dataset.with_values({EI1: 4.4e6}), cases, [EI1], starts=1)
    assert res.values[0] == pytest.approx(4.0e6, rel=1e-11) and res.dof == 1  # achieved 3.9e-14


# -- bad input -------------------------------------------------------------------
GOOD = {"joints": "1-0-1", "base": "fixed", "theta_deg": [90, 0, 0], "mode": 1, "omega_rad_s": 1.02}


@pytest.mark.parametrize("names, match", [
    (["link1.stiffness"], r"unknown parameter 'link1.stiffness'.*allowed: link1.length"),
    (["nonsense"], "unknown parameter 'nonsense'"),
    (["configuration.base"], r"configuration.base is not a model parameter.*choice"),
    (["configuration.locked"], "configuration.locked is not a model parameter"),
    (["configuration.theta_deg[1]"], "set per measurement case"),
    (["joints.locked_stiffness"], r"fit one as joints.locked_stiffness\[0\]"),
    (["joints.locked_stiffness[3]"], r"index \[3\]"),
    (["link1.length[0]"], "single number"),
    ([], "no parameter to fit"),
    ([EI1, f"{EI1}=link2.flexural_rigidity"], "fitted twice"),
    (["link1.length=link1.mass_per_length"], "different units"),
])
def test_bad_parameter_names(dataset, names, match):
    with pytest.raises(ValueError, match=match):
        calibrate(dataset, [GOOD], names)


def test_allowed_names_listed():
    names = fittable_names()
    assert "joints.locked_stiffness[2]" in names and EI1 in names
    assert not any(n.startswith("configuration.") for n in names)


@pytest.mark.parametrize("cases", [[], {"cases": []}, {"sigma_rad_s": 0.01}, None])
def test_empty_measurement_set(dataset, cases):
    with pytest.raises(ValueError, match="empty measurement set"):
        calibrate(dataset, cases, [EI1])


def test_empty_measurement_file(tmp_path):
    p = tmp_path / "m.yaml"
    p.write_text("# nothing measured yet\n")
    with pytest.raises(ValueError, match="empty measurement set"):
        load_measurements(p)
    with pytest.raises(ValueError, match="No such file"):
        load_measurements(tmp_path / "missing.yaml")
    p.write_text("cases: [\n")
    with pytest.raises(ValueError, match="not valid YAML"):
        load_measurements(p)


@pytest.mark.parametrize("change, match", [
    ({"mode": 0}, r"case 1.*mode \(1-based flexible mode number\) must be a finite integer in \[1, 200\]"),
    ({"mode": -1}, "mode .* must be a finite integer"),
    ({"mode": 1.5}, "mode .* must be a finite integer"),
    ({"omega_rad_s": float("nan")}, "omega_rad_s must be a finite number in \\(0.01, 1e\\+06\\]"),
    ({"omega_rad_s": -1.0}, "omega_rad_s must be a finite number in \\(0.01, 1e\\+06\\]"),
    ({"omega_rad_s": 0.0}, "omega_rad_s must be a finite number in \\(0.01, 1e\\+06\\]"),
    ({"omega_rad_s": "fast"}, "omega_rad_s must be"),
    ({"sigma_rad_s": 0.0}, "sigma_rad_s must be a finite number > 0"),
    ({"weight": -2.0}, "weight must be a finite number > 0"),
    ({"sigma_rad_s": 0.01, "weight": 2.0}, "not both"),
    ({"joints": "1-2-1"}, "joints must be three 0/1 digits"),
    ({"base": "floating"}, "base must be one of"),
    ({"theta_deg": [90, 0]}, "configuration.theta_deg must be 3"),
    ({"omega": 1.0}, r"unknown key\(s\) \['omega'\]"),
])
def test_bad_measurement(change, match):
    with pytest.raises(ValueError, match=match):
        parse_measurements([dict(GOOD, **change)])


def test_missing_key_names_case_and_label():
    bad = {k: v for k, v in GOOD.items() if k != "mode"}
    with pytest.raises(ValueError, match=r"case 2 \(tap test\): missing key\(s\) \['mode'\]"):
        parse_measurements([GOOD, dict(bad, label="tap test")])


@pytest.mark.parametrize("bounds, match", [
    ({EI1: (5e6, 3e6)}, "impossible bounds for link1.flexural_rigidity: low 5e\\+06 >= high 3e\\+06"),
    ({EI1: (4e6, 4e6)}, "impossible bounds.*>= high"),
    ({EI1: (-1.0, 1e7)}, "impossible bounds.*positive physical value"),
    ({EI1: (0.0, 1e7)}, "impossible bounds.*positive physical value"),  # EI > 0 strictly
    ({EI1: (1.0, float("inf"))}, "two finite numbers"),
    ({EI1: (1.0,)}, r"must be \(low, high\)"),
    ({EI1: (5e6, 1e7)}, "start value of link1.flexural_rigidity = 4e\\+06.*outside its bounds"),
    ({EI2: (1e6, 1e7)}, "not fitted"),
])
def test_impossible_bounds(dataset, bounds, match):
    with pytest.raises(ValueError, match=match):
        calibrate(dataset, [GOOD], [EI1], bounds=bounds)


def test_bad_starts_and_options(dataset):
    with pytest.raises(ValueError, match=r"start 1: link1.flexural_rigidity = 1e\+08 is outside its bounds"):
        calibrate(dataset, [GOOD], [EI1], starts=[{EI1: 1e8}], bounds={EI1: (1e6, 1e7)})
    with pytest.raises(ValueError, match="not fitted"):
        calibrate(dataset, [GOOD], [EI1], starts=[{EI2: 1e6}])
    with pytest.raises(ValueError, match=r"starts \(or a list of \{name: value\}\) must be a finite integer in \[1, 100\]"):
        calibrate(dataset, [GOOD], [EI1], starts=0)
    with pytest.raises(ValueError, match="empty list"):
        calibrate(dataset, [GOOD], [EI1], starts=[])
    with pytest.raises(ValueError, match="model must be one of"):
        calibrate(dataset, [GOOD], [EI1], model="exact")
    # a non-negative parameter at 0 has no default range: bounds are required
    with pytest.raises(ValueError, match=r"joints.gear_inertia\[2\] starts at 0.*give bounds"):
        calibrate(dataset, [GOOD], ["joints.gear_inertia[2]"])


def test_linear_fit_of_a_non_negative_parameter(dataset):
    """Lower bound 0 (allowed for a non-negative parameter): fitted linearly."""
    w = float(frequencies(dataset.with_configuration(locked=(True, False, True)), 1).omega[0])
    cases = [Measurement("1-0-1", "fixed", (90, 0, 0), 1, w, 1e-6 * w)]
    start = dataset.with_values({"payload.offset": 3.0})
    res = calibrate(start, cases, ["payload.offset"], bounds={"payload.offset": (0.0, 10.0)}, starts=1)
    assert not res.parameters[0].log
    assert res.values[0] == pytest.approx(2.0, rel=1e-11)  # achieved 2.4e-15
