"""Hostile and careless input files: every one answered by the CLI with exit code 2 and
one line naming the file (and the parameter where one is to blame), no traceback,
within a bounded time and memory (issue 12; the loader is srms_core/model/yaml_reader.py)."""
import os
import json
import subprocess
import sys
import time

import numpy as np
import pytest

from srms_core.model.arm import load_params
from srms_core.model.yaml_reader import MAX_BYTES, excerpt, load_yaml

RSS_LIMIT_KB = 200 * 1024


def _bomb(levels=9):
    """The "billion laughs": 9 levels of 9 aliases each (9^9 ~ 4e8 leaves from 515 bytes)."""
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, levels)]
    return "\n".join(lines + [f"/**: {{ros__parameters: {{link1: {{length: *a{levels - 1}}}}}}}"]) + "\n"


ROS = "/**:\n  ros__parameters:\n"
# name -> (content (bytes, str or None for a special path), what the one line must contain)
CORPUS = {
    "bomb.yaml": (_bomb(), "anchors"),
    "alias_only.yaml": (ROS + "    link1: {length: 1.0}\n    link2: {length: *x}\n", "aliases"),
    "deep1000.yaml": (ROS + "    link1:\n      length: " + "[" * 1000 + "]" * 1000 + "\n", "nest"),
    "deep40.yaml": (ROS + "    link1:\n      length: " + "[" * 40 + "]" * 40 + "\n", "nested deeper than 32"),
    "int401.yaml": (ROS + "    link1:\n      length: " + "9" * 401 + "\n", "link1.length"),
    "int401_list.yaml": (ROS + "    joints:\n      locked_stiffness: [1, 2, -" + "7" * 401 + "]\n",
                         "joints.locked_stiffness[2]"),
    "binary.yaml": (bytes(range(256)) * 8, "binary"),
    "utf16.yaml": ((ROS + "    link1: {length: 7.0}\n").encode("utf-16"), "UTF-16"),
    "latin1.yaml": ((ROS + "    link1: {length: 7.0}  # caf\xe9\n").encode("latin-1"), "not UTF-8"),
    "list1e6.yaml": (ROS + "    joints:\n      locked_stiffness: [" + "1.0, " * 999999 + "1.0]\n", "KiB"),
    "list2e4.yaml": (ROS + "    joints:\n      locked_stiffness: [" + "1, " * 19999 + "1]\n", "10000 entries"),
    "list5k.yaml": (ROS + "    joints:\n      locked_stiffness: [" + "1.0, " * 4999 + "1.0]\n",
                    "joints.locked_stiffness"),
    "long_string.yaml": (ROS + "    configuration:\n      base: " + "f" * 4000 + "\n", "configuration.base"),
    "huge_scalar.yaml": (ROS + "    configuration:\n      base: " + "f" * 5000 + "\n", "longer than 4096"),
    "malformed.yaml": (ROS + "    link1: {length: [1, 2}\n", "not valid YAML"),
    "two_docs.yaml": ("a: 1\n---\nb: 2\n", "more than one YAML document"),
    "python_tag.yaml": (ROS + "    link1: {length: !!python/object/apply:os.system [ls]}\n", "not valid YAML"),
    "top_scalar.yaml": ("42\n", "mapping"),
    "params_not_mapping.yaml": ("/**: {ros__parameters: [1, 2]}\n", "ros__parameters must be a mapping"),
    "dev_zero": ("/dev/zero", "not a regular file"),
    "missing.yaml": (None, "No such file"),
    "a_directory": ("<dir>", "directory"),
}


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    root = tmp_path_factory.mktemp("hostile")
    paths = {}
    for name, (content, _) in CORPUS.items():
        p = root / name
        if content is None:
            pass
        elif content == "<dir>":
            p.mkdir()
        elif content == "/dev/zero":
            p = "/dev/zero"
        elif isinstance(content, bytes):
            p.write_bytes(content)
        else:
            p.write_text(content)
        paths[name] = str(p)
    return paths


def run_measured(args, timeout=10.0):
    """(exit code, stderr, wall seconds, max RSS [kB]) of ``python -m srms_core ARGS``;
    the child's own peak memory: VmHWM of /proc/PID/status, polled while it runs (exec
    starts it afresh; wait4's ru_maxrss also counts the pages of the forked test process,
    which grows through the suite), and at least the last reading."""
    import tempfile
    with tempfile.TemporaryFile() as err:
        t0 = time.monotonic()
        p = subprocess.Popen([sys.executable, "-m", "srms_core", *args], stdout=subprocess.DEVNULL,
                             stderr=err, env=os.environ.copy())
        hwm = 0
        while True:
            try:
                with open(f"/proc/{p.pid}/status") as f:
                    hwm = max([hwm] + [int(line.split()[1]) for line in f if line.startswith("VmHWM:")])
            except (OSError, ValueError, IndexError):
                pass
            pid, status, usage = os.wait4(p.pid, os.WNOHANG)
            if pid:
                break
            if time.monotonic() - t0 > timeout:
                p.kill()
                os.wait4(p.pid, 0)
                p.returncode = -9
                raise AssertionError(f"no answer within {timeout} s: {args}")
            time.sleep(0.01)
        seconds = time.monotonic() - t0
        p.returncode = os.waitstatus_to_exitcode(status)
        err.seek(0)
        return p.returncode, err.read().decode("utf-8", "replace"), seconds, hwm


@pytest.mark.parametrize("name", sorted(CORPUS))
def test_loader_refuses_with_one_clear_line(corpus, name):
    """In-process: ValueError naming the file and what is wrong, at most ~300 characters."""
    with pytest.raises(ValueError) as e:
        load_params(corpus[name])
    text = str(e.value)
    assert CORPUS[name][1] in text and corpus[name] in text
    assert "\n" not in text and len(text) < 300 + len(corpus[name]), text


TIME_LIMIT_S = 2.0
MEASURED = os.path.join(os.path.dirname(os.path.dirname(load_params.__code__.co_filename)), "data",
                        "measured_table1.yaml")  # srms_core/data/ (was srms_core/model/data/, which does not exist)
CLI_CASES = [("frequencies", "--params", n) for n in sorted(CORPUS)] + \
    [("calibrate", "--measured", n) for n in ("bomb.yaml", "int401.yaml", "binary.yaml", "list1e6.yaml")] + \
    [(cmd, "--params", n) for cmd in ("modes", "table1", "lagrange", "simulate", "calibrate", "report")
     for n in ("bomb.yaml", "deep1000.yaml", "dev_zero")]  # every subcommand reads through the loader
EXTRA_ARGS = {"calibrate": ["--fit", "end_effector.length"], "simulate": ["--duration", "1"],
              "report": ["--output", "{tmp}"]}


def test_cli_answers_every_hostile_file_in_one_line(corpus, tmp_path):
    """Each file through the CLI: exit 2, one stderr line naming the file (and what is
    wrong, the parameter where one is to blame), no traceback, within 2 s (wall time of the
    whole process: typically 0.3 s, 1.1 s for calibrate, which imports scipy first) and
    below 200 MB peak memory of the child (typically 52 MB, 76 MB for calibrate)."""
    slowest = (0.0, None)
    for cmd, option, name in CLI_CASES:
        args = [cmd, option, corpus[name]]
        if cmd == "calibrate" and option == "--params":
            args += ["--measured", MEASURED]
        if cmd == "calibrate" and option == "--measured":
            args += ["--fit", "end_effector.length"]
        else:
            args += [a.format(tmp=tmp_path) for a in EXTRA_ARGS.get(cmd, [])]
        rc, err, seconds, rss_kb = run_measured(args)
        lines = err.strip().splitlines()
        assert rc == 2, (cmd, name, err[-500:])
        assert len(lines) == 1 and "Traceback" not in err, (cmd, name, err[-500:])
        assert corpus[name] in lines[0] and CORPUS[name][1] in lines[0], lines[0]
        assert rss_kb < RSS_LIMIT_KB, (cmd, name, rss_kb)
        slowest = max(slowest, (seconds, (cmd, name)))
    print(f"slowest: {slowest[0]:.2f} s {slowest[1]}")
    assert slowest[0] < TIME_LIMIT_S, slowest


def test_excerpt_is_short_and_never_builds_the_whole_repr():
    assert excerpt(list(range(10**6))).endswith("(1000000 items)]")
    assert len(excerpt(list(range(10**6)))) < 80
    assert len(excerpt("x" * 10**6)) < 80 and "1000000 characters" in excerpt("x" * 10**6)
    assert excerpt(10**400) == "<integer of 401 digits>"
    assert excerpt(1.5) == "1.5" and excerpt({"a": 1}) == "{'a': 1}"


def test_limits_are_generous_for_real_files(tmp_path, arm):
    """The shipped data set and a params file with comments, flow and block style load."""
    p = tmp_path / "ok.yaml"
    p.write_text("# comment\n" + arm.with_values({"link1.length": 7.5}).to_yaml())
    assert load_params(p).L1 == 7.5
    assert os.path.getsize(p) < MAX_BYTES
    assert load_yaml(p)["/**"]["ros__parameters"]["link1"]["length"] == 7.5


def test_integer_beyond_float_is_named_by_its_path(tmp_path):
    """In a measurement file (no schema check behind the loader): the path of the value."""
    p = tmp_path / "m.yaml"
    p.write_text("cases:\n  - {joints: 1-1-1, base: fixed, theta_deg: [90, 0, 0], mode: 1, omega_rad_s: 0.17}\n"
                 "  - {joints: 1-1-1, base: fixed, theta_deg: [90, 0, -" + "3" * 401 + "], mode: 1, omega_rad_s: 1}\n")
    with pytest.raises(ValueError, match=r"cases\[1\]\.theta_deg\[2\]: <integer of 401 digits> is beyond"):
        load_yaml(p, "measurement file")
    rc, err, _, _ = run_measured(["calibrate", "--measured", str(p), "--fit", "end_effector.length"])
    assert rc == 2 and len(err.strip().splitlines()) == 1 and "cases[1].theta_deg[2]" in err


def test_any_failure_inside_a_command_is_one_line(monkeypatch, capsys):
    """The last-resort handler: e.g. the integration-failure branch of sim/scenarios.py, which
    raised AttributeError ('DOP853' object has no attribute 'message') with a traceback."""
    import srms_core.api.simulation
    from srms_core.__main__ import main

    def broken(*a, **k):
        raise AttributeError("'DOP853' object has no attribute 'message'")
    monkeypatch.setattr(srms_core.api.simulation, "simulate_report", broken)
    assert main(["simulate", "--duration", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["srms simulate: error: internal error (AttributeError: 'DOP853' object has no attribute "
                   "'message')"]
    monkeypatch.setattr(srms_core.api.simulation, "simulate_report",
                        lambda *a, **k: (_ for _ in ()).throw(RuntimeError("integration failed at t = 3 s")))
    assert main(["simulate", "--duration", "1"]) == 2
    assert capsys.readouterr().err.strip() == "srms simulate: error: integration failed at t = 3 s"


def _nan_after(t_fail):
    """An _Equations.acceleration that turns NaN after t_fail: scipy's solver then shrinks
    its step until it fails (status 'failed'), the branch of the issue."""
    from srms_core.sim.simulator import Equations as _Equations
    original = _Equations.acceleration

    def acceleration(self, t, q, qd):
        return original(self, t, q, qd) * (np.nan if t > t_fail else 1.0)
    return acceleration


def test_integration_failure_is_a_clear_error(monkeypatch, capsys, arm):
    """The real failure branch of the reference method (it raised AttributeError: an
    OdeSolver has no .message), a generalised-alpha Newton failure, and both through the
    CLI: one line with the reason."""
    from srms_core.__main__ import main
    from srms_core.sim.simulator import Equations as _Equations, IntegrationError, Simulator
    from srms_core.sim.integrators import GeneralizedAlpha, NewtonFailure
    monkeypatch.setattr(_Equations, "acceleration", _nan_after(0.05))
    sim = Simulator(arm, method="DOP853")
    with pytest.raises(IntegrationError, match=r"integration failed at t = 0\.05 s: Required step size"):
        sim.advance(0.2)
    assert main(["simulate", "--duration", "1", "--method", "DOP853"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("srms simulate: error: integration failed at t = "), err
    assert "Required step size is less than spacing between numbers" in err[0]

    def fail(*a, **k):
        raise NewtonFailure("Newton iteration did not converge at t = 0.01 s")
    monkeypatch.setattr(GeneralizedAlpha, "step", fail)
    monkeypatch.setattr(GeneralizedAlpha, "step_damped", fail)
    assert main(["simulate", "--duration", "1", "--initial-static-load", "20", "20"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Newton iteration did not converge" in err[0], err


@pytest.mark.parametrize("args, fragment", [
    (["frequencies", "--joints", ""], "--joints: empty value"),
    (["simulate", "--duration", "1", "--output", ""], "--output: empty value"),
    (["frequencies", "--params", " "], "--params: empty value"),
    (["simulate", "--duration", "1e308"], "--duration must be a finite number in (0, 100000]"),
    (["frequencies", "--modes", "many"], "argument --modes: invalid int value"),
])
def test_empty_and_absurd_options_are_one_line(capsys, args, fragment):
    from srms_core.__main__ import main
    try:
        rc = main(args)
    except SystemExit as e:  # argparse's usage errors
        rc = e.code
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and fragment in err[0], err


@pytest.mark.parametrize("cmd", [["lagrange"], ["simulate", "--duration", "0.5"]])
def test_numerical_failure_names_the_parameters_outside_the_domain(tmp_path, arm, capsys, cmd):
    """EI = 1e-8 on both links: the reduced model's mass matrix is not positive definite
    (a LinAlgError); the one line names the two parameters outside the certified domain."""
    from srms_core.__main__ import main
    p = tmp_path / "soft.yaml"
    p.write_text(arm.with_values({"link1.flexural_rigidity": 1e-8, "link2.flexural_rigidity": 1e-8}).to_yaml())
    assert main(cmd + ["--params", str(p)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].endswith(
        "(parameters outside the certified domain: link1.flexural_rigidity, link2.flexural_rigidity)"), err


@pytest.mark.parametrize("cmd", [["lagrange"], ["simulate", "--duration", "0.5"]])
def test_reduced_model_results_outside_the_domain_carry_the_warning(tmp_path, cmd):
    """lagrange and simulate answer with the certified-domain warning of their parameters
    (JSON ``warnings`` and a text line); the shipped data set gives none.  EI = 1e35,
    outside the domain's 1e30 (at 1e300 the mass matrix's Cholesky factorisation fails
    on some LAPACK builds: then the answer is the one-line error of the test above)."""
    p = tmp_path / "stiff.yaml"
    p.write_text("/**:\n  ros__parameters:\n    link1:\n      flexural_rigidity: 1.0e+35\n")
    for params, expected in ((str(p), 1), (None, 0)):
        args = [sys.executable, "-m", "srms_core", *cmd, "--json"] + (["--params", params] if params else [])
        out = subprocess.run(args, capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, out.stderr
        warnings = json.loads(out.stdout)["warnings"]
        assert len(warnings) == expected, warnings
        if expected:
            assert "link1.flexural_rigidity" in warnings[0] and "certified domain" in warnings[0]


# -- issue 21: the hostile corpus over every file option (bench/hostile_corpus.py) ------------------
def _cli_line(args, timeout=60):
    """(exit code, the stderr lines) of ``python -m srms_core ARGS``; a hang guard only."""
    p = subprocess.run([sys.executable, "-m", "srms_core", *args], capture_output=True, text=True,
                       timeout=timeout, stdin=subprocess.DEVNULL)
    return p.returncode, [ln for ln in p.stderr.splitlines() if ln.strip()]


@pytest.mark.parametrize("cmd", [["urdf"], ["calibrate", "--measured", MEASURED, "--fit", "end_effector.length"],
                                 ["simulate", "--duration", "0.5"]])
def test_a_fifo_or_missing_folder_as_written_output_is_refused_before_the_work(tmp_path, cmd):
    """Was: open(FIFO, 'w') blocked for ever (no reader); a figure into a FIFO ended in
    'File or stream is not seekable', naming neither option nor file."""
    fifo = tmp_path / "out.csv"
    os.mkfifo(fifo)
    rc, err = _cli_line(cmd + ["--output", str(fifo)])
    assert rc == 2 and err == [f"srms {cmd[0]}: error: --output {fifo}: not a regular file (a FIFO); "
                               "use - for stdout"], err
    missing = tmp_path / "no_such_folder" / "out.csv"
    rc, err = _cli_line(cmd + ["--output", str(missing)])
    assert rc == 2 and err == [f"srms {cmd[0]}: error: --output {missing}: no such folder "
                               f"{missing.parent}"], err


def test_a_fifo_or_folder_as_figure_is_refused(tmp_path):
    fifo = tmp_path / "f.png"
    os.mkfifo(fifo)
    rc, err = _cli_line(["simulate", "--duration", "0.5", "--figure", str(fifo)])
    assert rc == 2 and err == [f"srms simulate: error: --figure {fifo}: not a regular file (a FIFO); "
                               "use - for stdout"], err
    rc, err = _cli_line(["shape", "--joint", "1", "--joints", "0-1-1", "--rate", "1:0.01:1", "--figure",
                         str(tmp_path)])
    assert rc == 2 and err == [f"srms shape: error: --figure {tmp_path}: not a regular file (a directory)"], err


def _sweep_output(tmp_path, name="o.csv"):
    out = tmp_path / name
    rc, err = _cli_line(["sweep", "--grid", "theta2_deg=0:10:3", "--output", str(out)])
    assert rc == 0, err
    return out


@pytest.mark.parametrize("kind", ["output_fifo", "output_device", "record_fifo", "record_deep", "record_sparse",
                                  "record_binary"])
def test_a_resumed_output_and_its_record_are_read_bounded(tmp_path, kind):
    """Was: a FIFO as sweep --output or as its record F.resume.json blocked for ever; a
    20000-deep record: 'maximum recursion depth exceeded' (no file named); a 1 GiB record
    was read whole; /dev/zero as --output took the rows (exit 0)."""
    out = tmp_path / "o.csv"
    if kind == "output_fifo":
        os.mkfifo(out)
    elif kind == "output_device":
        out.symlink_to("/dev/zero")
    else:
        out = _sweep_output(tmp_path)
        rec = tmp_path / "o.csv.resume.json"
        rec.unlink()
        if kind == "record_fifo":
            os.mkfifo(rec)
        elif kind == "record_sparse":
            with open(rec, "wb") as f:
                f.truncate(1 << 30)
        else:
            rec.write_bytes(b"[" * 20_000 + b"]" * 20_000 if kind == "record_deep" else bytes(range(256)))
    rc, err = _cli_line(["sweep", "--grid", "theta2_deg=0:10:3", "--output", str(out)])
    assert rc == 2 and len(err) == 1 and str(out) in err[0], err
    assert {"output_fifo": "not a regular file (a FIFO); a resumable output must be a regular file",
            "output_device": "not a regular file (a character device); a resumable output must be a regular file",
            "record_fifo": "its record " + str(out) + ".resume.json: not a regular file (a FIFO)",
            "record_deep": "nested deeper than 32 levels", "record_sparse": "larger than 64 KiB",
            "record_binary": "a binary file"}[kind] in err[0], err
    assert err[0].endswith("use another output or --restart") or "resumable" in err[0], err


def test_hostile_inputs_are_refused_before_the_simulator_is_imported(tmp_path):
    """ensemble's --params/--study/--from-calibration, shape's and sweep's --from-calibration:
    refused before numba is loaded (was: after the simulator's import, 205-207 MB peak for
    a one-line refusal); the same for the nodes' --params-file (was: after rclpy and the
    node's simulator)."""
    fifo = tmp_path / "in.yaml"
    os.mkfifo(fifo)
    ens = ["ensemble", "--samples", "2", "--rate", "1:0.01:1"]
    probe = ("import sys\nfrom srms_core.__main__ import main\nrc = main(sys.argv[1:])\n"
             "print(rc, 'numba' in sys.modules)\n")
    for args in (ens + ["--range", "payload.mass=1:2", "--params", str(fifo)],
                 ens + ["--range", "payload.mass=1:2", "--study", str(fifo)],
                 ens + ["--from-calibration", str(fifo)],
                 ["sweep", "--samples", "2", "--from-calibration", str(fifo)],
                 ["shape", "--joint", "1", "--joints", "0-1-1", "--rate", "1:0.01:1", "--from-calibration", str(fifo)]):
        p = subprocess.run([sys.executable, "-c", probe, *args], capture_output=True, text=True, timeout=60)
        assert p.stdout.split() == ["2", "False"], (args, p.stdout, p.stderr)
        assert str(fifo) in p.stderr and "not a regular file (a FIFO)" in p.stderr
    node = ("import sys\nsys.argv = ['srms_sim_node', '--ros-args', '--params-file', sys.argv[1]]\n"
            "from srms_modal_ros.node_main import sim_main\nrc = sim_main()\n"
            "print(rc, 'numba' in sys.modules, 'rclpy' in sys.modules)\n")
    p = subprocess.run([sys.executable, "-c", node, str(fifo)], capture_output=True, text=True, timeout=60)
    assert p.stdout.split() == ["2", "False", "False"], (p.stdout, p.stderr)
    assert p.stderr.strip() == f"srms_sim: --params-file {fifo}: not a regular file (a FIFO)"


@pytest.mark.parametrize("digits, fragment", [(400, "parameters[0].value: <integer of 400 digits> is beyond the "
                                                    "range of a float"),
                                              (5000, "an integer of 5000 digits is beyond the range of a float")])
def test_a_huge_integer_in_a_calibration_report_is_named(tmp_path, digits, fragment):
    """Was: 'int too large to convert to float' (400 digits) and 'Exceeds the limit (4300
    digits) for integer string conversion' (5000), naming neither file nor field."""
    from srms_core.model.yaml_reader import load_json
    p = tmp_path / "fit.json"
    p.write_text('{"schema": "srms.calibration/1", "parameters": [{"name": "end_effector.length", "value": '
                 + "9" * digits + "}]}")
    with pytest.raises(ValueError) as e:
        load_json(p, "calibration report")
    assert str(e.value) == f"calibration report {p}: {fragment} (|x| <= 1.798e+308)"
    rc, err = _cli_line(["sweep", "--samples", "3", "--from-calibration", str(p)])
    assert rc == 2 and err == [f"srms sweep: error: calibration report {p}: {fragment} (|x| <= 1.798e+308)"], err
    q = tmp_path / "ok.json"
    q.write_text('{"a": 12345678901234567890, "b": [1, -2]}')
    assert load_json(q, "x") == {"a": 12345678901234567890, "b": [1, -2]}


@pytest.mark.parametrize("text, section", [(ROS, "section '/**': "), ("ros__parameters:\n", ""),
                                           ("srms_sim:\n  ros__parameters:\n", "section 'srms_sim': ")])
def test_a_null_ros_parameters_section_is_refused_as_ros_does(tmp_path, capsys, text, section):
    """A params file cut after 'ros__parameters:' (the corpus' truncated file): rcl refuses it
    ('Cannot have a value before ros__parameters'), the CLI computed with the shipped data set
    and exited 0."""
    from srms_core.__main__ import main
    p = tmp_path / "cut.yaml"
    p.write_text(text)
    assert main(["frequencies", "--params", str(p)]) == 2
    assert capsys.readouterr().err.strip() == (
        f"srms frequencies: error: params file {p}: {section}ros__parameters is empty (null), which ROS 2 "
        "refuses (a truncated file?): give its parameters, or write ros__parameters: {}")
    p.write_text("/**:\n  ros__parameters: {}\n")  # an explicit empty mapping: rcl takes it, so do we
    assert load_params(p).values == load_params(None).values


def test_a_yaml_study_whose_cases_give_no_column_names_the_file(tmp_path, capsys):
    """Was: 'the study has no rows', naming neither file nor option."""
    from srms_core.__main__ import main
    p = tmp_path / "s.yaml"
    p.write_text("[1, 2, 3]\n")
    assert main(["sweep", "--study", str(p)]) == 2
    assert capsys.readouterr().err.strip() == (f"srms sweep: error: study file {p}: no case gives a column "
                                               "(row 1: expected a mapping of column: value, got 1)")


def test_report_output_that_is_not_a_folder_is_refused_before_the_work(tmp_path):
    """Was: the whole report computed (370 MB, over 20 s), then 'File exists'."""
    f = tmp_path / "file"
    f.write_text("")
    probe = ("import sys\nfrom srms_core.__main__ import main\nrc = main(sys.argv[1:])\n"
             "print(rc, 'numba' in sys.modules)\n")
    p = subprocess.run([sys.executable, "-c", probe, "report", "--output", str(f)], capture_output=True, text=True,
                       timeout=120)
    assert p.stdout.split() == ["2", "False"], (p.stdout, p.stderr[-500:])
    assert p.stderr.strip() == f"srms report: error: --output {f}: not a folder (report writes reproduction.md " \
        "and figures/ into a folder)"


@pytest.mark.parametrize("kind", ["no_record", "record_fifo", "bad_params"])
def test_ensemble_output_and_params_are_checked_before_the_simulator_loads(tmp_path, kind):
    """Was: refused after numba's import (230 MB for a one-line refusal)."""
    out = tmp_path / "m.csv"
    out.write_text("joints\n1-1-1\n")
    args = ["ensemble", "--samples", "2", "--range", "payload.mass=1:2", "--rate", "1:0.01:1", "--output", str(out)]
    if kind == "record_fifo":
        os.mkfifo(tmp_path / "m.csv.resume.json")
    if kind == "bad_params":
        bad = tmp_path / "p.yaml"
        bad.write_text(ROS + "    link1: {length: .inf}\n")
        args += ["--params", str(bad)]
    probe = ("import sys\nfrom srms_core.__main__ import main\nrc = main(sys.argv[1:])\n"
             "print(rc, 'numba' in sys.modules)\n")
    p = subprocess.run([sys.executable, "-c", probe, *args], capture_output=True, text=True, timeout=120)
    assert p.stdout.split() == ["2", "False"], (p.stdout, p.stderr[-500:])
    want = {"no_record": f"output {out} exists without its record",
            "record_fifo": f"its record {out}.resume.json: not a regular file (a FIFO)",
            "bad_params": f"params file {bad if kind == 'bad_params' else ''}: link1.length must be a finite"}[kind]
    assert len(p.stderr.strip().splitlines()) == 1 and want in p.stderr, p.stderr


def test_a_node_refusing_a_value_of_its_params_file_names_the_file(tmp_path):
    """Was: 'invalid parameter override: ... link1.length' naming neither file nor option."""
    pytest.importorskip("rclpy")
    f = tmp_path / "nan.yaml"
    f.write_text(ROS + "    link1: {length: .nan}\n")
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID="151",
               ROS_LOG_DIR=str(tmp_path / "log"), RCUTILS_LOGGING_USE_STDOUT="0")
    node = "import sys\nfrom srms_modal_ros.node_main import sim_main\nsys.exit(sim_main())\n"
    p = subprocess.run([sys.executable, "-c", node, "--ros-args", "--params-file", str(f)], capture_output=True,
                       text=True, timeout=120, env=env)
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 2 and len(lines) == 1, p.stderr[-800:]
    assert lines[0].startswith("srms_sim: invalid parameter override: ") and "link1.length" in lines[0]
    assert lines[0].endswith(f"(parameter overrides from --params-file {f} / -p)"), lines[0]


def test_ensemble_study_clash_names_the_study_file(tmp_path, capsys):
    """Was: 'the study sets drawn parameter(s) ['payload.mass']', naming neither file nor option."""
    from srms_core.__main__ import main
    s = tmp_path / "s.csv"
    s.write_text("theta2_deg,payload.mass\n10,100\n")
    assert main(["ensemble", "--samples", "2", "--range", "payload.mass=1:2", "--rate", "1:0.01:1",
                 "--study", str(s)]) == 2
    assert capsys.readouterr().err.strip() == (
        f"srms ensemble: error: the study (--study {s}) sets drawn parameter(s) ['payload.mass'] (--range, "
        "--from-calibration): drop those columns")


def test_a_refused_ensemble_output_costs_no_simulator(tmp_path, monkeypatch, capsys):
    """Another run's output is refused by its record before the simulator is built (was:
    after it, 203 MB for a one-line refusal); a fresh output still builds it first."""
    import srms_core.api.ensemble as ens
    from srms_core.__main__ import main
    out = tmp_path / "m.csv"
    args = ["ensemble", "--samples", "2", "--range", "payload.mass=100:200", "--rate", "1:0.01:1", "--settle", "1",
            "--output", str(out)]
    assert main(args) == 0, capsys.readouterr().err
    capsys.readouterr()
    built = []
    monkeypatch.setattr(ens, "Simulator", lambda *a, **k: built.append(1) or (_ for _ in ()).throw(
        ValueError("--rtol: planted option error")))
    assert main(args + ["--seed", "7"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"srms ensemble: error: output {out} was written with other inputs") and not built, err
    assert main(args[:-2] + ["--output", str(tmp_path / "new.csv")]) == 2
    assert capsys.readouterr().err.strip() == "srms ensemble: error: --rtol: planted option error" and built


def _corpus_module():
    """bench/hostile_corpus.py (a script, not a package), loaded by its path."""
    import importlib.util
    path = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "bench", "hostile_corpus.py")
    spec = importlib.util.spec_from_file_location("hostile_corpus", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


SUBSET_KINDS = ("fifo", "sparse_1g", "devzero_link", "deep", "huge_int", "truncated", "wrong_schema", "json_list")


def test_a_fixed_subset_of_the_hostile_corpus_is_all_ok(tmp_path):
    """8 kinds of bench/hostile_corpus.py on --params, --study and --from-calibration (24
    cases, about 15 s; the whole corpus, 577 cases, is docs/hostile.md's): every one ok
    (the study's 400-digit number: a bad row, exit 3)."""
    hc = _corpus_module()
    p = subprocess.run(hc.cli(["calibrate", "--measured", MEASURED, "--fit", "end_effector.length", "--json"]),
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stderr
    hc.FIT = p.stdout
    wanted = {"frequencies --params", "sweep --study (csv)", "sweep --from-calibration (json)"}
    results = []
    for label, fmt, argv in hc.input_options(str(tmp_path)):
        if label not in wanted:
            continue
        for kind in SUBSET_KINDS:
            sub = tmp_path / f"{len(results)}"
            sub.mkdir()
            f = hc.make_input(kind, fmt, str(sub), kind)
            option = argv[argv.index("{f}") - 1]
            code, err, _, mb = hc.run(hc.cli([a.replace("{f}", f) for a in argv]), 60)
            # memory is not judged here: wait4's ru_maxrss counts the forked pages of this (large) test
            # process; run_measured's VmHWM does it in the tests above, the corpus from a small parent
            results.append((label, kind, hc.classify(code, err, mb, [f, option], float("inf")), err.strip()[-300:]))
    assert len(results) == 3 * len(SUBSET_KINDS)
    bad = [r for r in results if r[2] != ("bad-rows-exit-3" if r[:2] == ("sweep --study (csv)", "huge_int") else "ok")]
    assert not bad, bad  # the study's huge number is a bad row: the documented exit 3 with its error
