"""The simulator node's pure part (no rclpy): its parameters and command checking (its
time and pacing: pacing.py; free-run batches: batching.py; model rebuilds: rebuild.py;
/diagnostics: sim_diagnostics.py)."""
from __future__ import annotations

import math
from typing import Mapping, Sequence

from .pacing import Pacer, substeps_per_period  # noqa: F401 -- re-exported (their home until pacing.py)
from .ros_params import NodeParam
from .trajectory_feedback import TRAJECTORY_PARAMS
from srms_core.reduced.joints import DriveParams

_DRIVES = DriveParams()  # the core's drive defaults: those of the servo.* parameters

__all__ = ["SIM_PARAMS", "INTERFACES", "CommandError", "joint_state_command", "array_command",
           "trajectory_tables", "braked_joints", "set_commands", "set_trajectory", "substeps_per_period", "Pacer"]

INTERFACES = ("effort", "velocity", "position")
DEFAULT_JOINTS = ["shoulder_pitch", "elbow_pitch", "wrist_pitch"]

SIM_PARAMS = (
    NodeParam("joints", DEFAULT_JOINTS, "names of joints 1-3 (shoulder, elbow, wrist): joint_states "
              "order, joint_commands matching, ~/commands order", length=3),
    NodeParam("command_interface", "velocity", "field of joint_commands / meaning of ~/commands that "
              "drives the joints: effort [N m], velocity [rad/s] (rate servo) or position [rad]",
              choices=INTERFACES),
    NodeParam("publish_rate", 100.0, "joint_states, tip_deflection, ~/modal_state and /clock per "
              "second of simulated time; ~/step advances 1/publish_rate", unit="Hz", low=1.0, high=1000.0),
    NodeParam("integration_step", 0.01, "step of the simulation clock: commands are taken and ramped over "
              "one step (first-order hold), the integrator's fixed step unless integrator.step or "
              "integrator.adaptive say otherwise; 1/publish_rate must be a whole number of steps",
              unit="s", low=1e-4, high=0.1),
    NodeParam("real_time_factor", 1.0, "simulated seconds per wall second; 0 = as fast as possible",
              low=0.0, high=1000.0),
    NodeParam("free_run.periods", 0, "real_time_factor 0: publish periods integrated per executor turn in "
              "one call of the core; 0 = as many as take about 20 ms of wall time (at most 10), n = exactly n, "
              "so that the integrator's steps, and the results, do not depend on wall time", low=0, high=10),
    NodeParam("damping_ratio", 0.0, "modal damping ratio of the flexible modes (applied at ~/reset)",
              low=0.0, high=1.0, high_inclusive=False),
    NodeParam("basis", "craig-bampton", "link shapes of the reduced model: craig-bampton (constraint shapes, "
              "fixed-interface modes below max_frequency and their static correction), modes (the exact modes "
              "of the servo-held configuration, modes_per_link per link), clamped-free (applied at ~/reset)",
              choices=("craig-bampton", "modes", "clamped-free")),
    NodeParam("max_frequency", 0.0, "0 = automatic: the modes below 30 rad/s and those above that the "
              "commands excite are resolved (adaptive step), the others quasi-static; a number > 0 caps the "
              "resolved modes (excited modes above it: integrator_unresolved_excited_modes in /diagnostics); "
              "fixed-interface link modes below it (0: 30) join the basis (applied at ~/reset)",
              unit="rad/s", low=0.0, high=1e5),
    NodeParam("modes_per_link", 1, "shapes per link of the modes and clamped-free bases (applied at ~/reset)",
              low=1, high=4),
    NodeParam("high_mode_damping", 0.01, "damping ratio of the modes above max_frequency: their "
              "vibration, which the basis does not represent, dies out; their quasi-static deflection is "
              "kept (applied at ~/reset)", low=0.0, high=10.0),
    NodeParam("foreshortening", True, "second-order axial shortening of the bent links: the geometric "
              "nonlinearity of large slews (applied at ~/reset)"),
    NodeParam("integrator.method", "generalized-alpha", "generalized-alpha (implicit, Newton on the "
              "analytic Jacobian) or reference (scipy's adaptive integrator.reference_solver; slow, for "
              "verification) (applied at ~/reset)", choices=("generalized-alpha", "reference")),
    NodeParam("integrator.reference_solver", "DOP853", "scipy solver of the reference method (applied at ~/reset)",
              choices=("DOP853", "RK45", "Radau", "BDF", "LSODA")),
    NodeParam("integrator.step", 0.0, "fixed generalized-alpha step; 0 = integration_step (applied at ~/reset)",
              unit="s", low=0.0, high=0.1),
    NodeParam("integrator.adaptive", True, "error-controlled steps (integrator.rtol/atol, at most "
              "integrator.max_step), as the core simulator's default; false: fixed steps (integrator.step), bounded cost "
              "per step, accuracy of the stiff rotor mode only for steps well below 1 ms (applied at ~/reset)"),
    NodeParam("integrator.max_step", 0.1, "largest error-controlled step, the core simulator's default "
              "(a step also ends at every command and, at real_time_factor > 0, at every publication; "
              "published states between steps are interpolated to the steps' accuracy) (applied at ~/reset)",
              unit="s", low=1e-4, high=10.0),
    NodeParam("integrator.rho_inf", 0.98, "generalized-alpha spectral radius at infinite frequency "
              "(1: no numerical dissipation) (applied at ~/reset)", low=0.0, high=1.0),
    NodeParam("integrator.rtol", 1e-6, "relative tolerance of the adaptive or reference integrator "
              "(applied at ~/reset)", low=1e-13, high=0.1),
    NodeParam("integrator.atol", 1e-9, "absolute tolerance of the adaptive or reference integrator "
              "(applied at ~/reset)", low=1e-15, high=1.0),
    NodeParam("start_paused", False, "start paused (advance with ~/step or unpause with ~/pause false)",
              read_only=True),
    NodeParam("publish_clock", True, "publish rosgraph_msgs/Clock on /clock (only while this node's "
              "use_sim_time is false: it then owns time)"),
    NodeParam("frame_id", "srms_base", "frame of tip_deflection: the Shuttle body frame (x along the "
              "Shuttle axis, y in the arm plane; with a fixed base the model's inertial frame)"),
    NodeParam("diagnostics_period", 1.0, "wall seconds between /diagnostics messages", unit="s",
              low=0.05, high=60.0),
    NodeParam("arm_shape.rate", 10.0, "~/arm_shape (the deflected arm, visualization_msgs/MarkerArray) "
              "per second of simulated time, at publish times (at real_time_factor 0 also at most 2 "
              "arm_shape.rate per wall second); 0 = not published", unit="Hz", low=0.0, high=1000.0),
    NodeParam("arm_shape.scale", 1.0, "magnification of the elastic deflection drawn on ~/arm_shape, about "
              "the rigid arm at the same joint angles (1 = as simulated)", low=0.0, high=1.0e4),
    NodeParam("shaping.enabled", False, "input shaping: joint commands and ~/joint_trajectory reach the simulator "
              "convolved with the impulse train of the shaper of each joint's drive, designed at the present "
              "configuration and brake state (redesigned when either changes); a joint whose shaper cannot be "
              "designed (locked, no excited mode) is commanded unshaped, warned and counted (shaping_unshaped)"),
    NodeParam("shaping.shaper", "zvd", "shaper kind: zv, zvd, ei or auto (the shortest of them that meets "
              "shaping.vibration_tolerance)", choices=("zv", "zvd", "ei", "auto")),
    NodeParam("shaping.modes", 3, "most vibration modes shaped per joint (the first ones the drive excites)",
              low=1, high=10),
    NodeParam("shaping.vibration_tolerance", 0.05, "EI's residual vibration V_tol at the design frequency (and "
              "the auto kind's target)", low=0.0, high=1.0, low_inclusive=False, high_inclusive=False),
) + TRAJECTORY_PARAMS + tuple(
    NodeParam(f"servo.{name}", default, f"{what} per joint (shoulder, elbow, wrist) of the drives' servos, "
              "srms_core DriveParams." + name + " (applied at ~/reset)", unit=unit, low=0.0, high=1e12,
              length=3, low_inclusive=False)
    for name, default, what, unit in (
        ("position_kp", _DRIVES.position_kp.tolist(), "position-loop stiffness Kp", "N m/rad"),
        ("position_kd", _DRIVES.position_kd.tolist(), "position-loop damping Kd", "N m s/rad"),
        ("rate_gain", _DRIVES.rate_gain.tolist(), "rate-servo gain Kv", "N m s/rad")))


class CommandError(ValueError):
    """A rejected command message; the text says why."""


def _finite(values, what) -> list:
    out = [float(v) for v in values]
    bad = [i for i, v in enumerate(out) if not math.isfinite(v)]
    if bad:
        raise CommandError(f"{what}: non-finite value(s) at index {bad}")
    return out


def joint_state_command(joints: Sequence[str], interface: str, names: Sequence[str],
                        fields: Mapping[str, Sequence[float]]) -> list[tuple[int, float]]:
    """A sensor_msgs/JointState command -> [(joint index, value)].

    Matched by name; the array named ``interface`` must have one entry per name.
    Names of other joints are ignored (a robot-wide command topic); a message that
    drives none of ours, a wrong length or a non-finite value rejects the message."""
    values = fields.get(interface, ())
    if len(values) != len(names):
        raise CommandError(f"joint_commands: '{interface}' has {len(values)} entries for {len(names)} "
                           f"names (command_interface is '{interface}')")
    if len(set(names)) != len(names):
        raise CommandError(f"joint_commands: duplicate joint names {list(names)}")
    index = {n: j for j, n in enumerate(joints)}
    picked = [(index[n], v) for n, v in zip(names, values) if n in index]
    if not picked:
        raise CommandError(f"joint_commands: none of {list(names)} is one of ours {list(joints)}")
    vals = _finite(values, f"joint_commands '{interface}'")  # any entry, ours or not: rejected whole
    return [(index[n], v) for n, v in zip(names, vals) if n in index]


def array_command(joints: Sequence[str], data: Sequence[float]) -> list[tuple[int, float]]:
    """A std_msgs/Float64MultiArray on ~/commands: one value per joint, ``joints`` order."""
    if len(data) != len(joints):
        raise CommandError(f"~/commands: {len(data)} values, expected {len(joints)} (order {list(joints)})")
    return list(enumerate(_finite(data, "~/commands")))


def trajectory_tables(joints: Sequence[str], names: Sequence[str], points: Sequence[tuple],
                      t_start: float, current: Sequence[float]) -> list[tuple[int, list, list]]:
    """A trajectory_msgs/JointTrajectory -> [(joint index, times [s], positions [rad])] of
    linear position tables in sim time, as joint_trajectory_controller takes it.

    ``points``: (time_from_start [s], positions, velocities) per point; ``t_start``: sim
    time of time_from_start = 0; ``current``: the joints' positions now, the table's first
    row when the first point lies after ``t_start`` (the motion starts where the arm is).
    Rejected (CommandError, nothing applied): no names or points, duplicate or unknown
    joint names, a point whose positions (or non-empty velocities) do not have one entry
    per name, a non-finite time or position, times not strictly increasing or negative."""
    if not names:
        raise CommandError("~/joint_trajectory: no joint_names")
    if len(set(names)) != len(names):
        raise CommandError(f"~/joint_trajectory: duplicate joint names {list(names)}")
    index = {n: j for j, n in enumerate(joints)}
    unknown = [n for n in names if n not in index]
    if unknown:
        raise CommandError(f"~/joint_trajectory: unknown joint(s) {unknown}; ours are {list(joints)}")
    if not points:
        raise CommandError("~/joint_trajectory: no points")
    times = []
    for k, (t, positions, velocities) in enumerate(points, start=1):
        if len(positions) != len(names):
            raise CommandError(f"~/joint_trajectory: point {k} has {len(positions)} positions for "
                               f"{len(names)} joint names")
        if len(velocities) not in (0, len(names)):
            raise CommandError(f"~/joint_trajectory: point {k} has {len(velocities)} velocities for "
                               f"{len(names)} joint names")
        if not math.isfinite(t) or t < 0.0:
            raise CommandError(f"~/joint_trajectory: point {k} time_from_start {t!r} s (finite, >= 0)")
        _finite(list(positions) + list(velocities), f"~/joint_trajectory point {k}")
        if times and t <= times[-1]:
            raise CommandError(f"~/joint_trajectory: times must increase: point {k} at {t:g} s after "
                               f"{times[-1]:g} s")
        times.append(float(t))
    out = []
    for i, name in enumerate(names):
        j = index[name]
        ts = [t_start + t for t in times]
        vs = [float(p[i]) for _, p, _ in points]
        if times[0] > 0.0:
            ts.insert(0, t_start)
            vs.insert(0, float(current[j]))
        out.append((j, ts, vs))
    return out


def set_commands(sim, mode: str, commands: Sequence[tuple[int, float]], ramp: float) -> None:
    """[(joint index, value)] as setpoints of ``mode`` of the core simulator ``sim``, all or
    nothing (the core checks every limit first, ValueError); a new setpoint of an unchanged
    mode is ramped over ``ramp`` seconds (first-order hold), an unchanged one leaves the
    integrator alone."""
    sim.set_commands([(j, mode, value) for j, value in commands], ramp=ramp)


def set_trajectory(sim, joints: Sequence[str], stamp_ns: int, names: Sequence[str], points: Sequence[tuple],
                   t_ns: int, apply=None) -> None:
    """A trajectory (header stamp [ns], joint names, points as :func:`trajectory_tables`
    takes them) as position tables of the core simulator ``sim`` at node time ``t_ns``:
    from the stamp (0: now), starting from the joints' present angles; all or nothing; ``apply(tables)``
    instead of plain position tables if given.  Returns the tables (the reference of trajectory_feedback)."""
    from srms_core.reduced.profiles import Table
    t0 = sim.time + ((stamp_ns - t_ns) * 1e-9 if stamp_ns else 0.0)
    tables = trajectory_tables(joints, names, points, t0, sim.state().theta)
    if apply is not None:  # e.g. the node's input shaping (command_shaping.CommandShaping.trajectory)
        apply(tables)
    else:
        sim.set_profiles([(j, "position", Table(ts, vs)) for j, ts, vs in tables])
    return tables


def braked_joints(joints: Sequence[str], locked: Sequence[bool], names: Sequence[str]) -> list[str]:
    """The names among ``names`` of our joints whose brake is on (``locked``, joints order)."""
    return [n for n in names if n in joints and locked[list(joints).index(n)]]
