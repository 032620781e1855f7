"""Run a design study: batched frequencies of every row, written in chunks as they
finish, resumable, optionally on a Dask cluster (:mod:`srms_core.distributed`).

Output (``msg_docs/json.md``, "sweep"): CSV with the columns
``<study input columns>, omega_1_rad_s .. omega_K_rad_s, checked, solver, error``, or
a JSON document ``srms.sweep/1`` with one row object per line.  A row's ``checked``
is true when its completeness was proven by the Wittrick-Williams count; ``solver``
says which solver gave it (``batch``, or ``scalar`` when the batched check failed and
the scalar solver was used); a bad row has ``checked`` false, no frequencies and its
``error``.  Rerunning the same command on an existing output continues after its
last complete row (``restart=True`` starts again).
"""
from __future__ import annotations

import json
import math
import os
import time
from typing import Callable, Iterable

import numpy as np

from .params import ArmModel
from .study import Study
from .validation import MAX_MODES, integer

__all__ = ["solve_chunk", "run_sweep", "output_columns", "SCHEMA", "DEFAULT_CHUNK"]

SCHEMA = "srms.sweep/1"
#: Cases per chunk: large enough for the batched solver's throughput, small enough
#: for frequent writes (about 0.1 s of work for fundamentals)
DEFAULT_CHUNK = 2000


def output_columns(study: Study, n_modes: int) -> list:
    """Columns of the CSV output, in order."""
    return (study.echo_columns + [f"omega_{k + 1}_rad_s" for k in range(n_modes)]
            + ["checked", "solver", "error"])


def solve_chunk(base_values: dict, chunk: Study, n_modes: int, offset: int) -> dict:
    """Validate and solve the rows of one chunk (a pure function: what a Dask worker runs).

    Parameters
    ----------
    base_values : dict
        ``ArmModel.values`` of the parameter file (every column a row does not give).
    chunk : Study
    n_modes : int
    offset : int
        Number of rows before this chunk (for the row numbers in the messages).

    Returns
    -------
    dict
        ``text`` (column -> normalised input text per row), ``omega`` (m, K) [rad/s]
        (NaN for a bad row), ``checked`` (m,) bool, ``solver`` and ``error`` (m,) str.
    """
    from .batch import batch_frequencies
    base = ArmModel(base_values)
    cases, good, errors, text = chunk.cases(base, offset)
    m = len(chunk)
    omega = np.full((m, n_modes), np.nan)
    checked = np.zeros(m, dtype=bool)
    solver = [""] * m
    error = [""] * m
    if cases is not None:
        res = batch_frequencies(cases, n_modes)
        omega[good] = res.omega
        checked[good] = res.checked
        for i, fb, ok in zip(good, res.fallback, res.checked):
            solver[i] = ("scalar" if fb else "batch") if ok else ""
        for k, msg in res.stats.get("errors", {}).items():
            error[good[k]] = f"row {offset + good[k] + 1}: {msg}"
    for i, e in errors.items():
        error[i] = e
    return {"text": text, "omega": omega, "checked": checked, "solver": solver, "error": error}


# -- writers ----------------------------------------------------------------------------
def _json_value(col: str, text: str, tags):
    """JSON value of an input cell: strings for joints, base and tags that are not
    integers; numbers otherwise (a bad cell stays the string it was)."""
    if col in ("joints", "base"):
        return text
    if col in tags:
        return int(text) if text.isdigit() else text
    try:
        return float(text)
    except ValueError:
        return text


def _json_text(col: str, value, tags) -> str:
    if isinstance(value, str):
        return value
    if col in tags:
        return str(value)
    return repr(float(value))


class _CsvOut:
    def __init__(self, path, columns):
        self.path, self.columns = path, columns

    def header(self) -> str:
        import csv
        import io
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(self.columns)
        return buf.getvalue()

    def rows(self, res: dict, inputs: list, offset: int) -> str:
        import csv
        import io
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        for i in range(len(res["checked"])):
            om = ["" if math.isnan(x) else repr(float(x)) for x in res["omega"][i]]
            w.writerow([res["text"][c][i] for c in inputs] + om
                       + ["true" if res["checked"][i] else "false", res["solver"][i], res["error"][i]])
        return buf.getvalue()

    def footer(self, summary) -> str:
        return ""

    def read(self, n_inputs, n_modes):
        """(input texts, omegas) of the complete rows of an existing file; truncates a
        partial last line."""
        import csv
        with open(self.path, "r+", newline="") as f:
            data = f.read()
            if data and not data.endswith("\n"):
                cut = data.rfind("\n") + 1
                f.seek(cut)
                f.truncate()
                data = data[:cut]
        lines = list(csv.reader(data.splitlines()))
        if not lines:
            return None
        if lines[0] != self.columns:
            raise ValueError(f"output {self.path} holds other columns ({','.join(lines[0])}) than this "
                             f"study ({','.join(self.columns)}): use another output or --restart")
        rows = lines[1:]
        texts = [r[:n_inputs] for r in rows]
        omega = np.array([[float(x) if x else np.nan for x in r[n_inputs:n_inputs + n_modes]] for r in rows],
                         dtype=float).reshape(len(rows), n_modes)
        checked = np.array([r[n_inputs + n_modes] == "true" for r in rows], dtype=bool)
        return texts, omega, checked, [r[n_inputs + n_modes + 1] for r in rows]


class _JsonOut:
    def __init__(self, path, columns, inputs_doc, tags=()):
        self.path, self.columns, self.inputs_doc, self.tags = path, columns, inputs_doc, tuple(tags)

    def _head(self):
        return {"schema": SCHEMA, "inputs": self.inputs_doc, "columns": self.columns}

    def header(self) -> str:
        return json.dumps(self._head())[:-1] + ', "rows": [\n'

    def rows(self, res, inputs, offset) -> str:
        out = []
        for i in range(len(res["checked"])):
            row = {"row": offset + i + 1}
            for c in inputs:
                t = res["text"][c][i]
                row[c] = _json_value(c, t, self.tags)
            row["omega_rad_s"] = [None if math.isnan(x) else float(x) for x in res["omega"][i]]
            row["checked"] = bool(res["checked"][i])
            row["solver"] = res["solver"][i] or None
            row["error"] = res["error"][i] or None
            out.append(("," if offset + i else "") + json.dumps(row) + "\n")
        return "".join(out)

    def footer(self, summary) -> str:
        return '], "summary": ' + json.dumps(summary) + "}\n"

    def read(self, n_inputs, n_modes):
        with open(self.path, "r+") as f:
            lines = f.read().split("\n")
            if not lines or not lines[0]:
                return None
            if not lines[0].endswith('"rows": ['):
                raise ValueError(f"output {self.path} is not a srms.sweep/1 JSON file: use another output or --restart")
            head = json.loads(lines[0][:-len(', "rows": [')] + "}")
            if head != json.loads(json.dumps(self._head())):
                raise ValueError(f"output {self.path} holds another study (its inputs differ): "
                                 "use another output or --restart")
            rows, keep = [], len(lines[0]) + 1
            for ln in lines[1:]:
                if ln.startswith("]"):
                    break
                try:
                    rows.append(json.loads(ln.lstrip(",")))
                except json.JSONDecodeError:
                    break  # a partial last line
                keep += len(ln) + 1
            f.seek(keep)
            f.truncate()
        cols = self.columns[:n_inputs]
        texts = [[_json_text(c, r[c], self.tags) for c in cols] for r in rows]
        omega = np.array([[np.nan if x is None else x for x in r["omega_rad_s"]] for r in rows],
                         dtype=float).reshape(len(rows), n_modes)
        return texts, omega, np.array([r["checked"] for r in rows], dtype=bool), [r["solver"] or "" for r in rows]


def _writer(path, columns, inputs_doc, tags=()):
    path = str(path)
    if path.endswith(".csv"):
        return _CsvOut(path, columns)
    if path.endswith(".json"):
        return _JsonOut(path, columns, inputs_doc, tags)
    raise ValueError(f"--output must end in .csv or .json, got {path!r}")


# -- the run ------------------------------------------------------------------------------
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
        None: this process.  See :func:`srms_core.distributed.chunk_map`.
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
    n = len(study)
    if n < 1:
        raise ValueError("the study has no rows")
    inputs = study.echo_columns
    columns = output_columns(study, n_modes)
    doc = dict(inputs_doc or {}, n_modes=n_modes, rows=n, params=base.to_nested())
    writer = _writer(output, columns, doc, study.tags) if output is not None else _CsvOut(None, columns)
    summary = {"rows": n, "computed": 0, "resumed": 0, "errors": 0, "fallback": 0,
               "scheduler": scheduler or "none", "workers": workers, "chunk_size": int(chunk_size)}
    first_errors: list = []
    start = 0
    t0 = time.perf_counter()
    if output is not None and os.path.exists(output) and not restart:
        old = writer.read(len(inputs), n_modes)
        if old is not None:
            start = _check_resume(old, study, base, inputs, output, chunk_size)
            texts, omega, checked, solver = old
            summary["resumed"] = start
            summary["errors"] += int(np.count_nonzero(~checked))
            summary["fallback"] += sum(s == "scalar" for s in solver)
            if on_chunk is not None and start:
                on_chunk(0, {"omega": omega, "checked": checked, "solver": solver})
    if start >= n and isinstance(writer, _CsvOut):  # nothing left (a JSON file gets its summary again)
        summary.update(elapsed_s=0.0, rows_per_s=None, first_errors=[])
        return summary
    jobs = [(base.values, study.slice(a, min(a + chunk_size, n)), n_modes, a) for a in range(start, n, chunk_size)]
    if scheduler is None:
        results = _local_map(solve_chunk, jobs)
    else:  # connects (or starts the local cluster) before any output is touched
        from .distributed import chunk_map
        results = chunk_map(solve_chunk, jobs, scheduler, workers)
    f = stream
    if output is not None:
        try:
            f = open(output, "a" if start else "w", newline="")
        except OSError as e:
            if hasattr(results, "close"):
                results.close()
            raise ValueError(f"cannot write {output}: {e.strerror}") from None
    try:
        if start == 0 and f is not None:
            f.write(writer.header())
        done = start
        for (_, chunk, _, a), res in zip(jobs, results):
            if f is not None:
                f.write(writer.rows(res, inputs, a))
                f.flush()
            m = len(chunk)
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
            f.write(writer.footer({k: v for k, v in summary.items() if k != "first_errors"}))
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


# -- command line ---------------------------------------------------------------------------
def add_arguments(p) -> None:
    """The ``sweep`` subcommand's options (argparse)."""
    src = p.add_argument_group("cases (one of)")
    src.add_argument("--study", metavar="FILE.csv|FILE.yaml", help="one row per case (columns: msg_docs/json.md) (default: none)")
    src.add_argument("--grid", action="append", metavar="NAME=VALUES",
                     help="a grid axis: START:STOP:COUNT, a comma list, or 'all' for joints/base; repeat for "
                          "the product (the first varies slowest) (default: none)")
    src.add_argument("--random", type=int, metavar="N", help="N random configurations (brakes, base, angles) (default: none)")
    p.add_argument("--seed", type=int, default=0, help="seed of --random and --samples (default: %(default)s)")
    p.add_argument("--params", metavar="FILE", help="parameter YAML for every column a case does not give (default: shipped data set)")
    p.add_argument("--modes", type=int, default=1, metavar="K", help="flexible frequencies per case (default: %(default)s)")
    p.add_argument("--output", metavar="FILE.csv|FILE.json|-",
                   help="written in chunks as they finish; an existing output of the same study is continued; "
                        "- = the rows on stdout (default: stdout)")
    p.add_argument("--restart", action="store_true", help="discard an existing --output instead of continuing it (default: continue)")
    p.add_argument("--chunk-size", type=int, default=DEFAULT_CHUNK, metavar="M", help="cases per chunk (default: %(default)s)")
    p.add_argument("--scheduler", metavar="processes|ADDRESS",
                   help="Dask: a local cluster of worker processes, or a running scheduler (tcp://host:8786); "
                        "needs the extra 'scale' (default: this process)")
    p.add_argument("--workers", type=int, metavar="W", help="workers of --scheduler processes (default: CPUs)")
    u = p.add_argument_group("uncertainty propagation")
    u.add_argument("--samples", type=int, metavar="N", help="draws of the fitted parameters per configuration (default: none)")
    u.add_argument("--from-calibration", metavar="FIT.json",
                   help="the report of `calibrate --json` (fitted values, sigma, correlation) (default: none)")
    u.add_argument("--scaled-sigma", action="store_true", help="draw with sigma_scaled (inflated by the misfit) (default: sigma)")
    u.add_argument("--percentiles", type=float, nargs="+", default=[5.0, 50.0, 95.0], metavar="P",
                   help="percentiles of each distribution (default: %(default)s)")
    u.add_argument("--figure", metavar="FILE.png", help="plot of the distributions (matplotlib) (default: none)")
    p.add_argument("--json", action="store_true", help="print JSON (the rows, or the summary with --output) (default: text/CSV)")


def _configs(args, required: bool) -> Study | None:
    from .study import grid_study, load_study, random_study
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


def cli(args, progress=None):
    """``python -m srms_core sweep``: returns the dict or text to print, or None when
    the rows went to stdout.  Ctrl-C exits with 130 and one line: the rows written so
    far stay, and the same command continues after them."""
    import sys
    try:
        return _cli(args, progress)
    except KeyboardInterrupt:
        sys.stderr.write("\nsrms sweep: interrupted; run the same command again to continue after the last "
                         "complete row\n")
        raise SystemExit(130)


def _cli(args, progress):
    import sys
    from .params import load_params
    if args.output == "-":  # as every command's --output -: stdout
        args.output = None
    if args.samples is not None or args.from_calibration is not None:
        return _cli_uncertainty(args, progress)
    for opt in ("figure",):
        if getattr(args, opt) is not None:
            raise ValueError(f"--{opt} needs --samples and --from-calibration")
    study = _configs(args, required=True)
    base = load_params(args.params)
    doc = {"source": _source(args), "params_file": args.params}
    if args.output is None:
        fmt = "json" if args.json else "csv"
        summary = run_sweep_to_stream(study, base, args.modes, fmt, sys.stdout, args.chunk_size,
                                      args.scheduler, args.workers, doc)
        _report_errors(summary)
        return None
    summary = run_sweep(study, base, args.modes, args.output, args.chunk_size, args.scheduler, args.workers,
                        args.restart, progress, inputs_doc=doc)
    _report_errors(summary)
    if args.json:
        return {"schema": "srms.sweep_summary/1", "output": str(args.output), **summary}
    rate = f", {summary['rows_per_s']:.0f} rows/s" if summary.get("rows_per_s") else ""
    return (f"wrote {args.output}: {summary['rows']} rows ({summary['resumed']} from an earlier run, "
            f"{summary['computed']} computed in {summary['elapsed_s']:.2f} s{rate}); {summary['errors']} bad rows, "
            f"{summary['fallback']} by the scalar fallback")


def run_sweep_to_stream(study, base, n_modes, fmt, stream, chunk_size=DEFAULT_CHUNK, scheduler=None,
                        workers=None, inputs_doc=None) -> dict:
    """:func:`run_sweep` writing CSV or the JSON document to an open text stream."""
    import tempfile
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


def _report_errors(summary) -> None:
    import sys
    if summary["errors"]:
        sys.stderr.write(f"srms sweep: {summary['errors']} bad row(s), not computed (their errors are in the "
                         f"output's error column):\n")
        for e in summary.get("first_errors", []):
            sys.stderr.write(f"  {e}\n")
        more = summary["errors"] - len(summary.get("first_errors", []))
        if more > 0:
            sys.stderr.write(f"  ... and {more} more\n")


def _cli_uncertainty(args, progress):
    from .study import CONFIG_COLUMNS as cfg_cols
    from .uncertainty import load_calibration, run_uncertainty, uncertainty_text
    if args.samples is None or args.from_calibration is None:
        raise ValueError("uncertainty propagation needs both --samples N and --from-calibration FIT.json")
    if args.params is not None:
        raise ValueError("--from-calibration carries the fitted parameter set: drop --params")
    dist = load_calibration(args.from_calibration, args.scaled_sigma)
    configs = _configs(args, required=False)
    if configs is None:  # the calibrated parameter file's own configuration
        a = dist.arm
        configs = Study(list(cfg_cols), {"joints": np.array([a.joints_label], dtype=object),
                                         "base": np.array([a.base], dtype=object),
                                         **{f"theta{k + 1}_deg": np.array([a.theta_deg[k]], dtype=object)
                                            for k in range(3)}})
    rep = run_uncertainty(configs, dist, args.samples, args.modes, args.seed, args.percentiles, args.output,
                          args.figure, source=str(args.from_calibration), chunk_size=args.chunk_size,
                          scheduler=args.scheduler, workers=args.workers, restart=args.restart, progress=progress)
    _report_errors(rep["summary"])
    return rep if args.json else uncertainty_text(rep)
