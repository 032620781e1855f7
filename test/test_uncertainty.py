"""Uncertainty propagation (srms_core.studies.uncertainty) from a real calibration report: the
draws have the report's covariance, and the frequency spread equals the linearised
propagation through the scalar solver (finite differences, an independent path)."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from srms_core.api.calibration import calibration_report
from srms_core.studies.calibration import calibrate, example_measurements_path, load_measurements
from srms_core.exact.eigen import frequencies
from srms_core.studies.study_sources import grid_study
from srms_core.api.uncertainty import run_uncertainty
from srms_core.studies.uncertainty import distribution_from_report, load_calibration

FIT = ["end_effector.length", "link2.flexural_rigidity", "joints.locked_stiffness[2]"]


@pytest.fixture(scope="module")
def report(arm):
    cases = load_measurements(example_measurements_path())
    res = calibrate(arm, cases, FIT, starts=1)
    return calibration_report(arm, cases, FIT, result=res, starts=1)


def test_draws_have_the_reported_covariance(report):
    dist = distribution_from_report(report)
    cols, redrawn = dist.sample(20000, np.random.default_rng(1))
    assert redrawn == 0 and sorted(cols) == sorted(FIT)
    u = np.log(np.array([cols[n] for n in FIT]))  # all three were fitted in log
    rel = np.array([p["relative_sigma"] for p in report["parameters"]])
    corr = np.array(report["correlation"]["matrix"])
    np.testing.assert_allclose(u.std(axis=1, ddof=1) / rel, 1.0, atol=0.02)  # achieved 0.008 (sampling 0.005)
    np.testing.assert_allclose(np.corrcoef(u), corr, atol=0.02)              # achieved 0.009 (sampling ~0.007)
    mean = np.exp(u.mean(axis=1)) / [p["value"] for p in report["parameters"]] - 1
    assert np.all(np.abs(mean) < 4 * rel / np.sqrt(20000))                   # achieved 2.1 sigma of the mean


def test_frequency_spread_equals_linearised_propagation(report):
    """std of omega over the draws = sqrt(g^T C g), g = d omega / d ln p by central
    differences of the scalar solver at the fitted values; mean near the nominal."""
    dist = distribution_from_report(report)
    configs = grid_study(["joints=1-0-1,1-1-0", "theta2_deg=0,60"])
    rep = run_uncertainty(configs, dist, 4000, n_modes=2, seed=3, percentiles=(5, 50, 95))
    cases, _, _, _ = configs.cases(dist.arm)
    for i, row in enumerate(rep["configurations"]):
        base = cases.arm(i)
        g = []
        for k, name in enumerate(FIT):
            vals = []
            for f in (np.exp(1e-4), np.exp(-1e-4)):
                p = base.values[name.split("[")[0]]
                if "[" in name:
                    p = list(p)
                    p[2] *= f
                    p = tuple(p)
                else:
                    p *= f
                vals.append(frequencies(base.with_values({name.split("[")[0]: p}), 2).omega)
            g.append((vals[0] - vals[1]) / 2e-4)
        g = np.array(g)                                  # (3, 2)
        lin = np.sqrt(np.einsum("im,ij,jm->m", g, dist.cov, g))
        nominal = frequencies(base, 2).omega
        np.testing.assert_allclose(row["nominal_rad_s"], nominal, rtol=1e-10)
        # sampling error of a std over 4000 draws ~1.1 %, nonlinearity ~1 %: achieved within 2.4 %
        np.testing.assert_allclose(row["std_rad_s"], lin, rtol=0.05)
        # the mean sits 0.02-0.11 std below the nominal (sampling 0.016 std, plus the curvature)
        assert np.all(np.abs(np.array(row["mean_rad_s"]) - nominal) < 0.2 * lin)
        p5, p50, p95 = (np.array(row["percentiles_rad_s"][k]) for k in ("5", "50", "95"))
        assert np.all(p5 < p50) and np.all(p50 < p95)
        np.testing.assert_allclose((p95 - p5) / (2 * 1.6449 * lin), 1.0, atol=0.05)  # Gaussian: achieved 2.5 %
    assert rep["summary"]["rows"] == 4 * 4000 and rep["summary"]["errors"] == 0


def test_reports_without_covariance_or_identification_are_refused(report, tmp_path, arm):
    p = tmp_path / "fitted.yaml"
    p.write_text(arm.to_yaml())
    with pytest.raises(ValueError, match="not a calibration report.*holds no covariance"):
        load_calibration(p)
    bad = json.loads(json.dumps(report))
    bad["parameters"][1]["sigma"] = None
    with pytest.raises(ValueError, match="parameter link2.flexural_rigidity has no finite uncertainty"):
        distribution_from_report(bad)
    dist = distribution_from_report(report)
    with pytest.raises(ValueError, match=r"the study sets fitted parameter\(s\) \['end_effector.length'\]"):
        run_uncertainty(grid_study(["end_effector.length=1,2"]), dist, 10)


def test_cli_samples_from_calibration_with_figure(report, tmp_path):
    """The figure needs the `plots` extra (matplotlib, as test_report.py); the rest does not."""
    from srms_core.api.figures import available
    (tmp_path / "fit.json").write_text(json.dumps(report))
    figure = ["--figure", "u.png"] if available() else []
    p = subprocess.run([sys.executable, "-m", "srms_core", "sweep", "--samples", "200", "--from-calibration",
                        "fit.json", "--grid", "joints=1-1-1,1-0-1", "--json", "--output", "draws.csv", *figure],
                       capture_output=True, text=True, cwd=tmp_path, env=os.environ.copy(), timeout=300)
    assert p.returncode == 0, p.stderr
    rep = json.loads(p.stdout)
    assert rep["schema"] == "srms.uncertainty/1" and len(rep["configurations"]) == 2
    if figure:
        assert (tmp_path / "u.png").read_bytes()[:4] == b"\x89PNG"
    lines = (tmp_path / "draws.csv").read_text().splitlines()
    assert len(lines) == 401 and lines[0].startswith("joints,base,theta1_deg,theta2_deg,theta3_deg,")
    head = lines[0].split(",")
    assert "sample" in head
    # the same draws for every configuration: sample k carries the same parameter values in both
    import csv
    rows = list(csv.DictReader(lines))
    by = {}
    for r in rows:
        by.setdefault(r["sample"], set()).add(tuple(r[n] for n in FIT))
    assert len(by) == 200 and all(len(v) == 1 for v in by.values())
