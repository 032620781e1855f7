"""The output files of a sweep (``msg_docs/json.md``, "sweep"): CSV rows, or the JSON
document ``srms.sweep/1`` written one row object per line, both appended chunk by
chunk and read back to continue an interrupted run (:func:`srms_core.api.sweep.run_sweep`).
"""
from __future__ import annotations

import csv
import io
import json
import math

import numpy as np

from ..studies.sweep import SCHEMA

__all__ = ["CsvOutput", "JsonOutput", "output_writer"]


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


class CsvOutput:
    def __init__(self, path, columns):
        self.path, self.columns = path, columns

    def header(self) -> str:
        buf = io.StringIO()
        csv.writer(buf, lineterminator="\n").writerow(self.columns)
        return buf.getvalue()

    def rows(self, res: dict, inputs: list, offset: int) -> str:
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


class JsonOutput:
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


def output_writer(path, columns, inputs_doc, tags=()):
    path = str(path)
    if path.endswith(".csv"):
        return CsvOutput(path, columns)
    if path.endswith(".json"):
        return JsonOutput(path, columns, inputs_doc, tags)
    raise ValueError(f"--output must end in .csv or .json, got {path!r}")
