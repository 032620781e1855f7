"""Brake switches create no energy: the issue's 1000 random switch sequences (issue 19,
item 3), the long counterpart of test/test_brake_energy.py (which runs 48 short ones).

Each sequence (test/brake_sequences.py, seeded 0..N-1): fixed or free base, at rest or
vibrating in a low mode, 0.1-60 s, switches 1 ms to 1 s apart toggling random subsets of
the brakes, with or without small constant drive torques whose work is counted exactly.
Checked: no switch adds more than 1e-9 of the scale, and E <= E0 + W over the whole run
within 1e-9 of the scale (the issue's bound; the simulator's energy ledger removes the energy
its steps create: srms_core/sim/energy_ledger.py; without it 5 sequences gained 2.2e-5 to
1.6e-4, reported here as "drift").  Not run by CI (about half an hour on one core); run:
``python bench/bench_brake_energy.py [--n 1000] [--start 0] [--max-duration 60]``.
"""
from __future__ import annotations

import argparse
import os
import sys
import time

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "test"))
import brake_sequences  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--start", type=int, default=0)
    ap.add_argument("--max-duration", type=float, default=60.0)
    args = ap.parse_args(argv)
    worst_jump, worst_run, failures, drift, t0 = -float("inf"), -float("inf"), [], [], time.time()
    for seed in range(args.start, args.start + args.n):
        t1 = time.time()
        r = brake_sequences.run(brake_sequences.draw(seed, args.max_duration))
        worst_jump, worst_run = max(worst_jump, r["switch_excess"]), max(worst_run, r["excess"])
        bad = r["switch_excess"] > brake_sequences.TOLERANCE
        if bad:
            failures.append(seed)
        if r["excess"] > brake_sequences.RUN_TOLERANCE:
            drift.append(seed)
            bad = True
        print(f"seed {seed:4d} {r['base']:5s} {r['switches']:4d} switches {r['steps']:7d} steps "
              f"E0 {r['E0']:9.3g} W {r['W']:10.3g} E {r['E']:9.3g} switch {r['switch_excess']:10.3g} "
              f"run {r['excess']:10.3g} removed {r['removed']:9.2g} {time.time() - t1:6.1f} s{'  FAIL' if bad else ''}",
              flush=True)
    print(f"{args.n} sequences in {time.time() - t0:.0f} s: largest gain across a switch {worst_jump:.3g}, "
          f"largest run excess {worst_run:.3g} of the scale; switch failures {failures or 'none'}; "
          f"integration drift above {brake_sequences.RUN_TOLERANCE:g}: {drift or 'none'}")
    return 1 if failures or drift else 0


if __name__ == "__main__":
    sys.exit(main())
