"""Running a design study: every row solved in chunks (:func:`srms_core.studies.sweep.solve_chunk`),
written as they finish, resumable, optionally on a Dask cluster
(:mod:`srms_core.studies.dask_chunks`); and ``python -m srms_core sweep`` (:func:`sweep_cli`),
which also runs the uncertainty propagation of :mod:`srms_core.api.uncertainty`.

Output (``msg_docs/json.md``, "sweep"; :mod:`srms_core.api.sweep_output`): CSV with the
columns ``<study input columns>, omega_1_rad_s .. omega_K_rad_s, checked, solver, error``,
or a JSON document ``srms.sweep/1``.  Rerunning the same command on an existing output
continues after its last complete row (``restart=True`` starts again).
"""
from __future__ import annotations

import os
import sys
import tempfile
import time
from typing import Callable, Iterable

import numpy as np

from ..model.arm import ArmModel, load_params
from ..model.validation import MAX_MODES, integer
from ..studies.dask_chunks import chunk_map
from ..studies.study_sources import Study, grid_study, load_study, random_study
from ..studies.sweep import DEFAULT_CHUNK, output_columns, solve_chunk
from .sweep_output import CsvOutput, ResumeRecord, inputs_digest, lock_output, output_writer

__all__ = ["run_sweep", "run_sweep_to_stream", "sweep_cli", "study_of_args", "report_errors", "EXIT_BAD_ROWS"]

#: Exit status of a sweep that wrote every row but some rows failed (their errors are in
#: the output's error column and on stderr); 0 when every row was computed, 2 for bad input
EXIT_BAD_ROWS = 3


def _local_map(fn, jobs: Iterable):
    for args in jobs:
        yield fn(*args)


def run_sweep(study: Study, base: ArmModel, n_modes: int = 1, output=None, chunk_size: int = DEFAULT_CHUNK,
              scheduler: str | None = None, workers: int | None = None, restart: bool = False,
              progress: Callable | None = None, on_chunk: Callable | None = None,
              inputs_doc: dict | None = None, stream=None) -> dict:
    """Solve every row of ``study`` in chunks and write them as they finish.

    Parameters
    ----------
    study : Study
    base : ArmModel
        Values of the columns the study does not give.
    n_modes : int
        Flexible frequencies per row, 1..200.
    output : path, optional
        ``.csv`` or ``.json``; an existing file of the same study is continued.
    chunk_size : int
        Rows per chunk (per Dask task), >= 1.
    scheduler : None, 'processes' or a Dask scheduler address
        None: this process.  See :func:`srms_core.studies.dask_chunks.chunk_map`.
    workers : int, optional
        Local Dask workers for ``'processes'`` (default: CPU count).
    restart : bool
        Discard an existing output instead of continuing it.
    progress : callable(fraction), optional
    on_chunk : callable(offset, result dict), optional
        Called for every chunk in row order (also for the rows an earlier run wrote,
        with ``omega``, ``checked`` and ``solver`` read back).
    inputs_doc : dict, optional
        The ``inputs`` echoed by the JSON output.
    stream : file, optional
        Without ``output``, write the CSV rows here as they finish.

    Returns
    -------
    dict
        Summary: ``rows``, ``computed``, ``resumed``, ``errors`` (bad rows),
        ``fallback`` (rows the scalar solver gave), ``elapsed_s``, ``rows_per_s``,
        ``scheduler``, ``workers``, ``chunk_size``, ``first_errors`` (up to 20 messages).
    """
    n_modes = integer("n_modes", n_modes, 1, MAX_MODES)
    chunk_size = integer("chunk_size", chunk_size, 1)
    if len(study) < 1:
        raise ValueError("the study has no rows")
    if output is None:
        return _run(study, base, n_modes, None, chunk_size, scheduler, workers, restart, progress, on_chunk,
                    inputs_doc, stream)
    output = str(output)
    output_writer(output, [], {})  # the suffix checked before the lock file is made
    lock = lock_output(output)  # held until the end: a second sweep on this output is refused
    try:
        return _run(study, base, n_modes, output, chunk_size, scheduler, workers, restart, progress, on_chunk,
                    inputs_doc, stream)
    finally:
        lock.close()


def _run(study, base, n_modes, output, chunk_size, scheduler, workers, restart, progress, on_chunk,
         inputs_doc, stream) -> dict:
    n = len(study)
    inputs = study.echo_columns
    columns = output_columns(study, n_modes)
    doc = dict(inputs_doc or {}, n_modes=n_modes, rows=n, params=base.to_nested())
    writer = output_writer(output, columns, doc, study.tags) if output is not None else CsvOutput(None, columns)
    summary = {"rows": n, "computed": 0, "resumed": 0, "errors": 0, "fallback": 0,
               "scheduler": scheduler or "none", "workers": workers, "chunk_size": int(chunk_size)}
    first_errors: list = []
    start = 0
    t0 = time.perf_counter()
    record = None
    if output is not None:
        fmt = "csv" if isinstance(writer, CsvOutput) else "json"
        record = ResumeRecord(output, inputs_digest(fmt, columns, n_modes, base.to_nested(), study))
        if os.path.exists(output) and os.path.getsize(output) and not restart:
            held = record.resume()  # refuses other inputs or a changed file; cuts back to the record
            old = writer.read(len(inputs), n_modes) if held else None
            if old is not None:
                if len(old[0]) != held:
                    raise ValueError(f"output {output} holds {len(old[0])} complete rows, its record "
                                     f"{record.path} {held}: use another output or --restart")
                start = _check_resume(old, study, base, inputs, output, chunk_size)
                texts, omega, checked, solver = old
                summary["resumed"] = start
                summary["errors"] += int(np.count_nonzero(~checked))
                summary["fallback"] += sum(s == "scalar" for s in solver)
                if on_chunk is not None and start:
                    on_chunk(0, {"omega": omega, "checked": checked, "solver": solver})
        if not start:
            record.start()
    if start >= n and isinstance(writer, CsvOutput):  # nothing left (a JSON file gets its summary again)
        summary.update(elapsed_s=0.0, rows_per_s=None, first_errors=[])
        return summary
    values = dict(base.values)  # plain, picklable for the Dask workers
    jobs = [(values, study.slice(a, min(a + chunk_size, n)), n_modes, a) for a in range(start, n, chunk_size)]
    if scheduler is None:
        results = _local_map(solve_chunk, jobs)
    else:  # connects (or starts the local cluster) before any output is touched
        results = chunk_map(solve_chunk, jobs, scheduler, workers)
    f = stream
    if output is not None:
        try:
            f = open(output, "a" if start else "w", newline="", encoding="utf-8")
        except OSError as e:
            if hasattr(results, "close"):
                results.close()
            raise ValueError(f"cannot write {output}: {e.strerror}") from None

    def write(text, rows=0):
        f.write(text)
        f.flush()
        if record is not None:
            record.append(text, rows)
    try:
        if start == 0 and f is not None:
            write(writer.header())
        done = start
        for (_, chunk, _, a), res in zip(jobs, results):
            m = len(chunk)
            if f is not None:
                write(writer.rows(res, inputs, a), m)
            bad = [e for e, ok in zip(res["error"], res["checked"]) if not ok]
            summary["errors"] += len(bad)
            first_errors += bad[:max(0, 20 - len(first_errors))]
            summary["fallback"] += sum(s == "scalar" for s in res["solver"])
            summary["computed"] += m
            done += m
            if on_chunk is not None:
                on_chunk(a, res)
            if progress is not None:
                progress(done / n)
        elapsed = time.perf_counter() - t0
        summary.update(elapsed_s=elapsed, rows_per_s=summary["computed"] / elapsed if elapsed > 0 else None,
                       first_errors=first_errors)
        if f is not None:
            f.write(writer.footer({k: v for k, v in summary.items() if k != "first_errors"}))  # not recorded
    finally:
        if hasattr(results, "close"):
            results.close()  # a Dask cluster is shut down also on Ctrl-C
        if output is not None:
            f.close()
    return summary


def _check_resume(old, study, base, inputs, output, chunk_size) -> int:
    """Rows already written; ValueError when they are not the first rows of this study."""
    texts = old[0]
    k = len(texts)
    if k > len(study):
        raise ValueError(f"output {output} holds {k} rows, more than this study's {len(study)}: "
                         "use another output or --restart")
    for a in range(0, k, max(chunk_size, 1000)):
        part = study.slice(a, min(a + max(chunk_size, 1000), k))
        _, _, _, text = part.cases(base, a)
        for i in range(len(part)):
            want = [text[c][i] for c in inputs]
            if texts[a + i] != want:
                raise ValueError(f"output {output} row {a + i + 1} ({','.join(texts[a + i])}) is not this "
                                 f"study's ({','.join(want)}): use another output or --restart")
    return k



def study_of_args(args, required: bool) -> Study | None:
    """The cases of ``--study``, ``--grid`` or ``--random`` (None: none given and not required)."""
    given = [n for n, v in (("--study", args.study), ("--grid", args.grid), ("--random", args.random))
             if v is not None]
    if len(given) > 1:
        raise ValueError(f"give one of --study, --grid, --random, not {' and '.join(given)}")
    if not given:
        if required:
            raise ValueError("no cases: give --study FILE, --grid NAME=VALUES or --random N")
        return None
    if args.study is not None:
        return load_study(args.study)
    if args.grid is not None:
        return grid_study(args.grid)
    return random_study(args.random, args.seed)


def sweep_cli(args, progress=None):
    """``python -m srms_core sweep`` without ``--samples``: returns the dict or text to print,
    or None when the rows went to stdout (``--output`` None)."""
    for opt in ("figure",):
        if getattr(args, opt) is not None:
            raise ValueError(f"--{opt} needs --samples and --from-calibration")
    study = study_of_args(args, required=True)
    base = load_params(args.params)
    doc = {"source": _source(args), "params_file": args.params}
    if args.output is None:
        fmt = "json" if args.json else "csv"
        summary = run_sweep_to_stream(study, base, args.modes, fmt, sys.stdout, args.chunk_size,
                                      args.scheduler, args.workers, doc)
        args.exit_status = report_errors(summary)
        return None
    summary = run_sweep(study, base, args.modes, args.output, args.chunk_size, args.scheduler, args.workers,
                        args.restart, progress, inputs_doc=doc)
    args.exit_status = report_errors(summary)
    if args.json:
        return {"schema": "srms.sweep_summary/1", "output": str(args.output), **summary}
    rate = f", {summary['rows_per_s']:.0f} rows/s" if summary.get("rows_per_s") else ""
    return (f"wrote {args.output}: {summary['rows']} rows ({summary['resumed']} from an earlier run, "
            f"{summary['computed']} computed in {summary['elapsed_s']:.2f} s{rate}); {summary['errors']} bad rows, "
            f"{summary['fallback']} by the scalar fallback")


def run_sweep_to_stream(study, base, n_modes, fmt, stream, chunk_size=DEFAULT_CHUNK, scheduler=None,
                        workers=None, inputs_doc=None) -> dict:
    """:func:`run_sweep` writing CSV or the JSON document to an open text stream."""
    if fmt == "csv":
        return run_sweep(study, base, n_modes, None, chunk_size, scheduler, workers, stream=stream,
                         inputs_doc=inputs_doc)
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "sweep.json")
        summary = run_sweep(study, base, n_modes, path, chunk_size, scheduler, workers, inputs_doc=inputs_doc)
        with open(path) as f:
            stream.write(f.read())
    return summary


def _source(args) -> dict:
    if args.study is not None:
        return {"study": str(args.study)}
    if args.grid is not None:
        return {"grid": list(args.grid)}
    if args.random is not None:
        return {"random": args.random, "seed": args.seed}
    return {"configuration": "params"}


def report_errors(summary) -> int:
    """The bad rows on stderr (up to 20 messages); the exit status: :data:`EXIT_BAD_ROWS`
    when there are any, else 0."""
    if summary["errors"]:
        sys.stderr.write(f"srms sweep: {summary['errors']} of {summary['rows']} row(s) bad, not computed (their "
                         f"errors are in the output's error column; exit status {EXIT_BAD_ROWS}):\n")
        for e in summary.get("first_errors", []):
            sys.stderr.write(f"  {e}\n")
        more = summary["errors"] - len(summary.get("first_errors", []))
        if more > 0:
            sys.stderr.write(f"  ... and {more} more\n")
        return EXIT_BAD_ROWS
    return 0
