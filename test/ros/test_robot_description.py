"""robot_description from the simulator node: latched (a late joiner gets it), equal to
the core's URDF of the node's parameters, and regenerated when they change."""
import json
import xml.etree.ElementTree as ET

from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from std_srvs.srv import Trigger

from .ros_helpers import call, spin_until, trigger, trigger_json
from .test_sim_node import JOINTS, Rig
from srms_core.model.arm import default_model
from srms_core.api.urdf import DEFAULT_JOINT_NAMES, arm_urdf
from srms_modal_ros.sim_node import _default_factory
from srms_modal_ros.sim_support import DEFAULT_JOINTS

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)


def _revolute(text):
    robot = ET.fromstring(text)
    return [(j.get("name"), float(j.find("origin").get("xyz").split()[0]))
            for j in robot.findall("joint") if j.get("type") == "revolute"]


def test_default_joint_names_are_the_simulators():
    assert list(DEFAULT_JOINT_NAMES) == DEFAULT_JOINTS


def test_late_joiner_gets_robot_description_and_changes(spawn, executor, client_node):
    names = ["arm_j1", "arm_j2", "arm_j3"]
    node = spawn("srms_sim_node", "srms_modal_ros.sim_node", "--ros-args", "-p", "start_paused:=true",
                 "-p", f"joints:=[{','.join(names)}]", "-p", "link1.length:=7.5")
    step = client_node.create_client(Trigger, "/srms_sim/step")
    spin_until(executor, step.service_is_ready, what="srms_sim")
    got = []  # subscribed only now: after the node published (a late joiner)
    client_node.create_subscription(String, "/robot_description", lambda m: got.append(m.data), LATCHED)
    spin_until(executor, lambda: got, what="latched robot_description")
    arm = default_model().with_values({"link1.length": 7.5})
    assert got[-1] == arm_urdf(arm, names)
    assert _revolute(got[-1]) == [("arm_j1", 0.0), ("arm_j2", 7.5), ("arm_j3", arm.L2)]
    # a model change regenerates it when it takes effect, at the ~/reset that rebuilds the model
    setp = client_node.create_client(SetParameters, "/srms_sim/set_parameters")
    req = SetParameters.Request(parameters=[Parameter("link2.length", value=8.25).to_parameter_msg(),
                                            Parameter("payload.mass", value=1000.0).to_parameter_msg()])
    assert all(r.successful for r in call(executor, setp, req).results)
    assert trigger_json(executor, client_node.create_client(Trigger, "/srms_sim/reset"))["rebuilt"] is True
    changed = arm.with_values({"link2.length": 8.25, "payload.mass": 1000.0})
    spin_until(executor, lambda: got[-1] == arm_urdf(changed, names), what="robot_description after the rebuild")
    assert got[1:] == [arm_urdf(changed, names)]  # nothing between: not at the set
    assert _revolute(got[-1])[2] == ("arm_j3", 8.25)
    # and a late joiner after the change gets the new one only
    late = []
    client_node.create_subscription(String, "/robot_description", lambda m: late.append(m.data), LATCHED)
    spin_until(executor, lambda: late, what="latched robot_description (second joiner)")
    assert late == [got[-1]]
    assert node.stop() == 0, node.output()


def test_robot_description_is_the_model_in_force(context, executor, client_node):
    """robot_description follows the simulator's model: a geometry change is published when
    ~/reset's rebuild puts it in force, not at the set; a rebuild that fails keeps the model
    in force and its URDF; joint names (presentation) act at once."""
    def factory(arm, values):
        if arm.L1 == 9.0:
            raise ValueError("geometry rejected (test)")
        return _default_factory(arm, values)
    r = Rig(context, executor, client_node, factory=factory)
    got = []
    client_node.create_subscription(String, "/robot_description", lambda m: got.append(m.data), LATCHED)
    try:
        spin_until(executor, lambda: got, what="latched robot_description")
        arm0 = r.node.guard.arm
        assert got == [arm_urdf(arm0, JOINTS)] and r.node.sim.arm.L1 == 6.37
        assert r.set("link1.length", 7.5).successful
        assert r.node._description.text == got[-1] == arm_urdf(arm0, JOINTS)  # not in force yet
        assert r.node.sim.arm.L1 == 6.37
        assert json.loads(trigger(executor, r.reset_cli).message)["rebuilt"] is True
        arm1 = arm0.with_values({"link1.length": 7.5})
        spin_until(executor, lambda: got[-1] == arm_urdf(arm1, JOINTS), what="the URDF of the rebuilt model")
        assert r.node.sim.arm.L1 == 7.5 and _revolute(got[-1])[1] == ("elbow_pitch", 7.5)
        assert r.set("link1.length", 9.0).successful
        assert json.loads(trigger(executor, r.reset_cli).message)["rebuilt"] is True
        spin_until(executor, lambda: not r.node._rebuild.pending, what="the rebuild to fail")
        assert "geometry rejected" in r.node.rebuild_error and r.node.sim.arm.L1 == 7.5
        assert r.node._description.text == got[-1] == arm_urdf(arm1, JOINTS)  # the rejected one never
        names = ["a1", "a2", "a3"]
        assert r.set("joints", names).successful
        spin_until(executor, lambda: got[-1] == arm_urdf(arm1, names), what="the renamed joints")
        assert all(arm_urdf(arm0.with_values({"link1.length": 9.0}), n) not in got for n in (JOINTS, names))
    finally:
        executor.remove_node(r.node)
        r.node.destroy_node()
