"""In-process tests of the srms_modal node (fresh context per test, services over DDS)."""
import json

import numpy as np
import pytest
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters, SetParametersAtomically
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import String
from std_srvs.srv import Trigger
from visualization_msgs.msg import Marker, MarkerArray

from .ros_helpers import call, make_node, spin_until, trigger, trigger_json
from srms_core import api
from srms_core.modes.shapes import compute_modes
from srms_core.sim.outline import deflected_outline
from srms_core.model.arm import SCHEMA, default_model
from srms_modal_ros.markers import OUTLINE_IDS, marker_angle
from srms_modal_ros.modal_node import ModalNode

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL, reliability=ReliabilityPolicy.RELIABLE)


@pytest.fixture
def modal(context, executor):
    node = make_node(ModalNode, context, executor)
    yield node
    executor.remove_node(node)
    node.destroy_node()


def _msg(name, value):
    return Parameter(name, value=value).to_parameter_msg()


def _set_atomically(executor, client_node, params):
    cli = client_node.create_client(SetParametersAtomically, "/srms_modal/set_parameters_atomically")
    return call(executor, cli, SetParametersAtomically.Request(parameters=[_msg(n, v) for n, v in params])).result


def test_parameters_declared_from_schema_with_descriptors(modal, executor, client_node):
    cli = client_node.create_client(DescribeParameters, "/srms_modal/describe_parameters")
    names = [s.name for s in SCHEMA]
    res = call(executor, cli, DescribeParameters.Request(names=names))
    by_name = {d.name: d for d in res.descriptors}
    assert set(by_name) == set(names)
    for spec in SCHEMA:
        d = by_name[spec.name]
        assert d.description.startswith(spec.description)
        if spec.unit:
            assert f"[{spec.unit}]" in d.description
        assert d.additional_constraints == spec.range_text()
        if spec.kind in ("float", "float3"):
            assert d.floating_point_range and d.floating_point_range[0].from_value == spec.low
    assert by_name["link1.length"].type == ParameterType.PARAMETER_DOUBLE
    assert by_name["configuration.locked"].type == ParameterType.PARAMETER_BOOL_ARRAY
    get = client_node.create_client(GetParameters, "/srms_modal/get_parameters")
    vals = call(executor, get, GetParameters.Request(names=["link1.length", "query.n_modes", "query.model"])).values
    assert vals[0].double_value == default_model().L1
    assert vals[1].integer_value == 5 and vals[2].string_value == "full"


def test_get_frequencies_equals_core_report(modal, executor, client_node):
    cli = client_node.create_client(Trigger, "/srms_modal/get_frequencies")
    got = trigger_json(executor, cli)
    assert got == json.loads(json.dumps(api.frequencies_report(default_model(), 5, "full")))
    assert got["schema"].startswith("srms.frequencies/")
    hits = modal.cache.hits
    assert trigger_json(executor, cli) == got
    assert modal.cache.hits == hits + 1  # second call served from the cache


def test_get_modes_and_table1(modal, executor, client_node):
    modes = trigger_json(executor, client_node.create_client(Trigger, "/srms_modal/get_modes"))
    assert modes["schema"].startswith("srms.modes/")
    assert len(modes["modes"]) == 3 and modes["inputs"]["n_samples"] == 21
    assert modes == json.loads(json.dumps(api.modes_report(default_model(), 3, "full", 21, 1e-3)))
    table = trigger_json(executor, client_node.create_client(Trigger, "/srms_modal/get_table1"))
    assert table["schema"].startswith("srms.table1/") and len(table["table1"]) == 16


def test_atomic_change_changes_answers_and_latched_topic(modal, executor, client_node):
    cli = client_node.create_client(Trigger, "/srms_modal/get_frequencies")
    before = trigger_json(executor, cli)
    res = _set_atomically(executor, client_node, [("configuration.locked", [True, False, True]),
                                                  ("query.n_modes", 3)])
    assert res.successful, res.reason
    after = trigger_json(executor, cli)
    arm = default_model().with_configuration(locked=(True, False, True))
    assert after == json.loads(json.dumps(api.frequencies_report(arm, 3, "full")))
    assert after["omega_rad_s"] != before["omega_rad_s"][:3]
    assert after["inputs"]["joints"] == "1-0-1" and after["inputs"]["n_modes"] == 3
    # a subscriber joining late gets the current result (transient local)
    got = []
    client_node.create_subscription(String, "/srms_modal/frequencies", lambda m: got.append(json.loads(m.data)),
                                    LATCHED)
    spin_until(executor, lambda: got and got[-1]["inputs"]["joints"] == "1-0-1", what="latched ~/frequencies")
    assert got[-1] == after


def test_invalid_parameters_rejected_with_reason_state_kept(modal, executor, client_node):
    cli = client_node.create_client(Trigger, "/srms_modal/get_frequencies")
    before = trigger_json(executor, cli)
    setp = client_node.create_client(SetParameters, "/srms_modal/set_parameters")
    cases = [("link1.length", 0.0, "link1.length"), ("configuration.theta_deg", [90.0, 0.0], "theta_deg"),
             ("configuration.base", "moon", "configuration.base"), ("query.n_modes", 0, "query.n_modes"),
             ("query.model", "exact", "query.model"), ("link2.flexural_rigidity", float("nan"), "link2"),
             ("link1.length", "long", "type"),
             # brakes as numbers (a mixed array cannot even be built: rclpy's TypeError)
             ("configuration.locked", [1.0, 0.0, 1.0], "expected 'Type.BOOL_ARRAY' got 'Type.DOUBLE_ARRAY'")]
    for name, value, word in cases:
        res = call(executor, setp, SetParameters.Request(parameters=[_msg(name, value)])).results[0]
        assert not res.successful, (name, value)
        assert word.lower() in res.reason.lower(), res.reason
    # atomic: one bad value rejects the whole request
    res = _set_atomically(executor, client_node, [("link1.length", 7.0), ("payload.mass", -1.0)])
    assert not res.successful and "payload.mass" in res.reason
    assert modal.get_parameter("link1.length").value == default_model().L1
    assert trigger_json(executor, cli) == before
    # integers for double parameters are accepted as doubles
    res = _set_atomically(executor, client_node, [("link1.length", 7), ("configuration.theta_deg", [90, 10, 0])])
    assert res.successful, res.reason
    assert modal.get_parameter("link1.length").type_ == Parameter.Type.DOUBLE
    assert trigger_json(executor, cli)["inputs"]["theta_deg"] == [90.0, 10.0, 0.0]


def test_query_service_is_per_call_and_leaves_state(modal, executor, client_node):
    q = client_node.create_client(SetParametersAtomically, "/srms_modal/query_frequencies")
    req = SetParametersAtomically.Request(parameters=[_msg("link1.length", 7.5), _msg("query.n_modes", 2)])
    res = call(executor, q, req).result
    assert res.successful, res.reason
    arm = default_model().with_values({"link1.length": 7.5})
    assert json.loads(res.reason) == json.loads(json.dumps(api.frequencies_report(arm, 2, "full")))
    assert modal.get_parameter("link1.length").value == default_model().L1
    for bad in ([_msg("link1.length", -2.0)], [_msg("no.such", 1.0)], [_msg("query.n_samples", 1)]):
        res = call(executor, q, SetParametersAtomically.Request(parameters=bad)).result
        assert not res.successful and res.reason
    qm = client_node.create_client(SetParametersAtomically, "/srms_modal/query_modes")
    res = call(executor, qm, SetParametersAtomically.Request(parameters=[_msg("query.n_mode_shapes", 1)])).result
    assert res.successful and len(json.loads(res.reason)["modes"]) == 1


def test_mode_shape_markers_latched_equal_the_core_outline(modal, executor, client_node):
    """~/mode_shapes draws srms_core.sim.outline.deflected_outline: every marker point equals the
    core's, and mode 3's payload turns by exactly scale * ModeSet.payload_motion(2)[2]."""
    got = []
    client_node.create_subscription(MarkerArray, "/srms_modal/mode_shapes", got.append, LATCHED)
    spin_until(executor, lambda: got, what="latched ~/mode_shapes")
    markers = got[-1].markers
    assert markers[0].action == Marker.DELETEALL
    ns = {m.ns for m in markers}
    assert {"arm", "mode_1", "mode_2", "mode_3"} <= ns
    arm = default_model()  # theta1 = 90 deg: the undeformed arm runs along +y
    ms = compute_modes(arm, 3)
    by = {(m.ns, m.id): m for m in markers}
    for ns_, outline in [("arm", deflected_outline(arm, n=21))] + [
            (f"mode_{k + 1}", deflected_outline(ms, k, None, amplitude=1.0, n=21)) for k in range(3)]:
        for name, pts in (("link_1", outline.links[0]), ("link_2", outline.links[1]),
                          ("end_effector", outline.end_effector), ("joints", outline.joints)):
            m = by[(ns_, OUTLINE_IDS[name])]
            assert m.header.frame_id == "srms_base"
            np.testing.assert_allclose([(p.x, p.y) for p in m.points], pts, rtol=0, atol=1e-12)
        payload = by[(ns_, OUTLINE_IDS["payload"])]
        np.testing.assert_allclose([payload.pose.position.x, payload.pose.position.y], outline.payload, atol=1e-12)
        assert marker_angle(payload) == pytest.approx(outline.payload_angle, abs=1e-12)
    base = by[("arm", OUTLINE_IDS["end_effector"])]
    assert base.points[0].y == pytest.approx(arm.L1 + arm.L2)
    outline3 = deflected_outline(ms, 2, None, amplitude=1.0, n=21)  # the scale: from the drawn samples
    drawn = marker_angle(by[("mode_3", OUTLINE_IDS["payload"])]) - arm.theta.sum()
    exact = outline3.scale * ms.payload_motion(2)[2]
    assert drawn == pytest.approx(exact, rel=1e-9, abs=1e-15)


def test_core_failure_becomes_error_response(modal, executor, client_node, monkeypatch):
    def boom(*a, **k):
        raise RuntimeError("no convergence")
    monkeypatch.setattr(api, "table1_report", boom)
    res = trigger(executor, client_node.create_client(Trigger, "/srms_modal/get_table1"))
    assert not res.success and "no convergence" in res.message
    assert trigger_json(executor, client_node.create_client(Trigger, "/srms_modal/get_frequencies"))


def test_params_file_with_integers_and_invalid_file(context, executor, tmp_path):
    good = tmp_path / "good.yaml"
    good.write_text("/**:\n  ros__parameters:\n    link1:\n      length: 7\n"
                    "    configuration:\n      theta_deg: [90, 20, 0]\n    query:\n      n_modes: 4\n")
    node = ModalNode(context=context, cli_args=["--ros-args", "--params-file", str(good)])
    assert node.guard.arm.L1 == 7.0 and node.guard.arm.theta_deg == (90.0, 20.0, 0.0)
    assert node.guard.values["query.n_modes"] == 4
    node.destroy_node()
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters:\n    payload:\n      mass: 0.0\n")
    with pytest.raises(ValueError, match="payload.mass"):
        ModalNode(context=context, cli_args=["--ros-args", "--params-file", str(bad)])


CHANGED = {"query.model": "paper", "query.n_modes": 3, "query.n_mode_shapes": 2, "query.n_samples": 5,
           "query.tolerance": 1e-6, "query.shaper_joint": 2, "query.shaper": "zv", "query.shaper_modes": 1,
           "query.shaper_drive": "effort", "query.vibration_tolerance": 0.1}
#: set first, so that the report reading the parameter depends on it: the shaper needs a
#: released joint (shoulder and elbow: joint 0 means the shoulder, 2 the elbow), and only EI
#: reads the vibration tolerance
RELEASED = {"configuration.locked": [False, False, True]}
PRE = {"query.shaper_joint": RELEASED, "query.shaper": RELEASED, "query.shaper_modes": RELEASED,
       "query.shaper_drive": RELEASED, "query.vibration_tolerance": RELEASED | {"query.shaper": "ei"}}


@pytest.mark.parametrize("name", list(CHANGED))
def test_reports_follow_every_query_parameter_changed_at_run_time(modal, executor, client_node, name):
    """After a run-time change of one query parameter, every ~/get_<kind> answers what the
    core's api computes for the new values (called here, written out); a report that does
    not read the parameter is not computed again."""
    from srms_modal_ros.reports import KINDS, QUERY_PARAMS

    from srms_core.api.shaping import shape_report

    def compute_json(kind, arm, q):
        if kind == "shaper" and all(arm.locked):
            return None, None                                       # no released joint: a failed answer
        report = {"frequencies": lambda: api.frequencies_report(arm, n_modes=q["query.n_modes"],
                                                                model=q["query.model"]),
                  "modes": lambda: api.modes_report(arm, n_modes=q["query.n_mode_shapes"], model=q["query.model"],
                                                    n_samples=q["query.n_samples"], tolerance=q["query.tolerance"]),
                  "table1": lambda: api.table1_report(model=q["query.model"], params=arm),
                  "shaper": lambda: shape_report(arm, q["query.shaper_joint"] or arm.locked.index(False) + 1,
                                                 q["query.shaper"],
                                                 q["query.shaper_modes"], drive=q["query.shaper_drive"],
                                                 vibration_tolerance=q["query.vibration_tolerance"])}[kind]()
        return json.dumps(report, separators=(",", ":"), allow_nan=True), report
    assert set(CHANGED) == {p.name for p in QUERY_PARAMS}          # every query parameter
    pre = PRE.get(name, {})
    if pre:
        assert _set_atomically(executor, client_node, list(pre.items())).successful
    arm = default_model().with_configuration(locked=tuple(pre.get("configuration.locked", (True, True, True))))
    clients = {k: client_node.create_client(Trigger, f"/srms_modal/get_{k}") for k in KINDS}
    before = {k: trigger(executor, c).message for k, c in clients.items()}
    old = {p.name: p.default for p in QUERY_PARAMS} | {k: v for k, v in pre.items() if k.startswith("query.")}
    assert all(before[k] == compute_json(k, arm, old)[0] for k in KINDS if compute_json(k, arm, old)[0])
    computed, compute = [], modal.cache._compute
    modal.cache._compute = lambda kind, arm, query: (computed.append(kind), compute(kind, arm, query))[1]
    assert _set_atomically(executor, client_node, [(name, CHANGED[name])]).successful
    new = old | {name: CHANGED[name]}
    answers = {kind: trigger(executor, cli) for kind, cli in clients.items()}
    changed, failed = set(), set()
    for kind, res in answers.items():
        expected = compute_json(kind, arm, new)[0]
        if expected is None:                                        # a failure is not cached
            assert not res.success and "locked" in res.message
            failed.add(kind)
            continue
        assert res.success and res.message == expected, (kind, name)
        if expected != before[kind]:
            changed.add(kind)
    assert changed                                                  # the parameter is read by some report
    # the reports that do not read it were not computed again (the latched topics ask too)
    assert set(computed) - failed == changed, (name, computed)


def test_get_shaper_and_query_shaper_serve_the_core_shape_report(modal, executor, client_node):
    from srms_core.api.shaping import shape_report
    res = trigger(executor, client_node.create_client(Trigger, "/srms_modal/get_shaper"))
    assert not res.success and "locked" in res.message  # default configuration: every brake on
    q = client_node.create_client(SetParametersAtomically, "/srms_modal/query_shaper")
    req = SetParametersAtomically.Request(parameters=[_msg("configuration.locked", [True, False, True])])
    res = call(executor, q, req).result
    assert res.successful, res.reason
    got = json.loads(res.reason)
    arm = default_model().with_configuration(locked=(True, False, True))
    want = json.loads(json.dumps(shape_report(arm, 2, "zvd", 3, drive="velocity", vibration_tolerance=0.05)))
    assert got["schema"] == "srms.shape/1" and got["inputs"]["joint"] == 2
    assert got["impulses"] == want["impulses"] and got["added_time_s"] == want["added_time_s"]
    assert modal.get_parameter("configuration.locked").value == [True, True, True]  # per call
