"""Benchmark: a sweep study end to end (validation, batched solve, CSV writing) in this
process, and on a local Dask cluster of 1 and 2 worker processes, same study, same run.

Prints rows/s of each (the cluster is started before the clock, its start time shown
apart), the ratios to the single-process run and between 2 and 1 workers (on a 2-core
machine, where the client, the scheduler and other work share the cores, 2 workers can
reach at most 2x), and whether every output file is identical to the single-process one.
Run: ``python bench/bench_sweep.py [--rows 40000] [--modes 1]``.
"""
import argparse
import os
import tempfile
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from srms_core import default_model  # noqa: E402
from srms_core.studies.dask_chunks import local_cluster  # noqa: E402
from srms_core.studies.study_sources import random_study  # noqa: E402
from srms_core.api.sweep import run_sweep  # noqa: E402


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rows", type=int, default=40000)
    ap.add_argument("--modes", type=int, default=1)
    ap.add_argument("--chunk-size", type=int, default=2000)
    args = ap.parse_args(argv)
    arm = default_model()
    study = random_study(args.rows, seed=11)
    with tempfile.TemporaryDirectory() as d:
        ref = os.path.join(d, "single.csv")
        t = time.perf_counter()
        run_sweep(study, arm, args.modes, ref, chunk_size=args.chunk_size)
        t_single = time.perf_counter() - t
        print(f"Sweep of {args.rows} random configurations, {args.modes} mode(s), chunks of {args.chunk_size}")
        print(f"  single process        {args.rows / t_single:9.0f} rows/s  ({t_single:6.2f} s)")
        times = {}
        for w in (1, 2):
            out = os.path.join(d, f"dask{w}.csv")
            t = time.perf_counter()
            cluster, client = local_cluster(w)
            t_start = time.perf_counter() - t
            try:
                t = time.perf_counter()
                run_sweep(study, arm, args.modes, out, chunk_size=args.chunk_size, scheduler=cluster.scheduler_address)
                times[w] = time.perf_counter() - t
            finally:
                client.close()
                cluster.close()
            with open(ref) as a, open(out) as b:
                same = a.read() == b.read()
            print(f"  Dask, {w} worker(s)      {args.rows / times[w]:9.0f} rows/s  ({times[w]:6.2f} s, plus "
                  f"{t_start:.1f} s to start the cluster)  ratio to single {t_single / times[w]:5.2f}  "
                  f"identical output: {same}")
        print(f"  scaling 2 / 1 workers {times[1] / times[2]:9.2f}")


if __name__ == "__main__":
    main()
