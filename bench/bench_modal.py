"""Benchmark: exact modal analysis vs the reference FEM at equal accuracy, same process.

Prints: Table 1 (16 cases) time, first 10 modes of one case, and a batch sweep in
configurations per second; ratios are FEM time / exact time.
Run: ``python bench/bench_modal.py [--sweep N]``.
"""
import argparse
import os
import sys
import time

# one BLAS thread: the FEM's dense eigensolver otherwise spins against other load on
# these 2-core machines and its timings vary 50x between runs
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "test"))
from fem_reference import fem_flexible, fem_flexible_extrapolated  # noqa: E402

from srms_core import default_model, parse_joints
from srms_core.model import paper_tables  # noqa: E402
from srms_core.exact.eigen import frequencies  # noqa: E402


def _timed(fn, repeat=3):
    best = np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def _table1_cases(arm):
    return [arm.with_configuration(locked=parse_joints(j), base=b, theta_deg=(90, 0, 0))
            for j in paper_tables.TABLE1 for b in ("free", "fixed")]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweep", type=int, default=1000, help="configurations in the batch sweep")
    args = ap.parse_args(argv)
    arm = default_model()
    cases = _table1_cases(arm)

    t_exact, exact = _timed(lambda: [frequencies(c, 1).omega[0] for c in cases])
    exact = np.array(exact)
    # the FEM mesh that reaches 1e-8 on every fundamental: extrapolated 8/16/32
    fem = lambda: np.array([fem_flexible_extrapolated(c, 1, n_elements=8)[0] for c in cases])
    t_fem, fem_vals = _timed(fem)
    err_fem = np.max(np.abs(fem_vals / exact - 1))
    t_fem1, fem1 = _timed(lambda: np.array([fem_flexible(c, 1, 32)[1][0] for c in cases]))
    err_fem1 = np.max(np.abs(fem1 / exact - 1))
    print("Table 1 (16 fundamentals)")
    print(f"  exact (Wittrick-Williams + brentq)      {t_exact * 1e3:8.1f} ms")
    print(f"  FEM Richardson 8/16/32 el./link          {t_fem * 1e3:8.1f} ms  max rel diff {err_fem:.1e}"
          f"  ratio FEM/exact {t_fem / t_exact:6.1f}")
    print(f"  FEM single mesh 32 el./link              {t_fem1 * 1e3:8.1f} ms  max rel diff {err_fem1:.1e}"
          f"  ratio FEM/exact {t_fem1 / t_exact:6.1f}")

    case = arm.with_configuration(locked=(True, False, True), base="free", theta_deg=(90, 30, 0))
    t_e10, e10 = _timed(lambda: frequencies(case, 10).omega)
    t_f10, f10 = _timed(lambda: fem_flexible_extrapolated(case, 10, n_elements=12))
    print("First 10 modes, 1-0-1 free base, theta = (90, 30, 0)")
    print(f"  exact                                    {t_e10 * 1e3:8.1f} ms")
    print(f"  FEM Richardson 12/24/48 el./link         {t_f10 * 1e3:8.1f} ms  max rel diff "
          f"{np.max(np.abs(f10 / e10 - 1)):.1e}  ratio FEM/exact {t_f10 / t_e10:6.1f}")

    rng = np.random.default_rng(1)
    sweep = [arm.with_configuration(locked=tuple(rng.integers(0, 2, 3).astype(bool)),
                                    base=("fixed", "free")[rng.integers(0, 2)],
                                    theta_deg=tuple(rng.uniform(-150, 150, 3)))
             for _ in range(args.sweep)]
    t = time.perf_counter()
    for c in sweep:
        frequencies(c, 1)
    dt = time.perf_counter() - t
    print(f"Batch sweep: {args.sweep} random configurations (fundamental), "
          f"{args.sweep / dt:.0f} configurations/s")


if __name__ == "__main__":
    main()
