"""Run a design study: batched frequencies of every row, written in chunks as they
finish, resumable, optionally on a Dask cluster (:mod:`srms_core.studies.dask_chunks`).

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

import numpy as np

from ..exact.batch import batch_frequencies
from ..model.arm import ArmModel
from .study_sources import Study

__all__ = ["solve_chunk", "output_columns", "SCHEMA", "DEFAULT_CHUNK"]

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

    Example: the two lowest frequencies [rad/s] of the default arm with the elbow at 0 and
    90 deg::

        >>> from srms_core import default_model
        >>> from srms_core.studies.study_sources import grid_study
        >>> res = solve_chunk(default_model().values, grid_study(["theta2_deg=0,90"]), 2, 0)
        >>> res["omega"].round(4).tolist(), res["checked"].tolist(), res["solver"]
        ([[0.1708, 1.0221], [0.1967, 0.8574]], [True, True], ['batch', 'batch'])
    """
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
