"""Ensembles of simulations (srms_core.studies.ensemble, srms_core.api.ensemble, ``srms ensemble``):
every member checked against an independent ``simulate`` of its arm; Dask equal to one process;
an interrupted ensemble resumed to the same file; other inputs refused; bad input one line, exit 2.
Short slews (5 s + 10 s settling) keep each member at about 0.3 s."""
import csv
import importlib.util
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from srms_core.api.ensemble import draw_parameters, parse_ranges, run_ensemble
from srms_core.api.simulation import simulate_report
from srms_core.reduced.profiles import Table
from srms_core.shaping.design import simulation_shaper
from srms_core.sim.scenarios import released
from srms_core.sim.simulator import Simulator
from srms_core.studies.study_sources import grid_study

RATE = "1:0.002:5"
SETTLE = 10.0
RANGES = ["payload.mass=10000:30000", "joints.locked_stiffness[1]=1e6:1e7"]


def run(*args, cwd=None):
    p = subprocess.run([sys.executable, "-m", "srms_core", *args], capture_output=True, text=True,
                       env=os.environ.copy(), timeout=300, cwd=cwd)
    return p.returncode, p.stdout, p.stderr


def _configs(arm):
    return grid_study([f"joints={arm.joints_label}", "base=fixed", "theta1_deg=90", "theta2_deg=0,30",
                       "theta3_deg=0"])


def _ensemble(arm, n, output=None, seed=0, settle=SETTLE, **kw):
    samples, _ = draw_parameters(n, seed, None, parse_ranges(RANGES))
    return run_ensemble(_configs(arm), samples, arm, rate=RATE, settle=settle, output=output, chunk_size=2, **kw)


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


@pytest.fixture(scope="module")
def full(tmp_path_factory, arm):
    """The uninterrupted 2 configurations x 3 draws ensemble, in one process."""
    path = tmp_path_factory.mktemp("ens") / "full.csv"
    return path, _ensemble(arm, 3, path)


def test_members_are_the_simulations_of_their_arms(full, arm):
    """Each member recomputed by ``simulate`` (api.simulation.simulate_report) of its own arm: the
    drawn values set, the same rate slew, the run of move + settle."""
    path, rep = full
    rows = _rows(path)
    assert len(rows) == 6 and rep["summary"]["computed"] == 6 and rep["summary"]["errors"] == 0
    assert [r["sample"] for r in rows] == ["1", "2", "3"] * 2 and [r["theta2_deg"] for r in rows[::3]] == ["0.0", "30.0"]
    for r in rows[::2]:
        member = arm.with_values({"payload.mass": float(r["payload.mass"]),
                                  "joints.locked_stiffness": (arm.values["joints.locked_stiffness"][0],
                                                              float(r["joints.locked_stiffness[1]"]),
                                                              arm.values["joints.locked_stiffness"][2])})
        member = member.with_configuration(theta_deg=[float(r[f"theta{k}_deg"]) for k in (1, 2, 3)])
        sim = simulate_report(member, 5.0 + SETTLE, rate=RATE)
        t = np.array(sim["t"])
        d = np.linalg.norm(np.array(sim["tip_deflection"]), axis=1)
        assert float(r["peak_deflection_m"]) == pytest.approx(d[t <= 5.0].max(), rel=1e-12)
        assert float(r["residual_rms_m"]) == pytest.approx(sim["summary"]["residual_vibration"]["rms_m"], rel=1e-12)
        assert float(r["final_angle_deg"]) == pytest.approx(sim["summary"]["final_theta_deg"][0], rel=1e-12)
    # the summary: the distributions of these rows, per configuration
    for c, conf in enumerate(rep["configurations"]):
        x = np.array([float(r["residual_rms_m"]) for r in rows[3 * c:3 * c + 3]])
        d = conf["residual_rms_m"]
        assert d["members"] == 3 and d["mean"] == pytest.approx(x.mean(), rel=1e-14)
        assert d["percentiles"]["95"] == pytest.approx(np.percentile(x, 95), rel=1e-14)
        assert conf["nominal"]["residual_rms_m"] > 0 and "unshaped_nominal" not in conf


def test_draws_are_seeded_uniform_and_in_range():
    a, _ = draw_parameters(2000, 7, None, parse_ranges(RANGES))
    b, _ = draw_parameters(2000, 7, None, parse_ranges(RANGES))
    assert all((a[k] == b[k]).all() for k in a)
    m = a["payload.mass"]
    assert m.min() >= 1e4 and m.max() < 3e4 and abs(m.mean() - 2e4) < 3 * 1e4 / np.sqrt(12 * 2000)


def test_dask_two_workers_equal_the_single_process_run(tmp_path, full, arm):
    pytest.importorskip("distributed")
    two = tmp_path / "two.csv"
    rep = _ensemble(arm, 3, two, scheduler="processes", workers=2)
    assert rep["summary"]["computed"] == 6
    assert two.read_text() == full[0].read_text()


def test_interrupted_ensemble_resumes_to_the_same_file(tmp_path, full, arm):
    part = tmp_path / "part.csv"
    seen = []

    def stop(a, res):
        seen.append(a)
        if len(seen) == 1:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        _ensemble(arm, 3, part, on_chunk=stop)
    with open(part, "a") as f:
        f.write(full[0].read_text().splitlines(True)[3][:20])  # part of a row, as a kill leaves it
    rep = _ensemble(arm, 3, part)
    assert rep["summary"]["resumed"] == 2 and rep["summary"]["computed"] == 4
    assert part.read_text() == full[0].read_text()
    assert rep["configurations"][1]["residual_rms_m"] == full[1]["configurations"][1]["residual_rms_m"]
    # other draws, another slew or another settling window on this output: refused, the file kept
    for kw in ({"seed": 1}, {"settle": 12.0}):
        with pytest.raises(ValueError, match="written with other inputs"):
            _ensemble(arm, 3, part, **kw)
    assert part.read_text() == full[0].read_text()


def test_json_output_and_cli_report(tmp_path, arm):
    """The CLI: members to a JSON file, the srms.ensemble/1 report, a refused resume as one line."""
    args = ["ensemble", "--samples", "2", "--range", RANGES[0], "--rate", RATE, "--settle", str(SETTLE),
            "--output", "m.json", "--json"]
    figure = importlib.util.find_spec("matplotlib") is not None
    rc, out, err = run(*args, *(["--figure", "h.png"] if figure else []), cwd=tmp_path)
    assert rc == 0, err
    rep = json.loads(out)
    assert not figure or (rep["figure"] == "h.png" and (tmp_path / "h.png").stat().st_size > 1000)
    members = json.loads((tmp_path / "m.json").read_text())
    assert rep["schema"] == "srms.ensemble/1" and members["schema"] == "srms.ensemble_members/1"
    x = [r["residual_rms_m"] for r in members["rows"]]
    assert len(x) == 2 and rep["configurations"][0]["residual_rms_m"]["mean"] == pytest.approx(np.mean(x), rel=1e-14)
    rc, out, err = run(*[a if a != "2" else "3" for a in args], cwd=tmp_path)
    assert rc == 2 and err.count("\n") == 1 and "written with other inputs" in err, err


def test_bad_input_is_one_line_exit_2(tmp_path):
    (tmp_path / "params.json").write_text('{"schema": "srms.frequencies/1"}')
    base = ["ensemble", "--rate", RATE]
    for args, fragment in [(("--samples", "0", "--range", RANGES[0]), "--samples must be a finite integer"),
                           (("--samples", "200000", "--range", RANGES[0]), "--samples must be a finite integer"),
                           (("--samples", "2", "--range", "payload.mass=-5:10"), "--range payload.mass=-5:10: LOW -5"),
                           (("--samples", "2", "--range", "joints.locked_stiffness[1]=1:2:3"), "--range joints"),
                           (("--samples", "2", "--range", "theta2_deg=0:10"), "--range theta2_deg: a configuration"),
                           (("--samples", "2", "--from-calibration", "params.json"),
                            "--from-calibration: calibration report params.json: not a calibration report"),
                           (("--samples", "2"), "no parameter draws"),
                           # shaper options answered once, before any configuration (two configurations
                           # here: each row used to carry the error, exit 3)
                           (("--samples", "2", "--range", RANGES[0], "--grid", "theta2_deg=0,10",
                             "--shaper", "zvd", "--shaper-modes", "0"), "--shaper-modes must"),
                           (("--samples", "2", "--range", RANGES[0], "--grid", "theta2_deg=0,10",
                             "--shaper", "ei", "--vibration-tolerance", "1"), "--vibration-tolerance must")]:
        rc, out, err = run(*base, *args, cwd=tmp_path)
        assert rc == 2 and err.count("\n") == 1 and fragment in err, (args, err)


def test_auto_shaper_is_the_verified_design_of_each_configuration(arm):
    """``--shaper auto``: each configuration's shaper is the design verified by simulation on its
    nominal arm with the members' simulator settings (the same as ``simulate --shaper auto``),
    and its members run it."""
    configs = grid_study([f"joints={arm.joints_label}", "base=fixed", "theta1_deg=90", "theta2_deg=30",
                          "theta3_deg=0"])
    samples, _ = draw_parameters(1, 0, None, parse_ranges(RANGES))
    rep = run_ensemble(configs, samples, arm, rate=RATE, settle=SETTLE, shaper="auto", chunk_size=2)
    row = rep["configurations"][0]
    cases, good, _, _ = configs.cases(arm)
    nominal = cases.arm(good[0])
    sim = Simulator(released(nominal, [0]))
    profile = Table([0.0, 5.0, 5.0], [0.002, 0.002, 0.0])
    _, direct = simulation_shaper(sim.arm, 0, "velocity", profile, 5.0, "auto", damping_ratio=sim.damping_ratio,
                                  max_frequency=sim.max_frequency, drive_params=sim.drives.params,
                                  settings=sim.simulator_settings)
    ver = row["shaper"]["verification"]
    print(f"\nENSEMBLE auto: {ver}")
    assert ver == direct["verification"] and ver["verified"]
    assert row["shaper"]["impulses"] == direct["impulses"]
    assert row["nominal"]["move_end_s"] == pytest.approx(direct["move_end_s"], rel=1e-12)
