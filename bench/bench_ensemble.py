"""Benchmark: "how sure am I that this slew is quiet": an ensemble of arms drawn from a
calibration, one rate slew of joint 1 shaped by a shaper designed on the fitted (nominal) model.

Writes the calibration as the README does (``calibrate ... --json > fit.json``), runs
``srms ensemble --samples N --from-calibration fit.json --rate ... --shaper KIND --json`` in one
process (one BLAS thread: one core), and prints for each shaper the 5/50/95th percentiles of
the members' residual vibration RMS relative to the unshaped nominal residual (the check:
p95 <= 10 %), and the throughput in slews per second per core (the simulations of the nominal
design counted too).  Run: ``python bench/bench_ensemble.py [--samples 200] [--shaper zvd ei]``.
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

RATE = "1:0.002:20"
#: The check of issue 20 item 4: p95 of the shaped residual over the unshaped nominal residual
LIMIT = 0.10


def srms(*args, cwd):
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    p = subprocess.run([sys.executable, "-m", "srms_core", *args], capture_output=True, text=True, env=env, cwd=cwd)
    if p.returncode:
        raise SystemExit(f"srms {args[0]} failed ({p.returncode}): {p.stderr.strip()}")
    return p.stdout


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--shaper", nargs="+", default=["zvd", "ei"])
    ap.add_argument("--settle", type=float, default=60.0)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as d:
        data = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "srms_core", "data")
        fit = srms("calibrate", "--measured", os.path.join(data, "measured_table1.yaml"), "--fit",
                   "end_effector.length", "link1.flexural_rigidity", "link2.flexural_rigidity", "--json", cwd=d)
        with open(os.path.join(d, "fit.json"), "w") as f:
            f.write(fit)
        spread = {p["name"]: p["relative_sigma"] for p in json.loads(fit)["parameters"]}
        print(f"calibration: {', '.join(f'{k} (relative sigma {v:.3g})' for k, v in spread.items())}")
        print(f"ensemble: {args.samples} draws, --rate {RATE} of joint 1 (1-1-1 fixed, theta 90 0 0), residual "
              f"over {args.settle:g} s after the move; load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} CPUs")
        ok = True
        for kind in args.shaper:
            t = time.perf_counter()
            rep = json.loads(srms("ensemble", "--samples", str(args.samples), "--from-calibration", "fit.json",
                                  "--rate", RATE, "--shaper", kind, "--settle", str(args.settle), "--json", cwd=d))
            wall = time.perf_counter() - t
            c = rep["configurations"][0]
            s = rep["summary"]
            r = c["residual_rms_over_unshaped_nominal"]
            ok &= r["95"] <= LIMIT and s["errors"] == 0
            print(f"  {kind:<4} move {c['shaper']['move_end_s']:.1f} s (+{c['shaper']['added_time_s']:.1f} s); "
                  f"unshaped nominal residual RMS {c['unshaped_nominal']['residual_rms_m']:.4g} m, shaped nominal "
                  f"{c['nominal']['residual_rms_m']:.3g} m; members p5/p50/p95 "
                  + "/".join(f"{c['residual_rms_m']['percentiles'][p]:.3g}" for p in ("5", "50", "95"))
                  + " m = " + "/".join(f"{100 * r[p]:.3g}" for p in ("5", "50", "95"))
                  + f" % of the unshaped nominal (limit {100 * LIMIT:g} %); peak deflection p95 "
                  f"{c['peak_deflection_m']['percentiles']['95']:.4g} m (unshaped nominal "
                  f"{c['unshaped_nominal']['peak_deflection_m']:.4g} m); {s['errors']} bad")
            print(f"       {s['members_per_s']:.3g} slews/s per core ({s['computed']} members in "
                  f"{s['elapsed_s']:.1f} s; {wall:.1f} s wall with start, design and 2 nominal slews)")
        print("check p95 <= 10 %:", "passed" if ok else "FAILED")
        return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
