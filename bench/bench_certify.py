"""Sweep: random parameter sets over the issue-12 ranges, every result certified or flagged.

For each case (test/certify_sweep.py): frequencies and modes (4 flexible), then the
checks -- agreement of the two, count step within 1e-8, generalised mass within 1e-8,
Rayleigh quotient within 2e-8, monotonicity in the stiffnesses and masses (each scaled
by 1.3; ``--monotone all`` perturbs all ten per case, the default one random one), and
the wall time. Prints per range: cases, certified, flagged (with the reasons), unflagged
failures (must be 0), the slowest case, and times per case; exits with 1 unless there
is no unflagged failure, nothing flagged over realistic ranges, and no case over 30 s.

Run: ``python bench/bench_certify.py [--cases 500] [--ranges wide realistic] [--seed 0] [--monotone one|all]``
(the acceptance figures of issue 12: ``--cases 2000 --monotone all``).
"""
import argparse
import collections
import json
import os
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "test"))
import certify_sweep as cs  # noqa: E402


def run(kind, n, seed, monotone, out=None):
    rng = np.random.default_rng(seed)
    gen = cs.wide_case if kind == "wide" else cs.realistic_case
    names = cs.STIFFNESSES + cs.MASSES
    stats, reasons, fails, times = collections.Counter(), collections.Counter(), [], []
    slowest = (0.0, None)
    t0 = time.perf_counter()
    for i in range(n):
        values = gen(rng)
        mono = None if monotone == "all" else (names[rng.integers(len(names))],)
        r = cs.check_case(values, monotone=mono)
        times.append(r["seconds"])
        if r["seconds"] > slowest[0]:
            slowest = (r["seconds"], values)
        if r["flagged"]:
            stats["flagged"] += 1
            for w in (r["warnings"] or [r["error"]]):
                reasons[(w or "").split(":")[0].split(" = ")[0][:70]] += 1
        elif r["failed"]:
            stats["failed"] += 1
            fails.append({"case": i, "failed": r["failed"], "values": values})
            if out is not None:
                print(f"  FAILED {json.dumps(fails[-1])}", file=out, flush=True)
        else:
            stats["certified"] += 1
        if out is not None and (i + 1) % 100 == 0:
            print(f"  {kind}: {i + 1}/{n} {dict(stats)} ({time.perf_counter() - t0:.0f} s)", file=out, flush=True)
    t = np.array(times)
    print(f"{kind}: {n} cases, certified {stats['certified']}, flagged {stats['flagged']}, "
          f"unflagged failures {stats['failed']}; frequencies + modes per case: median {np.median(t):.3f} s, "
          f"p99 {np.percentile(t, 99):.2f} s, max {t.max():.2f} s; total with checks "
          f"{time.perf_counter() - t0:.0f} s")
    for reason, k in reasons.most_common(12):
        print(f"    flagged: {k:5d} x {reason}")
    for f in fails[:20]:
        print("    FAILED", json.dumps(f))
    print(f"    slowest case ({slowest[0]:.2f} s): {json.dumps(slowest[1])}")
    stats["slowest_s"] = slowest[0]
    return stats


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=500)
    ap.add_argument("--ranges", nargs="+", default=["wide", "realistic"], choices=["wide", "realistic"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--monotone", choices=["one", "all"], default="one")
    ap.add_argument("--progress", action="store_true")
    a = ap.parse_args(argv)
    bad = []
    for k, kind in enumerate(a.ranges):
        st = run(kind, a.cases, a.seed + k, a.monotone, sys.stderr if a.progress else None)
        if st["failed"]:
            bad.append(f"{kind}: {st['failed']} unflagged failures")
        if kind == "realistic" and st["flagged"]:
            bad.append(f"realistic: {st['flagged']} flagged (expected none)")
        if st["slowest_s"] > 30.0:
            bad.append(f"{kind}: a case took {st['slowest_s']:.1f} s (> 30 s)")
    print("acceptance (issue 12): " + ("; ".join(bad) if bad else "met"))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
