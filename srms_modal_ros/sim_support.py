"""The simulator node's pure part (no rclpy): its parameters, command checking and
wall-clock pacing of a fixed integration step."""
from __future__ import annotations

import math
from typing import Mapping, Sequence

from .ros_params import NodeParam

__all__ = ["SIM_PARAMS", "INTERFACES", "CommandError", "joint_state_command", "array_command",
           "substeps_per_period", "Pacer"]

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
    NodeParam("integration_step", 0.01, "fixed step of the simulation: commands are sampled and held "
              "over each step, which the core integrates adaptively (DOP853, rtol 1e-9); 1/publish_rate "
              "must be a whole number of steps", unit="s", low=1e-4, high=0.1),
    NodeParam("real_time_factor", 1.0, "simulated seconds per wall second; 0 = as fast as possible",
              low=0.0, high=1000.0),
    NodeParam("damping_ratio", 0.0, "modal damping ratio of the flexible modes (applied at ~/reset)",
              low=0.0, high=1.0, high_inclusive=False),
    NodeParam("modes_per_link", 1, "assumed modes per link in the reduced model (applied at ~/reset)",
              low=1, high=4),
    NodeParam("integrator.method", "DOP853", "scipy integrator of the core (applied at ~/reset); the "
              "default DOP853 at rtol 1e-9 conserves energy to the diagnostics' 1e-3; RK45 at rtol 1e-6 "
              "is faster under commands that change every step (see msg_docs/ros.md)",
              choices=("DOP853", "RK45", "Radau", "BDF", "LSODA")),
    NodeParam("integrator.rtol", 1e-9, "relative tolerance of the integrator (applied at ~/reset)",
              low=1e-13, high=0.1),
    NodeParam("integrator.atol", 1e-12, "absolute tolerance of the integrator, in state units "
              "(applied at ~/reset)", low=1e-15, high=1.0),
    NodeParam("start_paused", False, "start paused (advance with ~/step or unpause with ~/pause false)",
              read_only=True),
    NodeParam("publish_clock", True, "publish rosgraph_msgs/Clock on /clock (only while this node's "
              "use_sim_time is false: it then owns time)"),
    NodeParam("frame_id", "srms_base", "frame of tip_deflection: the Shuttle body frame (x along the "
              "Shuttle axis, y in the arm plane; with a fixed base the model's inertial frame)"),
    NodeParam("diagnostics_period", 1.0, "wall seconds between /diagnostics messages", unit="s",
              low=0.05, high=60.0),
)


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


def substeps_per_period(publish_rate: float, step: float) -> int:
    """Integration steps per publish period; ValueError unless a whole number."""
    n = (1.0 / publish_rate) / step
    k = round(n)
    if k < 1 or abs(n - k) > 1e-9 * max(1.0, n):
        raise ValueError(f"1/publish_rate = {1.0 / publish_rate:g} s must be a whole number of "
                         f"integration_step = {step:g} s (got {n:.6g} steps)")
    return k


class Pacer:
    """How many fixed steps are due at a wall time for a real-time factor.

    Simulated time is advanced only in whole steps; timer jitter changes how many
    are taken per tick, never their size.  When more than ``max_lag`` wall seconds
    behind (a stall, or a simulation slower than asked), the lag is dropped and
    counted in ``overruns`` instead of bursting."""

    def __init__(self, step: float, rtf: float, max_lag: float = 0.25):
        self.step, self.rtf, self.max_lag = step, rtf, max_lag
        self.overruns = 0
        self._wall0 = None
        self._done = 0

    def restart(self, wall: float) -> None:
        self._wall0, self._done = wall, 0

    def due(self, wall: float) -> int:
        if self.rtf <= 0.0:
            raise ValueError("as fast as possible: no pacing")
        if self._wall0 is None:
            self.restart(wall)
        target = int(math.floor((wall - self._wall0) * self.rtf / self.step + 1e-9))
        n = target - self._done
        if n * self.step > self.max_lag * self.rtf:  # more than max_lag behind: drop the lag
            self.overruns += 1
            self.restart(wall)
            return 0
        return max(n, 0)

    def took(self, n: int) -> None:
        self._done += n
