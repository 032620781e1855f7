"""The command line as a user runs it: subprocesses, exit codes, JSON schemas."""
import json
import os
import subprocess
import sys

import pytest

from srms_core.api import frequencies_report
from srms_core.calibrate import example_measurements_path

MEASURED = str(example_measurements_path())


def run(*args):
    p = subprocess.run([sys.executable, "-m", "srms_core", *args], capture_output=True, text=True,
                       env=os.environ.copy(), timeout=300)
    return p.returncode, p.stdout, p.stderr


def test_frequencies_json_matches_library_and_echoes_inputs(arm):
    rc, out, err = run("frequencies", "--joints", "1-0-1", "--base", "free", "--theta-deg", "90", "30", "0",
                       "--modes", "3", "--json")
    assert rc == 0, err
    rep = json.loads(out)
    assert rep["schema"] == "srms.frequencies/1"
    assert rep["inputs"]["joints"] == "1-0-1" and rep["inputs"]["base"] == "free"
    assert rep["inputs"]["theta_deg"] == [90.0, 30.0, 0.0]
    lib = frequencies_report(arm.with_configuration(locked=(True, False, True), base="free",
                                                    theta_deg=(90, 30, 0)), 3)
    assert rep["omega_rad_s"] == lib["omega_rad_s"]
    assert len(rep["near_zero_rad_s"]) == 4 and all(w < 1e-2 for w in rep["near_zero_rad_s"])


def test_params_file_and_overrides(tmp_path, arm):
    p = tmp_path / "p.yaml"
    p.write_text(arm.with_values({"payload.mass": 15000.0, "configuration.locked": (True, True, False)}).to_yaml())
    rc, out, _ = run("frequencies", "--params", str(p), "--modes", "1", "--json")
    rep = json.loads(out)
    assert rc == 0 and rep["inputs"]["joints"] == "1-1-0"
    assert rep["inputs"]["params"]["payload"]["mass"] == 15000.0
    rc, out2, _ = run("frequencies", "--params", str(p), "--joints", "1-1-1", "--modes", "1", "--json")
    assert json.loads(out2)["inputs"]["joints"] == "1-1-1"
    assert json.loads(out2)["omega_rad_s"] != rep["omega_rad_s"]


def test_modes_json(arm):
    rc, out, err = run("modes", "--modes", "2", "--samples", "5", "--json")
    assert rc == 0, err
    rep = json.loads(out)
    assert rep["schema"] == "srms.modes/1"
    assert len(rep["generalized_mass"]) == 2 and len(rep["modes"]) == 2
    link1 = rep["modes"][0]["links"][0]
    assert len(link1["x_m"]) == 5 and link1["polynomial"]["max_relative_deviation"] <= 1e-3


def test_table1_text_and_json():
    rc, out, _ = run("table1", "--json")
    rep = json.loads(out)
    assert rc == 0 and len(rep["table1"]) == 16 and len(rep["table2"]) == 4 and len(rep["table3"]) == 4
    rc, text, _ = run("table1")
    assert rc == 0 and "1-1-1" in text and "Table 2" in text


@pytest.mark.parametrize("args, fragment", [
    (("frequencies", "--joints", "1-1"), "joints must be three 0/1 digits"),
    (("frequencies", "--theta-deg", "nan", "0", "0"), "configuration.theta_deg[0]"),
    (("frequencies", "--modes", "0"), "n_modes"),
    (("frequencies", "--params", "/nonexistent.yaml"), "params file"),
    (("modes", "--tolerance", "2"), "tolerance"),
    (("modes", "--samples", "1"), "n_samples"),
    (("report", "--output", "/proc/srms_no_such_dir"), "/proc/srms_no_such_dir"),
])
def test_bad_input_exit_2_one_line(args, fragment):
    rc, out, err = run(*args)
    assert rc == 2
    assert fragment in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_bad_parameter_in_file(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("/**:\n  ros__parameters:\n    link1: {mass_per_length: -2.7}\n")
    rc, _, err = run("frequencies", "--params", str(p))
    assert rc == 2 and "link1.mass_per_length" in err


def test_calibrate_cli_writes_fitted_params(tmp_path):
    out = tmp_path / "fitted.yaml"
    rc, text, err = run("calibrate", "--measured", MEASURED,
                        "--fit", "end_effector.length", "--output", str(out), "--json")
    assert rc == 0, err
    rep = json.loads(text)
    assert rep["schema"] == "srms.calibration/1"
    from srms_core import load_params
    fitted = load_params(out)
    assert abs(fitted.L3 - 2.0) < 0.2
    rc, _, err = run("calibrate", "--measured", MEASURED, "--fit", "configuration.base")
    assert rc == 2 and "configuration.base" in err


def test_lagrange_cli_matches_exact_at_reference():
    rc, out, err = run("lagrange", "--joints", "1-0-1", "--json")
    assert rc == 0, err
    rep = json.loads(out)
    rc, out2, _ = run("frequencies", "--joints", "1-0-1", "--modes", "1", "--json")
    exact = json.loads(out2)["omega_rad_s"][0]
    lag = min(w for w in rep["omega_rad_s"] if w > 1e-2)
    assert abs(lag / exact - 1) < 1e-5  # polynomial modes (1e-3 fit) perturb the Ritz value at second order


def test_simulate_cli_csv_and_bad_joint(tmp_path):
    out = tmp_path / "run.csv"
    rc, _, err = run("simulate", "--duration", "2", "--rate", "1:0.001:1", "--output", str(out))
    assert rc == 0, err
    header, *rows = out.read_text().strip().splitlines()
    assert header.startswith("t,theta_1") and len(rows) > 10
    rc, js, err = run("simulate", "--duration", "3", "--rate", "1:0.001:2", "--method", "Radau", "--json")
    assert rc == 0, err
    rep = json.loads(js)
    assert rep["inputs"]["method"] == "reference" and rep["inputs"]["reference_solver"] == "Radau"
    rc, js, err = run("simulate", "--duration", "4", "--smooth-bang-bang", "1:300:2", "--high-mode-damping", "0.05",
                      "--rtol", "1e-5", "--json")
    assert rc == 0, err
    rep = json.loads(js)
    assert rep["inputs"]["smooth_bang_bang"] == [1, 300.0, 2.0] and rep["inputs"]["high_mode_damping"] == 0.05
    assert rep["inputs"]["rtol"] == 1e-5 and rep["summary"]["final_theta_deg"][0] > 90.0    # it slewed
    rc, js, err = run("simulate", "--duration", "1", "--initial-static-load", "20", "20", "--json")
    assert rc == 0, err
    assert json.loads(js)["summary"]["max_tip_deflection_m"] > 0.01                        # about 1 cm
    rc, _, err = run("simulate", "--duration", "2", "--rate", "4:0.001:1")
    assert rc == 2 and "JOINT" in err
    rc, _, err = run("simulate", "--duration", "-1")
    assert rc == 2 and "duration" in err
