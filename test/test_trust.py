"""Nothing silently wrong (issue 21): every input the CLI reads is bounded and checked, a
resumed or shared sweep output cannot mix two studies, a tampered calibration report is
refused, and every command ends in one line (2 for bad input, 3 for a sweep with bad
rows, 130 when interrupted)."""
import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from srms_core.__main__ import main
from srms_core.api.calibration import calibration_report
from srms_core.api.sweep import run_sweep
from srms_core.model.arm import load_params
from srms_core.model.yaml_reader import load_json, load_yaml, read_bounded_text
from srms_core.studies.calibration import calibrate, example_measurements_path, load_measurements
from srms_core.studies.study_sources import STUDY_LIMITS, grid_study, load_study
from srms_core.studies.uncertainty import distribution_from_report, load_calibration

ROS = "/**:\n  ros__parameters:\n"
FIT = ["end_effector.length", "link2.flexural_rigidity"]


def cli(capsys, *args):
    """(exit code, stdout, stderr lines) of the CLI run in this process."""
    try:
        rc = main(list(args))
    except SystemExit as e:
        rc = e.code
    out, err = capsys.readouterr()
    return rc, out, [ln for ln in err.splitlines() if ln.strip()]


def run(*args, cwd=None, timeout=120, **kw):
    return subprocess.run([sys.executable, "-m", "srms_core", *args], capture_output=True, text=True, cwd=cwd,
                          env=os.environ.copy(), timeout=timeout, **kw)


def one_line(p, rc=2):
    lines = p.stderr.strip().splitlines()
    assert p.returncode == rc and len(lines) == 1 and "Traceback" not in p.stderr, (p.returncode, p.stderr[-800:])
    return lines[0]


# -- 5. one file, one reading -------------------------------------------------------------------
def test_sexagesimal_number_is_refused_naming_the_key(tmp_path):
    """YAML 1.1 reads `1:30` as 90, the ROS 2 parser as a string: refused, naming the key
    (was: a 90 m link)."""
    p = tmp_path / "p.yaml"
    p.write_text(ROS + "    link1: {length: 1:30}\n")
    with pytest.raises(ValueError, match=r"link1\.length: '1:30' is a YAML 1\.1 base-60 number"):
        load_params(p)
    p.write_text(ROS + "    link1: {length: 6.5}\n    configuration: {base: free}\n")
    assert load_params(p).L1 == 6.5  # decimals, exponents, quoted '1:30' strings are unchanged
    q = tmp_path / "q.yaml"
    q.write_text("a: 1.5e+3\nb: '1:30'\nc: 1_000\nd: -2\n")
    assert load_yaml(q) == {"a": 1500.0, "b": "1:30", "c": 1000, "d": -2}


def test_empty_params_file_is_an_error_as_for_the_nodes(tmp_path, capsys):
    p = tmp_path / "empty.yaml"
    p.write_text("# nothing\n")
    rc, _, err = cli(capsys, "frequencies", "--params", str(p))
    assert rc == 2 and len(err) == 1 and str(p) in err[0] and "empty" in err[0]


# -- 6. bounded readers ---------------------------------------------------------------------------
@pytest.fixture
def fifo(tmp_path):
    path = tmp_path / "fifo"
    os.mkfifo(path)
    return str(path)


def test_shared_reader_refuses_what_is_not_a_regular_file(fifo, tmp_path):
    for path in (fifo, "/dev/zero", str(tmp_path)):
        with pytest.raises(ValueError, match="not a regular file"):
            read_bounded_text(path, "some file", 100)
    big = tmp_path / "big.txt"
    big.write_text("x" * 101)
    with pytest.raises(ValueError, match=r"some file .*big.txt: larger than 101 bytes|larger than 100 bytes"):
        read_bounded_text(big, "some file", 100)
    deep = tmp_path / "deep.json"
    deep.write_text("[" * 200_000 + "]" * 200_000)
    with pytest.raises(ValueError, match=r"deep.json: nested deeper than 32 levels"):
        load_json(deep, "calibration report", 10**6)
    ok = tmp_path / "ok.json"
    ok.write_text('{"a": "[[[[", "b": [1, 2]}')
    assert load_json(ok, "x") == {"a": "[[[[", "b": [1, 2]}


@pytest.mark.parametrize("option", ["--command-file", "--study", "--from-calibration", "--params", "--measured"])
def test_a_fifo_as_any_input_is_refused_at_once(fifo, option):
    """Was: blocked for ever."""
    args = {"--command-file": ["simulate", "--duration", "1", "--command-file", fifo],
            "--study": ["sweep", "--study", fifo],
            "--from-calibration": ["sweep", "--samples", "10", "--from-calibration", fifo],
            "--params": ["frequencies", "--params", fifo],
            "--measured": ["calibrate", "--measured", fifo, "--fit", "end_effector.length"]}[option]
    line = one_line(run(*args, timeout=10))
    assert fifo in line and "not a regular file (a FIFO)" in line


def _peak_kb(args, timeout=60):
    """(exit code, stderr, peak RSS [kB]) of the CLI (VmHWM polled, as test_hostile)."""
    import tempfile
    with tempfile.TemporaryFile() as err:
        p = subprocess.Popen([sys.executable, "-m", "srms_core", *args], stdout=subprocess.DEVNULL, stderr=err)
        hwm, t0 = 0, time.monotonic()
        while p.poll() is None:
            try:
                with open(f"/proc/{p.pid}/status") as f:
                    hwm = max([hwm] + [int(ln.split()[1]) for ln in f if ln.startswith("VmHWM:")])
            except (OSError, ValueError):
                pass
            assert time.monotonic() - t0 < timeout, args
            time.sleep(0.01)
        err.seek(0)
        return p.returncode, err.read().decode(), hwm


def test_huge_study_and_calibration_files_are_refused_before_reading(tmp_path):
    """A 1 GiB study CSV / calibration JSON (sparse files): refused by their size (was: a
    2.2 GB peak)."""
    for name, args in (("s.csv", ["sweep", "--study"]), ("c.json", ["sweep", "--samples", "5",
                                                                    "--from-calibration"])):
        p = tmp_path / name
        with open(p, "wb") as f:
            f.truncate(1 << 30)
        rc, err, kb = _peak_kb(args + [str(p)])
        assert rc == 2 and len(err.strip().splitlines()) == 1 and str(p) in err and "larger than" in err, err
        assert kb < 250 * 1024, (name, kb)  # the imports (numpy, scipy): 60-190 MB; the file is not read
        print(name, kb, "kB")


def test_study_csv_bounds_name_the_file(tmp_path, capsys):
    p = tmp_path / "s.csv"
    p.write_text("theta2_deg\n" + "x" * 200_000 + "\n")  # was: internal error (field larger than field limit)
    rc, _, err = cli(capsys, "sweep", "--study", str(p))
    assert rc == 2 and len(err) == 1 and str(p) in err[0] and "row 1" in err[0], err
    p.write_text("theta2_deg\n" + "1" * (STUDY_LIMITS["field"] + 1) + "\n")
    rc, _, err = cli(capsys, "sweep", "--study", str(p))
    assert rc == 2 and f"longer than {STUDY_LIMITS['field']}" in err[0]
    p.write_bytes(b"theta2_deg\n\xff30\n")  # was: 'utf-8' codec can't decode (no file named)
    rc, _, err = cli(capsys, "sweep", "--study", str(p))
    assert rc == 2 and len(err) == 1 and str(p) in err[0] and "not UTF-8" in err[0], err
    p.write_text("theta2_deg\n10\n20\n")
    assert len(load_study(p)) == 2


def test_grid_and_random_are_bounded_before_allocation(capsys):
    """A 1e10-point grid (was: allocates until MemoryError)."""
    for args in (["--grid", "theta2_deg=0:1:10000000000"],
                 ["--grid", "theta2_deg=0:1:100000", "--grid", "payload.mass=1:2:100000"],
                 ["--random", "10000000000"]):
        t0 = time.perf_counter()
        rc, _, err = cli(capsys, "sweep", *args)
        assert rc == 2 and len(err) == 1 and ("--grid" in err[0] or "--random" in err[0]), err
        # refused before allocating (was: allocates until MemoryError); a hang guard, not a timing
        assert time.perf_counter() - t0 < 10.0
    assert len(grid_study(["theta2_deg=0:1:1000", "joints=all"])) == 8000


# -- 1. a resumed sweep must have the same inputs -----------------------------------------------
@pytest.mark.parametrize("fmt", ["csv", "json"])
def test_resume_refuses_other_parameters_modes_or_study(tmp_path, arm, fmt, capsys):
    """Was: a CSV resumed with other --params mixed the rows of two arms (exit 0)."""
    out = str(tmp_path / f"o.{fmt}")
    heavy = tmp_path / "heavy.yaml"
    heavy.write_text(ROS + "    payload: {mass: 20000.0}\n")
    grid = ["--grid", "theta2_deg=0:90:30"]
    rc, _, err = cli(capsys, "sweep", *grid, "--output", out, "--chunk-size", "7")
    assert rc == 0, err
    for other in (["--params", str(heavy)], ["--modes", "2"], ["--grid", "theta2_deg=0:90:31"]):
        args = (grid if other[0] != "--grid" else []) + other
        rc, _, err = cli(capsys, "sweep", *args, "--output", out)
        assert rc == 2 and len(err) == 1 and out in err[0], err
        assert "other inputs" in err[0] or "more than this study" in err[0], err
    rc, _, err = cli(capsys, "sweep", *grid, "--output", out, "--chunk-size", "3")  # same rows: continued
    assert rc == 0, err
    rc, _, err = cli(capsys, "sweep", *grid, "--params", str(heavy), "--output", out, "--restart")
    assert rc == 0, err


@pytest.mark.parametrize("fmt", ["csv", "json"])
def test_resume_refuses_a_row_changed_by_hand(tmp_path, arm, fmt):
    out = tmp_path / f"o.{fmt}"
    study = grid_study(["theta2_deg=0:90:20"])
    run_sweep(study, arm, 1, out, chunk_size=5)
    text = out.read_text()
    i = text.index("0.16") if "0.16" in text else text.index("0.1")
    out.write_text(text[:i] + "9" + text[i + 1:])  # one digit of one frequency
    with pytest.raises(ValueError, match=r"was changed after it was written"):
        run_sweep(study, arm, 1, out, chunk_size=5)
    (tmp_path / f"o.{fmt}.resume.json").unlink()
    with pytest.raises(ValueError, match=r"exists without its record"):
        run_sweep(study, arm, 1, out, chunk_size=5)


# -- 2. one sweep per output --------------------------------------------------------------------
def test_second_sweep_on_the_same_output_is_refused(tmp_path, arm):
    """Was: both exit 0, duplicated rows and a torn line."""
    out = tmp_path / "o.csv"
    study = grid_study(["theta2_deg=0:90:40"])
    started, release, errors = threading.Event(), threading.Event(), []

    def first():
        def wait(a, res):
            started.set()
            release.wait(30)
        try:
            run_sweep(study, arm, 1, out, chunk_size=10, on_chunk=wait)
        except Exception as e:  # noqa: BLE001
            errors.append(e)
    t = threading.Thread(target=first)
    t.start()
    assert started.wait(60)
    try:
        p = run("sweep", "--grid", "theta2_deg=0:90:40", "--output", str(out))
        line = one_line(p)
        assert str(out) in line and "being written by another sweep" in line
    finally:
        release.set()
        t.join(60)
    assert not errors
    rows = out.read_text().splitlines()
    assert len(rows) == 41 and len(set(rows)) == 41


# -- 3. a calibration report is checked field by field ------------------------------------------
@pytest.fixture(scope="module")
def report(arm):
    cases = load_measurements(example_measurements_path())
    res = calibrate(arm, cases, FIT, starts=1)
    return calibration_report(arm, cases, FIT, result=res, starts=1)


def _tamper(report, change):
    bad = json.loads(json.dumps(report))
    change(bad)
    return bad


TAMPERED = {
    "non-PSD": (None, "not positive semi-definite"),  # needs 3 parameters: built in the test
    "asymmetric": (lambda r: r["correlation"].update(matrix=[[1.0, 0.5], [0.2, 1.0]]), "not symmetric"),
    "diagonal": (lambda r: r["correlation"].update(matrix=[[2.0, 0.0], [0.0, 1.0]]), "diagonal"),
    "relative_sigma": (lambda r: r["parameters"][0].update(relative_sigma=-0.1), "relative_sigma"),
    "success": (lambda r: r.update(success=False), "success"),
    "identifiable": (lambda r: r.update(identifiable=False), "identifiable"),
    "param_identifiable": (lambda r: r["parameters"][1].update(identifiable=False), r"parameters\[1\].*identifiable"),
    "sigma0": (lambda r: r["parameters"][0].update(sigma=0), r"parameters\[0\].*sigma: must be a finite number > 0"),
    "targets": (lambda r: r["parameters"][0].update(targets=[]), r"targets: expected a non-empty list"),
    "value": (lambda r: r["parameters"][0].update(value="7"), r"value: expected a number"),
}


@pytest.mark.parametrize("name", sorted(TAMPERED))
def test_tampered_calibration_report_is_refused_naming_the_field(report, name, tmp_path, capsys):
    """Was: propagated with exit 0 (an empty targets list: internal error (IndexError))."""
    change, match = TAMPERED[name]
    if name == "non-PSD":  # symmetric, unit diagonal, |rho| < 1, an eigenvalue -0.8
        bad = _tamper(report, lambda r: None)
        bad["parameters"].append(dict(bad["parameters"][1], name="x", targets=["link1.flexural_rigidity"]))
        bad["correlation"]["names"].append("x")
        bad["correlation"]["matrix"] = [[1.0, 0.9, 0.9], [0.9, 1.0, -0.9], [0.9, -0.9, 1.0]]
    else:
        bad = _tamper(report, change)
    with pytest.raises(ValueError, match=match):
        distribution_from_report(bad)
    f = tmp_path / "fit.json"
    f.write_text(json.dumps(bad))
    rc, _, err = cli(capsys, "sweep", "--samples", "5", "--from-calibration", str(f))
    assert rc == 2 and len(err) == 1 and str(f) in err[0], err
    distribution_from_report(report)  # the untouched report is taken


# -- 4. measured frequencies in a physical range ------------------------------------------------
def test_measured_omega_outside_the_physical_range_is_refused(tmp_path, capsys):
    """Was: omega 1e-300 reported 'ok' with chi2 = 0."""
    from srms_core.exact.paper_model import NEAR_ZERO_RAD_S, OMEGA_SEARCH_CAP
    from srms_core.studies.measurements import OMEGA_RANGE_RAD_S
    assert OMEGA_RANGE_RAD_S == (NEAR_ZERO_RAD_S, OMEGA_SEARCH_CAP)
    m = tmp_path / "m.yaml"
    for omega in ("1.0e-300", "1.0e+7", "0.01"):
        m.write_text("cases:\n  - {joints: 1-0-1, base: fixed, theta_deg: [90, 0, 0], mode: 1, "
                     f"omega_rad_s: {omega}}}\n")
        rc, _, err = cli(capsys, "calibrate", "--measured", str(m), "--fit", "end_effector.length")
        assert rc == 2 and len(err) == 1 and str(m) in err[0] and "omega_rad_s must be a finite number in " \
            "(0.01, 1e+06] [rad/s]" in err[0], err


# -- 7. Ctrl-C and SIGTERM: one line, status 130 ------------------------------------------------
MARKED = """import sys, srms_core.api as api
from srms_core.__main__ import main
name = sys.argv[1]
real = getattr(api, name)
def marked(*a, **k):
    if "progress" in k and k["progress"] is None:
        k["progress"] = lambda f: print("MARK", file=sys.stderr, flush=True)
    print("MARK", file=sys.stderr, flush=True)
    return real(*a, **k)
setattr(api, name, marked)
sys.exit(main(sys.argv[2:]))
"""


def interrupt(tmp_path, api_name, args, sig=signal.SIGINT, marks=1):
    """Run the CLI with ``api.<api_name>`` marked (a line MARK on stderr when it starts,
    and at every progress report), send ``sig`` after ``marks`` marks; (code, other lines)."""
    script = tmp_path / "marked.py"
    script.write_text(MARKED)
    p = subprocess.Popen([sys.executable, str(script), api_name, *args], stderr=subprocess.PIPE,
                         stdout=subprocess.DEVNULL, text=True, cwd=tmp_path)
    seen = 0
    try:
        for line in p.stderr:
            if line.startswith("MARK"):
                seen += 1
                if seen == marks:
                    time.sleep(0.2)
                    p.send_signal(sig)
                    break
        rest = p.stderr.read()
        rc = p.wait(60)
    finally:
        p.kill()
    return rc, [ln for ln in rest.splitlines() if ln.strip() and not ln.startswith("MARK")]


@pytest.mark.parametrize("cmd,api_name,args", [
    ("report", "write_report", ["--output", "rep"]),
    ("calibrate", "run_calibration", ["--measured", str(example_measurements_path()), "--fit",
                                      "end_effector.length", "link1.flexural_rigidity", "link2.flexural_rigidity"]),
])
def test_every_command_stops_with_one_line_on_ctrl_c(tmp_path, cmd, api_name, args):
    """Was: a traceback of 31 (report) and 94 (calibrate) lines."""
    rc, lines = interrupt(tmp_path, api_name, [cmd, *args])
    assert rc == 130 and lines == [f"srms {cmd}: interrupted"], lines


@pytest.mark.parametrize("fmt,sig", [("json", signal.SIGINT), ("csv", signal.SIGTERM)])
def test_interrupted_simulation_keeps_the_series_marked_partial(tmp_path, fmt, sig):
    """Was: a 25-line traceback and no output."""
    out = tmp_path / f"s.{fmt}"
    rc, lines = interrupt(tmp_path, "simulate_report", ["simulate", "--duration", "5000", "--bang-bang", "1:10:20",
                                                        "--output", str(out)], sig, marks=3)
    assert rc == 130 and len(lines) == 1, lines
    assert lines[0].startswith("srms simulate: interrupted; the series up to t = ") and "marked partial" in lines[0]
    if fmt == "json":
        doc = json.loads(out.read_text())
        assert doc["partial"] is True and 0 < doc["t"][-1] < 5000 and len(doc["t"]) == len(doc["energy"]) > 2
        assert np.all(np.diff(doc["t"]) > 0)
    else:
        first, header, *rows = out.read_text().splitlines()
        assert first.startswith("# partial: interrupted at t = ") and header.startswith("t,theta_1") and rows


def test_uninterrupted_simulation_is_not_partial(capsys):
    rc, out, err = cli(capsys, "simulate", "--duration", "0.5", "--json")
    assert rc == 0 and json.loads(out)["partial"] is False


# -- 8. a sweep with bad rows exits 3 -----------------------------------------------------------
def test_sweep_with_bad_rows_exits_3_with_the_counts(tmp_path, capsys):
    s = tmp_path / "s.csv"
    s.write_text("theta2_deg\n10\nabc\n20\n")
    rc, out, err = cli(capsys, "sweep", "--study", str(s))
    assert rc == 3 and err[0] == "srms sweep: 1 of 3 row(s) bad, not computed (their errors are in the output's " \
        "error column; exit status 3):", err
    s.write_text("theta2_deg\n10\n20\n")
    assert cli(capsys, "sweep", "--study", str(s))[0] == 0


# -- 9. shared stack files ----------------------------------------------------------------------
def test_stack_file_keys_for_other_nodes_are_ignored_with_one_info_line(tmp_path, capsys):
    """Was: robot_state_publisher's publish_frequency under /** refused."""
    p = tmp_path / "stack.yaml"
    p.write_text(ROS + "    publish_frequency: 30.0\n    use_sim_time: true\n    link1: {length: 6.5}\n"
                 "robot_state_publisher:\n  ros__parameters:\n    robot_description: x\n"
                 "srms_sim:\n  ros__parameters:\n    publish_rate: 20.0\n")
    rc, out, err = cli(capsys, "frequencies", "--params", str(p), "--modes", "1", "--json")
    assert rc == 0 and len(err) == 1, err
    assert err[0].startswith("srms frequencies: info: params file") and "publish_frequency" in err[0]
    assert json.loads(out)["inputs"]["params"]["link1"]["length"] == 6.5
    assert load_params(p).L1 == 6.5
    p.write_text(ROS + "    link1: {length: 6.5}\nsrms_sim:\n  ros__parameters:\n    publish_rate: 20.0\n"
                 "    publish_rat: 20.0\n")
    rc, out, err = cli(capsys, "frequencies", "--params", str(p))
    assert rc == 2 and len(err) == 1 and "unknown parameter 'publish_rat' under 'srms_sim'" in err[0] and \
        "did you mean 'publish_rate'" in err[0], err
