"""Slew scenarios and time series of the reduced flexible dynamics.

The stepping engine is :class:`srms_core.sim.simulator.Simulator` (re-exported here);
this module drives it through scenarios (step and smooth bang-bang torque
slews, rate slews, events at given times), samples the states into a
:class:`Series` and measures the residual vibration.  The JSON/CSV time series
of ``python -m srms_core simulate`` (schema ``srms.simulate/1``,
msg_docs/json.md) are written by the API layer, :mod:`srms_core.api.simulation`.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..model.arm import ArmModel
from ..model.validation import number
from ..reduced.joints import check_joint
from ..reduced.profiles import SmoothBangBang, StepBangBang, Table
from .simulator import BASES, METHODS, MODE_SETS, REFERENCE_SOLVERS, SimState, Simulator

__all__ = ["SimState", "Simulator", "METHODS", "MODE_SETS", "BASES", "REFERENCE_SOLVERS", "bang_bang_slew",
           "smooth_bang_bang_slew", "rate_slew", "residual_vibration", "released", "Series", "run"]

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


def released(arm: ArmModel, joints) -> ArmModel:
    """``arm`` with the brakes of ``joints`` (0-based indices) released."""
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
    **sim_kw : passed to :class:`Simulator` (``settings``: a SimulatorSettings, or its fields)

    Returns
    -------
    Series
    """
    j = check_joint(joint)
    sim = Simulator(released(arm, [j]), **sim_kw)
    sim.set_profile(j, "effort", StepBangBang(torque, _positive_time("t_half", t_half, MAX_DURATION)))
    return run(sim, duration, sample_dt, progress=progress)


def smooth_bang_bang_slew(arm: ArmModel, joint: int, torque: float, t_half: float, duration: float, *,
                          sample_dt: float = 0.5, progress=None, **sim_kw) -> Series:
    """Smooth bang-bang torque slew on joint ``joint`` (0..2, brake released):
    torque/2 (1 - cos(2 pi t / t_half)) on [0, t_half), its negative on
    [t_half, 2 t_half), zero after (``torque`` [N m] is the peak).  Returns a Series."""
    j = check_joint(joint)
    sim = Simulator(released(arm, [j]), **sim_kw)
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
    sim = Simulator(released(arm, [j]), **sim_kw)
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

