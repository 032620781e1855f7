"""Design studies: many configurations from a study file, a grid or random draws.

A :class:`~srms_core.studies.study_table.Study` is a table: one row per case, one column per
input (the columns and the per-row validation: :mod:`srms_core.studies.study_table`).  Here
the sources of a study: a study file (CSV or YAML, :func:`load_study`), the product of
``--grid`` axes (:func:`grid_study`), random configurations (:func:`random_study`), and
every configuration with every parameter draw of an uncertainty study
(:func:`product_study`).  A bad value in a file becomes a row error (the other rows are
computed); a bad grid or count is a ValueError naming the option.
"""
from __future__ import annotations

import csv
import io
import itertools
import math
from typing import Mapping, Sequence

import numpy as np

from ..model.arm import BASES, format_joints, read_yaml
from ..model.validation import integer
from ..model.yaml_reader import read_bounded_text
from .study_table import (
    CONFIG_COLUMNS,
    JOINT_PATTERNS,
    MISSING,
    Study,
    column_spec,
    column_spec_ok,
    ordered_columns,
    parse_column,
)

__all__ = ["Study", "CONFIG_COLUMNS", "column_spec", "load_study", "grid_study", "random_study",
           "product_study", "parse_grid", "JOINT_PATTERNS", "STUDY_LIMITS", "check_rows"]

#: Bounds of a study, checked before anything of that size is allocated: the bytes of a
#: study file, the rows of any study (file, grid, random, configurations x draws), the
#: characters of one CSV field.  1e6 rows of fundamentals take about a minute.
STUDY_LIMITS = {"bytes": 64 * 1024 * 1024, "rows": 1_000_000, "field": 1024}

#: Ranges of random studies [deg]
RANDOM_THETA_DEG = ((-180.0, 180.0), (-150.0, 150.0), (-150.0, 150.0))


def check_rows(n: int, what: str) -> None:
    """ValueError when a study of ``n`` rows (``what``: how they come about) is above
    :data:`STUDY_LIMITS`; checked before the rows are made."""
    if n > STUDY_LIMITS["rows"]:
        raise ValueError(f"{what} = {n} rows, above the study limit of {STUDY_LIMITS['rows']}: split the study")


def load_study(path) -> Study:
    """A study file: CSV (header row of column names; lines starting with ``#`` skipped)
    or YAML (a list of mappings, or ``{cases: [...]}``), one row per case.

    Raises
    ------
    ValueError
        Unreadable file, no rows, or an unknown column (a CSV header, naming it and the
        allowed names).  Bad values are not raised here: they become row errors.
    """
    path = str(path)
    if path.endswith((".yaml", ".yml")):
        return _yaml_study(read_yaml(path, "study file"), path)
    buf = io.StringIO(read_bounded_text(path, "study file", STUDY_LIMITS["bytes"], "CSV"))
    reader = csv.reader(ln for ln in buf if ln.strip() and not ln.lstrip().startswith("#"))
    try:
        header = [h.strip() for h in next(reader)]
    except StopIteration:
        raise ValueError(f"study file {path}: empty (expected a header row of column names)") from None
    except csv.Error as e:  # e.g. a field beyond csv's own limit
        raise ValueError(f"study file {path}: header: not valid CSV ({e})") from None
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise ValueError(f"study file {path}: column(s) {dup} given twice")
    try:
        columns = ordered_columns(header)
    except ValueError as e:
        raise ValueError(f"study file {path}: {e}") from None
    cols, errors, n = [[] for _ in header], {}, 0
    field = STUDY_LIMITS["field"]
    try:
        for i, rec in enumerate(reader):
            if i >= STUDY_LIMITS["rows"]:
                raise ValueError(f"study file {path}: more than {STUDY_LIMITS['rows']} rows: split the study")
            if len(rec) != len(header):
                errors[i] = f"{len(rec)} fields, the header has {len(header)}"
                rec = (rec + [""] * len(header))[:len(header)]
            for col, c in zip(cols, rec):
                if len(c) > field:
                    raise ValueError(f"study file {path}: row {i + 1}: a field longer than {field} characters")
                col.append(c)
            n += 1
    except csv.Error as e:  # e.g. a field beyond csv's own limit
        raise ValueError(f"study file {path}: row {n + 1}: not valid CSV ({e})") from None
    del buf
    if not n:
        raise ValueError(f"study file {path}: no rows after the header")
    data = {}
    for h, col in zip(header, cols):
        data[h] = np.array(col, dtype=object)
        col.clear()
    return Study(columns, data, (), errors)


def _yaml_study(doc, source) -> Study:
    if isinstance(doc, Mapping) and set(doc) == {"cases"}:
        doc = doc["cases"]
    if not isinstance(doc, list) or not doc:
        raise ValueError(f"study file {source}: expected a non-empty list of cases (mappings), "
                         "or {cases: [...]}")
    columns, errors, rows = [], {}, []
    for i, row in enumerate(doc):
        flat = {}
        if not isinstance(row, Mapping):
            errors[i] = f"expected a mapping of column: value, got {row!r}"
        else:
            for k, v in row.items():
                k = str(k)
                if isinstance(v, (list, tuple)) and column_spec_ok(k + "[0]"):
                    for j, x in enumerate(v):  # a whole 3-vector: its elements
                        flat[f"{k}[{j}]"] = x
                    if len(v) != 3:
                        errors[i] = f"column {k}: 3 values expected, got {len(v)}"
                    continue
                try:
                    column_spec(k)
                except ValueError as e:
                    errors[i] = str(e)
                    continue
                flat[k] = v
        for k in flat:
            if k not in columns:
                columns.append(k)
        rows.append(flat)
    if not columns:  # no row gives a value: a study of no rows, not one of bad rows
        first = min(errors) if errors else 0
        raise ValueError(f"study file {source}: no case gives a column (row {first + 1}: "
                         f"{errors.get(first, 'no values')[:200]})")
    data = {c: np.array([r.get(c, MISSING) for r in rows], dtype=object) for c in columns}
    return Study(ordered_columns(columns), data, (), errors)



def _grid_values(name: str, spec: str) -> list:
    spec = spec.strip()
    if name == "joints":
        return list(JOINT_PATTERNS) if spec == "all" else [s.strip() for s in spec.split(",")]
    if name == "base":
        return list(BASES) if spec == "all" else [s.strip() for s in spec.split(",")]
    parts = spec.split(":")
    try:
        if len(parts) == 3:
            a, b, c = float(parts[0]), float(parts[1]), parts[2]
            if not c.strip().isdigit() or int(c) < 1:
                raise ValueError
            if int(c) > STUDY_LIMITS["rows"]:
                raise ValueError(f"--grid {name}={spec}: COUNT above the study limit of {STUDY_LIMITS['rows']} rows")
            return [float(x) for x in np.linspace(a, b, int(c))]
        if len(parts) == 1:
            return [float(x) for x in spec.split(",")]
    except ValueError as e:
        if str(e).startswith("--grid"):
            raise
    raise ValueError(f"--grid {name}={spec}: expected START:STOP:COUNT (COUNT an integer >= 1, "
                     "both ends included) or a comma-separated list of numbers")


def parse_grid(items: Sequence[str]) -> list[tuple[str, list]]:
    """``['theta2_deg=-90:90:181', 'joints=all']`` -> [(column, values), ...]; values are
    checked here (ValueError naming the option) so a grid has no bad rows."""
    out, seen = [], set()
    for item in items:
        if "=" not in item:
            raise ValueError(f"--grid {item}: expected NAME=VALUES, e.g. theta2_deg=-90:90:181 or joints=all")
        name, spec = (s.strip() for s in item.split("=", 1))
        column_spec(name)
        if name in seen:
            raise ValueError(f"--grid {name} given twice")
        seen.add(name)
        vals = _grid_values(name, spec)
        _, bad, _ = parse_column(name, np.array(vals, dtype=object))
        for v, b in zip(vals, bad):
            if b:
                raise ValueError(f"--grid {name}={spec}: {b}")
        out.append((name, vals))
        rows = math.prod(len(v) for _, v in out)
        if rows > STUDY_LIMITS["rows"]:
            raise ValueError(f"--grid: {' x '.join(str(len(v)) for _, v in out)} = {rows} rows, above the study "
                             f"limit of {STUDY_LIMITS['rows']}: split the study")
    if not out:
        raise ValueError("no --grid given")
    return out


def grid_study(items: Sequence[str]) -> Study:
    """Cartesian product of ``--grid`` options; the first varies slowest."""
    axes = parse_grid(items)
    names = [a[0] for a in axes]
    rows = list(itertools.product(*(a[1] for a in axes)))
    data = {n: np.array([r[k] for r in rows], dtype=object) for k, n in enumerate(names)}
    return Study(ordered_columns(names), data)


def random_study(n: int, seed: int = 0) -> Study:
    """``n`` random configurations: each brake on or off with probability 1/2, base
    fixed or free with probability 1/2, theta1 uniform in [-180, 180] deg, theta2 and
    theta3 in [-150, 150] deg (numpy's default_rng(seed))."""
    n = integer("--random", n, 1, STUDY_LIMITS["rows"])
    rng = np.random.default_rng(seed)
    locked = rng.integers(0, 2, (n, 3)).astype(bool)
    free = rng.integers(0, 2, n).astype(bool)
    theta = np.column_stack([rng.uniform(lo, hi, n) for lo, hi in RANDOM_THETA_DEG])
    data = {"joints": np.array([format_joints(r) for r in locked], dtype=object),
            "base": np.where(free, "free", "fixed").astype(object)}
    for k in range(3):
        data[f"theta{k + 1}_deg"] = theta[:, k].astype(object)
    return Study(list(CONFIG_COLUMNS), data)


def product_study(configs: Study, samples: Mapping[str, np.ndarray], tag: str = "sample") -> Study:
    """Every configuration row with every sample (configuration-major): the sample's
    parameter columns and its 1-based number in the tag column."""
    n_c, n_s = len(configs), len(next(iter(samples.values())))
    check_rows(n_c * n_s, f"{n_c} configurations x {n_s} draws")
    data = {c: np.repeat(v, n_s) for c, v in configs.data.items()}
    for name, v in samples.items():
        data[name] = np.tile(np.asarray(v, dtype=object), n_c)
    data[tag] = np.tile(np.arange(1, n_s + 1), n_c).astype(object)
    cols = [c for c in configs.columns if c not in samples] + [c for c in samples if c not in configs.columns]
    errors = {i * n_s + s: e for i, e in configs.row_errors.items() for s in range(n_s)}
    return Study(ordered_columns(cols + [tag], (tag,)), data, (tag,), errors)

