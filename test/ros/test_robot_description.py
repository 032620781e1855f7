"""robot_description from the simulator node: latched (a late joiner gets it), equal to
the core's URDF of the node's parameters, and regenerated when they change."""
import xml.etree.ElementTree as ET

from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from std_srvs.srv import Trigger

from .ros_helpers import call, spin_until
from srms_core.model.arm import default_model
from srms_core.api.urdf import DEFAULT_JOINT_NAMES, arm_urdf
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
    # a parameter change regenerates it
    setp = client_node.create_client(SetParameters, "/srms_sim/set_parameters")
    req = SetParameters.Request(parameters=[Parameter("link2.length", value=8.25).to_parameter_msg(),
                                            Parameter("payload.mass", value=1000.0).to_parameter_msg()])
    assert all(r.successful for r in call(executor, setp, req).results)
    spin_until(executor, lambda: len(got) >= 2, what="robot_description after the change")
    changed = arm.with_values({"link2.length": 8.25, "payload.mass": 1000.0})
    assert got[-1] == arm_urdf(changed, names)
    assert _revolute(got[-1])[2] == ("arm_j3", 8.25)
    # and a late joiner after the change gets the new one only
    late = []
    client_node.create_subscription(String, "/robot_description", lambda m: late.append(m.data), LATCHED)
    spin_until(executor, lambda: late, what="latched robot_description (second joiner)")
    assert late == [got[-1]]
    assert node.stop() == 0, node.output()
