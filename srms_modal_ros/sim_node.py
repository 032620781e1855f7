"""srms_sim: the core's reduced flexible dynamics as a ROS node (see msg_docs/ros.md).

Commands in on joint_commands / ~/commands / ~/joint_trajectory; joint_states,
tip_deflection, ~/modal_state, ~/arm_shape, robot_description, /clock and /diagnostics out; fixed integration step paced by
real_time_factor; ~/reset, ~/pause, ~/step for deterministic use.
"""
import json
import math
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import Vector3Stamped
from rclpy.clock import Clock as RclpyClock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory
from visualization_msgs.msg import MarkerArray

from .description import RobotDescription
from .markers import arm_shape_markers
from .node_main import spin_node
from . import sim_messages as msgs
from .ros_params import ParameterGuard, declare_arm, declare_node_params
from .sim_support import SIM_PARAMS, CommandError, Pacer, array_command, joint_state_command, \
    substeps_per_period, trajectory_tables

RELIABLE = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
COMMANDS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)  # setpoints: the newest win
WALL = RclpyClock(clock_type=ClockType.STEADY_TIME)  # pacing timers: wall time even with use_sim_time
#: real_time_factor 0: wall time [s] of one executor turn's batch of publish periods (commands and
#: services wait at most this long), and the largest batch: the publishers' queue depth, so that
#: a subscriber of that depth that is served between turns misses no message
FREE_RUN_WALL = 0.02
FREE_RUN_MAX_PERIODS = RELIABLE.depth
# besides the arm parameters (but brakes act at once), these take effect at ~/reset
REBUILD = ("damping_ratio", "high_mode_damping", "basis", "max_frequency", "modes_per_link", "foreshortening", "integrator.method",
           "integrator.reference_solver", "integrator.step", "integrator.adaptive", "integrator.max_step", "integrator.rho_inf",
           "integrator.rtol", "integrator.atol")


def integrator_steps(values):
    """(fixed step or None, largest step) [s] of the core simulator for the node's parameters."""
    if values["integrator.adaptive"]:
        return None, values["integrator.max_step"]
    step = values["integrator.step"] or values["integration_step"]
    return step, step


def _default_factory(arm, values):
    from srms_core.sim.simulator import Simulator
    step, max_step = integrator_steps(values)
    return Simulator(arm, basis=values["basis"], max_frequency=values["max_frequency"] or None,   # 0: automatic
                     modes_per_link=values["modes_per_link"], foreshortening=values["foreshortening"],
                     damping_ratio=values["damping_ratio"], high_mode_damping=values["high_mode_damping"],
                     method=values["integrator.method"],
                     reference_solver=values["integrator.reference_solver"], step=step, max_step=max_step,
                     rho_inf=values["integrator.rho_inf"], rtol=values["integrator.rtol"],
                     atol=values["integrator.atol"])


def _build_key(arm, values):
    return (tuple(v for k, v in arm.values.items() if k != "configuration.locked"),
            tuple(values[k] for k in REBUILD))


class SimNode(Node):

    def __init__(self, simulator_factory=_default_factory, **kwargs):
        super().__init__("srms_sim", **kwargs)
        try:
            arm = declare_arm(self)
            values = declare_node_params(self, SIM_PARAMS)
            self._check(arm, values)
        except (ParameterException, ValueError) as e:
            raise ValueError(f"invalid parameter override: {e}") from None
        self._factory = simulator_factory
        self.sim = simulator_factory(arm, values)
        self._built = _build_key(arm, values)
        self._worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="srms_sim_rebuild")
        self._rebuild = None  # future of a Simulator while ~/reset rebuilds the model
        self.guard = ParameterGuard(self, arm, values, SIM_PARAMS, self._on_change, self._check)
        self.t_ns, self._since_pub, self.paused = 0, 0, values["start_paused"]
        self.fault = None  # reason of an integration failure, until ~/reset
        self.rebuild_error = None  # reason the last rebuild failed, until one succeeds
        self._stats = {"commands_received": 0, "commands_rejected": 0, "steps": 0, "step_wall_s": 0.0,
                       "trajectories_received": 0, "trajectories_rejected": 0}
        self._shape_ns, self._shape_wall = None, -math.inf  # sim and wall time of the last ~/arm_shape
        self._batch = 1  # publish periods per executor turn at real_time_factor 0 (adapted)
        self._window = (time.monotonic(), 0)
        self._energy_ref, self._passive = None, True
        self._messages = msgs.StateMessages()
        self._js_pub = self.create_publisher(JointState, "joint_states", RELIABLE)
        self._tip_pub = self.create_publisher(Vector3Stamped, "tip_deflection", RELIABLE)
        self._modal_pub = self.create_publisher(Float64MultiArray, "~/modal_state", RELIABLE)
        self._clock_pub = self.create_publisher(Clock, "/clock", RELIABLE)
        self._diag_pub = self.create_publisher(DiagnosticArray, "/diagnostics", RELIABLE)
        self._shape_pub = self.create_publisher(MarkerArray, "~/arm_shape", RELIABLE)
        self.create_subscription(JointState, "joint_commands", self._on_joint_commands, COMMANDS)
        self.create_subscription(Float64MultiArray, "~/commands", self._on_array_commands, COMMANDS)
        self.create_subscription(JointTrajectory, "~/joint_trajectory", self._on_trajectory, COMMANDS)
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(SetBool, "~/pause", self._on_pause)
        self.create_service(Trigger, "~/step", self._on_step)
        self._tick_timer = None
        self._diag_timer = self.create_timer(values["diagnostics_period"], self._publish_diagnostics,
                                             clock=WALL)
        self._configure_timing()
        self._publish()
        self._description = RobotDescription(self)  # robot_description (latched), regenerated on changes
        self._description.update(arm, values)

    # -- parameters ---------------------------------------------------------------------------
    @staticmethod
    def _check(arm, values):
        substeps_per_period(values["publish_rate"], values["integration_step"])

    def _on_change(self, arm, values, changed):
        self._description.update(arm, values)
        if "configuration.locked" in changed:  # brakes act at once; other model changes at ~/reset
            for j, locked in enumerate(arm.locked):
                self.sim.set_locked(j, locked)
            self._energy_ref = None
        if changed & {"publish_rate", "integration_step", "real_time_factor"}:
            self._configure_timing()
            if changed & {"publish_rate", "integration_step"}:
                self.sim.set_step(*integrator_steps(values))
        if "diagnostics_period" in changed:
            self.destroy_timer(self._diag_timer)
            self._diag_timer = self.create_timer(values["diagnostics_period"], self._publish_diagnostics,
                                             clock=WALL)

    def _configure_timing(self):
        v = self.guard.values
        self._step = v["integration_step"]
        self._step_ns = round(self._step * 1e9)
        self._substeps = substeps_per_period(v["publish_rate"], self._step)
        self._since_pub %= self._substeps
        rtf = v["real_time_factor"]
        self._pacer = Pacer(self._step, rtf) if rtf > 0 else None
        period = 0.0 if rtf == 0 else min(max(1.0 / (v["publish_rate"] * rtf), 1e-3), 0.1)
        if self._tick_timer is not None:
            self.destroy_timer(self._tick_timer)
        self._tick_timer = self.create_timer(period, self._tick, clock=WALL)
        self._set_running(not self.paused)

    def _set_running(self, running):
        self.paused = not running
        if running:
            self._tick_timer.reset()
            if self._pacer is not None:
                self._pacer.restart(time.monotonic())
        else:
            self._tick_timer.cancel()

    # -- stepping -----------------------------------------------------------------------------
    def _core_advance(self, dt, sample_times=None):
        """(True, the core's advance(dt, sample_times)), or (False, None) and paused, with
        the reason kept, if the core fails."""
        try:
            return True, self.sim.advance(dt, sample_times)
        except Exception as e:  # noqa: BLE001 -- integration failure: stop, say why, keep serving
            self.fault = f"integration failed at t = {self.t_ns * 1e-9:.6g} s: {type(e).__name__}: {e}"
            self.get_logger().error(self.fault + " (paused; ~/reset to recover)")
            self._set_running(False)
            return False, None

    def _advance(self, n):
        """n clock steps up to (at most) the next publication, in one call of the core
        (its integrator takes its own steps inside); False (and paused, with the
        reason kept) if the core fails."""
        t0 = time.perf_counter()
        if not self._core_advance(n * self._step)[0]:
            return False
        self.t_ns += n * self._step_ns
        self._since_pub += n
        if self._since_pub >= self._substeps:
            self._since_pub = 0
            self._publish()
        self._stats["steps"] += n
        self._stats["step_wall_s"] += time.perf_counter() - t0
        return True

    def _free_run(self):
        """real_time_factor 0: as many publish periods as fit in FREE_RUN_WALL seconds of
        wall time in one call of the core, their states read out together (vectorised)
        and published in order; commands and services are served between turns."""
        t0 = time.perf_counter()
        sub, first = self._substeps, self._substeps - self._since_pub
        counts = [first] + [sub] * (self._batch - 1)
        offsets = np.cumsum(counts)
        ok, states = self._core_advance(self._step * float(offsets[-1]), self.sim.time + self._step * offsets)
        if not ok:
            return
        for n, st in zip(counts, states):
            self.t_ns += n * self._step_ns
            self._publish(st, shape=False)
        self._since_pub = 0
        self._publish_shape(wall_cap=True)
        self._stats["steps"] += int(offsets[-1])
        wall = time.perf_counter() - t0
        self._stats["step_wall_s"] += wall
        self._batch = max(1, min(FREE_RUN_MAX_PERIODS, int(FREE_RUN_WALL * len(counts) / max(wall, 1e-9))))

    def _tick(self):
        if self._rebuild is not None:
            return
        if self._pacer is None:  # as fast as possible: publish periods in batches
            self._free_run()
            return
        # at most up to the next publish boundary per turn, so that commands and calls are
        # served between periods even when the simulation runs behind
        n = min(self._pacer.due(time.monotonic()), self._substeps - self._since_pub)
        self._pacer.took(n)
        self._advance(n)

    def _publish(self, st=None, shape=True):
        """joint_states, tip_deflection, ~/modal_state and /clock of state ``st`` (default
        the present one) at the node's time; ~/arm_shape too when due (``shape``)."""
        st = self.sim.state() if st is None else st
        v = self.guard.values
        if self._energy_ref is None:
            self._energy_ref = float(msgs.get(st, "energy"))
        m = self._messages.fill(st, v["joints"], v["frame_id"], self.t_ns)
        self._js_pub.publish(m.joint_state)
        self._tip_pub.publish(m.tip_deflection)
        self._modal_pub.publish(m.modal_state)
        if v["publish_clock"] and not self.get_parameter("use_sim_time").value:
            self._clock_pub.publish(m.clock)
        if shape:
            self._publish_shape()

    def _publish_shape(self, wall_cap=False):
        """~/arm_shape of the present state if arm_shape.rate says it is due in sim time
        (and, with ``wall_cap``, at most 2 arm_shape.rate per wall second: faster than
        real time, a display needs no more)."""
        rate = self.guard.values["arm_shape.rate"]
        if rate <= 0:
            return
        due = self._shape_ns is None or self.t_ns < self._shape_ns \
            or self.t_ns - self._shape_ns >= round(1e9 / rate) - self._step_ns // 2
        wall = time.monotonic()
        if due and (not wall_cap or wall - self._shape_wall >= 0.5 / rate):
            self._shape_ns, self._shape_wall = self.t_ns, wall
            self._shape_pub.publish(self.arm_shape())

    def arm_shape(self) -> MarkerArray:
        """~/arm_shape now: the core's deflected outline of the simulator state."""
        from srms_core.sim.outline import deflected_outline
        v = self.guard.values
        return arm_shape_markers(deflected_outline(self.sim, scale=v["arm_shape.scale"]), v["frame_id"],
                                 msgs.stamp(self.t_ns))

    # -- commands -----------------------------------------------------------------------------
    def _apply(self, commands):
        """All or nothing: the core checks the limits (torque, rate, position) of every
        command before any is applied; a new setpoint of an unchanged mode is ramped
        over one integration step (first-order hold), an unchanged one leaves the
        integrator alone."""
        mode = self.guard.values["command_interface"]
        try:
            self.sim.set_commands([(j, mode, value) for j, value in commands], ramp=self._step)
        except ValueError as e:
            raise CommandError(str(e)) from None
        self._stats["commands_received"] += 1
        self._passive, self._energy_ref = False, None

    def _reject(self, reason):
        self._stats["commands_rejected"] += 1
        self.get_logger().warning(f"command rejected: {reason}", throttle_duration_sec=1.0)

    def _on_joint_commands(self, msg):
        if self._rebuild is not None:
            return self._reject("reset in progress")
        v = self.guard.values
        try:
            fields = {"effort": msg.effort, "velocity": msg.velocity, "position": msg.position}
            self._apply(joint_state_command(v["joints"], v["command_interface"], msg.name, fields))
        except CommandError as e:
            self._reject(str(e))

    def _on_array_commands(self, msg):
        if self._rebuild is not None:
            return self._reject("reset in progress")
        try:
            self._apply(array_command(self.guard.values["joints"], msg.data))
        except CommandError as e:
            self._reject(str(e))

    def _reject_trajectory(self, reason):
        self._stats["trajectories_rejected"] += 1
        self.get_logger().warning(f"trajectory rejected: {reason}", throttle_duration_sec=1.0)

    def _on_trajectory(self, msg):
        """A JointTrajectory (positions, as joint_trajectory_controller takes it): linear
        position tables in sim time from the header stamp (zero: now), starting from the
        joints' present angles; joints not named keep their commands. All or nothing."""
        if self._rebuild is not None:
            return self._reject_trajectory("reset in progress")
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        t0 = self.sim.time + ((stamp_ns - self.t_ns) * 1e-9 if stamp_ns else 0.0)
        points = [(p.time_from_start.sec + p.time_from_start.nanosec * 1e-9, p.positions, p.velocities)
                  for p in msg.points]
        try:
            tables = trajectory_tables(self.guard.values["joints"], list(msg.joint_names), points, t0,
                                       self.sim.state().theta)
            from srms_core.reduced.profiles import Table
            # all or nothing: the core checks every table against the limits before any is applied
            self.sim.set_profiles([(j, "position", Table(ts, vs)) for j, ts, vs in tables])
        except (CommandError, ValueError) as e:
            return self._reject_trajectory(str(e))
        self._stats["trajectories_received"] += 1
        self._passive, self._energy_ref = False, None

    # -- services -----------------------------------------------------------------------------
    def _busy(self, response):
        if self._rebuild is None:
            return False
        if not self._rebuild.done():
            response.success, response.message = False, "reset in progress (rebuilding the reduced model)"
            return True
        self._finish_rebuild()
        return False

    def _finish_rebuild(self):
        fut, self._rebuild = self._rebuild, None
        self.destroy_timer(self._rebuild_timer)
        try:
            self.sim = fut.result()
            self._built, self.rebuild_error = self._rebuild_key, None
        except Exception as e:  # noqa: BLE001 -- keep the previous simulator, say why
            self.rebuild_error = f"rebuild failed, previous model kept: {type(e).__name__}: {e}"
            self.get_logger().error(self.rebuild_error)
            self.sim.reset()
        self._restart_time()

    def _restart_time(self):
        self.t_ns, self._since_pub, self._passive, self._energy_ref = 0, 0, True, None
        self.fault = None
        for j, locked in enumerate(self.guard.arm.locked):
            self.sim.set_locked(j, locked)
        if self._pacer is not None:
            self._pacer.restart(time.monotonic())
        self._publish()

    def _poll_rebuild(self):
        if self._rebuild is not None and self._rebuild.done():
            self._finish_rebuild()

    def _on_reset(self, request, response):
        if self._busy(response):
            return response
        g = self.guard
        key = _build_key(g.arm, g.values)
        if key == self._built:
            self.sim.reset()
            self._restart_time()
            response.success, response.message = True, json.dumps({"sim_time_s": 0.0, "rebuilt": False})
            return response
        self._rebuild_key = key
        self._rebuild = self._worker.submit(self._factory, g.arm, dict(g.values))
        self._rebuild_timer = self.create_timer(0.02, self._poll_rebuild, clock=WALL)
        response.success = True
        response.message = json.dumps({"sim_time_s": 0.0, "rebuilt": True,
                                       "note": "rebuilding the reduced model for changed parameters; "
                                               "other calls fail until it is done"})
        return response

    def _on_pause(self, request, response):
        if self._busy(response):
            return response
        if self.fault and not request.data:
            response.success, response.message = False, self.fault + " (~/reset to recover)"
            return response
        self._set_running(not request.data)
        response.success, response.message = True, "paused" if self.paused else "running"
        return response

    def _on_step(self, request, response):
        if self._busy(response):
            return response
        if self.fault:
            response.success, response.message = False, self.fault + " (~/reset to recover)"
            return response
        if not self.paused:
            response.success, response.message = False, "not paused: call ~/pause true first"
            return response
        if not self._advance(self._substeps - self._since_pub):
            response.success, response.message = False, self.fault
            return response
        response.success = True
        response.message = json.dumps({"sim_time_s": self.t_ns * 1e-9, "sim_time_ns": self.t_ns})
        return response

    # -- diagnostics --------------------------------------------------------------------------
    def _publish_diagnostics(self):
        wall, t_ns = time.monotonic(), self.t_ns
        w0, s0 = self._window
        self._window = (wall, t_ns)
        st = self.sim.state()
        energy = float(msgs.get(st, "energy"))
        ref = self._energy_ref if self._energy_ref is not None else energy
        drift = (energy - ref) / max(abs(ref), 1e-12)
        s, v = self._stats, self.guard.values
        level, message = DiagnosticStatus.OK, "running"
        if self.fault:
            level, message = DiagnosticStatus.ERROR, self.fault
        elif self._rebuild is not None:
            level, message = DiagnosticStatus.WARN, "reset in progress"
        elif self.rebuild_error:
            level, message = DiagnosticStatus.WARN, self.rebuild_error
        elif self.paused:
            message = "paused"
        elif v["real_time_factor"] > 0 and wall > w0 and (t_ns - s0) * 1e-9 / (wall - w0) < 0.9 * v["real_time_factor"]:
            level, message = DiagnosticStatus.WARN, "slower than real_time_factor"
        if self._passive and v["damping_ratio"] == 0.0 and abs(drift) > 1e-3:
            level, message = DiagnosticStatus.WARN, "energy drift above 1e-3 without commands or damping"
        values = {
            "sim_time_s": t_ns * 1e-9, "paused": self.paused,
            "integration_step_s": self._step, "steps_per_publish": self._substeps,
            "step_wall_time_us": 1e6 * s["step_wall_s"] / s["steps"] if s["steps"] else 0.0,
            "real_time_factor_requested": v["real_time_factor"],
            "real_time_factor_achieved": (t_ns - s0) * 1e-9 / (wall - w0) if wall > w0 else 0.0,
            "overruns": self._pacer.overruns if self._pacer else 0,
            "energy_J": energy, "energy_drift_relative": drift, "passive_since_reference": self._passive,
            "commands_received": s["commands_received"], "commands_rejected": s["commands_rejected"],
            "trajectories_received": s["trajectories_received"],
            "trajectories_rejected": s["trajectories_rejected"],
            **{f"integrator_{k}": v for k, v in self.sim.statistics().items()},
            "pending_reset": _build_key(self.guard.arm, v) != self._built,
        }
        s["steps"], s["step_wall_s"] = 0, 0.0
        self._diag_pub.publish(msgs.diagnostics(t_ns, level, message, values))

    def destroy_node(self):
        self._worker.shutdown(wait=False, cancel_futures=True)
        return super().destroy_node()


def main(args=None):
    spin_node(SimNode, "srms_sim", args)


if __name__ == "__main__":
    main()
