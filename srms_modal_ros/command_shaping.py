"""The simulator node's input shaping (no rclpy): with ``shaping.enabled`` every joint command
(joint_commands, ~/commands) and ~/joint_trajectory reaches the core simulator as its setpoint
profile convolved with the impulse train of the shaper of the joint's drive
(:class:`srms_core.shaping.profile.ShapedProfile`), designed at the present configuration
(the model's arm at the joints' present angles, to :data:`ANGLE_STEP_DEG`) and brake state
(:func:`srms_core.shaping.design.design_shaper`), redesigned when either changes.  A joint
whose shaper cannot be designed (locked, no excited mode above the participation tolerance)
gets its command unshaped; ``unshaped`` says why (the node warns and counts it)."""
from __future__ import annotations

import numpy as np

from srms_core.reduced.profiles import Table
from srms_core.shaping.design import design_shaper
from srms_core.shaping.profile import ShapedProfile

__all__ = ["CommandShaping", "ANGLE_STEP_DEG", "SHAPING_KEYS"]

#: The design's joint angles: the present ones rounded to this [deg] (a redesign per step of it).
ANGLE_STEP_DEG = 1.0
SHAPING_KEYS = ("shaping.enabled", "shaping.shaper", "shaping.modes", "shaping.vibration_tolerance")


class CommandShaping:
    """Shaped setpoints of the core simulator ``sim`` for the node's parameters ``values``."""

    def __init__(self, designer=design_shaper):
        self._designer = designer
        self._designs = {}  # design key -> ShaperDesign or the ValueError text
        self._history = {}  # joint -> (mode, times, values): the commanded (unshaped) setpoints
        self.in_force = {}  # joint -> ShaperDesign of the last shaped command
        self.unshaped = []  # [(joint, reason)] of the last call

    # -- design ---------------------------------------------------------------------------
    @staticmethod
    def _arm(sim):
        theta = np.round(np.degrees(np.asarray(sim.state().theta, dtype=float)) / ANGLE_STEP_DEG) * ANGLE_STEP_DEG
        return sim.arm.with_configuration(locked=tuple(bool(b) for b in sim.locked),
                                          theta_deg=tuple(float(t) + 0.0 for t in theta))

    def design(self, sim, values, j: int, drive: str):
        """(ShaperDesign or None, reason) of joint ``j``'s ``drive`` now; cached per configuration."""
        arm = self._arm(sim)
        key = (id(sim), j, drive, tuple(arm.locked), tuple(arm.theta_deg),
               *(values[k] for k in SHAPING_KEYS[1:]))
        if key not in self._designs:
            if len(self._designs) > 256:
                self._designs.clear()
            if arm.locked[j]:
                self._designs[key] = f"joint {j + 1} is locked (brake on): nothing to shape"
            else:
                try:
                    self._designs[key] = self._designer(
                        arm, j, values["shaping.shaper"], drive, values["shaping.modes"],
                        vibration_tolerance=values["shaping.vibration_tolerance"],
                        damping_ratio=getattr(sim, "damping_ratio", 0.0),
                        max_frequency=sim.max_frequency, drive_params=sim.drives.params)
                except ValueError as e:
                    self._designs[key] = str(e)
        d = self._designs[key]
        return (None, d) if isinstance(d, str) else (d, "")

    # -- commands -------------------------------------------------------------------------
    def _start(self, sim, j, mode):
        """The joint's present commanded setpoint of ``mode`` (the history's, else rest / the angle)."""
        h = self._history.get(j)
        t = sim.time
        if h is not None and h[0] == mode:
            return Table(h[1], h[2])(t)
        return float(sim.state().theta[j]) if mode == "position" else 0.0

    def _profile(self, sim, values, j, mode, times, vals):
        """The joint's profile (times [s] sim time, values): shaped if its shaper can be designed."""
        self._history[j] = (mode, list(times), list(vals))
        d, reason = self.design(sim, values, j, mode)
        base = Table(times, vals)
        if d is None:
            self.unshaped.append((j, reason))
            self.in_force.pop(j, None)
            return base
        self.in_force[j] = d
        return ShapedProfile(base, d.shaper, rest=float(vals[0]))

    def commands(self, sim, values, mode: str, commands, ramp: float) -> None:
        """[(joint, value)] setpoints of ``mode``, ramped over ``ramp`` [s], all or nothing."""
        self.unshaped = []
        if not values["shaping.enabled"]:
            self._history.clear()
            self.in_force.clear()
            return sim.set_commands([(j, mode, v) for j, v in commands], ramp=ramp)
        t, profiles = sim.time, []
        for j, value in commands:
            value = float(value)
            h = self._history.get(j)
            if h is not None and h[0] == mode and h[2][-1] == value and sim.drives.mode[j] == mode:
                continue  # unchanged target: the integrator goes on
            old = self._start(sim, j, mode)
            keep = self._kept(sim, values, j, mode, t)
            times, vals = keep[0] + [t, t + max(ramp, 1e-9)], keep[1] + [old, value]
            profiles.append((j, mode, self._profile(sim, values, j, mode, times, vals)))
        if profiles:
            try:
                sim.set_profiles(profiles)
            except ValueError:
                for j, _, _ in profiles:
                    self._history.pop(j, None)
                raise

    def _kept(self, sim, values, j, mode, t):
        """Rows of the joint's history the shaper still reads at ``t`` (the last shaper's length back)."""
        h = self._history.get(j)
        if h is None or h[0] != mode:
            return [], []
        d = self.in_force.get(j)
        back = t - (d.added_time if d is not None else 0.0) - 1e-9
        rows = [(a, b) for a, b in zip(h[1], h[2]) if a <= t]
        older = [r for r in rows if r[0] < back]
        rows = older[-1:] + [r for r in rows if r[0] >= back]
        return [a for a, _ in rows], [b for _, b in rows]

    def trajectory(self, sim, values, tables) -> None:
        """[(joint, times [s], positions [rad])] position tables (sim_support.trajectory_tables)."""
        self.unshaped = []
        if not values["shaping.enabled"]:
            return sim.set_profiles([(j, "position", Table(ts, vs)) for j, ts, vs in tables])
        sim.set_profiles([(j, "position", self._profile(sim, values, j, "position", ts, vs)) for j, ts, vs in tables])

    def reset(self) -> None:
        """After ~/reset or a brake change: no commanded history."""
        self._history.clear()
        self.in_force.clear()
        self._designs.clear()   # keyed by id(sim): a rebuilt simulator may reuse the old one's id

    # -- /diagnostics ---------------------------------------------------------------------
    def report(self, values, joints) -> dict:
        """/diagnostics values: the shaper in force per joint (kind, modes' frequencies, delay)."""
        out = {"shaping_enabled": bool(values["shaping.enabled"]), "shaping_shaper": values["shaping.shaper"]}
        if not values["shaping.enabled"]:
            return out
        for j, d in sorted(self.in_force.items()):
            name = joints[j]
            out[f"shaping_{name}_kind"] = "+".join(m["kind"] for m in d.modes)
            out[f"shaping_{name}_modes_rad_s"] = ", ".join(f"{m['omega_rad_s']:.6g}" for m in d.modes)
            out[f"shaping_{name}_added_delay_s"] = float(d.added_time)
        return out

