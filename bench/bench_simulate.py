"""Benchmark of the simulator (srms_core.sim.simulator) at its defaults, ratios in one run.

1. **Equal accuracy against the reference code.**  The smooth shoulder slew of
   test/data/reference_smooth_fixed.npz (200 N m 1-cos bang-bang, 50 s / 50 s,
   fixed base), first ``--window`` s: the simulator at its defaults against the
   independent rigid-finite-element code of test/multibody_reference.py (HHT,
   alpha -0.3) on meshes and steps (8, 2 ms), (16, 1 ms), (32, 0.5 ms).  Error =
   the larger of |peak / peak_ref - 1| and RMS(deflection - reference) / peak_ref
   against the stored converged history.  The ratio is taken against the cheapest
   reference run at least as accurate as ours (goal >= 10).
2. **600 s loaded slew from the CLI** (whole process, Section 5 payload, free
   base): the shoulder's rate servo flies 1 mrad/s for 480 s, the brake is applied
   at 540 s, free residual vibration to 600 s:
   ``python -m srms_core simulate --base free --rate 1:0.001:480:540 --duration 600``
   (goal >= 1000x real time), and the same in-process; the same command for 1 ms
   (the CLI's start-up), and the floor of any compiled run from the command line:
   importing numpy, scipy.linalg and numba and one call of a cached compiled function.
3. **Compiled kernels**: the in-process slew with ``SRMS_NUMBA=0`` (numpy path),
   ratio to the numba path.
4. **State readout**: cost per sample (10 000 samples against none).

Best of ``--repeats`` for the simulator runs (the machine is shared); the
reference runs once.  Run: ``python bench/bench_simulate.py [--window S] [--json]``.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

import srms_core
from srms_core.sim.simulator import Simulator
from srms_core.reduced.profiles import SmoothBangBang, Table

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "test"))
import multibody_reference as mr  # noqa: E402

REFERENCE_RUNS = ((8, 2e-3), (16, 1e-3), (32, 5e-4))
SLEW_ARGS = ["--base", "free", "--rate", "1:0.001:480:540", "--duration", "600"]


def _best(f, repeats):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t0)
    return min(times), out


def _error(t, d, ref_t, ref_d):
    ref = ref_d[: len(t)]
    pk = np.linalg.norm(ref, axis=1).max()
    peak = abs(np.linalg.norm(d, axis=1).max() / pk - 1.0)
    rms = math.sqrt(np.mean(np.sum((d - ref) ** 2, axis=1))) / pk
    return max(peak, rms)


def equal_accuracy(window, repeats):
    data = np.load(ROOT / "test" / "data" / "reference_smooth_fixed.npz")
    t_all, ref = data["t"], data["deflection"]
    t = t_all[t_all <= window + 1e-9]
    arm = srms_core.default_model().with_configuration(locked=(False, True, True))

    def ours():
        sim = Simulator(arm)
        sim.set_profile(0, "effort", SmoothBangBang(200.0, 50.0))
        first = sim.state().tip_deflection[:2]
        out = sim.advance(float(t[-1]), t[1:])
        return np.vstack([first, [s.tip_deflection[:2] for s in out]])

    ours()                                                   # caches and compiled kernels warm
    w_ours, d = _best(ours, repeats)
    e_ours = _error(t, d, t_all, ref)
    rows = []
    for n, h in REFERENCE_RUNS:
        t0 = time.perf_counter()
        run = mr.simulate(arm, n, float(t[-1]), float(t[1] - t[0]), joint=0, torque=mr.smooth_bang_bang(200.0, 50.0),
                          method="hht", step=h, alpha=-0.3)
        w = time.perf_counter() - t0
        rows.append({"segments_per_link": n, "step_s": h, "wall_s": w,
                     "error": _error(run.t, run.deflection, t_all, ref)})
    eq = [r for r in rows if r["error"] <= e_ours]
    pick = eq[0] if eq else rows[-1]
    return {"window_s": float(t[-1]), "ours_wall_s": w_ours, "ours_error": e_ours, "reference_runs": rows,
            "reference_at_equal_accuracy": bool(eq), "speedup_vs_reference": pick["wall_s"] / w_ours}


def _slew_in_process():
    arm = srms_core.default_model().with_configuration(locked=(False, True, True), base="free")
    sim = Simulator(arm)
    sim.set_profile(0, "velocity", Table([0.0, 480.0, 480.0], [1e-3, 1e-3, 0.0]))
    sim.advance(540.0, np.arange(0.6, 540.0, 0.6))
    sim.set_command(0, "none")
    sim.set_locked(0, True)
    sim.advance(60.0, np.arange(540.6, 600.001, 0.6))
    return sim.statistics()


def cli_slew(repeats):
    with tempfile.TemporaryDirectory() as d:
        cmd = [sys.executable, "-m", "srms_core", "simulate", *SLEW_ARGS, "--output", str(Path(d) / "s.csv")]
        subprocess.run(cmd, check=True, capture_output=True)     # warm: numba's cache on disk
        w, _ = _best(lambda: subprocess.run(cmd, check=True, capture_output=True), repeats)
        short = [c if c != "600" else "0.001" for c in cmd]       # the same command for 1 ms: start-up
        w_start, _ = _best(lambda: subprocess.run(short, check=True, capture_output=True), repeats)
        # the floor under any CLI run of this design: the interpreter importing numpy,
        # scipy.linalg and numba and calling one trivial cached compiled function (numba
        # initialises its dispatch on the first call); no srms code
        script = Path(d) / "floor.py"
        script.write_text("import numpy, scipy.linalg, numba\n@numba.njit(cache=True)\ndef f(x):\n"
                          "    return x + 1.0\nf(1.0)\n")
        floor = [sys.executable, str(script)]
        subprocess.run(floor, check=True, capture_output=True)    # compiles into numba's cache
        w_floor, _ = _best(lambda: subprocess.run(floor, check=True, capture_output=True), repeats)
    _slew_in_process()
    w_in, stats = _best(_slew_in_process, repeats)
    script = ("import time, sys; sys.path.insert(0, %r); import bench_simulate as b; b._slew_in_process(); "
              "t0 = time.perf_counter(); b._slew_in_process(); print(time.perf_counter() - t0)") % str(Path(__file__).parent)
    out = subprocess.run([sys.executable, "-c", script], env=dict(os.environ, SRMS_NUMBA="0"), check=True,
                         capture_output=True, text=True)
    w_numpy = float(out.stdout.strip().splitlines()[-1])
    return {"cli_wall_s": w, "cli_real_time_factor": 600.0 / w, "cli_startup_s": w_start,
            "cli_real_time_factor_bound": 600.0 / w_start, "import_floor_s": w_floor,
            "import_floor_real_time_factor_bound": 600.0 / w_floor, "in_process_wall_s": w_in,
            "in_process_real_time_factor": 600.0 / w_in, "integrator": stats,
            "numpy_path_wall_s": w_numpy, "numba_speedup": w_numpy / w_in}


def readout(repeats):
    arm = srms_core.default_model()

    def run(n, history=False):
        sim = Simulator(arm)
        sim.set_static_load((20.0, 20.0))
        ts = np.linspace(0.001, 10.0, n) if n else None
        return sim.history(10.0, ts) if history else sim.advance(10.0, ts)

    run(0)
    run(10, True)
    w0, _ = _best(lambda: run(0), repeats)
    w1, _ = _best(lambda: run(10_000), repeats)
    w2, _ = _best(lambda: run(10_000, True), repeats)
    # SimStates (Simulator.advance) and the arrays of Simulator.history, the same samples
    return {"per_sample_us": (w1 - w0) / 10_000 * 1e6, "history_per_sample_us": (w2 - w0) / 10_000 * 1e6}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--window", type=float, default=50.0, help="seconds of the smooth slew compared (default 50)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    res = {"equal_accuracy": equal_accuracy(a.window, a.repeats), "slew_600s": cli_slew(a.repeats),
           "readout": readout(a.repeats)}
    e, s = res["equal_accuracy"], res["slew_600s"]
    print(f"smooth slew, first {e['window_s']:.0f} s: ours {e['ours_wall_s']:.2f} s, error {e['ours_error']:.1e}")
    for r in e["reference_runs"]:
        print(f"  reference n={r['segments_per_link']:2d} h={r['step_s']:.0e}: {r['wall_s']:7.1f} s, "
              f"error {r['error']:.1e}")
    tag = "at equal accuracy" if e["reference_at_equal_accuracy"] else "(reference still less accurate: a lower bound)"
    print(f"  speed-up vs the reference code {tag}: {e['speedup_vs_reference']:.0f}x (goal >= 10)")
    print(f"600 s loaded slew: CLI {s['cli_wall_s']:.2f} s = {s['cli_real_time_factor']:.0f}x real time "
          f"(goal >= 1000); in-process {s['in_process_wall_s']:.2f} s = {s['in_process_real_time_factor']:.0f}x; "
          f"{s['integrator']['steps']} steps")
    print(f"  CLI start-up (the same command for 1 ms) {s['cli_startup_s']:.2f} s: alone it bounds the CLI "
          f"at {s['cli_real_time_factor_bound']:.0f}x on 600 s")
    print(f"  importing numpy, scipy.linalg and numba and one cached numba call, no srms code: "
          f"{s['import_floor_s']:.2f} s, the floor of any compiled CLI run: "
          f"{s['import_floor_real_time_factor_bound']:.0f}x on 600 s")
    print(f"  numpy path (SRMS_NUMBA=0) {s['numpy_path_wall_s']:.2f} s: numba {s['numba_speedup']:.1f}x faster")
    print(f"state readout: {res['readout']['per_sample_us']:.1f} us per sample as SimStates, "
          f"{res['readout']['history_per_sample_us']:.1f} us as a History (arrays)")
    if a.json:
        print(json.dumps(res))


if __name__ == "__main__":
    main()
