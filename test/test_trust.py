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
        assert time.perf_counter() - t0 < 1.0
    assert len(grid_study(["theta2_deg=0:1:1000", "joints=all"])) == 8000
