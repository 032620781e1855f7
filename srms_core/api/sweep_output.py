"""The output files of a sweep (``msg_docs/json.md``, "sweep"): CSV rows, or the JSON
document ``srms.sweep/1`` written one row object per line, both appended chunk by
chunk and read back to continue an interrupted run (:func:`srms_core.api.sweep.run_sweep`).

Beside an output ``F`` (``msg_docs/sweep.md``, "Resume"):

- ``F.lock``: held (``fcntl.flock``, exclusive, non-blocking) while a sweep writes ``F``:
  a second sweep on the same output is refused (:func:`lock_output`);
- ``F.resume.json``: the record of what ``F`` holds (:class:`ResumeRecord`): a SHA-256
  of the inputs that decide its rows (parameter values, study rows, modes, columns,
  format), and the length and SHA-256 of the bytes written so far, updated after every
  chunk.  A resume with other inputs, or of a file changed by hand, is refused.
"""
from __future__ import annotations

import csv
import errno
import fcntl
import hashlib
import io
import json
import math
import os

import numpy as np

from ..model.yaml_reader import check_output_path, load_json
from ..studies.sweep import SCHEMA

__all__ = ["CsvOutput", "JsonOutput", "output_writer", "lock_output", "ResumeRecord", "inputs_digest",
           "RECORD_SCHEMA", "read_record", "check_resumable"]

RECORD_SCHEMA = "srms.sweep_resume/1"
#: Largest record file read back [bytes] (a record is about 300)
RECORD_MAX_BYTES = 64 * 1024
_RESTART = "use another output or --restart"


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
        with open(self.path, "r+", newline="", encoding="utf-8") as f:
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
        with open(self.path, "r+", newline="", encoding="utf-8") as f:
            lines = f.read().split("\n")
            if not lines or not lines[0]:
                return None
            if not lines[0].endswith('"rows": ['):
                raise ValueError(f"output {self.path} is not a srms.sweep/1 JSON file: use another output or --restart")
            head = json.loads(lines[0][:-len(', "rows": [')] + "}")
            if head != json.loads(json.dumps(self._head())):
                raise ValueError(f"output {self.path} holds another study (its inputs differ): "
                                 "use another output or --restart")
            rows, keep = [], len(lines[0].encode()) + 1
            for ln in lines[1:]:
                if ln.startswith("]"):
                    break
                try:
                    rows.append(json.loads(ln.lstrip(",")))
                except json.JSONDecodeError:
                    break  # a partial last line
                keep += len(ln.encode()) + 1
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


def lock_output(path):
    """The open lock file ``<path>.lock``, locked exclusively (release: close it); a
    ValueError naming the output when another sweep holds it."""
    check_output_path(path, "output", resumable=True)  # a FIFO would block, a device take rows for ever
    lock = f"{path}.lock"
    try:
        fd = os.open(lock, os.O_RDWR | os.O_CREAT | getattr(os, "O_CLOEXEC", 0), 0o644)
    except OSError as e:
        raise ValueError(f"cannot write {path}: its lock file {lock}: {e.strerror}") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError as e:
        os.close(fd)
        if e.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
            raise ValueError(f"output {path} is being written by another sweep (it holds {lock}): wait for it "
                             "to finish, or use another output") from None
        raise ValueError(f"cannot lock {lock}: {e.strerror}") from None
    return os.fdopen(fd, "r+b")


def inputs_digest(fmt: str, columns, n_modes: int, params: dict, study) -> str:
    """SHA-256 of what decides a sweep's rows: the output format and columns, the
    number of modes, the parameter values (not the file they came from) and every
    value of the study.  Options that change no row (chunk size, scheduler, workers)
    are left out, so a study may continue on a cluster."""
    h = hashlib.sha256()
    h.update(json.dumps({"format": fmt, "columns": list(columns), "n_modes": int(n_modes), "params": params,
                         "study_columns": list(study.columns), "tags": list(study.tags)},
                        sort_keys=True).encode())
    for c in study.columns:
        h.update(f"\x1e{c}\x1e".encode())
        h.update("\x1f".join(map(repr, study.data[c])).encode())
    h.update(json.dumps(sorted((int(k), str(v)) for k, v in study.row_errors.items())).encode())
    return h.hexdigest()


def read_record(output) -> dict:
    """The record ``<output>.resume.json`` of an existing output, read bounded (a FIFO, a
    device, a huge or deeply nested record is refused, not read) and checked against
    :data:`RECORD_SCHEMA`; ValueError naming the output and the record.  Needs no study:
    a command checks it before it loads its solvers (``srms ensemble``)."""
    output = str(output)
    path = f"{output}.resume.json"
    if not os.path.lexists(path):
        raise ValueError(f"output {output} exists without its record {path} (written by another "
                         f"program or version, or the record was removed): its inputs cannot be checked; "
                         f"{_RESTART}")
    try:
        rec = load_json(path, f"output {output}: its record", RECORD_MAX_BYTES)
    except ValueError as e:
        raise ValueError(f"{e}; {_RESTART}") from None
    ok = isinstance(rec, dict) and rec.get("schema") == RECORD_SCHEMA and \
        all(isinstance(rec.get(k), int) and rec[k] >= 0 for k in ("rows", "bytes")) and \
        isinstance(rec.get("inputs_sha256"), str) and isinstance(rec.get("bytes_sha256"), str)
    if not ok:
        raise ValueError(f"output {output}: its record {path} is not a {RECORD_SCHEMA} record; {_RESTART}")
    return rec


def check_resumable(output, restart: bool = False) -> None:
    """What of a resumed ``output`` can be checked without its study: a regular file (or
    none), and, when it holds bytes and is continued, its record (:func:`read_record`)."""
    check_output_path(output, "output", resumable=True)
    if not restart and os.path.exists(output) and os.path.getsize(output):
        read_record(output)


class ResumeRecord:
    """``<output>.resume.json``: the inputs' digest and the running SHA-256 of the bytes
    of ``output`` written so far (header and complete chunks; not a JSON file's footer)."""

    def __init__(self, output, digest: str):
        self.output, self.path, self.digest = str(output), f"{output}.resume.json", digest
        self.rows, self.size, self._hash = 0, 0, hashlib.sha256()

    def start(self) -> None:
        """A new output: nothing written yet."""
        self.rows, self.size, self._hash = 0, 0, hashlib.sha256()
        self._save()

    def resume(self) -> int:
        """Check an existing output against its record and cut it back to the bytes the
        record covers (rows written after the last record are written again); the
        number of rows it holds.  ValueError naming the output when its inputs differ,
        the record is missing or damaged, or the file was changed."""
        rec = read_record(self.output)
        if rec["inputs_sha256"] != self.digest:
            raise ValueError(f"output {self.output} was written with other inputs (parameters, study, --modes or "
                             f"format differ from its record {self.path}): {_RESTART}")
        h = hashlib.sha256()
        with open(self.output, "r+b") as f:
            left = rec["bytes"]
            while left > 0:
                b = f.read(min(left, 1 << 20))
                if not b:
                    break
                h.update(b)
                left -= len(b)
            if left > 0 or h.hexdigest() != rec["bytes_sha256"]:
                raise ValueError(f"output {self.output} was changed after it was written (its first "
                                 f"{rec['bytes']} bytes differ from its record {self.path}): {_RESTART}")
            f.truncate(rec["bytes"])  # rows after the last record (a kill mid-chunk), a JSON footer
        self.rows, self.size, self._hash = rec["rows"], rec["bytes"], h
        return self.rows

    def append(self, text: str, rows: int) -> None:
        """Record ``text`` (already written and flushed to the output) and its rows."""
        data = text.encode("utf-8")
        self._hash.update(data)
        self.size += len(data)
        self.rows += rows
        self._save()

    def _save(self) -> None:
        tmp = f"{self.path}.tmp"
        with open(tmp, "w", encoding="utf-8") as f:
            json.dump({"schema": RECORD_SCHEMA, "output": os.path.basename(self.output), "rows": self.rows,
                       "bytes": self.size, "bytes_sha256": self._hash.hexdigest(), "inputs_sha256": self.digest},
                      f)
        os.replace(tmp, self.path)  # atomic: a kill leaves the old record or the new one
