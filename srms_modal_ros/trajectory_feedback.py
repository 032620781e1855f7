"""Tracking of the simulator node's ~/joint_trajectory (no rclpy graph needed; issue 21): while a
trajectory is active, per-joint desired, actual and error (sensor_msgs/JointState, one topic per
quantity: ``~/trajectory_state/desired``, ``.../actual``, ``.../error``) at every publication of
joint_states, stamped with sim time; when it ends a latched std_msgs/String ``~/trajectory_result``
holding JSON ``{"result", "reason", "joints", "final_error_rad", "t"}``:

* ``succeeded``: the last point's time has passed and every joint's |error| <= ``trajectory.goal_tolerance``;
* ``aborted``: a brake applied on one of its joints, ~/reset (or a rebuild), |error| >
  ``trajectory.path_tolerance`` (0: not checked) while it runs, or not within the goal tolerance
  ``trajectory.goal_time`` after the last point (0: no limit);
* ``preempted``: a new trajectory, or a joint command (joint_commands, ~/commands) for one of its joints.

desired = the trajectory's linear position table in sim time (``sim_support.trajectory_tables``, as the
core's ``Table`` interpolates it; with input shaping the unshaped reference), its slope the desired
velocity; actual = the simulator state's theta, theta_dot, effort; error = desired - actual."""
from __future__ import annotations

import json

from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from srms_core.reduced.profiles import Table

from .ros_params import NodeParam
from .sim_messages import RELIABLE, get, stamp

__all__ = ["TRAJECTORY_PARAMS", "TrajectoryFeedback", "LATCHED"]

LATCHED = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)

TRAJECTORY_PARAMS = (
    NodeParam("trajectory.goal_tolerance", 0.01, "~/trajectory_result succeeded once the last point's time "
              "has passed and every joint's |desired - actual| is within this", unit="rad", low=0.0, high=6.3,
              low_inclusive=False),
    NodeParam("trajectory.path_tolerance", 0.0, "a trajectory is aborted when a joint's |desired - actual| "
              "exceeds this while it runs; 0 = not checked", unit="rad", low=0.0, high=6.3),
    NodeParam("trajectory.goal_time", 0.0, "a trajectory is aborted when it is not within "
              "trajectory.goal_tolerance this long after its last point; 0 = no limit", unit="s",
              low=0.0, high=1e6),
)


def _slope(table: Table, t: float) -> float:
    """d/dt of the linear table at ``t`` (0 outside it, the later segment at a row)."""
    ts, vs = table.t, table.v
    for k in range(len(ts) - 1):
        if ts[k] <= t < ts[k + 1] and ts[k + 1] > ts[k]:
            return float((vs[k + 1] - vs[k]) / (ts[k + 1] - ts[k]))
    return 0.0


class TrajectoryFeedback:
    """The active trajectory of the node; ``create_publisher(kind, topic, qos)`` makes its topics
    (a node's, or stand-ins with ``publish``)."""

    def __init__(self, create_publisher):
        self._pubs = {q: create_publisher(JointState, f"~/trajectory_state/{q}", RELIABLE)
                      for q in ("desired", "actual", "error")}
        self._result = create_publisher(String, "~/trajectory_result", LATCHED)
        self.active = None  # dict: names, joints (indices), tables, t_end, locked (at the start)
        self.last_result = None  # the last result's dict
        self._error = None  # the last published error positions

    def start(self, tables, names, locked, t_ns: int) -> None:
        """A new trajectory: ``tables`` [(joint, times [s], positions)] (trajectory_tables), its joint
        ``names`` (same order), the brakes (3 bool) now; the active one, if any, is preempted."""
        self.end("preempted", "replaced by a new trajectory", t_ns)
        self.active = {"names": list(names), "joints": [j for j, _, _ in tables],
                       "tables": [Table(ts, vs) for _, ts, vs in tables],
                       "t_end": max(ts[-1] for _, ts, _ in tables), "locked": tuple(bool(b) for b in locked)}
        self._error = None

    def commanded(self, joints, t_ns: int) -> None:
        """Joint commands for ``joints`` (indices) were accepted: preempts a trajectory of any of them."""
        if self.active and set(joints) & set(self.active["joints"]):
            self.end("preempted", "replaced by a joint command", t_ns)

    def brakes(self, locked, t_ns: int) -> None:
        """The brakes changed: a brake applied on one of the trajectory's joints aborts it."""
        if self.active and any(locked[j] and not self.active["locked"][j] for j in self.active["joints"]):
            self.end("aborted", "brake applied on a trajectory joint", t_ns)

    def end(self, result: str, reason: str, t_ns: int) -> None:
        """End the active trajectory (if any) with ``result``; publishes ~/trajectory_result."""
        if not self.active:
            return
        names, self.active = self.active["names"], None
        err = self._error if self._error is not None else [0.0] * len(names)
        self.last_result = {"result": result, "reason": reason, "joints": names,
                            "final_error_rad": [float(e) for e in err], "t": t_ns * 1e-9}
        self._result.publish(String(data=json.dumps(self.last_result)))

    def update(self, st, t_sim: float, t_ns: int, values) -> None:
        """At a publication: the state ``st`` at sim time ``t_sim`` [s] (the core's clock) and node
        time ``t_ns``; publishes desired/actual/error and ends the trajectory when it is done."""
        a = self.active
        if not a:
            return
        theta, rate, effort = (list(get(st, k)) for k in ("theta", "theta_dot", "effort"))
        js = a["joints"]
        desired = [tab(t_sim) for tab in a["tables"]]
        d_rate = [_slope(tab, t_sim) for tab in a["tables"]]
        actual, a_rate = [float(theta[j]) for j in js], [float(rate[j]) for j in js]
        err = [d - x for d, x in zip(desired, actual)]
        self._error = err
        for q, pos, vel, eff in (("desired", desired, d_rate, []), ("actual", actual, a_rate, [float(effort[j]) for j in js]),
                                 ("error", err, [d - x for d, x in zip(d_rate, a_rate)], [])):
            msg = JointState(name=a["names"], position=pos, velocity=vel, effort=eff)
            msg.header.stamp = stamp(t_ns)
            self._pubs[q].publish(msg)
        worst = max(abs(e) for e in err)
        if t_sim >= a["t_end"] - 1e-12 and worst <= values["trajectory.goal_tolerance"]:
            self.end("succeeded", "last point reached within trajectory.goal_tolerance", t_ns)
        elif t_sim < a["t_end"] and values["trajectory.path_tolerance"] > 0 and worst > values["trajectory.path_tolerance"]:
            self.end("aborted", "error beyond trajectory.path_tolerance", t_ns)
        elif values["trajectory.goal_time"] > 0 and t_sim > a["t_end"] + values["trajectory.goal_time"]:
            self.end("aborted", "not within trajectory.goal_tolerance trajectory.goal_time after the last point", t_ns)
