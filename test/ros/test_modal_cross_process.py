"""Cross-process: srms_modal_node and srms-query as subprocesses, a client here, over DDS."""
import json
import subprocess

import pytest
import yaml
from std_srvs.srv import Trigger

from .ros_helpers import console_script, run_query, trigger_json


def _params_file(path, changes):
    doc = {"/**": {"ros__parameters": changes}}
    path.write_text(yaml.safe_dump(doc))
    return path


def _cli_frequencies(params_file):
    out = subprocess.run(console_script("srms", "srms_core") + ["frequencies", "--json", "--params", str(params_file)],
                         capture_output=True, text=True, timeout=60, check=True)
    return json.loads(out.stdout)


def test_modal_node_matches_cli_follows_changes_rejects_invalid(spawn, tmp_path, executor, client_node):
    first = {"configuration": {"locked": [True, False, True], "theta_deg": [90.0, 30.0, 0.0]}}
    p1 = _params_file(tmp_path / "p1.yaml", first)
    node = spawn("srms_modal_node", "srms_modal_ros.modal_node", "--ros-args", "--params-file", str(p1))
    cli = client_node.create_client(Trigger, "/srms_modal/get_frequencies")
    got = trigger_json(executor, cli)
    assert got == _cli_frequencies(p1)
    assert got["inputs"]["joints"] == "1-0-1"

    # a parameter change from a third process (srms-query) changes the answer accordingly
    r = run_query("set", "configuration.base=free", "payload.mass=20000")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["successful"] is True
    second = {"configuration": {**first["configuration"], "base": "free"}, "payload": {"mass": 20000.0}}
    after = trigger_json(executor, cli)
    assert after == _cli_frequencies(_params_file(tmp_path / "p2.yaml", second))
    assert after["omega_rad_s"] != got["omega_rad_s"]

    # an invalid value is rejected with a reason naming it; the node keeps its state and answers
    r = run_query("set", "link1.length=-3.0")
    assert r.returncode == 1 and "link1.length" in json.loads(r.stdout)["reason"]
    r = run_query("set", "configuration.theta_deg=[1, 2]")
    assert r.returncode == 1 and "theta_deg" in json.loads(r.stdout)["reason"]
    assert trigger_json(executor, cli) == after

    # srms-query prints the same report; --set is a per-call override that leaves the node as it is
    r = run_query("--compact", "frequencies")
    assert r.returncode == 0 and json.loads(r.stdout) == after
    r = run_query("--compact", "frequencies", "--set", "payload.mass=30000")
    assert r.returncode == 0
    assert json.loads(r.stdout)["omega_rad_s"] == _cli_frequencies(
        _params_file(tmp_path / "p3.yaml", {"configuration": second["configuration"]}))["omega_rad_s"]
    r = run_query("get", "payload.mass")
    assert json.loads(r.stdout) == {"payload.mass": 20000.0}
    r = run_query("get", "payload.mass", "--compact", "--node", "/srms_modal")     # options after the command
    assert r.returncode == 0 and r.stdout == '{"payload.mass": 20000.0}\n', r.stderr
    r = run_query("set", "payload.mas=1000.0")                      # a typo: refused, with the name meant
    assert r.returncode == 1 and "payload.mas (did you mean payload.mass or" in json.loads(r.stdout)["reason"]
    r = run_query("frequencies", "--set", "query.n_modes=0")
    assert r.returncode == 1 and "query.n_modes" in r.stderr

    # describe: type names, strict JSON (an unbounded range end is null), undeclared names exit 1
    def strict(text):
        return json.loads(text, parse_constant=lambda c: pytest.fail(f"non-JSON constant {c} in {text}"))
    r = run_query("describe", "link1.length", "query.n_modes", "configuration.locked")
    assert r.returncode == 0, r.stderr
    d = strict(r.stdout)
    assert d["link1.length"]["type"] == "double" and d["link1.length"]["range"] == [0.0, None]
    assert d["query.n_modes"]["type"] == "integer" and d["query.n_modes"]["range"] == [1, 50]
    assert d["configuration.locked"]["type"] == "bool[]"
    r = run_query("describe", "link1.length", "link1.lenght")
    assert r.returncode == 1 and "link1.lenght" in r.stderr
    assert list(strict(r.stdout)) == ["link1.length"]
    assert node.alive()
    assert node.stop() == 0, node.output()


def test_modal_node_bad_params_file_exits_with_reason(spawn, tmp_path):
    bad = _params_file(tmp_path / "bad.yaml", {"link2": {"length": -1.0}})
    node = spawn("srms_modal_node", "srms_modal_ros.modal_node", "--ros-args", "--params-file", str(bad))
    node.popen.wait(60)
    assert node.popen.returncode == 2
    assert "link2.length" in node.output()


def test_srms_query_without_node_times_out_cleanly():
    r = run_query("--node", "/no_such_node", "--timeout", "0.5", "frequencies")
    assert r.returncode == 2 and "not available" in r.stderr
    r = run_query("frequencies", "--node", "/no_such_node", "--timeout", "0.5")   # the same, after the command
    assert r.returncode == 2 and "/no_such_node/get_frequencies not available within 0.5 s" in r.stderr


def test_srms_query_version_is_the_package_version():
    import srms_core
    r = run_query("--version")
    assert r.returncode == 0 and r.stdout.split() == ["srms-query", srms_core.__version__]
