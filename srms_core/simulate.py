"""Slew scenarios and time series of the reduced flexible dynamics.

The stepping engine is :class:`srms_core.engine.Simulator` (re-exported here);
this module drives it through scenarios (step and smooth bang-bang torque
slews, rate slews, command files, free vibration from a static load), samples
the states and writes the JSON/CSV time series of ``python -m srms_core
simulate`` (schema ``srms.simulate/1``, msg_docs/json.md).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .engine import BASES, METHODS, MODE_SETS, REFERENCE_SOLVERS, SimState, Simulator
from .inputs import SmoothBangBang, StepBangBang, Table, read_command_file
from .joints import check_joint
from .params import ArmModel
from .validation import number

__all__ = ["SimState", "Simulator", "METHODS", "MODE_SETS", "BASES", "REFERENCE_SOLVERS", "bang_bang_slew",
           "smooth_bang_bang_slew", "rate_slew", "residual_vibration", "parse_bang_bang", "parse_rate",
           "simulate_report", "series_to_csv", "Series", "run"]

_FIELDS = ("theta", "theta_dot", "effort", "modal", "modal_dot", "tip_deflection", "ee_tip_deflection",
           "shuttle_pose", "energy", "linear_momentum", "angular_momentum")
#: Joint names of the command file (and of the ROS node's defaults).
JOINT_NAMES = ("shoulder_pitch", "elbow_pitch", "wrist_pitch")


@dataclass
class Series:
    """Sampled states: ``t`` (n,) and one array per :class:`SimState` field (n, ...)."""

    t: np.ndarray
    data: dict
    modal_labels: list = field(default_factory=list)

    @classmethod
    def of(cls, states: list) -> "Series":
        lazy = bool(states) and states[0].momentum_deferred         # fixed base: on demand only
        data = {k: np.array([getattr(s, k) for s in states]) for k in _FIELDS
                if not (lazy and k in ("linear_momentum", "angular_momentum"))}
        return cls(np.array([s.t for s in states]), data, states[0].modal_labels if states else [])

    def __getitem__(self, key):
        return self.t if key == "t" else self.data[key]


#: Longest simulated duration [s] of a scenario.
MAX_DURATION = 1e7


def _duration(duration) -> float:
    return number("duration", duration, 0.0, MAX_DURATION, low_open=True, unit="s")


def _positive_time(name, value, high) -> float:
    return number(name, value, 0.0, high, low_open=True, unit="s")


def run(sim: Simulator, duration: float, sample_dt: float, events=(), progress=None) -> Series:
    """Advance ``sim`` by ``duration`` [s] with its present inputs, applying
    ``events`` [(time [s], callable(sim))] at their times, sampling every
    ``sample_dt`` [s] (and at the start)."""
    duration = _duration(duration)
    sample_dt = _positive_time("sample_dt", sample_dt, max(duration, 1e-9))
    t0 = sim.time
    n = int(math.floor(duration / sample_dt + 1e-9))
    samples = list(t0 + np.arange(1, n + 1) * sample_dt)
    if not samples or samples[-1] < t0 + duration - 1e-9:
        samples.append(t0 + duration)
    samples = np.array(samples)
    evs = sorted([e for e in events if e[0] <= duration], key=lambda e: e[0])
    for t, act in evs:
        if t <= 0:
            act(sim)
    states = [sim.state()]
    stops = sorted({t0 + float(e[0]) for e in evs if e[0] > 0} | {t0 + duration})
    chunk = max(duration / 50.0, sample_dt)
    for ts in stops:
        while sim.time < ts - 1e-12 * max(1.0, ts):
            t_end = min(ts, sim.time + chunk)
            mask = (samples > sim.time + 1e-12) & (samples <= t_end + 1e-12)
            out = sim.advance(t_end - sim.time, samples[mask] if mask.any() else None)
            if out:
                states.extend(out)
            if progress is not None:
                progress(min(1.0, (sim.time - t0) / duration))
        for t, act in evs:
            if abs(t0 + t - ts) <= 1e-12 * max(1.0, ts) and t > 0:
                act(sim)
    return Series.of(states)


def _released(arm: ArmModel, joints) -> ArmModel:
    locked = list(arm.locked)
    for j in joints:
        locked[j] = False
    return arm.with_configuration(locked=locked)


def bang_bang_slew(arm: ArmModel, joint: int, torque: float, t_half: float, duration: float, *,
                   sample_dt: float = 0.5, progress=None, **sim_kw) -> Series:
    """Step bang-bang torque slew: +torque for ``t_half`` s, -torque for ``t_half``
    s on joint ``joint`` (0..2, brake released at t = 0), then no torque.

    Parameters
    ----------
    arm : ArmModel
    joint : int, 0..2
    torque : float [N m], within the torque limit
    t_half : float > 0 [s]
    duration : float > 0 [s]
    sample_dt : float > 0 [s]
    **sim_kw : passed to :class:`Simulator`

    Returns
    -------
    Series
    """
    j = check_joint(joint)
    sim = Simulator(_released(arm, [j]), **sim_kw)
    sim.set_profile(j, "effort", StepBangBang(torque, _positive_time("t_half", t_half, MAX_DURATION)))
    return run(sim, duration, sample_dt, progress=progress)


def smooth_bang_bang_slew(arm: ArmModel, joint: int, torque: float, t_half: float, duration: float, *,
                          sample_dt: float = 0.5, progress=None, **sim_kw) -> Series:
    """Smooth bang-bang torque slew on joint ``joint`` (0..2, brake released):
    torque/2 (1 - cos(2 pi t / t_half)) on [0, t_half), its negative on
    [t_half, 2 t_half), zero after (``torque`` [N m] is the peak).  Returns a Series."""
    j = check_joint(joint)
    sim = Simulator(_released(arm, [j]), **sim_kw)
    sim.set_profile(j, "effort", SmoothBangBang(torque, _positive_time("t_half", t_half, MAX_DURATION)))
    return run(sim, duration, sample_dt, progress=progress)


def rate_slew(arm: ArmModel, joint: int, rate: float, t_slew: float, duration: float, *,
              t_brake: float | None = None, sample_dt: float = 0.5, progress=None, **sim_kw) -> Series:
    """Rate-command slew: the rate servo of joint ``joint`` (0..2, brake released at
    t = 0) is commanded ``rate`` [rad/s] for ``t_slew`` s, then 0; optionally the
    brake is applied at ``t_brake`` s (>= t_slew).  Returns a Series."""
    j = check_joint(joint)
    t_slew = _positive_time("t_slew", t_slew, MAX_DURATION)
    if t_brake is not None:
        t_brake = _positive_time("t_brake", t_brake, MAX_DURATION)
        if t_brake < t_slew:
            raise ValueError(f"t_brake must be >= t_slew = {t_slew:g} s, got {t_brake!r}")
    sim = Simulator(_released(arm, [j]), **sim_kw)
    sim.set_profile(j, "velocity", Table([0.0, t_slew, t_slew], [rate, rate, 0.0]))
    events = []
    if t_brake is not None:
        events.append((t_brake, lambda s: (s.set_command(j, "none"), s.set_locked(j, True))))
    return run(sim, duration, sample_dt, events, progress)


def residual_vibration(series: Series, t_from: float) -> dict:
    """Residual vibration of the payload centre after ``t_from`` [s]: peak and RMS
    magnitude of the elastic deflection [m] in the first and the last third of the
    interval, and their ratio (1 = persists, < 1 = decays)."""
    t = series.t
    d = np.linalg.norm(series["tip_deflection"], axis=1)
    sel = t >= t_from
    if np.count_nonzero(sel) < 6:
        raise ValueError(f"residual_vibration needs >= 6 samples after t_from = {t_from!r} s")
    ts, ds = t[sel], d[sel]
    n3 = len(ts) // 3
    first, last = ds[:n3], ds[-n3:]
    return {"t_from_s": float(t_from), "peak_m": float(ds.max()), "rms_m": float(np.sqrt(np.mean(ds**2))),
            "peak_first_third_m": float(first.max()), "peak_last_third_m": float(last.max()),
            "decay_ratio": float(last.max() / first.max()) if first.max() > 0 else 1.0}


# ---------------------------------------------------------------------------
# CLI support
# ---------------------------------------------------------------------------
def _fields(text, name, n_min, n_max, fmt):
    parts = text.split(":") if isinstance(text, str) else list(text)
    if not n_min <= len(parts) <= n_max:
        raise ValueError(f"{name} must be {fmt}, got {text!r}")
    try:
        joint = int(parts[0])
        vals = [float(p) for p in parts[1:]]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be {fmt}, got {text!r}") from None
    if joint not in (1, 2, 3):
        raise ValueError(f"{name}: JOINT must be 1, 2 or 3, got {parts[0]!r}")
    if not all(math.isfinite(v) for v in vals):
        raise ValueError(f"{name} must be {fmt} with finite numbers, got {text!r}")
    return joint, vals


def parse_bang_bang(text, name: str = "bang_bang") -> tuple[int, float, float]:
    """``'JOINT:TORQUE_NM:T_HALF_S'`` (or a 3-sequence) -> (joint 1..3, torque [N m], t_half [s])."""
    fmt = "JOINT:TORQUE_NM:T_HALF_S (JOINT 1, 2 or 3; T_HALF_S > 0)"
    joint, (tq, th) = _fields(text, name, 3, 3, fmt)
    if th <= 0:
        raise ValueError(f"{name}: T_HALF_S must be > 0, got {th!r}")
    return joint, tq, th


def parse_rate(text) -> tuple[int, float, float, float | None]:
    """``'JOINT:RAD_S:T_S[:T_BRAKE_S]'`` (or a 3/4-sequence) -> (joint 1..3, rate
    [rad/s], slew time [s], brake time [s] or None)."""
    fmt = "JOINT:RAD_S:T_S[:T_BRAKE_S] (JOINT 1, 2 or 3; T_S > 0; T_BRAKE_S >= T_S)"
    joint, vals = _fields(text, "rate", 3, 4, fmt)
    rate, ts = vals[0], vals[1]
    tb = vals[2] if len(vals) > 2 else None
    if ts <= 0:
        raise ValueError(f"rate: T_S must be > 0, got {ts!r}")
    if tb is not None and tb < ts:
        raise ValueError(f"rate: T_BRAKE_S must be >= T_S = {ts:g}, got {tb!r}")
    return joint, rate, ts, tb


def simulate_report(arm: ArmModel, duration: float, bang_bang=None, rate=None, initial_modal=None,
                    progress=None, *, smooth_bang_bang=None, command_file=None, initial_static_load=None,
                    sample_dt: float | None = None, **sim_kw) -> dict:
    """JSON-ready time series of a simulation (schema ``srms.simulate/1``).

    Parameters
    ----------
    arm : ArmModel
        Parameters, brakes, base and initial joint angles (also the mode-set angles).
    duration : float > 0 [s]
    bang_bang, smooth_bang_bang : str 'JOINT:TORQUE_NM:T_HALF_S' or (joint 1..3, torque, t_half), optional
        Step or smooth (1 - cos, TORQUE_NM the peak) bang-bang torque slew.
    rate : str 'JOINT:RAD_S:T_S[:T_BRAKE_S]' or (joint 1..3, rate, t_slew[, t_brake]), optional
    command_file : path, optional
        CSV of time-varying commands (:func:`srms_core.inputs.read_command_file`).
        The commanded joints' brakes are released at t = 0.
    initial_modal : sequence of k floats, optional
        Initial elastic coordinates (link 1 first).
    initial_static_load : (FX, FY) [N], optional
        Start from the static deflection under this force at the payload centre
        (Shuttle frame), every joint locked.
    progress : callable(fraction in [0, 1]), optional
    sample_dt : float [s], optional
        Output interval (default duration / 1000, at most 0.5 s).
    **sim_kw : options of :class:`Simulator` (basis, max_frequency, modes_per_link,
        foreshortening, damping_ratio, method, step, rtol, atol, rho_inf, ...).

    Returns
    -------
    dict: ``t`` (n,), ``theta``/``theta_dot``/``effort`` (n, 3), ``modal``/``modal_dot``
    (n, k), ``tip_deflection``/``ee_tip_deflection`` (n, 3) [m, Shuttle frame],
    ``shuttle_pose`` (n, 3), ``energy`` (n,), for the free base ``linear_momentum``
    (n, 2) and ``angular_momentum`` (n,); ``modal_labels``, ``summary``, ``inputs``.
    """
    duration = _duration(duration)
    if sample_dt is None:
        sample_dt = min(0.5, duration / 1000.0)
    bb = parse_bang_bang(bang_bang) if bang_bang is not None else None
    sb = parse_bang_bang(smooth_bang_bang, "smooth_bang_bang") if smooth_bang_bang is not None else None
    rt = parse_rate(rate) if rate is not None else None
    cf = read_command_file(command_file, JOINT_NAMES) if command_file is not None else {}
    used = [x[0] - 1 for x in (bb, sb, rt) if x] + sorted(cf)
    if len(set(used)) != len(used):
        raise ValueError("bang_bang, smooth_bang_bang, rate and command_file act on the same joint; "
                         "one input per joint")
    if initial_static_load is not None and (used or initial_modal is not None):
        raise ValueError("initial_static_load starts a free vibration: it takes no slew input and no initial_modal")
    sim = Simulator(_released(arm, used), **sim_kw)
    events = []
    if bb:
        sim.set_profile(bb[0] - 1, "effort", StepBangBang(bb[1], bb[2]))
    if sb:
        sim.set_profile(sb[0] - 1, "effort", SmoothBangBang(sb[1], sb[2]))
    if rt:
        jr, w, ts, tb = rt[0] - 1, rt[1], rt[2], rt[3]
        sim.set_profile(jr, "velocity", Table([0.0, ts, ts], [w, w, 0.0]))
        if tb is not None:
            events.append((tb, lambda s: (s.set_command(jr, "none"), s.set_locked(jr, True))))
    for j, (iface, table) in cf.items():
        sim.set_profile(j, iface, table)
    if initial_modal is not None:
        sim.set_modal(initial_modal)
    if initial_static_load is not None:
        sim.set_static_load(initial_static_load)
    locked0 = sim.locked
    ser = run(sim, duration, sample_dt, events, progress)
    free = arm.base == "free"
    E = ser["energy"]
    inputs = {"joints": arm.joints_label, "base": arm.base, "theta_deg": list(arm.theta_deg),
              "duration_s": duration, "sample_dt_s": float(sample_dt),
              "bang_bang": list(bb) if bb else None, "smooth_bang_bang": list(sb) if sb else None,
              "rate": list(rt) if rt else None, "command_file": None if command_file is None else str(command_file),
              "initial_modal": None if initial_modal is None else [float(v) for v in initial_modal],
              "initial_static_load_N": None if initial_static_load is None else [float(v) for v in initial_static_load],
              "joints_during_run": "-".join("1" if b else "0" for b in locked0),
              "modes_at_deg": list(sim.modes_at_deg), "params": arm.to_nested()}
    inputs.update(sim.settings())
    out = {
        "schema": "srms.simulate/1",
        "inputs": inputs,
        "frames": {"tip_deflection": "Shuttle body frame (x along the Shuttle axis, y in the arm plane), m",
                   "angular_momentum": "about the inertial origin (reference position of O1), kg m^2/s"},
        "modal_labels": list(ser.modal_labels),
        "t": ser.t.tolist(),
    }
    for k in ("theta", "theta_dot", "effort", "modal", "modal_dot", "tip_deflection", "ee_tip_deflection",
              "shuttle_pose", "energy"):
        out[k] = ser[k].tolist()
    if free:
        out["linear_momentum"] = ser["linear_momentum"].tolist()
        out["angular_momentum"] = ser["angular_momentum"].tolist()
    summary = {"final_theta_deg": np.degrees(ser["theta"][-1]).tolist(),
               "max_tip_deflection_m": float(np.max(np.linalg.norm(ser["tip_deflection"], axis=1))),
               "energy_initial_J": float(E[0]), "energy_final_J": float(E[-1])}
    summary.update(sim.statistics())
    quiet = [2 * x[2] for x in (bb, sb) if x] + [x[2] for x in (rt,) if x] + [e[0] for e in events]
    quiet += [float(tb.t[-1]) for _, tb in cf.values()]
    t_quiet = max([0.0] + quiet)
    if t_quiet < duration and np.count_nonzero(ser.t >= t_quiet) >= 6:
        summary["residual_vibration"] = residual_vibration(ser, t_quiet)
    out["summary"] = summary
    from .certify import domain_warnings
    out["warnings"] = list(domain_warnings(arm))     # parameters outside the certified domain
    return out


def series_to_csv(report: dict) -> str:
    """CSV text of a :func:`simulate_report` result: one row per sample, vector
    fields expanded into columns (``theta_1``, ..., ``modal_link1.tip_deflection``...)."""
    cols = ["t"]
    data = [np.asarray(report["t"])[:, None]]
    labels = {"modal": report["modal_labels"], "modal_dot": report["modal_labels"]}
    for k in ("theta", "theta_dot", "effort", "modal", "modal_dot", "tip_deflection", "ee_tip_deflection",
              "shuttle_pose", "energy", "linear_momentum", "angular_momentum"):
        if k not in report:
            continue
        a = np.asarray(report[k], dtype=float)
        a = a[:, None] if a.ndim == 1 else a
        names = labels.get(k) or (["x", "y", "z"] if "deflection" in k else
                                  ["x", "y", "phi"] if k == "shuttle_pose" else
                                  ["x", "y"] if k == "linear_momentum" else [str(i + 1) for i in range(a.shape[1])])
        cols += [k] if a.shape[1] == 1 else [f"{k}_{n}" for n in names]
        data.append(a)
    rows = np.hstack(data)
    lines = [",".join(cols)] + [",".join(f"{v:.10g}" for v in r) for r in rows]
    return "\n".join(lines) + "\n"
