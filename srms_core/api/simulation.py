"""The simulation's JSON report and CLI helpers (``python -m srms_core simulate``).

:func:`simulate_report` runs a scenario of :mod:`srms_core.sim.scenarios` from the
CLI's arguments and returns the time series as the JSON-ready document of schema
``srms.simulate/1`` (msg_docs/json.md); :func:`series_to_csv` writes it as CSV;
:func:`parse_bang_bang` and :func:`parse_rate` read the CLI's slew arguments.
"""
from __future__ import annotations

import math

import numpy as np

from ..exact.certify import domain_warnings
from ..model.arm import ArmModel
from ..model.validation import integer, number
from ..reduced.profiles import SmoothBangBang, StepBangBang, Table, read_command_file
from ..shaping.design import simulation_shaper
from ..shaping.shapers import check_vibration_tolerance
from ..sim.scenarios import JOINT_NAMES, MAX_DURATION, Series, released, residual_vibration, run
from ..sim.energy_ledger import EXCESS_WARNING
from ..sim.settings import SimulatorSettings
from ..sim.simulator import Simulator

__all__ = ["simulate_report", "series_to_csv", "parse_bang_bang", "parse_rate", "MAX_STEPS", "MAX_SAMPLES"]

#: Work bound of one simulation, checked before it runs: at least duration / max_step
#: steps (duration / step with a fixed step), and one more at every time of a command
#: file inside the run (the integrator stops at each).  A step took 45 us (adaptive, a
#: 100 s slew) to 0.8 ms (fixed 1e-4 s steps) of CPU here: 1e6 steps are 1 to 13 minutes.
#: The default max_step 0.1 s reaches the bound at the CLI's longest duration, 1e5 s.
MAX_STEPS = 1_000_000
#: Most output samples (duration / sample_dt) kept in memory
MAX_SAMPLES = 1_000_000


class _Recording:
    """The simulator as :func:`srms_core.sim.scenarios.run` drives it, keeping every
    sampled state as it comes, so that an interrupted run still has its samples."""

    def __init__(self, sim):
        self._sim = sim
        self.states: list = []

    def __getattr__(self, name):
        return getattr(self._sim, name)

    def advance(self, dt, samples=None):
        if not self.states:  # the start, as run() samples it (after the events at t = 0)
            self.states.append(self._sim.state())
        out = self._sim.advance(dt, samples)
        if out:
            self.states.extend(out)
        return out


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
                    sample_dt: float | None = None, keep_partial: bool = False, shaper: str | None = None,
                    shaper_modes: int = 3, vibration_tolerance: float = 0.05,
                    settings: SimulatorSettings | None = None, **sim_kw) -> dict:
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
        CSV of time-varying commands (:func:`srms_core.reduced.profiles.read_command_file`).
        The commanded joints' brakes are released at t = 0.
    initial_modal : sequence of k floats, optional
        Initial elastic coordinates (link 1 first).
    initial_static_load : (FX, FY) [N], optional
        Start from the static deflection under this force at the payload centre
        (Shuttle frame), every joint locked.
    progress : callable(fraction in [0, 1]), optional
    sample_dt : float [s], optional
        Output interval (default duration / 1000, at most 0.5 s).
    keep_partial : bool
        On KeyboardInterrupt during the run, return the series up to the interrupt with
        ``partial`` true (the caller re-raises) instead of raising.
    shaper : 'zv', 'zvd', 'ei' or 'auto', optional
        Convolve the one slew input (rate, bang_bang or smooth_bang_bang) with the input shaper
        designed for its joint over its planned path (:func:`srms_core.shaping.design.simulation_shaper`;
        ``shaper_modes`` modes at most, EI tolerance ``vibration_tolerance``); ``summary.shaper``.
    settings : SimulatorSettings, optional
        The simulator's settings; ``**sim_kw``: its fields (basis, max_frequency,
        modes_per_link, foreshortening, damping_ratio, method, step, rtol, atol, rho_inf, ...),
        which build the settings (with ``settings``: replace its fields).

    Returns
    -------
    dict: ``t`` (n,), ``theta``/``theta_dot``/``effort`` (n, 3), ``modal``/``modal_dot``
    (n, k), ``tip_deflection``/``ee_tip_deflection`` (n, 3) [m, Shuttle frame],
    ``shuttle_pose`` (n, 3), ``energy`` (n,), for the free base ``linear_momentum``
    (n, 2) and ``angular_momentum`` (n,); ``modal_labels``, ``summary``, ``inputs``.
    """
    duration = number("duration", duration, 0.0, MAX_DURATION, low_open=True, unit="s")
    if sample_dt is None:
        sample_dt = min(0.5, duration / 1000.0)
    sample_dt = number("sample_dt", sample_dt, 0.0, duration, low_open=True, unit="s")
    if duration / sample_dt > MAX_SAMPLES:
        raise ValueError(f"sample_dt (--sample-dt): {duration:g} s / {sample_dt:g} s = {duration / sample_dt:.3g} "
                         f"samples, above the bound of {MAX_SAMPLES:.0e}: sample less often")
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
    settings = SimulatorSettings(**sim_kw) if settings is None else settings.replace(**sim_kw)
    sim = Simulator(released(arm, used), settings=settings)
    _check_work(sim, duration, cf)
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
    shaping = None
    if shaper is not None:
        slews = [(x[0] - 1, m, t) for x, m, t in ((bb, "effort", bb and 2 * bb[2]), (sb, "effort", sb and 2 * sb[2]),
                                                   (rt, "velocity", rt and rt[2])) if x]
        if len(slews) != 1 or (rt and rt[3] is not None):
            raise ValueError("--shaper shapes one slew: give exactly one of --rate (without T_BRAKE_S), --bang-bang, "
                             "--smooth-bang-bang")
        js, mode, t_move = slews[0]
        # the CLI's names (the design below names its own parameters)
        shaper_modes = integer("--shaper-modes", shaper_modes, 1, 40)
        vibration_tolerance = check_vibration_tolerance(vibration_tolerance, "--vibration-tolerance")
        shaped, shaping = simulation_shaper(sim.arm, js, mode, sim.drives.profile[js], t_move, shaper, shaper_modes,
                                            vibration_tolerance=vibration_tolerance, damping_ratio=sim.damping_ratio,
                                            max_frequency=sim.cutoff_frequency, drive_params=sim.drives.params,
                                            settings=sim.simulator_settings)
        sim.set_profile(js, mode, shaped)
    if initial_modal is not None:
        sim.set_modal(initial_modal)
    if initial_static_load is not None:
        sim.set_static_load(initial_static_load)
    locked0 = sim.locked
    rec = _Recording(sim)
    partial = False
    try:
        ser = run(rec, duration, sample_dt, events, progress)
    except KeyboardInterrupt:  # Ctrl-C, SIGTERM (the CLI): the samples so far, marked partial
        if not keep_partial or len(rec.states) < 1:
            raise
        ser, partial = Series.of(rec.states), True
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
    inputs["shaper"] = shaper
    out = {
        "schema": "srms.simulate/1",
        "inputs": inputs,
        "frames": {"tip_deflection": "Shuttle body frame (x along the Shuttle axis, y in the arm plane), m",
                   "angular_momentum": "about the inertial origin (reference position of O1), kg m^2/s"},
        "partial": partial,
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
    if shaping:
        summary["shaper"] = shaping
    quiet = [2 * x[2] for x in (bb, sb) if x] + [x[2] for x in (rt,) if x] + [e[0] for e in events]
    quiet += [float(tb.t[-1]) for _, tb in cf.values()]
    quiet += [shaping["move_end_s"]] if shaping else []
    t_quiet = max([0.0] + quiet)
    if t_quiet < duration and np.count_nonzero(ser.t >= t_quiet) >= 6:
        summary["residual_vibration"] = residual_vibration(ser, t_quiet)
    out["summary"] = summary
    out["warnings"] = list(domain_warnings(arm))     # parameters outside the certified domain
    if not used and not events:
        out["warnings"] += _energy_growth_warnings(E, sim.cutoff_frequency)
    out["warnings"] += _unresolved_mode_warnings(sim)
    out["warnings"] += _energy_excess_warnings(sim)
    return out


def _energy_excess_warnings(sim) -> list[str]:
    """A warning if the energy ledger (:mod:`srms_core.sim.energy_ledger`) removed energy that
    the steps created above the start plus the drives' work, or found such an excess, by
    more than EXCESS_WARNING of its scale."""
    st = sim.statistics()
    x, removed = st["energy_excess"], st["energy_removed"]
    out = []
    if removed > EXCESS_WARNING:
        out.append(f"the steps created {removed:.2g} of the energy scale above the start plus the drives' work "
                   f"(integration error), removed from the velocities with the momenta kept; a smaller rtol "
                   f"usually reduces it")
    if x is not None and x > EXCESS_WARNING:
        out.append(f"the energy exceeded its start plus the drives' work by {x:.2g} of the energy scale")
    return out


def _unresolved_mode_warnings(sim) -> list[str]:
    """A warning if the run's inputs excited modes the step control left unresolved
    (``Simulator.unresolved_excited_modes``: above a user's max_frequency cap, or above the
    basis's limit): their vibration is damped, the deflection history errs by about their share."""
    modes = sim.unresolved_excited_modes
    if not modes:
        return []
    listed = ", ".join(f"{m['frequency_rad_s']:g} rad/s ({m['share']:.1%})" for m in modes[:6])
    where = (f"above max_frequency = {sim.max_frequency:g} rad/s" if sim.mode_resolution == "cap"
             else "above the limit of the Craig-Bampton basis")
    return [f"the inputs excite {len(modes)} mode(s) {where} that are left unresolved (quasi-static, "
            f"damped): {listed} (participation in the step response); the deflection history may err "
            f"by about these shares; omit max_frequency (automatic mode resolution) or raise it"]


def _check_work(sim, duration: float, commands: dict) -> None:
    """ValueError when the run would take more than :data:`MAX_STEPS` steps."""
    step = sim.step or sim.max_step
    name = "step (--step)" if sim.step else "max_step (--max-step)"
    stops = len({float(x) for _, tb in commands.values() for x in tb.t if 0.0 < x <= duration})
    n = duration / step + stops
    if n > MAX_STEPS:
        where = f" + {stops} command-file times inside the run" if stops else ""
        raise ValueError(f"{name}: duration {duration:g} s / {step:g} s{where} = {n:.6g} steps, above the work "
                         f"bound of {MAX_STEPS:.0e} steps: a longer step, a shorter run or fewer command rows")


#: Relative energy growth above which a run without inputs is flagged
ENERGY_GROWTH_TOL = 1e-3


def _energy_growth_warnings(energy, max_frequency: float) -> list[str]:
    """A warning if the energy (n,) [J] of a run without inputs (a free vibration, which
    damping can only decrease) grows by more than ENERGY_GROWTH_TOL: the modes above the
    cut-off then carry the motion unresolved and the steps pump energy into them (a
    constraint-shape start with high_mode_damping 0: 3.58 J -> 3.90 J in 1 s)."""
    E = np.asarray(energy, dtype=float)
    growth = float(np.max(E) - E[0]) if len(E) else 0.0
    if not growth > ENERGY_GROWTH_TOL * abs(E[0]) + 1e-12:
        return []
    return [f"the energy of this run without inputs grew from {E[0]:.6g} J to {np.max(E):.6g} J "
            f"({growth / max(abs(E[0]), 1e-300):+.2%}): not a solution of the model; modes above the "
            f"cut-off ({max_frequency:g} rad/s) carry the motion unresolved: raise high_mode_damping or "
            f"max_frequency"]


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
    lines = [f"# partial: interrupted at t = {report['t'][-1]:g} s of {report['inputs']['duration_s']:g} s"] \
        if report.get("partial") else []
    lines += [",".join(cols)] + [",".join(f"{v:.10g}" for v in r) for r in rows]
    return "\n".join(lines) + "\n"
