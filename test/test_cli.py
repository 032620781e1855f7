"""The command line as a user runs it: subprocesses, exit codes, JSON schemas."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from srms_core.api import frequencies_report
from installed import console_script
from srms_core.studies.calibration import example_measurements_path

MEASURED = str(example_measurements_path())


SRMS = console_script("srms", "srms_core")  # the installed `srms` when there is one


def run(*args):
    p = subprocess.run([*SRMS, *args], capture_output=True, text=True, env=os.environ.copy(), timeout=300)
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
    from srms_core.exact.eigen import frequencies
    np.testing.assert_allclose(rep["omega_rad_s"], frequencies(arm, 2).omega, rtol=1e-12)  # achieved 0 (same roots)
    assert [m["omega_rad_s"] for m in rep["modes"]] == rep["omega_rad_s"]
    link1 = rep["modes"][0]["links"][0]
    assert len(link1["x_m"]) == 5 and link1["polynomial"]["max_relative_deviation"] <= 1e-3


#: Regression check of the calibrated data set (msg_docs/dataset.md) through the CLI: the
#: entries it reproduces, printed omega within the paper's two-decimal rounding (0.005 rad/s),
#: two of them (marked) within 1 % plus that rounding, as the data set is documented to.
#: Achieved |model - paper| [rad/s] in the comments.
AGREES = {("0-1-1", "free"): 0.01,   # 0.0057 (-0.7 %)
          ("0-1-1", "fixed"): 0.0,   # 0.0031
          ("1-0-1", "free"): 0.0,    # 0.0030
          ("1-0-1", "fixed"): 0.0,   # 0.0001
          ("1-1-0", "fixed"): 0.0,   # 0.0002
          ("1-1-1", "fixed"): 0.0}   # 0.0008
AGREES_T2 = {0.0: 0.0, 30.0: 0.01, 60.0: 0.0, 90.0: 0.0}  # 0.0001, 0.0057 (+0.6 %), 0.0023, 0.0020
AGREES_T3 = {0.0: 0.0, 90.0: 0.0}                          # 0.0002, 0.0004 (30, 60 deg: docs/reproduction.md)


def _within_rounding(model, paper, rel):
    from srms_core.model import paper_tables
    return abs(model - paper) <= rel * paper + paper_tables.ROUNDING


def test_table1_json_against_the_papers_tables_and_the_scalar_solver(arm):
    """Every printed number: the paper columns are paper_data's, the model column is the
    scalar solver's (eigen.frequencies, case by case; the CLI solves them in one batch) to
    1e-12 (achieved 1.3e-13), and the entries of the data set's calibration agree with the
    paper within its rounding."""
    from srms_core.model import paper_tables
    from srms_core.exact.eigen import frequencies
    rc, out, err = run("table1", "--json")
    assert rc == 0, err
    rep = json.loads(out)
    assert [(r["joints"], r["base"]) for r in rep["table1"]] == [(j, b) for j in paper_tables.TABLE1 for b in ("free", "fixed")]
    for r in rep["table1"]:
        assert r["paper_rad_s"] == paper_tables.TABLE1[r["joints"]][r["base"] == "fixed"]
        case = arm.with_configuration(locked=tuple(c == "1" for c in r["joints"].split("-")), base=r["base"],
                                      theta_deg=(90, 0, 0))
        assert abs(r["omega_rad_s"] / frequencies(case, 1).omega[0] - 1) < 1e-12
        assert r["relative_difference"] == pytest.approx(r["omega_rad_s"] / r["paper_rad_s"] - 1, rel=1e-12)
        if (r["joints"], r["base"]) in AGREES:
            assert _within_rounding(r["omega_rad_s"], r["paper_rad_s"], AGREES[(r["joints"], r["base"])]), r
    for key, table, agrees, which, joints in (("table2", paper_tables.TABLE2, AGREES_T2, 1, (True, False, True)),
                                              ("table3", paper_tables.TABLE3, AGREES_T3, 2, (True, True, False))):
        assert [r[f"theta{which + 1}_deg"] for r in rep[key]] == list(table)
        for r in rep[key]:
            angle = r[f"theta{which + 1}_deg"]
            assert (r["paper_det_rad_s"], r["paper_lag_rad_s"]) == table[angle]
            theta = [90.0, 0.0, 0.0]
            theta[which] = angle
            case = arm.with_configuration(locked=joints, base="fixed", theta_deg=theta)
            assert abs(r["omega_det_rad_s"] / frequencies(case, 1).omega[0] - 1) < 1e-12
            if angle in agrees:
                assert _within_rounding(r["omega_det_rad_s"], r["paper_det_rad_s"], agrees[angle]), r


def test_table1_text_prints_the_json_numbers():
    """The text table is the JSON's numbers, rounded as printed (4 decimals, the paper's 2,
    the difference in % to 1 decimal)."""
    rc, out, _ = run("table1", "--json")
    rep = json.loads(out)
    rc, text, err = run("table1")
    assert rc == 0, err
    rows = [ln.split() for ln in text.splitlines() if ln[:5] in {r["joints"] for r in rep["table1"]}]
    assert len(rows) == 16
    for (joints, base, model, paper, diff), r in zip(rows, rep["table1"]):
        assert (joints, base) == (r["joints"], r["base"])
        assert model == f"{r['omega_rad_s']:.4f}" and paper == f"{r['paper_rad_s']:.2f}"
        assert diff == f"{100 * r['relative_difference']:+.1f}%"
    sweeps = [ln.split() for ln in text.splitlines() if ln.strip()[:1].isdigit() and "-" not in ln.split()[0]]
    assert len(sweeps) == 8
    for (angle, det, pdet, plag, diff), r in zip(sweeps, rep["table2"] + rep["table3"]):
        assert float(angle) == r.get("theta2_deg", r.get("theta3_deg"))
        assert det == f"{r['omega_det_rad_s']:.4f}" and pdet == f"{r['paper_det_rad_s']:.2f}"
        assert plag == f"{r['paper_lag_rad_s']:.2f}" and diff == f"{100 * r['relative_difference']:+.1f}%"


@pytest.mark.parametrize("args, fragment", [
    (("frequencies", "--joints", "1-1"), "joints must be three 0/1 digits"),
    (("frequencies", "--theta-deg", "nan", "0", "0"), "configuration.theta_deg (joint 1)"),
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


def test_calibrate_cli_writes_fitted_params(tmp_path, arm):
    """The printed fit is the library's (same inputs, 1e-12), the written file holds it, and
    it is the data set's L3 = 2.0 m within its 1-sigma (achieved 1.9880 +- 0.0388 m: -0.31 sigma)."""
    from srms_core import load_params
    from srms_core.studies.calibration import calibrate, load_measurements
    out = tmp_path / "fitted.yaml"
    rc, text, err = run("calibrate", "--measured", MEASURED,
                        "--fit", "end_effector.length", "--output", str(out), "--json")
    assert rc == 0, err
    rep = json.loads(text)
    assert rep["schema"] == "srms.calibration/1"
    (p,) = rep["parameters"]
    lib = calibrate(arm, load_measurements(MEASURED), ["end_effector.length"])
    assert p["value"] == pytest.approx(lib.values[0], rel=1e-12) and p["sigma"] == pytest.approx(lib.sigma[0], rel=1e-9)
    assert load_params(out).L3 == p["value"]
    assert abs(p["value"] - arm.L3) < p["sigma"]
    for name, fragment in (("configuration.base", "configuration.base is not a model parameter"),
                           ("link1.stiffness", "unknown parameter 'link1.stiffness'")):
        rc, _, err = run("calibrate", "--measured", MEASURED, "--fit", name)
        assert rc == 2 and fragment in err and len(err.strip().splitlines()) == 1, err


def test_lagrange_cli_matches_exact_at_reference():
    rc, out, err = run("lagrange", "--joints", "1-0-1", "--json")
    assert rc == 0, err
    rep = json.loads(out)
    rc, out2, _ = run("frequencies", "--joints", "1-0-1", "--modes", "1", "--json")
    exact = json.loads(out2)["omega_rad_s"][0]
    lag = min(w for w in rep["omega_rad_s"] if w > 1e-2)
    assert abs(lag / exact - 1) < 1e-8  # polynomial modes (1e-3 fit) perturb the Ritz value at second order: 2.1e-9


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


def test_every_option_has_help_with_its_default():
    import argparse
    from srms_core.__main__ import build_parser
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    missing = []
    for name, p in sub.choices.items():
        for a in p._actions:
            if isinstance(a, argparse._HelpAction):
                continue
            text = (a.help or "") % {"default": a.default, "prog": p.prog}
            if "default" not in text and "required" not in text and not a.required:
                missing.append(f"{name} {'/'.join(a.option_strings) or a.dest}")
            if a.default not in (None, False) and "%(default)" not in (a.help or "") and "default:" not in text:
                missing.append(f"{name} {a.dest}: default {a.default!r} not shown")
    assert not missing


def test_version_is_the_package_version():
    import pathlib
    import re
    import xml.etree.ElementTree as ET
    root = pathlib.Path(__file__).parents[1]
    version = ET.parse(root / "package.xml").getroot().findtext("version")
    assert f'version="{version}"' in (root / "setup.py").read_text()
    rc, out, _ = run("--version")
    assert rc == 0 and out.strip() == f"srms {version}"
    import srms_core
    assert srms_core.__version__ == version and re.fullmatch(r"\d+\.\d+\.\d+", version)


def test_closed_reader_ends_quietly():
    """`srms modes --json | head`: the reader goes away after a few bytes of about 1 MB."""
    p = subprocess.Popen([*SRMS, "modes", "--samples", "2001", "--json"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=os.environ.copy())
    assert p.stdout.read(100).startswith(b"{")
    p.stdout.close()
    err = p.stderr.read().decode()
    assert p.wait(120) == 141 and err == "", err


def test_output_dash_writes_the_file_to_stdout():
    rc, out, err = run("simulate", "--duration", "0.2", "--output", "-")
    assert rc == 0, err
    rep = json.loads(out)  # stdout holds only the series; the summary went to stderr
    assert rep["schema"] == "srms.simulate/1" and rep["t"][-1] == pytest.approx(0.2)
    assert err.startswith("simulated 0.2 s, written to stdout")
    rc, _, err = run("report", "--output", "-")
    assert rc == 2 and "must be a folder" in err


def test_modes_paper_says_which_model_each_number_comes_from(arm):
    rc, out, err = run("modes", "--model", "paper", "--modes", "2", "--samples", "3")
    assert rc == 0, err
    header = out.splitlines()
    assert "full model (exact)" in header[1] and "omega paper: the paper's determinant" in header[1]
    assert "omega full [rad/s]" in header[2] and "omega paper [rad/s]" in header[2]
    from srms_core import frequencies
    paper = frequencies(arm, 2, "paper").omega
    row = header[3].split()
    assert float(row[2]) == pytest.approx(paper[0], abs=1e-8)  # the paper column is the paper model's
    rc, out, _ = run("modes", "--model", "paper", "--modes", "2", "--samples", "3", "--json")
    models = json.loads(out)["models"]
    assert models["paper_omega_rad_s"] == "paper" and models["omega_rad_s"] == models["modes"] == "full"


def test_report_warns_when_figures_are_skipped(tmp_path, monkeypatch, capsys):
    from srms_core import __main__ as cli
    from srms_core.api import figures, reproduction
    monkeypatch.setattr(figures, "available", lambda: False)
    monkeypatch.setattr(reproduction, "write_report", lambda out, arm, **kw: tmp_path / "reproduction.md")
    assert cli.main(["report", "--output", str(tmp_path)]) == 0
    err = capsys.readouterr().err
    assert "warning" in err and "figures skipped" in err and "matplotlib" in err
    monkeypatch.setattr(figures, "available", lambda: True)
    assert cli.main(["report", "--output", str(tmp_path)]) == 0
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("args,name", [
    (["--shaper-modes", "0"], "--shaper-modes must"),
    (["--shaper-modes", "41"], "--shaper-modes must"),
    (["--vibration-tolerance", "1.5"], "--vibration-tolerance must"),
    (["--vibration-tolerance", "0"], "--vibration-tolerance must"),
])
def test_simulate_shaper_options_are_named_as_the_user_typed_them(args, name):
    """simulate --shaper's own options are named in the error (the design's --modes / "vibration
    tolerance V" are shape's and the core's names)."""
    rc, _, err = run("simulate", "--shaper", "zvd", "--rate", "1:0.001:20", "--duration", "40", *args)
    lines = err.strip().splitlines()
    assert rc == 2 and len(lines) == 1 and name in lines[0], err
