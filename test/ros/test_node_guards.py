"""Bad start-ups of the nodes end in one line and exit code 2; a second node with the same
name exits and leaves the first one serving alone; an uncertified query is a failed
response (issue 12)."""
import json

import pytest
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from .ros_helpers import DEADLINE, call, make_node, scaled, spin_until, trigger
from srms_modal_ros.modal_node import ModalNode
from srms_modal_ros.node_main import params_files
from srms_modal_ros.sim_support import CommandError, joint_state_command

ROS = "/**:\n  ros__parameters:\n"
BAD_FILES = {  # name -> (content, fragment of the one line)
    "bomb.yaml": ("a: &a [1, 2]\nb: [*a, *a]\n", "anchors"),
    "deep.yaml": (ROS + "    link1:\n      length: " + "[" * 1000 + "]" * 1000 + "\n", "nest"),
    "int401.yaml": (ROS + "    link1:\n      length: " + "9" * 401 + "\n", "link1.length"),
    "binary.yaml": (bytes(range(256)) * 4, "binary"),
    "utf16.yaml": ((ROS + "    link1: {length: 7.0}\n").encode("utf-16"), "UTF-16"),
    "list1e6.yaml": (ROS + "    joints:\n      locked_stiffness: [" + "1.0, " * 999999 + "1.0]\n", "KiB"),
    "malformed.yaml": (ROS + "    link1: {length: [1, 2}\n", "not valid YAML"),
    # valid YAML that only rcl refuses (its own "[ERROR] [rcl]" log line is held back)
    "mixed_list.yaml": (ROS + "    link1: {length: 7.0}\n    foo: [1, a, 2.0]\n", "Sequence should be of same type"),
}


def _write(tmp_path, name):
    content = BAD_FILES[name][0]
    p = tmp_path / name
    p.write_bytes(content) if isinstance(content, bytes) else p.write_text(content)
    return str(p)


def _one_line_exit_2(proc, fragments, started=False):
    """``started``: the node got as far as its ready line (issue 10) before it learned of the
    duplicate; that INFO line is left out, the refusal itself must be one line."""
    proc.popen.wait(scaled(60))
    out = proc.output().strip().splitlines()
    if started:
        out = [line for line in out if not (line.startswith("[INFO]") and " ready: services " in line)]
    assert proc.popen.returncode == 2, proc.output()[-2000:]
    assert len(out) == 1 and "Traceback" not in out[0], proc.output()[-2000:]
    assert all(f in out[0] for f in fragments), out[0]


@pytest.mark.parametrize("name", sorted(BAD_FILES))
def test_modal_node_refuses_hostile_params_file_in_one_line(spawn, tmp_path, name):
    path = _write(tmp_path, name)
    node = spawn("srms_modal_node", "srms_modal_ros.modal_node", "--ros-args", "--params-file", path)
    _one_line_exit_2(node, [path, BAD_FILES[name][1], "srms_modal"])


@pytest.mark.parametrize("args, fragments", [
    (["--ros-args", "--params-file", "/nonexistent/p.yaml"], ["/nonexistent/p.yaml", "No such file"]),
    (["--ros-args", "-p", "payload.mass:=-1.0"], ["payload.mass"]),
    (["--ros-args", "--no-such-ros-flag"], ["invalid ROS arguments"]),
])
def test_sim_node_bad_start_ups_in_one_line(spawn, args, fragments):
    node = spawn("srms_sim_node", "srms_modal_ros.sim_node", *args)
    _one_line_exit_2(node, fragments + ["srms_sim"])


def test_params_files_found_only_inside_ros_args():
    assert params_files(["x", "--params-file", "a", "--ros-args", "--params-file", "b", "-p", "x:=1",
                         "--params-file=c", "--", "--params-file", "d"]) == ["b", "c"]


def test_second_sim_node_with_the_same_name_exits_first_keeps_serving(spawn, executor, client_node):
    first = spawn("srms_sim_node", "srms_modal_ros.sim_node", "--ros-args", "-p", "start_paused:=true")
    step = client_node.create_client(Trigger, "/srms_sim/step")
    spin_until(executor, step.service_is_ready, what="first sim node")
    second = spawn("srms_sim_node", "srms_modal_ros.sim_node", "--ros-args", "-p", "start_paused:=true")
    _one_line_exit_2(second, ["already running", "/srms_sim"], started=True)
    spin_until(executor, lambda: client_node.count_services("/srms_sim/step") == 1, what="one step server")
    res = trigger(executor, step)
    assert res.success and json.loads(res.message)["sim_time_ns"] == 10_000_000  # one node, one step
    assert first.alive()
    spin_until(executor, lambda: "a second node named /srms_sim" in first.output(), timeout=DEADLINE,
               what="the first node's warning")


def test_uncertified_query_is_a_failed_response_naming_the_reason(context, executor, client_node):
    node = make_node(ModalNode, context, executor)
    try:
        q = client_node.create_client(SetParametersAtomically, "/srms_modal/query_frequencies")
        bad = Parameter("link1.flexural_rigidity", value=1e31).to_parameter_msg()
        res = call(executor, q, SetParametersAtomically.Request(parameters=[bad])).result
        assert not res.successful
        assert "not certified" in res.reason and "link1.flexural_rigidity" in res.reason
        res = call(executor, q, SetParametersAtomically.Request(parameters=[])).result
        assert res.successful and json.loads(res.reason)["count_checked"] is True
    finally:
        executor.remove_node(node)
        node.destroy_node()


JOINTS = ["shoulder_pitch", "elbow_pitch", "wrist_pitch"]


@pytest.mark.parametrize("names, velocity", [
    (["elbow_pitch", "not_ours"], [0.02, float("nan")]),  # the message: NaN on a foreign joint
    (["not_ours", "elbow_pitch"], [float("inf"), 0.02]),
    (["elbow_pitch", "not_ours"], [float("nan"), 0.0]),
])
def test_a_non_finite_value_anywhere_rejects_the_command_whole(names, velocity):
    with pytest.raises(CommandError, match="non-finite"):
        joint_state_command(JOINTS, "velocity", names, {"velocity": velocity})
    # the same message with finite values: ours applied, the foreign joint ignored
    finite = [0.0 if v != v or abs(v) == float("inf") else v for v in velocity]
    assert joint_state_command(JOINTS, "velocity", names, {"velocity": finite}) == \
        [(1, finite[names.index("elbow_pitch")])]
