"""URDF of the arm (robot_description): parsed with xml.etree and checked against the
parameters, rigid-body kinematics and mass properties computed here independently."""
import math
import pathlib
import os
import subprocess
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from installed import console_script
from srms_core.reduced.joints import DriveParams
from srms_core.api.urdf import DEFAULT_JOINT_NAMES, arm_urdf

ROOT = pathlib.Path(__file__).parents[1]
NAMES = ("j_shoulder", "j_elbow", "j_wrist")


def _parse(text):
    robot = ET.fromstring(text)
    links = {l.get("name"): l for l in robot.findall("link")}
    joints = {j.get("name"): j for j in robot.findall("joint")}
    return robot, links, joints


def _floats(text):
    return [float(v) for v in text.split()]


def _mass(link):
    m = link.find("inertial/mass")
    return 0.0 if m is None else float(m.get("value"))


@pytest.fixture
def changed(arm):
    return arm.with_values({"link1.length": 5.5, "link2.length": 8.25, "link1.mass_per_length": 3.5,
                            "link2.mass_per_length": 1.75, "end_effector.length": 1.5, "payload.offset": 0.75,
                            "payload.mass": 1234.5, "payload.inertia": 6789.0, "shuttle.offset": 12.5})


def test_joints_links_lengths_masses_equal_the_params(changed):
    arm = changed
    robot, links, joints = _parse(arm_urdf(arm, NAMES))
    revolute = [j for j in robot.findall("joint") if j.get("type") == "revolute"]
    assert [j.get("name") for j in revolute] == list(NAMES)
    chain = [(j.find("parent").get("link"), j.find("child").get("link")) for j in revolute]
    assert chain == [("srms_base", "upper_arm"), ("upper_arm", "lower_arm"), ("lower_arm", "end_effector")]
    for j in revolute:
        assert _floats(j.find("axis").get("xyz")) == [0.0, 0.0, 1.0]
    # each joint sits at the end of the previous body: O1, then L1, L2; G at L3 + a beyond O3
    offsets = [_floats(j.find("origin").get("xyz")) for j in revolute]
    assert offsets == [[0.0, 0.0, 0.0], [arm.L1, 0.0, 0.0], [arm.L2, 0.0, 0.0]]
    pj = joints["payload_joint"]
    assert pj.get("type") == "fixed" and pj.find("parent").get("link") == "end_effector"
    assert _floats(pj.find("origin").get("xyz")) == [arm.L3 + arm.a, 0.0, 0.0]
    assert _floats(joints["shuttle_joint"].find("origin").get("xyz")) == [arm.dy, 0.0, 0.0]
    # masses: links m_b L, massless end effector, payload Mp, Shuttle Ms
    assert _mass(links["upper_arm"]) == pytest.approx(arm.m1 * arm.L1, rel=1e-15)
    assert _mass(links["lower_arm"]) == pytest.approx(arm.m2 * arm.L2, rel=1e-15)
    assert _mass(links["end_effector"]) == 0.0
    assert _mass(links["payload"]) == arm.Mp and _mass(links["shuttle"]) == arm.Ms
    assert float(links["payload"].find("inertial/inertia").get("izz")) == arm.Ip
    # limits: the drives' (torque, rate), position +-2 pi
    d = DriveParams()
    for k, j in enumerate(revolute):
        lim = j.find("limit")
        assert float(lim.get("effort")) == d.torque_limit[k] and float(lim.get("velocity")) == d.rate_limit[k]
        assert float(lim.get("lower")) == -2 * math.pi and float(lim.get("upper")) == 2 * math.pi


def _transform(origin_xyz, angle):
    c, s = math.cos(angle), math.sin(angle)
    T = np.eye(3)
    T[:2, :2] = [[c, -s], [s, c]]
    T[:2, 2] = origin_xyz[:2]
    return T


def _forward(text, q):
    """Pose (3x3 planar homogeneous) of every link for joint positions q, from the URDF alone."""
    robot, links, joints = _parse(text)
    qmap = dict(zip(NAMES, q))
    pose = {"srms_base": np.eye(3)}
    pending = list(joints.values())
    while pending:
        for j in list(pending):
            parent = j.find("parent").get("link")
            if parent in pose:
                o = _floats(j.find("origin").get("xyz"))
                assert _floats(j.find("origin").get("rpy")) == [0.0, 0.0, 0.0]
                pose[j.find("child").get("link")] = pose[parent] @ _transform(o, qmap.get(j.get("name"), 0.0))
                pending.remove(j)
    return pose, links


@pytest.mark.parametrize("theta", [(0.0, 0.0, 0.0), (math.pi / 2, 0.0, 0.0), (1.1, -0.7, 2.3), (-2.0, 3.0, -1.0)])
def test_forward_kinematics_is_the_models_geometry(changed, theta):
    arm = changed
    pose, _ = _forward(arm_urdf(arm, NAMES), theta)
    a1, a2, a3 = np.cumsum(theta)
    e = lambda a: np.array([math.cos(a), math.sin(a)])  # noqa: E731
    o2 = arm.L1 * e(a1)
    o3 = o2 + arm.L2 * e(a2)
    g = o3 + (arm.L3 + arm.a) * e(a3)
    np.testing.assert_allclose(pose["lower_arm"][:2, 2], o2, atol=1e-12)
    np.testing.assert_allclose(pose["end_effector"][:2, 2], o3, atol=1e-12)
    np.testing.assert_allclose(pose["payload"][:2, 2], g, atol=1e-12)
    assert math.atan2(pose["payload"][1, 0], pose["payload"][0, 0]) == pytest.approx(math.remainder(a3, 2 * math.pi))


def test_rigid_inertia_about_the_shoulder_equals_the_models(changed):
    """With the arm straight, the URDF's bodies (COM, mass, izz, parallel axis) give the
    model's rigid inertia about O1: m1 L1^3/3 + m2 L2 (L2^2/12 + (L1 + L2/2)^2) + Mp R^2 + Ip."""
    arm = changed
    text = arm_urdf(arm, NAMES)
    pose, links = _forward(text, (0.0, 0.0, 0.0))
    total = 0.0
    for name in ("upper_arm", "lower_arm", "end_effector", "payload"):
        inertial = links[name].find("inertial")
        if inertial is None:
            continue
        com = pose[name] @ np.array(_floats(inertial.find("origin").get("xyz"))[:2] + [1.0])
        m = float(inertial.find("mass").get("value"))
        izz = float(inertial.find("inertia").get("izz"))
        total += izz + m * (com[0] ** 2 + com[1] ** 2)
        i = {k: float(inertial.find("inertia").get(k)) for k in ("ixx", "iyy", "izz")}
        assert i["ixx"] + i["iyy"] == pytest.approx(i["izz"])  # planar lamina: admissible, izz the model's
    R = arm.L1 + arm.L2 + arm.L3 + arm.a
    expected = (arm.m1 * arm.L1 ** 3 / 3 + arm.m2 * arm.L2 * (arm.L2 ** 2 / 12 + (arm.L1 + arm.L2 / 2) ** 2)
                + arm.Mp * R ** 2 + arm.Ip)
    assert total == pytest.approx(expected, rel=1e-12)


def test_shipped_urdf_is_generated_from_the_shipped_data_set(arm):
    """urdf/srms.urdf (installed under share/) is up to date: regenerate with
    `python -m srms_core urdf --output urdf/srms.urdf`."""
    assert (ROOT / "urdf" / "srms.urdf").read_text() == arm_urdf(arm)
    assert DEFAULT_JOINT_NAMES == ("shoulder_pitch", "elbow_pitch", "wrist_pitch")


def test_bad_names_rejected(arm):
    with pytest.raises(ValueError, match="joint names"):
        arm_urdf(arm, ("a", "a", "b"))
    with pytest.raises(ValueError, match="base link"):
        arm_urdf(arm, NAMES, base_link="payload")


def test_cli_urdf_file_and_stdout(tmp_path, changed):
    params = tmp_path / "p.yaml"
    params.write_text(changed.to_yaml())
    out = tmp_path / "arm.urdf"
    srms = console_script("srms", "srms_core")
    run = lambda *a: subprocess.run([*srms, "urdf", "--params", str(params), *a],  # noqa: E731
                                    capture_output=True, text=True, env=os.environ.copy(), timeout=120)
    p = run("--output", str(out), "--joint-names", *NAMES)
    assert p.returncode == 0, p.stderr
    assert out.read_text() == arm_urdf(changed, NAMES)
    p = run()  # default: stdout
    assert p.returncode == 0 and p.stdout == arm_urdf(changed)


def test_ros2_control_block_for_topic_based_ros2_control(arm):
    """--ros2-control topic_based: one <ros2_control> system whose hardware publishes on the
    simulator's joint_commands and reads its joint_states (the topics of msg_docs/ros.md),
    every joint with the chosen command interface and position/velocity/effort states."""
    plain = ET.fromstring(arm_urdf(arm))
    assert plain.find("ros2_control") is None                           # not without the option
    names = ("j_a", "j_b", "j_c")
    robot = ET.fromstring(arm_urdf(arm, names, ros2_control="topic_based", command_interface="effort"))
    (rc,) = robot.findall("ros2_control")
    assert rc.get("type") == "system" and rc.findtext("hardware/plugin") == "topic_based_ros2_control/TopicBasedSystem"
    params = {p.get("name"): p.text for p in rc.findall("hardware/param")}
    doc = (pathlib.Path(__file__).parents[1] / "msg_docs" / "ros.md").read_text()
    for key, direction in (("joint_commands_topic", "in"), ("joint_states_topic", "out")):
        assert f"| `{params[key].lstrip('/')}` | {direction} | sensor_msgs/msg/JointState |" in doc
    assert [j.get("name") for j in rc.findall("joint")] == list(names)
    assert {j.get("name") for j in robot.findall("joint") if j.get("type") == "revolute"} == set(names)
    for j in rc.findall("joint"):
        assert [c.get("name") for c in j.findall("command_interface")] == ["effort"]
        assert [s.get("name") for s in j.findall("state_interface")] == ["position", "velocity", "effort"]
    with pytest.raises(ValueError, match="ros2_control"):
        arm_urdf(arm, ros2_control="mock")
    with pytest.raises(ValueError, match="command_interface"):
        arm_urdf(arm, ros2_control="topic_based", command_interface="torque")
    out = subprocess.run(console_script("srms", "srms_core") + ["urdf", "--ros2-control", "topic_based"],
                         capture_output=True, text=True, timeout=120, check=True)
    assert ET.fromstring(out.stdout).find("ros2_control/joint/command_interface").get("name") == "velocity"
    # the default is the simulator node's command_interface default, and its choices are the node's
    row = next(r for r in doc.splitlines() if r.startswith("| `command_interface` |"))
    assert row.split("|")[4].strip() == "one of 'effort', 'velocity', 'position'" and row.split("|")[5].strip() == "velocity"
