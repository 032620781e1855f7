"""The table of a design study (:class:`Study`): one row per case, one column per input,
and the check of every row against the parameter schema.  Columns
(``msg_docs/json.md``, "sweep"):

- ``joints`` (paper notation ``1-0-1``), ``base`` (``fixed``/``free``),
  ``theta1_deg``, ``theta2_deg``, ``theta3_deg`` [deg]: the configuration;
- any numeric model parameter by its YAML name (``payload.mass``), and one element
  of a 3-vector as ``joints.locked_stiffness[2]``;
- tag columns (``sample`` of an uncertainty study) that are echoed, not used.

Columns a study does not give take the values of the parameter file.  Every row is
validated on its own (:meth:`Study.cases`): a bad row gets an error naming the row
(1-based) and the column, and the other rows are computed.  Where studies come from
(files, grids, random draws): :mod:`srms_core.studies.study_sources`.
"""
from __future__ import annotations

import itertools
import re
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..model.arm import BASES, SPEC_BY_NAME, ArmModel, parse_joints
from ..model.cases import CaseSet

__all__ = ["Study", "CONFIG_COLUMNS", "JOINT_PATTERNS", "column_spec", "column_spec_ok", "parse_column",
           "ordered_columns", "MISSING"]

CONFIG_COLUMNS = ("joints", "base", "theta1_deg", "theta2_deg", "theta3_deg")
#: The 8 lock patterns, paper notation
JOINT_PATTERNS = tuple("-".join(p) for p in itertools.product("01", repeat=3))
_ELEMENT = re.compile(r"^([A-Za-z0-9_]+\.[A-Za-z0-9_]+)\[([0-2])\]$")


def _allowed() -> str:
    names = [n for n, s in SPEC_BY_NAME.items() if not n.startswith("configuration.") and s.kind == "float"]
    return (", ".join(CONFIG_COLUMNS) + ", " + ", ".join(names)
            + ", and name[0..2] of joints.locked_stiffness, joints.unlocked_stiffness, joints.gear_inertia")


def column_spec(name: str):
    """(schema name, element index or None) of a parameter column; None for the
    configuration columns; ValueError for an unknown name."""
    if name in CONFIG_COLUMNS:
        return None
    m = _ELEMENT.match(name)
    base, idx = (m.group(1), int(m.group(2))) if m else (name, None)
    spec = SPEC_BY_NAME.get(base)
    if spec is None or base.startswith("configuration."):
        hint = " (use joints, base, theta1_deg..theta3_deg)" if base.startswith("configuration.") else ""
        raise ValueError(f"unknown column {name!r}{hint}; allowed: {_allowed()}")
    if spec.kind == "float" and idx is None:
        return base, None
    if spec.kind == "float3" and idx is not None:
        return base, idx
    if spec.kind == "float3":
        raise ValueError(f"column {name!r} is a 3-vector: give one element per column, "
                         f"{name}[0], {name}[1] or {name}[2]")
    raise ValueError(f"column {name!r} takes no index")


@dataclass
class Study:
    """Input table of a sweep.

    Attributes
    ----------
    columns : list of str
        Input columns, configuration first, then parameters, then tags.
    data : dict
        Column -> array of one entry per row (object dtype: raw values as read;
        float for generated studies).
    tags : tuple of str
        Columns echoed but not used by the model (e.g. ``sample``).
    row_errors : dict
        Row (0-based) -> error found while reading (wrong field count, ...).
    """

    columns: list
    data: dict
    tags: tuple = ()
    row_errors: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(next(iter(self.data.values()))) if self.data else 0

    @property
    def echo_columns(self) -> list:
        """Input columns of the output: the five configuration columns (from the parameter
        file where the study does not give them), the study's parameters, its tags."""
        return list(CONFIG_COLUMNS) + [c for c in self.columns if c not in CONFIG_COLUMNS]

    def slice(self, a: int, b: int) -> "Study":
        """Rows a..b-1 (errors re-indexed)."""
        return Study(list(self.columns), {k: v[a:b] for k, v in self.data.items()}, self.tags,
                     {i - a: e for i, e in self.row_errors.items() if a <= i < b})

    # -- validation ------------------------------------------------------------------
    def cases(self, base: ArmModel, offset: int = 0) -> tuple[CaseSet | None, np.ndarray, dict, dict]:
        """Validate every row and build the cases of the good ones.

        Parameters
        ----------
        base : ArmModel
            Values of every column a row does not give.
        offset : int
            Number of the first row minus one, for the messages.

        Returns
        -------
        cases : CaseSet or None
            The good rows, in order (None if there is none).
        good : ndarray of int
            Their row indices in this study.
        errors : dict
            Row index -> message naming the row (offset + index + 1) and column(s).
        text : dict
            Column -> list of str: the normalised input values of every row.
        """
        n = len(self)
        problems: dict = {i: [e] for i, e in self.row_errors.items()}
        values = {k: np.array([base.values[k]] * n) if n else np.zeros((0,)) for k in SPEC_BY_NAME}
        values["configuration.base"] = np.array([base.base] * n, dtype=object)
        text = {}
        for col in self.columns:
            raw = self.data[col]
            missing = np.array([v is MISSING for v in raw], dtype=bool)
            if missing.any():  # a YAML row that leaves the column out: the parameter file's value
                raw = raw.copy()
                raw[missing] = _default_value(col, base)
            if col in self.tags:
                text[col] = [_fmt(v) for v in raw]
                continue
            out, bad, txt = parse_column(col, raw)
            text[col] = txt
            for i, why in enumerate(bad):
                if why:
                    problems.setdefault(i, []).append(f"column {col}: {why}")
            ok = np.array([not why for why in bad], dtype=bool)
            target = _target(col)
            if target[0] == "configuration.theta_deg" or target[1] is not None:
                name, j = target
                arr = values[name].astype(float)
                arr[ok, j] = out[ok]
                values[name] = arr
            elif target[0] == "configuration.locked":
                arr = values[target[0]].copy()
                arr[ok] = out[ok]  # (n, 3) bool from _column
                values[target[0]] = arr
            elif target[0] == "configuration.base":
                arr = values[target[0]].copy()
                arr[ok] = np.asarray(txt, dtype=object)[ok]
                values[target[0]] = arr
            else:
                arr = values[target[0]].astype(float)
                arr[ok] = out[ok]
                values[target[0]] = arr
        for col in CONFIG_COLUMNS:  # echo the configuration of rows that do not give it
            if col not in text:
                text[col] = _default_text(col, base, n)
        errors = {i: f"row {offset + i + 1}: " + "; ".join(p) for i, p in sorted(problems.items())}
        good = np.array([i for i in range(n) if i not in errors], dtype=int)
        if not len(good):
            return None, good, errors, text
        return CaseSet({k: v[good] for k, v in values.items()}), good, errors, text


def _target(col: str):
    if col == "joints":
        return "configuration.locked", None
    if col == "base":
        return "configuration.base", None
    if col in ("theta1_deg", "theta2_deg", "theta3_deg"):
        return "configuration.theta_deg", int(col[5]) - 1
    return column_spec(col)


def _fmt(v) -> str:
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    return str(v)


def _default_value(col, base):
    if col == "joints":
        return base.joints_label
    if col == "base":
        return base.base
    if col in CONFIG_COLUMNS:
        return float(base.theta_deg[int(col[5]) - 1])
    name, idx = column_spec(col)
    v = base.values[name]
    return float(v if idx is None else v[idx])


def _default_text(col, base, n):
    if col == "joints":
        return [base.joints_label] * n
    if col == "base":
        return [base.base] * n
    return [repr(float(base.theta_deg[int(col[5]) - 1]))] * n


#: The valid lock-pattern spellings and their brakes (parse_joints of each)
_PATTERNS = {p: parse_joints(p) for p in JOINT_PATTERNS}


def parse_column(col: str, raw) -> tuple[np.ndarray, list, list]:
    """Parse and range-check one column: (values, per-row error or '', text).

    Values are floats, (n, 3) bool brakes for ``joints``, unused for ``base``."""
    n = len(raw)
    bad = [""] * n
    if col == "joints":
        txt = [str(v).strip() if v is not None else "" for v in raw]
        out = np.zeros((n, 3), dtype=bool)
        for i, s in enumerate(txt):
            lk = _PATTERNS.get(s)
            if lk is None:
                bad[i] = f"must be three 0/1 digits joined by '-' (1 = locked, joint 1 first), e.g. 1-0-1; got {s!r}"
            else:
                out[i] = lk
        return out, bad, txt
    if col == "base":
        txt = [str(v).strip() if v is not None else "" for v in raw]
        for i, s in enumerate(txt):
            if s not in BASES:
                bad[i] = f"must be one of {', '.join(repr(b) for b in BASES)}; got {s!r}"
        return np.zeros(n), bad, txt
    spec = SPEC_BY_NAME[_target(col)[0]]
    try:  # fast path: every cell a number (or a numeric string)
        if any(isinstance(v, (bool, np.bool_)) or v is None or (isinstance(v, str) and not v.strip()) for v in raw):
            raise ValueError
        out = np.asarray(raw, dtype=object).astype(float)
        if spec.admits(out).all():
            return out, bad, [repr(x) for x in out.tolist()]
    except (ValueError, TypeError):
        pass
    out = np.full(n, np.nan)
    txt = []
    for i, v in enumerate(raw):
        x, why = _number(v)
        if why is None and not spec.admits(x):
            why = f"must be {spec.range_text().replace('3 finite numbers, each', 'a finite number')}" \
                  f" [{spec.unit}], got {_fmt(v) if not isinstance(v, str) else v.strip()}"
        if why is not None:
            bad[i] = why
            txt.append(str(v).strip() if v is not None else "")
        else:
            out[i] = x
            txt.append(repr(x))
    return out, bad, txt


def _number(v):
    if v is None or (isinstance(v, str) and not v.strip()):
        return None, "empty (give a value, or leave the column out to use the parameter file's)"
    if isinstance(v, bool):
        return None, f"must be a number, got {v!r}"
    if isinstance(v, (int, float, np.integer, np.floating)):
        return float(v), None
    try:
        return float(str(v).strip()), None
    except ValueError:
        return None, f"must be a number, got {str(v).strip()!r}"


def ordered_columns(columns: Sequence[str], tags=()) -> list:
    for c in columns:
        if c not in tags:
            column_spec(c)
    cfg = [c for c in CONFIG_COLUMNS if c in columns]
    return cfg + [c for c in columns if c not in CONFIG_COLUMNS and c not in tags] + [c for c in tags if c in columns]



class _Missing:
    def __repr__(self):
        return "<missing>"


MISSING = _Missing()


def column_spec_ok(name: str) -> bool:
    try:
        column_spec(name)
        return True
    except ValueError:
        return False

