"""Design studies (srms_core.studies.study_sources, srms_core.api.sweep, srms_core.studies.dask_chunks): study files
with bad rows, grids, random studies, chunked resumable output, the Dask scheduler;
every computed number compared with the scalar solver."""
import csv
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from srms_core import parse_joints
from srms_core.exact.eigen import frequencies
from srms_core.studies.study_sources import grid_study, load_study, random_study
from srms_core.api.sweep import run_sweep


def run(*args, cwd=None):
    p = subprocess.run([sys.executable, "-m", "srms_core", *args], capture_output=True, text=True,
                       env=os.environ.copy(), timeout=300, cwd=cwd)
    return p.returncode, p.stdout, p.stderr


def _rows(path):
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def _assert_same_rows(a, b):
    """The same CSV rows: text fields equal, numbers to 1e-14 (the batched kernels run
    in chunks of another length after a resume, and numpy's vectorised loops can round
    an element of the remainder loop differently: 1 ulp in one value of 900 rows)."""
    ra, rb = _rows(a), _rows(b)
    assert len(ra) == len(rb) and all(x.keys() == y.keys() for x, y in zip(ra, rb))
    for x, y in zip(ra, rb):
        for k in x:
            try:
                fx, fy = float(x[k]), float(y[k])
            except ValueError:
                assert x[k] == y[k], (k, x[k], y[k])
                continue
            assert fx == pytest.approx(fy, rel=1e-14, abs=0.0) or (np.isnan(fx) and np.isnan(fy)), (k, x[k], y[k])


def _scalar(arm, row, n_modes):
    case = arm.with_configuration(locked=parse_joints(row["joints"]), base=row["base"],
                                  theta_deg=[float(row[f"theta{k}_deg"]) for k in (1, 2, 3)])
    return frequencies(case, n_modes).omega


STUDY = """# joints, base and two overrides; rows 2, 4 and 5 are bad
joints,base,theta2_deg,payload.mass,joints.locked_stiffness[2]
1-0-1,fixed,30,30000,2.4e5
1-1-1,free,abc,30000,2.4e5
0-1-1,free,45,1e4,1e6
1-2-1,fixed,0,-5,2.4e5
1-1-0,fixed,60,2e4
1-1-1,fixed,90,5e4,1e5
"""


def test_study_file_with_bad_rows_reports_them_and_computes_the_others(tmp_path, arm):
    (tmp_path / "study.csv").write_text(STUDY)
    rc, out, err = run("sweep", "--study", "study.csv", "--modes", "2", "--output", "out.csv", cwd=tmp_path)
    assert rc == 3, err  # every row written, some bad: exit status 3 (was 0)
    assert "3 of 6 row(s) bad" in err and "exit status 3" in err
    assert "row 2: column theta2_deg: must be a number, got 'abc'" in err
    assert "row 4: column joints: must be three 0/1 digits" in err and "column payload.mass: must be a finite " \
        "number in (0, inf) [kg], got -5" in err
    assert "row 5: 4 fields, the header has 5" in err
    rows = _rows(tmp_path / "out.csv")
    assert list(rows[0]) == ["joints", "base", "theta1_deg", "theta2_deg", "theta3_deg", "payload.mass",
                             "joints.locked_stiffness[2]", "omega_1_rad_s", "omega_2_rad_s", "checked",
                             "solver", "error"]
    assert [r["checked"] for r in rows] == ["true", "false", "true", "false", "false", "true"]
    for r in (rows[0], rows[2], rows[5]):
        assert r["theta1_deg"] == "90.0" and r["error"] == "" and r["solver"] == "batch"
        got = [float(r["omega_1_rad_s"]), float(r["omega_2_rad_s"])]
        case = arm.with_configuration(locked=parse_joints(r["joints"]), base=r["base"],
                                      theta_deg=(90, float(r["theta2_deg"]), 0))
        lk = list(arm.values["joints.locked_stiffness"])
        lk[2] = float(r["joints.locked_stiffness[2]"])
        ref = frequencies(case.with_values({"payload.mass": float(r["payload.mass"]),
                                            "joints.locked_stiffness": tuple(lk)}), 2).omega
        np.testing.assert_allclose(got, ref, rtol=1e-10)
    assert rows[1]["omega_1_rad_s"] == "" and rows[1]["error"].startswith("row 2: column theta2_deg")


def test_yaml_study_rows_take_missing_columns_from_the_params(tmp_path, arm):
    p = tmp_path / "study.yaml"
    p.write_text("cases:\n"
                 "  - {joints: 1-0-1, theta2_deg: 30}\n"
                 "  - {joints: 1-1-0, base: free, joints.gear_inertia: [100, 50, 10]}\n"
                 "  - {joints: 1-1-1, payload.mas: 3}\n")
    study = load_study(p)
    cases, good, errors, text = study.cases(arm)
    assert list(good) == [0, 1] and set(errors) == {2} and "unknown column 'payload.mas'" in errors[2]
    assert text["theta2_deg"][1] == "0.0" and text["base"][0] == "fixed"
    np.testing.assert_array_equal(cases["joints.gear_inertia"][1], [100, 50, 10])
    np.testing.assert_array_equal(cases["joints.gear_inertia"][0], arm.values["joints.gear_inertia"])


def test_grid_is_the_product_first_axis_slowest(arm):
    st = grid_study(["joints=1-0-1,1-1-0", "theta2_deg=0:90:4", "base=all"])
    assert len(st) == 2 * 4 * 2
    cases, good, errors, text = st.cases(arm)
    assert not errors
    assert text["joints"][:8] == ["1-0-1"] * 8 and text["base"][:2] == ["fixed", "free"]
    assert text["theta2_deg"][:8:2] == ["0.0", "30.0", "60.0", "90.0"]
    with pytest.raises(ValueError, match=r"--grid theta2_deg=0:90:x: expected START:STOP:COUNT"):
        grid_study(["theta2_deg=0:90:x"])
    with pytest.raises(ValueError, match=r"--grid payload.mass=-1,2: must be a finite number in \(0, inf\)"):
        grid_study(["payload.mass=-1,2"])
    assert len(grid_study(["joints=all"])) == 8


def test_random_study_is_seeded_and_in_range(arm):
    a, b, c = random_study(500, 3), random_study(500, 3), random_study(500, 4)
    assert all((a.data[k] == b.data[k]).all() for k in a.data)
    assert not (a.data["theta2_deg"] == c.data["theta2_deg"]).all()
    th = np.array([a.data[f"theta{k}_deg"] for k in (1, 2, 3)], dtype=float)
    assert th[0].min() >= -180 and th[0].max() <= 180 and np.abs(th[1:]).max() <= 150
    assert set(a.data["joints"]) == {"-".join(p) for p in
                                     [(x, y, z) for x in "01" for y in "01" for z in "01"]}


def interrupted(study, arm, n_modes, path, chunks, chunk_size, tail):
    """A run of ``study`` into ``path`` stopped after ``chunks`` chunks (as Ctrl-C stops it),
    then ``tail`` appended to the output (the part of a row a kill leaves, or a whole row
    written but not yet recorded)."""
    seen = []

    def stop(a, res):
        seen.append(a)
        if len(seen) == chunks:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        run_sweep(study, arm, n_modes, path, chunk_size=chunk_size, on_chunk=stop)
    with open(path, "a") as f:
        f.write(tail)


def test_interrupted_study_resumes_to_the_same_file(tmp_path, arm):
    study = random_study(900, 5)
    full, part = tmp_path / "full.csv", tmp_path / "part.csv"
    run_sweep(study, arm, 2, full, chunk_size=200)
    data = full.read_text()
    interrupted(study, arm, 2, part, 2, 200, data.splitlines(True)[401][:17])  # cut inside a row, as a kill would
    s = run_sweep(study, arm, 2, part, chunk_size=200)
    assert s["resumed"] == 400 and s["computed"] == 500
    _assert_same_rows(part, full)
    rows = _rows(full)
    for r in rows[::150]:
        np.testing.assert_allclose([float(r["omega_1_rad_s"]), float(r["omega_2_rad_s"])], _scalar(arm, r, 2),
                                   rtol=1e-10)
    # another study on the same output is refused; --restart starts again
    with pytest.raises(ValueError, match="written with other inputs"):
        run_sweep(random_study(900, 6), arm, 2, part, chunk_size=200)
    s = run_sweep(random_study(50, 6), arm, 2, part, restart=True)
    assert s["resumed"] == 0 and len(_rows(part)) == 50


def test_interrupted_json_study_resumes_to_the_same_rows(tmp_path, arm):
    study = grid_study(["joints=all", "theta3_deg=-60:60:5"])
    full, part = tmp_path / "full.json", tmp_path / "part.json"
    run_sweep(study, arm, 1, full, chunk_size=7)
    text = full.read_text()
    interrupted(study, arm, 1, part, 3, 7, text.splitlines(True)[22])  # a whole row written, not recorded
    s = run_sweep(study, arm, 1, part, chunk_size=7)
    assert s["resumed"] == 21
    a, b = json.loads(full.read_text()), json.loads(part.read_text())
    assert a["schema"] == "srms.sweep/1" and a["rows"] == b["rows"] and len(a["rows"]) == 40
    assert a["summary"]["rows"] == 40 and b["summary"]["resumed"] == s["resumed"]


@pytest.mark.parametrize("how", ["processes", "address"])
def test_dask_two_workers_equal_the_single_process_run(tmp_path, arm, how):
    """A local cluster of 2 worker processes (dask.distributed, in the test extra): started
    by the sweep (--scheduler processes), or running already (--scheduler ADDRESS); skipped
    where the optional 'scale' extra is absent (a colcon venv of package.xml's test_depends)."""
    pytest.importorskip("distributed")
    from srms_core.studies.dask_chunks import local_cluster
    study = random_study(240, 9)
    one, two = tmp_path / "one.csv", tmp_path / "two.csv"
    run_sweep(study, arm, 2, one, chunk_size=40)
    if how == "processes":
        s = run_sweep(study, arm, 2, two, chunk_size=40, scheduler="processes", workers=2)
    else:
        cluster, client = local_cluster(2)
        try:
            s = run_sweep(study, arm, 2, two, chunk_size=40, scheduler=cluster.scheduler_address)
        finally:
            client.close()
            cluster.close()
    assert s["computed"] == 240 and s["errors"] == 0
    assert two.read_text() == one.read_text()


def test_cli_errors_are_one_line_exit_2(tmp_path):
    (tmp_path / "s.csv").write_text("joints,payload.weight\n1-0-1,3\n")
    for args, fragment in [(("--study", "s.csv"), "unknown column 'payload.weight'"),
                           (("--random", "3", "--grid", "joints=all"), "give one of --study, --grid, --random"),
                           ((), "no cases: give --study FILE"),
                           (("--random", "3", "--output", "x.txt"), "--output must end in .csv or .json"),
                           (("--study", "missing.csv"), "study file missing.csv: No such file"),
                           (("--random", "0"), "--random must be a finite integer in [1, 1e+06]"),
                           (("--random", "2", "--modes", "0"), "n_modes must be a finite integer in [1, 200]")]:
        rc, out, err = run("sweep", *args, cwd=tmp_path)
        assert rc == 2 and err.count("\n") == 1 and fragment in err, (args, err)


def test_progress_reaches_one_and_chunks_arrive_in_order(arm):
    seen, offsets = [], []
    run_sweep(random_study(50, 1), arm, 1, chunk_size=16, progress=seen.append,
              on_chunk=lambda a, res: offsets.append((a, len(res["checked"]))))
    assert seen == sorted(seen) and seen[-1] == 1.0 and len(seen) == 4
    assert offsets == [(0, 16), (16, 16), (32, 16), (48, 2)]
