"""srms_sim: the core's reduced flexible dynamics as a ROS node (msg_docs/ros.md): commands in on
joint_commands / ~/commands / ~/joint_trajectory; joint_states, tip_deflection, ~/modal_state,
~/arm_shape, robot_description, /clock and /diagnostics out; ~/reset, ~/pause, ~/step. The node translates
messages and calls; pacing.py, batching.py, rebuild.py, sim_diagnostics.py, command_shaping.py and
trajectory_feedback.py (~/trajectory_state/*, ~/trajectory_result) are its plain classes."""
import json
import time

from rclpy.clock import Clock as RclpyClock, ClockType
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import SetBool, Trigger
from trajectory_msgs.msg import JointTrajectory

from .batching import FreeRunBatches, Stepper
from .command_shaping import CommandShaping
from .description import RobotDescription
from .markers import simulator_shape_markers
from .node_main import spin_node
from .pacing import Pacer, ShapeSchedule, SimClock, tick_period
from .rebuild import Rebuilder, build_key as _build_key, default_factory as _default_factory, integrator_steps
from . import sim_messages as msgs
from .ros_params import ParameterGuard, declare_arm, declare_node_params
from .sim_diagnostics import SimDiagnostics, node_report
from .trajectory_feedback import TrajectoryFeedback
from .sim_support import SIM_PARAMS, CommandError, array_command, braked_joints, joint_state_command, set_trajectory

COMMANDS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)  # setpoints: the newest win
WALL = RclpyClock(clock_type=ClockType.STEADY_TIME)  # pacing timers: wall time even with use_sim_time
FREE_RUN_MAX_PERIODS = msgs.RELIABLE.depth  # real_time_factor 0: the largest batch, the queue depth
_check = lambda arm, values: SimClock(values["integration_step"], values["publish_rate"])  # noqa: E731


class SimNode(Node):

    def __init__(self, simulator_factory=_default_factory, **kwargs):
        super().__init__("srms_sim", **kwargs)
        try:
            arm = declare_arm(self)
            values = declare_node_params(self, SIM_PARAMS)
            _check(arm, values)
        except (ParameterException, ValueError) as e:
            raise ValueError(f"invalid parameter override: {e}") from None
        self.sim = simulator_factory(arm, values)
        self._built, self._model_arm = _build_key(arm, values), arm  # of the model in force
        self._rebuild = Rebuilder(simulator_factory)
        self.guard = ParameterGuard(self, arm, values, SIM_PARAMS, self._on_change, _check)
        self.clock, self.paused = SimClock(values["integration_step"], values["publish_rate"]), values["start_paused"]
        self.fault = self.rebuild_error = None  # why integration failed (until ~/reset), why the last rebuild did
        self.diag, self._shapes, self.shaping = SimDiagnostics(time.monotonic()), ShapeSchedule(), CommandShaping()
        self._pubs, self.traj = msgs.StatePublishers(self), TrajectoryFeedback(self.create_publisher)
        self._stepper = Stepper(self.clock, self.diag, self._publish, self._on_fault)
        self.create_subscription(JointState, "joint_commands", self._on_joint_commands, COMMANDS)
        self.create_subscription(Float64MultiArray, "~/commands", self._on_array_commands, COMMANDS)
        self.create_subscription(JointTrajectory, "~/joint_trajectory", self._on_trajectory, COMMANDS)
        for kind, name, handler in ((Trigger, "reset", self._reset), (SetBool, "pause", self._pause), (Trigger, "step", self._step)):
            self.create_service(kind, f"~/{name}", self._service(handler))
        self._tick_timer = self._rebuild_timer = None
        self._diag_timer = self._timer(None, values["diagnostics_period"], self._publish_diagnostics)
        self._configure_timing(values)
        self._publish()
        self._description = RobotDescription(self)  # robot_description (latched): of the model in force
        self._description.update(arm, values)

    t_ns = property(lambda self: self.clock.t_ns)  # the node's (simulated) time [ns]

    def _on_change(self, arm, values, changed):
        self._description.update(self._model_arm, values)  # joints, frame_id: at once; the model at ~/reset
        if "configuration.locked" in changed:  # brakes act at once; other model changes at ~/reset
            for j, locked in enumerate(arm.locked):
                self.sim.set_locked(j, locked)
            self.traj.brakes(arm.locked, self.t_ns)
            self.diag.new_reference()
            self.shaping.reset()
        if changed & {"publish_rate", "integration_step", "real_time_factor", "free_run.periods"}:
            self._configure_timing(values)
            if changed & {"publish_rate", "integration_step"}:
                self.sim.set_step(*integrator_steps(values))
        if "diagnostics_period" in changed:
            self._diag_timer = self._timer(self._diag_timer, values["diagnostics_period"], self._publish_diagnostics)

    def _timer(self, old, period, callback):
        if old is not None:
            self.destroy_timer(old)
        return self.create_timer(period, callback, clock=WALL)

    def _configure_timing(self, v):
        self.clock.configure(v["integration_step"], v["publish_rate"])
        rtf = v["real_time_factor"]
        self._pacer = Pacer(self.clock.step, rtf) if rtf > 0 else None
        self._batches = FreeRunBatches(FREE_RUN_MAX_PERIODS, v["free_run.periods"])
        self._tick_timer = self._timer(self._tick_timer, tick_period(v["publish_rate"], rtf), self._tick)
        self._set_running(not self.paused)

    def _set_running(self, running):
        self.paused = not running
        if not running:
            return self._tick_timer.cancel()
        self._tick_timer.reset()
        if self._pacer is not None:
            self._pacer.restart(time.monotonic())

    def _on_fault(self, reason):
        self.fault = reason
        self.get_logger().error(reason + " (paused; ~/reset to recover)")
        self._set_running(False)

    def _tick(self):
        if not self._rebuild.pending and self._stepper.tick(self.sim, self._pacer, self._batches, time.monotonic()):
            self._publish_shape(wall_cap=True)

    def _publish(self, st=None, shape=True):
        """State ``st`` (default: the present one) at the node's time; ~/arm_shape too if ``shape``."""
        st = self.sim.state() if st is None else st
        v = self.guard.values
        self.diag.published(msgs.get(st, "energy"))
        self._pubs.state(st, v["joints"], v["frame_id"], self.t_ns,
                         v["publish_clock"] and not self.get_parameter("use_sim_time").value)
        self.traj.update(st, getattr(st, "t", self.sim.time), self.t_ns, v)
        if shape:
            self._publish_shape()

    def _publish_shape(self, wall_cap=False):
        """~/arm_shape (the core's deflected outline of the simulator state) when due."""
        v = self.guard.values
        if self._shapes.due(v["arm_shape.rate"], self.t_ns, self.clock.step_ns, time.monotonic(), wall_cap):
            self._pubs.shape.publish(simulator_shape_markers(self.sim, v["arm_shape.scale"], v["frame_id"],
                                                             msgs.stamp(self.t_ns)))

    def _command(self, kind, convert):
        """``convert()`` (-> the core, all or nothing), counted; else the rejection counted, logged."""
        try:
            if self._rebuild.pending:
                raise CommandError("reset in progress")
            convert()
            for j, why in self.shaping.unshaped:  # shaping on, no shaper for the joint: passed unshaped, counted
                self.diag.count("shaping_unshaped") or self.get_logger().warning(
                    f"{self.guard.values['joints'][j]}: command unshaped ({why})", throttle_duration_sec=5.0)
        except (CommandError, ValueError) as e:
            self.diag.count(f"{kind}_rejected")
            what = {"commands": "command", "trajectories": "trajectory"}[kind]
            return self.get_logger().warning(f"{what} rejected: {e}", throttle_duration_sec=1.0)
        self.diag.count(f"{kind}_received")
        self.diag.commanded()
        return True

    def _on_joint_commands(self, msg):
        v = self.guard.values
        fields = {"effort": msg.effort, "velocity": msg.velocity, "position": msg.position}
        self._command("commands", lambda: self._drive(v, joint_state_command(v["joints"], v["command_interface"],
                                                                             msg.name, fields)))

    def _on_array_commands(self, msg):
        self._command("commands", lambda: self._drive(self.guard.values, array_command(self.guard.values["joints"],
                                                                                       msg.data)))

    def _drive(self, v, commands):  # setpoints [(joint, value)]; a trajectory of any of them: preempted
        self.shaping.commands(self.sim, v, v["command_interface"], commands, self.clock.step)
        self.traj.commanded([j for j, _ in commands], self.t_ns)

    def _on_trajectory(self, msg):
        """Positions, as joint_trajectory_controller takes them (sim_support.set_trajectory)."""
        v, (stamp_ns, names, points) = self.guard.values, msgs.trajectory(msg)
        joints, apply = v["joints"], lambda tables: self.shaping.trajectory(self.sim, v, tables)
        if self._command("trajectories", lambda: self.traj.start(set_trajectory(
                self.sim, joints, stamp_ns, names, points, self.t_ns, apply), names, self.sim.locked, self.t_ns)) \
                and (braked := braked_joints(joints, self.guard.arm.locked, names)):
            self.diag.count("trajectories_braked")
            self.get_logger().warning(f"trajectory for braked joint(s) {braked}: kept, no motion until the brake is "
                                      "released (configuration.locked)", throttle_duration_sec=1.0)

    def _service(self, handler):
        """Callback of ``handler(request)`` -> (success, message); fails while a rebuild runs."""
        def callback(request, response):
            self._poll_rebuild()
            response.success, response.message = (False, "reset in progress (rebuilding the reduced model)") \
                if self._rebuild.pending else handler(request)
            return response
        return callback

    def _poll_rebuild(self):
        if not self._rebuild.done():
            return
        self.destroy_timer(self._rebuild_timer)
        sim, self.rebuild_error = self._rebuild.take()
        if sim is None:
            self.get_logger().error(self.rebuild_error)
            self.sim.reset()
        else:
            self.sim, self._built, self._model_arm = sim, self._rebuild.key, self._rebuild.arm
            self._description.update(self._model_arm, self.guard.values)
        self._restart_time()

    def _restart_time(self):
        self.traj.end("aborted", "~/reset (the simulator restarted)", self.t_ns)
        self.clock.restart()
        self.diag.restart()
        self.fault = None
        self.shaping.reset()
        for j, locked in enumerate(self.guard.arm.locked):
            self.sim.set_locked(j, locked)
        if self._pacer is not None:
            self._pacer.restart(time.monotonic())
        self._publish()

    def _reset(self, request):
        key = _build_key(self.guard.arm, self.guard.values)
        if key == self._built:
            self.sim.reset()
            self._restart_time()
            return True, json.dumps({"sim_time_s": 0.0, "rebuilt": False})
        self._rebuild.start(key, self.guard.arm, self.guard.values)
        self._rebuild_timer = self.create_timer(0.02, self._poll_rebuild, clock=WALL)
        return True, json.dumps({"sim_time_s": 0.0, "rebuilt": True, "note": "rebuilding the reduced model for "
                                 "changed parameters; other calls fail until it is done"})

    def _pause(self, request):
        if self.fault and not request.data:
            return False, self.fault + " (~/reset to recover)"
        self._set_running(not request.data)
        return True, "paused" if self.paused else "running"

    def _step(self, request):
        if self.fault:
            return False, self.fault + " (~/reset to recover)"
        if not self.paused:
            return False, "not paused: call ~/pause true first"
        if not self._stepper.advance(self.sim, self.clock.to_publication):
            return False, self.fault
        return True, json.dumps({"sim_time_s": self.t_ns * 1e-9, "sim_time_ns": self.t_ns})

    def _publish_diagnostics(self):
        self._pubs.diagnostics.publish(msgs.diagnostics(self.t_ns, *node_report(self, time.monotonic())))

    def destroy_node(self):
        self._rebuild.shutdown()
        return super().destroy_node()


def main(args=None):
    spin_node(SimNode, "srms_sim", args)


if __name__ == "__main__":
    main()
