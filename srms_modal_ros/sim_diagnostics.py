"""The simulator node's /diagnostics content (no rclpy): counters, the energy reference of
the conservation check, the achieved real-time factor, and the status level and message.
Levels are diagnostic_msgs/DiagnosticStatus's: 0 OK, 1 WARN, 2 ERROR."""
from __future__ import annotations

from srms_core.sim.energy_ledger import EXCESS_WARNING

__all__ = ["OK", "WARN", "ERROR", "SimDiagnostics", "DRIFT_LIMIT", "node_report"]

OK, WARN, ERROR = 0, 1, 2
#: relative energy drift flagged without commands or damping
DRIFT_LIMIT = 1e-3
COUNTERS = ("commands_received", "commands_rejected", "trajectories_received", "trajectories_rejected",
            "trajectories_braked", "shaping_unshaped")


class SimDiagnostics:
    """What /diagnostics reports between two messages and since the last reference."""

    def __init__(self, wall: float | None = None):
        self.stats = dict.fromkeys(COUNTERS, 0) | {"steps": 0, "step_wall_s": 0.0}
        #: (wall [s], sim time [ns]) of the last message (the first window starts at ``wall``)
        self.window = None if wall is None else (wall, 0)
        self.energy_ref, self.passive = None, True

    def count(self, counter: str) -> None:
        self.stats[counter] += 1

    def stepped(self, n: int, wall: float) -> None:
        """n integration steps took ``wall`` seconds."""
        self.stats["steps"] += n
        self.stats["step_wall_s"] += wall

    def commanded(self) -> None:
        """A command was applied: no longer passive; new energy reference."""
        self.passive, self.energy_ref = False, None

    def new_reference(self) -> None:
        """The brakes changed: the next published energy is the reference."""
        self.energy_ref = None

    def restart(self) -> None:
        """A reset: passive again, new reference."""
        self.passive, self.energy_ref = True, None

    def published(self, energy: float) -> None:
        """A state was published: the first after a (re)start is the energy reference."""
        if self.energy_ref is None:
            self.energy_ref = float(energy)

    def report(self, wall: float, t_ns: int, energy: float, *, fault=None, rebuilding=False, rebuild_error=None,
               paused=False, rtf=1.0, damping_ratio=0.0, step=0.0, substeps=1, overruns=0, integrator=None,
               pending_reset=False, shaping=None) -> tuple[int, str, dict]:
        """(level, message, values) of the message at wall time ``wall`` [s] and sim time
        ``t_ns``; starts the next window (achieved factor, mean step time). ``integrator``:
        the core's statistics, reported as ``integrator_<key>``; ``shaping``: the input shaper in force
        (command_shaping.CommandShaping.report: shaping_enabled, shaping_shaper, per shaped joint
        shaping_<joint>_kind / _modes_rad_s / _added_delay_s)."""
        w0, s0 = self.window if self.window is not None else (wall, t_ns)
        self.window = (wall, t_ns)
        ref = self.energy_ref if self.energy_ref is not None else energy
        drift = (energy - ref) / max(abs(ref), 1e-12)
        achieved = (t_ns - s0) * 1e-9 / (wall - w0) if wall > w0 else 0.0
        level, message = OK, "running"
        if fault:
            level, message = ERROR, fault
        elif rebuilding:
            level, message = WARN, "reset in progress"
        elif rebuild_error:
            level, message = WARN, rebuild_error
        elif paused:
            message = "paused"
        elif rtf > 0 and wall > w0 and achieved < 0.9 * rtf:
            level, message = WARN, "slower than real_time_factor"
        if self.passive and damping_ratio == 0.0 and abs(drift) > DRIFT_LIMIT:
            level, message = WARN, f"energy drift above {DRIFT_LIMIT:g} without commands or damping"
        removed = (integrator or {}).get("energy_removed") or 0.0
        if level == OK and removed > EXCESS_WARNING:          # srms_core.sim.energy_ledger
            level, message = WARN, f"the integration created {removed:.2g} of the energy scale (removed)"
        s = self.stats
        values = {"sim_time_s": t_ns * 1e-9, "paused": paused, "integration_step_s": step,
                  "steps_per_publish": substeps,
                  "step_wall_time_us": 1e6 * s["step_wall_s"] / s["steps"] if s["steps"] else 0.0,
                  "real_time_factor_requested": rtf, "real_time_factor_achieved": achieved, "overruns": overruns,
                  "energy_J": energy, "energy_drift_relative": drift, "passive_since_reference": self.passive,
                  **{k: s[k] for k in COUNTERS}, **{f"integrator_{k}": v for k, v in (integrator or {}).items()},
                  "pending_reset": pending_reset, **(shaping or {})}
        s["steps"], s["step_wall_s"] = 0, 0.0
        return level, message, values


def node_report(node, wall: float) -> tuple:
    """(level byte, message, values) of /diagnostics for the simulator node ``node`` (its
    simulator, clock, pacer, rebuild, shaping and trajectory state) at wall time ``wall``."""
    from .rebuild import build_key
    from .sim_messages import get
    v, traj = node.guard.values, node.traj
    level, message, values = node.diag.report(
        wall, node.t_ns, float(get(node.sim.state(), "energy")), fault=node.fault,
        rebuilding=node._rebuild.pending, rebuild_error=node.rebuild_error, paused=node.paused,
        rtf=v["real_time_factor"], damping_ratio=v["damping_ratio"], step=node.clock.step,
        substeps=node.clock.substeps, overruns=node._pacer.overruns if node._pacer else 0,
        integrator=node.sim.statistics(), pending_reset=build_key(node.guard.arm, v) != node._built,
        shaping=node.shaping.report(v, v["joints"]))
    values["trajectory_active"] = bool(traj.active)
    values["trajectory_last_result"] = traj.last_result["result"] if traj.last_result else "none"
    return bytes([level]), message, values
