"""Time-varying joint commands: profiles of a setpoint over time.

A profile is a function of time t [s] with the times where it is not smooth
(``breaks``: the integrator ends a step there, and restarts its acceleration
history where the value jumps).  Units are those of the drive mode: N m
(effort), rad/s (velocity), rad (position).

* :class:`Constant`, :class:`Ramp` (linear from one value to another);
* :class:`Table`: linear between rows (a command file), constant outside;
* :class:`StepBangBang`: +T on [t0, t0 + T_half), -T on [.., t0 + 2 T_half), 0 after;
* :class:`SmoothBangBang`: T/2 (1 - cos(2 pi s / T_half)) on [0, T_half), its
  negative on [T_half, 2 T_half), zero after (s = t - t0; T the peak).

:func:`read_command_file` parses a CSV command file: a ``t`` column and one
column per ``<joint_name>.<effort|velocity|position>``.
"""
from __future__ import annotations

import bisect
import csv
import io
import math

import numpy as np

from ..model.validation import number
from ..model.yaml_reader import read_bounded_text

__all__ = ["Profile", "Constant", "Ramp", "Table", "StepBangBang", "SmoothBangBang", "read_command_file",
           "COMMAND_FILE_LIMITS"]

#: Bounds of a command file: rows, columns, bytes.
COMMAND_FILE_LIMITS = {"rows": 1_000_000, "columns": 64, "bytes": 64 * 1024 * 1024}


class Profile:
    """A setpoint as a function of time (see the module docstring)."""

    breaks: tuple = ()
    #: breaks where the value itself jumps (a subset of ``breaks``)
    jumps: tuple = ()

    def __call__(self, t: float) -> float:
        raise NotImplementedError

    def values(self, ts) -> np.ndarray:
        """The setpoint at the times ``ts`` (n,) [s], (n,): the same numbers as calling the
        profile at each time (subclasses vectorise it where the arithmetic stays identical)."""
        return np.array([self(float(t)) for t in np.asarray(ts, dtype=float)], dtype=float)

    def extreme(self) -> float:
        """Largest |value| the profile takes (for limit checks)."""
        raise NotImplementedError

    def piece(self, t0: float, t1: float):
        """The profile on (t0, t1) [s], an interval without breaks, as (kind, c) for the
        compiled step loop (:mod:`srms_core.sim.compiled_loop`): kind 0 the constant c[0];
        1 the line c[2] + ((t - c[0]) / (c[1] - c[0])) (c[3] - c[2]); 2 the cosine
        c[3] (c[1] / 2) (1 - cos(2 pi (t - c[0]) / c[2])); each with the arithmetic of
        ``__call__``, so both give the same numbers.  None: no such form (the Python loop)."""
        return None

    def terms(self, t0: float, t1: float):
        """The profile on (t0, t1) [s] as sum_i A_i p_i(t - s_i), pieces p_i of :meth:`piece`'s
        forms: [(A_i, s_i [s], kind_i, c_i)] (a shaped command: one per impulse), or None."""
        p = self.piece(t0, t1)
        return None if p is None else [(1.0, 0.0, p[0], p[1])]


class Constant(Profile):
    """value for all t."""

    def __init__(self, value: float):
        self.value = number("command value", value)

    def __call__(self, t):
        return self.value

    def values(self, ts):
        return np.full(np.shape(ts), float(self.value))

    def piece(self, t0, t1):
        return 0, (float(self.value), 0.0, 0.0, 0.0)

    def extreme(self):
        return abs(self.value)


class Table(Profile):
    """Linear interpolation between rows (times increasing; a repeated time is a
    jump: the later row holds from that time on); constant before the first and
    after the last row."""

    def __init__(self, times, values):
        t = np.asarray(times, dtype=float)
        v = np.asarray(values, dtype=float)
        if t.ndim != 1 or t.shape != v.shape or len(t) == 0:
            raise ValueError(f"a command table needs equal-length 1-d times and values, got {t.shape} and {v.shape}")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(v))):
            raise ValueError("command table: times and values must be finite")
        if np.any(np.diff(t) < 0):
            k = int(np.flatnonzero(np.diff(t) < 0)[0]) + 1
            raise ValueError(f"command table: times must not decrease (row {k + 1}: {t[k]:g} s after {t[k - 1]:g} s)")
        self.t, self.v = t, v
        self._tl, self._vl = t.tolist(), v.tolist()          # the scalar lookup (bisect: no numpy call)
        dup = np.flatnonzero(np.diff(t) == 0)
        self.jumps = tuple(float(t[i]) for i in dup if v[i] != v[i + 1])
        self.breaks = tuple(sorted(set(float(x) for x in t)))

    def __call__(self, t):
        tl, vl = self._tl, self._vl
        i = bisect.bisect_right(tl, t)                  # numpy.searchsorted(self.t, t, side="right")
        if i == 0:
            return vl[0]
        if i >= len(tl):
            return vl[-1]
        t0, t1 = tl[i - 1], tl[i]
        if t1 == t0:
            return vl[i]
        s = (t - t0) / (t1 - t0)
        return float(vl[i - 1] + s * (vl[i] - vl[i - 1]))

    def values(self, ts):
        ts = np.asarray(ts, dtype=float)
        i = np.searchsorted(self.t, ts, side="right")
        inner = (i > 0) & (i < len(self.t))
        j = np.clip(i, 1, len(self.t) - 1)
        t0, t1, v0, v1 = self.t[j - 1], self.t[j], self.v[j - 1], self.v[j]
        ramp = inner & (t1 != t0)
        dt = np.where(ramp, t1 - t0, 1.0)
        out = np.where(i == 0, self.v[0], self.v[-1])
        out = np.where(inner, v1, out)                      # a repeated time: the later row
        return np.where(ramp, v0 + ((ts - t0) / dt) * (v1 - v0), out)

    def extreme(self):
        return float(np.max(np.abs(self.v)))

    def piece(self, t0, t1):
        tl, vl = self._tl, self._vl
        i = bisect.bisect_right(tl, 0.5 * (t0 + t1))    # the row pair of the whole interval
        if i == 0 or i >= len(tl):
            return 0, (vl[0] if i == 0 else vl[-1], 0.0, 0.0, 0.0)
        if tl[i] == tl[i - 1]:
            return 0, (vl[i], 0.0, 0.0, 0.0)
        return 1, (tl[i - 1], tl[i], vl[i - 1], vl[i])


class Ramp(Table):
    """From v0 at t0 linearly to v1 at t1, constant outside."""

    def __init__(self, v0, v1, t0, t1):
        super().__init__([t0, t1], [v0, v1])


class StepBangBang(Profile):
    """+peak on [t0, t0 + t_half), -peak on [t0 + t_half, t0 + 2 t_half), 0 elsewhere."""

    def __init__(self, peak, t_half, t0=0.0):
        self.peak, self.t0 = number("peak", peak), number("t0", t0, unit="s")
        self.t_half = number("t_half", t_half, 0.0, low_open=True, unit="s")
        self.breaks = self.jumps = (self.t0, self.t0 + self.t_half, self.t0 + 2 * self.t_half)

    def __call__(self, t):
        s = t - self.t0
        if s < 0 or s >= 2 * self.t_half:
            return 0.0
        return self.peak if s < self.t_half else -self.peak

    def values(self, ts):
        s = np.asarray(ts, dtype=float) - self.t0
        on = (s >= 0) & (s < 2 * self.t_half)
        return np.where(on, np.where(s < self.t_half, self.peak, -self.peak), 0.0)

    def extreme(self):
        return abs(self.peak)

    def piece(self, t0, t1):
        return 0, (float(self(0.5 * (t0 + t1))), 0.0, 0.0, 0.0)


class SmoothBangBang(Profile):
    """peak/2 (1 - cos(2 pi s / t_half)) on [0, t_half), its negative on
    [t_half, 2 t_half), zero elsewhere, s = t - t0 (continuous, with a continuous
    first derivative)."""

    def __init__(self, peak, t_half, t0=0.0):
        self.peak, self.t0 = number("peak", peak), number("t0", t0, unit="s")
        self.t_half = number("t_half", t_half, 0.0, low_open=True, unit="s")
        self.breaks = (self.t0, self.t0 + self.t_half, self.t0 + 2 * self.t_half)
        self.jumps = ()

    def __call__(self, t):
        s = t - self.t0
        if s < 0 or s >= 2 * self.t_half:
            return 0.0
        v = 0.5 * self.peak * (1.0 - math.cos(2.0 * math.pi * s / self.t_half))
        return v if s < self.t_half else -v

    def extreme(self):
        return abs(self.peak)

    def piece(self, t0, t1):
        s = 0.5 * (t0 + t1) - self.t0
        if s < 0 or s >= 2 * self.t_half:
            return 0, (0.0, 0.0, 0.0, 0.0)
        return 2, (self.t0, self.peak, self.t_half, 1.0 if s < self.t_half else -1.0)


def read_command_file(path, joint_names, max_bytes: int | None = None) -> dict:
    """Parse a CSV command file.

    The header has a ``t`` column [s] and one column per ``<joint>.<interface>``
    with ``joint`` one of ``joint_names`` (or its number 1..3) and ``interface``
    one of effort [N m], velocity [rad/s], position [rad]; one interface per
    joint.  Rows: times not decreasing (a repeated time is a jump), values
    finite.  Values are linear between rows and held after the last one.

    Returns
    -------
    dict joint index (0..2) -> (interface, :class:`Table`)
    """
    limit = COMMAND_FILE_LIMITS["bytes"] if max_bytes is None else max_bytes
    text = read_bounded_text(path, "command file", limit, "CSV")  # regular files only, UTF-8, bounded
    try:
        rows = list(csv.reader(io.StringIO(text)))
    except csv.Error as e:  # e.g. a field beyond csv's own limit
        raise ValueError(f"command file {path!s}: not valid CSV ({e})") from None
    rows = [r for r in rows if r and any(c.strip() for c in r)]
    if len(rows) < 2:
        raise ValueError(f"command file {path!s}: needs a header and at least one row")
    if len(rows) - 1 > COMMAND_FILE_LIMITS["rows"]:
        raise ValueError(f"command file {path!s}: more than {COMMAND_FILE_LIMITS['rows']} rows")
    header = [h.strip() for h in rows[0]]
    if len(header) > COMMAND_FILE_LIMITS["columns"]:
        raise ValueError(f"command file {path!s}: more than {COMMAND_FILE_LIMITS['columns']} columns")
    if "t" not in header:
        raise ValueError(f"command file {path!s}: no 't' column (header: {', '.join(header)[:200]})")
    names = list(joint_names)
    cols = {}
    for c, h in enumerate(header):
        if h == "t":
            continue
        joint, _, iface = h.rpartition(".")
        if joint in names:
            j = names.index(joint)
        elif joint in ("1", "2", "3"):
            j = int(joint) - 1
        else:
            raise ValueError(f"command file {path!s}: column {h[:60]!r}: joint must be one of "
                             f"{', '.join(names)} (or 1..3)")
        if iface not in ("effort", "velocity", "position"):
            raise ValueError(f"command file {path!s}: column {h[:60]!r}: interface must be effort, "
                             f"velocity or position")
        if j in cols:
            raise ValueError(f"command file {path!s}: joint {names[j]} has two columns; one interface per joint")
        cols[j] = (iface, c)
    if not cols:
        raise ValueError(f"command file {path!s}: no joint columns besides 't'")
    ti = header.index("t")
    data = np.empty((len(rows) - 1, len(header)))
    for r, row in enumerate(rows[1:]):
        if len(row) != len(header):
            raise ValueError(f"command file {path!s}: row {r + 2} has {len(row)} fields, header has {len(header)}")
        for c, cell in enumerate(row):
            try:
                x = float(cell)
            except ValueError:
                raise ValueError(f"command file {path!s}: row {r + 2}, column {header[c][:60]!r}: "
                                 f"not a number: {cell[:40]!r}") from None
            if not math.isfinite(x):
                raise ValueError(f"command file {path!s}: row {r + 2}, column {header[c][:60]!r}: "
                                 f"must be finite, got {cell[:40]!r}")
            data[r, c] = x
    t = data[:, ti]
    if np.any(np.diff(t) < 0):
        k = int(np.flatnonzero(np.diff(t) < 0)[0]) + 1
        raise ValueError(f"command file {path!s}: row {k + 2}: t = {t[k]:g} s is before the previous row's {t[k - 1]:g} s")
    if t[0] < 0:
        raise ValueError(f"command file {path!s}: row 2: t must be >= 0, got {t[0]:g}")
    return {j: (iface, Table(t, data[:, c])) for j, (iface, c) in cols.items()}
