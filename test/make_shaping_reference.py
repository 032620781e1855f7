"""Shaped slews replayed in the independent flexible-multibody reference (issue 20).

For each case of :data:`CASES` (a rest-to-rest torque slew of one released joint):

1. ``python -m srms_core shape ... --json --output cmds.csv`` designs the shaper and
   writes the shaped command file (the ``--command-file`` format);
2. the file is read back with ``srms_core.reduced.profiles.read_command_file`` and its
   torque table (linear between rows, a repeated time a jump: ``Table``) drives the
   rigid-finite-element chain of ``test/multibody_reference.py``; the unshaped run is
   driven by the reference's own bang-bang profile;
3. both runs are integrated (HHT, ``STEP``) on the meshes ``MESHES`` and on the coarser
   mesh at twice the step; the stored history is the Richardson extrapolation in both
   (as test/make_reference.py).

Residual: RMS of |payload deflection| over [t_move + added time, + 2 lowest shaped
periods], the window of test/test_shaping.py, for both runs.  The reference chain is
undamped, so the shaper is designed with ``--damping-ratio 0`` (the default).

Run (about 3 minutes on one core): ``python test/make_shaping_reference.py``.
"""
from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

import multibody_reference as mr  # noqa: E402
from srms_core import default_model  # noqa: E402
from srms_core.reduced.profiles import read_command_file  # noqa: E402
from srms_core.sim.scenarios import JOINT_NAMES  # noqa: E402

OUT = Path(__file__).parent / "data" / "shaping_reference.npz"
MESHES = (16, 32)
STEP = 5e-4          # s
ALPHA = -0.3
SAMPLE_DT = 0.05     # s

#: name -> (joints (paper notation), base, theta_deg, joint (1..3), profile (kind, N m, t_half s), shaper)
CASES = {
    "shoulder_fixed_smooth_zvd": ("0-1-1", "fixed", (90.0, 0.0, 0.0), 1, ("smooth", 200.0, 10.0), "zvd"),
    "elbow_fixed_step_zv": ("1-0-1", "fixed", (90.0, 30.0, 0.0), 2, ("step", 200.0, 10.0), "zv"),
    "shoulder_free_smooth_zvd": ("0-1-1", "free", (90.0, 0.0, 0.0), 1, ("smooth", 200.0, 10.0), "zvd"),
}


def arm_of(case):
    joints, base, theta, *_ = CASES[case]
    locked = tuple(c == "1" for c in joints.split("-"))
    return default_model().with_configuration(locked=locked, base=base, theta_deg=theta)


def shaped_command(case, folder):
    """Run the CLI: (report dict, {joint index: (interface, Table)}) of the shaped command file."""
    joints, base, theta, joint, (kind, peak, t_half), shaper = CASES[case]
    path = Path(folder) / f"{case}.csv"
    opt = "--smooth-bang-bang" if kind == "smooth" else "--bang-bang"
    cmd = [sys.executable, "-m", "srms_core", "shape", "--joints", joints, "--base", base,
           "--theta-deg", *map(str, theta), "--joint", str(joint), opt, f"{joint}:{peak:g}:{t_half:g}",
           "--shaper", shaper, "--json", "--output", str(path)]
    rep = json.loads(subprocess.run(cmd, check=True, capture_output=True, text=True).stdout)
    return rep, read_command_file(path, JOINT_NAMES)


def timing(case, rep):
    """(start of the residual window t0 [s], window [s], duration [s])."""
    t_half = CASES[case][4][2]
    t0 = 2.0 * t_half + rep["added_time_s"]
    window = 2.0 * rep["lowest_shaped_period_s"]
    return t0, window, t0 + window


def base_torque(case):
    kind, peak, t_half = CASES[case][4]
    return (mr.smooth_bang_bang if kind == "smooth" else mr.step_bang_bang)(peak, t_half)


def reference_run(case, table, n, step, duration):
    joint = CASES[case][3] - 1
    torque = base_torque(case) if table is None else table
    return mr.simulate(arm_of(case), n, duration, SAMPLE_DT, joint=joint, torque=torque, method="hht",
                       step=step, alpha=ALPHA)


def residual(t, defl, t0, window):
    d = np.linalg.norm(defl, axis=1)
    sel = (t >= t0 - 1e-9) & (t <= t0 + window + 1e-9)
    return float(np.sqrt(np.mean(d[sel] ** 2)))


def generate():
    out, meta = {}, {"meshes": MESHES, "step_s": STEP, "alpha": ALPHA, "sample_dt_s": SAMPLE_DT, "cases": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for case in CASES:
            w0 = time.perf_counter()
            rep, cmds = shaped_command(case, tmp)
            iface, table = cmds[CASES[case][3] - 1]
            assert iface == "effort", iface
            t0, window, duration = timing(case, rep)
            info = {"added_time_s": rep["added_time_s"], "lowest_period_s": rep["lowest_shaped_period_s"],
                    "t0_s": t0, "window_s": window, "duration_s": duration,
                    "modes_rad_s": [m["omega_rad_s"] for m in rep["modes_shaped"]]}
            out[f"{case}/cmd_t"], out[f"{case}/cmd_v"] = table.t, table.v
            for kind, tab in (("shaped", table), ("unshaped", None)):
                r1, r2 = (reference_run(case, tab, n, STEP, duration) for n in MESHES)
                r1h = reference_run(case, tab, MESHES[0], 2 * STEP, duration)
                a, b, c = r1.deflection, r2.deflection, r1h.deflection
                best = b + (b - a) / 3.0 + (a - c) / 3.0
                out[f"{case}/t"] = r2.t
                for key, val in (("n1", a), ("n2", b), ("n1_2h", c), ("best", best)):
                    out[f"{case}/{kind}_{key}"] = val
                    info[f"residual_{kind}_{key}_m"] = residual(r2.t, val, t0, window)
                info[f"peak_{kind}_m"] = float(np.max(np.linalg.norm(best, axis=1)))
            info["ratio_best"] = info["residual_shaped_best_m"] / info["residual_unshaped_best_m"]
            for key in ("n1", "n2", "n1_2h"):
                info[f"ratio_{key}"] = info[f"residual_shaped_{key}_m"] / info[f"residual_unshaped_{key}_m"]
            info["wall_s"] = time.perf_counter() - w0
            meta["cases"][case] = info
            print(case, json.dumps(info), flush=True)
    np.savez_compressed(OUT, meta=json.dumps(meta), **out)


if __name__ == "__main__":
    generate()
