"""Studies that outgrow one process: chunks of a sweep as Dask tasks (optional extra
``scale``: ``pip install srms_modal_ros[scale]``, i.e. dask.distributed).

Each chunk is solved by the same pure function as in a single process
(:func:`srms_core.studies.sweep.solve_chunk`), and a case's result does not depend on the
other cases of its chunk (``test_batch.py``), so the output is identical to a
single-process run.  Results are yielded in chunk order, with a bounded number of
chunks in flight (memory stays flat however long the study).
"""
from __future__ import annotations

import os
from typing import Callable, Iterable, Iterator

__all__ = ["chunk_map", "local_cluster"]

#: Chunks in flight per worker
IN_FLIGHT = 2


def _import():
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise ValueError("--scheduler needs dask.distributed: pip install 'srms_modal_ros[scale]' "
                         "(or dask[distributed])") from None
    return distributed


def local_cluster(workers: int | None = None):
    """A local cluster of ``workers`` single-threaded worker processes (default: CPU
    count), one BLAS thread each; returns (cluster, client)."""
    distributed = _import()
    n = int(workers) if workers is not None else (os.cpu_count() or 1)
    if n < 1:
        raise ValueError(f"--workers must be an integer >= 1, got {workers!r}")
    env = {"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}
    cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                       dashboard_address=None, env=env, silence_logs=40)
    return cluster, distributed.Client(cluster)


def chunk_map(fn: Callable, jobs: Iterable[tuple], scheduler: str, workers: int | None = None) -> Iterator:
    """``fn(*job)`` for every job on Dask, yielded in job order.

    Parameters
    ----------
    fn : callable
        A module-level function (it is pickled to the workers).
    jobs : iterable of tuple
    scheduler : 'processes' or str
        'processes': a local cluster (:func:`local_cluster`, closed at the end);
        otherwise the address of a running Dask scheduler (``tcp://host:8786``),
        whose workers can import srms_core.
    workers : int, optional
        Workers of the local cluster.
    """
    distributed = _import()
    cluster = None
    if scheduler == "processes":
        cluster, client = local_cluster(workers)
    else:
        try:
            client = distributed.Client(scheduler, timeout="10s")
        except (OSError, TimeoutError, ValueError) as e:
            raise ValueError(f"--scheduler {scheduler}: cannot connect to a Dask scheduler ({e})") from None
    return _Results(client, cluster, fn, jobs)  # connected before anything is written


class _Results:
    """Iterator over the chunk results in job order; :meth:`close` shuts the client
    (and a local cluster) down, also when iteration never started or was interrupted."""

    def __init__(self, client, cluster, fn, jobs):
        self.client, self.cluster, self.fn, self.jobs = client, cluster, fn, jobs

    def __iter__(self) -> Iterator:
        client = self.client
        window = IN_FLIGHT * max(1, len(client.scheduler_info().get("workers", {})))
        pending: list = []
        it = iter(self.jobs)
        exhausted = False
        while True:
            while not exhausted and len(pending) < window:
                try:
                    job = next(it)
                except StopIteration:
                    exhausted = True
                    break
                pending.append(client.submit(self.fn, *job, pure=False))
            if not pending:
                return
            yield pending.pop(0).result()

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
            self.client = None
        if self.cluster is not None:
            self.cluster.close()
            self.cluster = None
