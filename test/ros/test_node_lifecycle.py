"""The nodes as a robot stack runs them: the executables, started and stopped by signals,
fed parameter files (typos, stack files), and queried while busy."""
import json
import signal
import subprocess
import time

import pytest

import srms_core
import yaml
from rcl_interfaces.srv import GetParameters, SetParametersAtomically
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from .ros_helpers import DEADLINE, call, console_script, scaled, spin_until, trigger_json
from srms_core.model.arm import NODE_PARAMETERS, ROS_NODE_PARAMETERS, SPEC_BY_NAME, load_params

NODES = {"srms_modal": ("srms_modal_node", "srms_modal_ros.modal_node"),
         "srms_sim": ("srms_sim_node", "srms_modal_ros.sim_node")}
SIGNAL_TRIES = 20  # per node (issue 10), half SIGINT, half SIGTERM
BATCH = 10  # started at once: the cycles overlap, the test stays short


def _wait_for_output(proc, text, timeout=60.0):
    """Poll the process log (a condition with a deadline)."""
    timeout = scaled(timeout)
    end = time.monotonic() + timeout
    while text not in proc.output():
        if not proc.alive():
            raise AssertionError(f"exited with {proc.popen.returncode} before {text!r}: {proc.output()}")
        if time.monotonic() > end:
            raise AssertionError(f"no {text!r} within {timeout:g} s: {proc.output()}")
        time.sleep(0.02)


@pytest.mark.parametrize("node", list(NODES))
def test_signal_stops_cleanly_every_time_and_ready_line(spawn, node):
    script, module = NODES[node]
    codes = []
    for batch in range(SIGNAL_TRIES // BATCH):
        procs = [spawn(script, module, "--ros-args", "-r", f"__node:={node}_{batch}_{k}") for k in range(BATCH)]
        for k, p in enumerate(procs):  # each is signalled the moment it says it is ready
            _wait_for_output(p, " ready: ")
            p.popen.send_signal(signal.SIGINT if k % 2 else signal.SIGTERM)
        for k, p in enumerate(procs):
            rc = p.popen.wait(scaled(DEADLINE))
            out = p.output()
            codes.append(rc)
            assert rc == 0 and "Traceback" not in out and "Error" not in out and "never retrieved" not in out, \
                (k, rc, out)
            ready = [line for line in out.splitlines() if " ready: " in line]
            assert len(ready) == 1 and ready[0].startswith("[INFO]"), out
    assert codes == [0] * SIGNAL_TRIES
    line = ready[0]
    if node == "srms_modal":
        assert "/get_frequencies" in line and "/query_modes" in line and "/mode_shapes" in line
    else:
        assert "/step" in line and "/joint_states" in line and "/robot_description" in line \
            and "/joint_commands" in line


def _write(path, doc):
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


@pytest.mark.parametrize("node, doc, key, hint", [
    ("srms_modal", {"srms_modal": {"ros__parameters": {"link1": {"lenght": 9.0}}}}, "link1.lenght", "link1.length"),
    ("srms_sim", {"srms_sim": {"ros__parameters": {"publish_rte": 50.0}}}, "publish_rte", "publish_rate"),
])
def test_unknown_key_exits_2_naming_it_as_the_cli_does(spawn, tmp_path, node, doc, key, hint):
    """A typo under the node's own section is refused, with the name it is close to."""
    f = _write(tmp_path / "typo.yaml", doc)
    p = spawn(*NODES[node], "--ros-args", "--params-file", str(f))
    assert p.popen.wait(scaled(60)) == 2
    lines = p.output().strip().splitlines()
    assert len(lines) == 1 and f"unknown parameter '{key}'" in lines[0] and hint in lines[0], lines
    cli = subprocess.run(console_script("srms", "srms_core") + ["frequencies", "--params", str(f)],
                         capture_output=True, text=True, timeout=scaled(60))
    if node == "srms_modal":  # the CLI reads /** and srms_* sections; srms_sim's keys are srms_sim's
        assert cli.returncode == 2 and f"unknown parameter '{key}'" in cli.stderr and hint in cli.stderr
    else:
        assert cli.returncode == 2 and "publish_rte" in cli.stderr, cli.stderr


def test_foreign_keys_under_the_wildcard_start_both_nodes_with_one_info_line(spawn, tmp_path):
    """A shared bringup file: keys under /** that no srms node declares (another node's, or a
    typo there) are ignored with one INFO line naming them, by both nodes and by the CLI, as
    ROS 2 nodes ignore keys they do not declare."""
    f = _write(tmp_path / "bringup.yaml", {"/**": {"ros__parameters": {
        "publish_frequency": 20.0, "link1": {"lenght": 9.0}, "payload": {"mass": 20000.0}}}})
    for node in NODES:
        p = spawn(*NODES[node], "--ros-args", "--params-file", str(f))
        _wait_for_output(p, " ready: ")
        info = [line for line in p.output().splitlines() if "ignoring" in line]
        assert len(info) == 1 and "publish_frequency" in info[0] and "link1.lenght (did you mean 'link1.length'?)" \
            in info[0], p.output()
        assert p.stop() == 0, p.output()
    cli = subprocess.run(console_script("srms", "srms_core") + ["frequencies", "--params", str(f)],
                         capture_output=True, text=True, timeout=scaled(60))
    assert cli.returncode == 0 and cli.stderr.count("ignoring") == 1 and "publish_frequency" in cli.stderr, cli.stderr


STACK = {
    "/**": {"ros__parameters": {"use_sim_time": False, "payload": {"mass": 20000.0},
                                "configuration": {"locked": [True, False, True], "theta_deg": [90, 30, 0]}}},
    "robot_state_publisher": {"ros__parameters": {"publish_frequency": 20.0}},  # another node's: ignored
    "srms_sim": {"ros__parameters": {"publish_rate": 50.0, "link1": {"length": 7.0}, "start_paused": True}},
    "srms_modal": {"ros__parameters": {"query": {"n_modes": 4}, "link1": {"length": 7}}},
}


def test_stack_file_gives_the_cli_and_both_nodes_one_model(context, tmp_path):
    from srms_modal_ros.modal_node import ModalNode
    from srms_modal_ros.sim_node import SimNode
    f = _write(tmp_path / "stack.yaml", STACK)
    cli_model = load_params(f)
    assert cli_model.L1 == 7.0 and cli_model.Mp == 20000.0 and cli_model.joints_label == "1-0-1"
    args = ["--ros-args", "--params-file", str(f)]
    modal = ModalNode(context=context, cli_args=args)
    sim = SimNode(context=context, cli_args=args)
    try:
        assert modal.guard.arm.values == cli_model.values == sim.guard.arm.values
        assert modal.guard.values["query.n_modes"] == 4 and sim.guard.values["publish_rate"] == 50.0
        # the CLI's lists of node parameters are the ones the nodes declare
        for node, name in ((modal, "srms_modal"), (sim, "srms_sim")):
            declared = set(node._parameters) - set(SPEC_BY_NAME) - set(ROS_NODE_PARAMETERS)
            assert declared == set(NODE_PARAMETERS[name])
    finally:
        modal.destroy_node()
        sim.destroy_node()
    out = subprocess.run(console_script("srms", "srms_core") + ["frequencies", "--json", "--modes", "1",
                                                                "--params", str(f)],
                         capture_output=True, text=True, timeout=scaled(120))
    assert out.returncode == 0, out.stderr
    assert json.loads(out.stdout)["inputs"]["params"] == cli_model.to_nested()
    # two node sections that would give the nodes different models: the CLI says so
    conflict = dict(STACK, srms_modal={"ros__parameters": {"link1": {"length": 6.0}}})
    with pytest.raises(ValueError, match="srms_modal and srms_sim would run different models.*link1.length"):
        load_params(_write(tmp_path / "conflict.yaml", conflict))
    # a srms_modal key under /** is srms_modal's; srms_sim leaves it alone (as ROS 2 nodes do)
    shared = {"/**": {"ros__parameters": {"query": {"n_modes": 4}}}}
    assert load_params(_write(tmp_path / "shared.yaml", shared)).values == srms_core.default_model().values


def test_parameters_and_cached_reports_answer_while_a_query_computes(context, executor, client_node):
    """A long query (20 shapes, all joints free, the paper model) never blocks the parameter
    services or a cached report: the core's computation is held at a gate until 20 probes of
    each have been answered, so the test depends on no wall time (it fails, at the probes'
    deadline, if the query's callback shares their thread or group)."""
    import threading
    from rclpy.executors import MultiThreadedExecutor
    from srms_modal_ros.modal_node import PARALLEL_QUERIES, ModalNode
    node = ModalNode(context=context)
    node_ex = MultiThreadedExecutor(num_threads=PARALLEL_QUERIES + 2, context=context)  # as node_main runs it
    node_ex.add_node(node)
    spinner = threading.Thread(target=node_ex.spin, daemon=True)
    spinner.start()
    entered, release = threading.Event(), threading.Event()
    compute = node.cache._compute

    def gated(kind, arm, query):
        if query["query.n_mode_shapes"] == 20:
            entered.set()
            release.wait(scaled(DEADLINE))
        return compute(kind, arm, query)
    try:
        long_query = client_node.create_client(SetParametersAtomically, "/srms_modal/query_modes")
        get = client_node.create_client(GetParameters, "/srms_modal/get_parameters")
        freq = client_node.create_client(Trigger, "/srms_modal/get_frequencies")
        reference = trigger_json(executor, freq)  # warm: discovery done, answer cached
        node.cache._compute = gated
        heavy = [Parameter(n, value=v).to_parameter_msg() for n, v in (
            ("query.n_mode_shapes", 20), ("query.model", "paper"), ("configuration.locked", [False, False, False]),
            ("payload.mass", 20000.0))]
        fut = long_query.call_async(SetParametersAtomically.Request(parameters=heavy))
        spin_until(executor, entered.is_set, what="the long query to reach the core")
        for _ in range(20):
            values = call(executor, get, GetParameters.Request(names=["link1.length", "query.n_samples"])).values
            assert values[0].double_value == 6.37 and values[1].integer_value == 21  # the query changes nothing
            assert trigger_json(executor, freq) == reference  # another report, from the cache
            assert not fut.done()  # answered while the query is held in the core
        release.set()
        spin_until(executor, fut.done, what="the long query's answer")
        res = fut.result().result
        assert res.successful, res.reason
        assert len(json.loads(res.reason)["modes"]) == 20
    finally:
        release.set()
        node_ex.shutdown(timeout_sec=scaled(DEADLINE))
        spinner.join(scaled(DEADLINE))
        node.destroy_node()
