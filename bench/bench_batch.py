"""Benchmark: the batched exact solver (srms_core.exact.batch) against the scalar solver and
the reference FEM, same process, one BLAS thread (one core).

Prints, each with its ratio against a baseline measured in the same run:

- random configurations (lock pattern, base, angles): batched fundamentals and first
  5 modes in cases/s, the scalar solver on the same cases, the largest relative
  difference between the two and the number of scalar fallbacks;
- Table 1 (16 fundamentals): batched, scalar and the 4-element-per-link FEM;
- the first 10 modes of one case: batched against the FEM at equal accuracy (1e-8,
  Richardson 12/24/48 elements per link);
- cold start (fresh interpreters): importing numpy + scipy.linalg, a cold
  ``frequencies()`` call (scalar), and a cold batched call.

Run: ``python bench/bench_batch.py [--cases 2000] [--scalar-cases N]``.
"""
import argparse
import os
import subprocess
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "test"))
from fem_reference import fem_flexible, fem_flexible_extrapolated  # noqa: E402

from srms_core import default_model, parse_joints
from srms_core.model import paper_tables  # noqa: E402
from srms_core.exact.batch import batch_frequencies  # noqa: E402
from srms_core.model.cases import CaseSet  # noqa: E402
from srms_core.exact.eigen import frequencies  # noqa: E402


def _best(fn, repeat=3):
    best, out = np.inf, None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def random_cases(arm, n, seed=1):
    """Random lock patterns, bases and angles in [-150, 150] deg (as bench_modal.py)."""
    rng = np.random.default_rng(seed)
    return CaseSet.from_arrays(arm, locked=rng.integers(0, 2, (n, 3)).astype(bool),
                               base_name=np.where(rng.integers(0, 2, n) == 1, "free", "fixed"),
                               theta_deg=rng.uniform(-150, 150, (n, 3)))


def _goal(ok: bool) -> str:
    return "met" if ok else "NOT met"


def _random_block(arm, n, n_scalar, n_modes, goal):
    cases = random_cases(arm, n)
    t_b, res = _best(lambda: batch_frequencies(cases, n_modes))
    m = min(n, n_scalar)
    arms = [cases.arm(i) for i in range(m)]
    t0 = time.perf_counter()
    ref = np.array([frequencies(a, n_modes).omega for a in arms])
    t_s = time.perf_counter() - t0
    err = np.max(np.abs(res.omega[:m] / ref - 1))
    roots = n * n_modes
    print(f"  batched  {n / t_b:10.0f} cases/s   ({t_b * 1e3:7.1f} ms for {n}; "
          f"{res.stats['counts'] / roots:.2f} counts, {res.stats['determinants'] / roots:.2f} determinants per root)")
    print(f"  scalar   {m / t_s:10.0f} cases/s   ratio batched/scalar {(n / t_b) / (m / t_s):6.1f}")
    print(f"  max |batched / scalar - 1| = {err:.1e} over {m} cases; count check failed "
          f"(scalar fallback) in {res.n_fallback} of {n}")
    print(f"  goal >= {goal:.0e} cases/s: {_goal(n / t_b >= goal)}; within 1e-10 of the scalar solver: "
          f"{_goal(err <= 1e-10)}")


def _table1(arm):
    cases = [arm.with_configuration(locked=parse_joints(j), base=b, theta_deg=(90, 0, 0))
             for j in paper_tables.TABLE1 for b in ("free", "fixed")]
    t_b, wb = _best(lambda: batch_frequencies(cases, 1).omega[:, 0], 5)
    t_s, ws = _best(lambda: np.array([frequencies(c, 1).omega[0] for c in cases]))
    t_f, wf = _best(lambda: np.array([fem_flexible(c, 1, 4)[1][0] for c in cases]), 5)
    print("Table 1 (16 fundamentals)")
    print(f"  batched                     {t_b * 1e3:7.2f} ms  "
          f"max rel diff to scalar {np.max(np.abs(wb / ws - 1)):.1e}")
    print(f"  scalar                      {t_s * 1e3:7.2f} ms  ratio scalar/batched {t_s / t_b:6.1f}")
    print(f"  FEM 4 elements per link     {t_f * 1e3:7.2f} ms  ratio FEM/batched {t_f / t_b:6.1f}"
          f"  (its max rel error {np.max(np.abs(wf / ws - 1)):.1e})")
    print(f"  goal: no slower than the 4-element FEM: {_goal(t_b <= t_f)}")


def _ten_modes(arm):
    case = arm.with_configuration(locked=(True, False, True), base="free", theta_deg=(90, 30, 0))
    t_b, wb = _best(lambda: batch_frequencies([case], 10).omega[0], 5)
    t_s, ws = _best(lambda: frequencies(case, 10).omega)
    t_f, wf = _best(lambda: fem_flexible_extrapolated(case, 10, n_elements=12))
    print("First 10 modes, 1-0-1 free base, theta = (90, 30, 0)")
    print(f"  batched                     {t_b * 1e3:7.2f} ms  "
          f"max rel diff to scalar {np.max(np.abs(wb / ws - 1)):.1e}")
    print(f"  scalar                      {t_s * 1e3:7.2f} ms  ratio scalar/batched {t_s / t_b:6.1f}")
    print(f"  FEM Richardson 12/24/48     {t_f * 1e3:7.2f} ms  ratio FEM/batched {t_f / t_b:6.1f}"
          f"  (its max rel error {np.max(np.abs(wf / ws - 1)):.1e})")
    print(f"  goal: no slower than the FEM at 1e-8: {_goal(t_b <= t_f)}")


def _cold(code, repeat=3):
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        subprocess.run([sys.executable, "-c", code], check=True, env=os.environ.copy())
        best = min(best, time.perf_counter() - t)
    return best


def _cold_start():
    base = _cold("import numpy, scipy.linalg")
    scalar = _cold("from srms_core import frequencies, default_model; frequencies(default_model())")
    batched = _cold("from srms_core import default_model; from srms_core.exact.batch import batch_frequencies; "
                    "batch_frequencies([default_model()], 5)")
    opt = _cold("import scipy.optimize")
    print("Cold start (fresh interpreter, best of 3)")
    print(f"  import numpy, scipy.linalg  {base * 1e3:7.0f} ms")
    print(f"  import scipy.optimize       {opt * 1e3:7.0f} ms  (the scalar solver's brentq)")
    print(f"  frequencies() (scalar)      {scalar * 1e3:7.0f} ms  ratio to the imports {scalar / base:5.2f}")
    print(f"  batch_frequencies()         {batched * 1e3:7.0f} ms  ratio to the imports {batched / base:5.2f}")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=2000, help="random configurations per batch")
    ap.add_argument("--scalar-cases", type=int, default=2000, help="of those, solved by the scalar solver too")
    args = ap.parse_args(argv)
    arm = default_model()
    batch_frequencies(random_cases(arm, 50), 5)  # warm up
    print(f"Random configurations, fundamentals ({args.cases} cases)")
    _random_block(arm, args.cases, args.scalar_cases, 1, 1e4)
    print(f"Random configurations, first 5 modes ({args.cases} cases)")
    _random_block(arm, args.cases, args.scalar_cases, 5, 2e3)
    _table1(arm)
    _ten_modes(arm)
    _cold_start()


if __name__ == "__main__":
    main()
