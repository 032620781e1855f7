"""Parameter schema: loading, overrides, and clear errors for bad input."""
import math

import pytest
import yaml

from srms_core import ArmModel, SCHEMA, load_params, parse_joints, format_joints
from srms_core.model.arm import default_params_path, validate_value


def test_default_file_matches_schema_and_is_a_ros_params_file():
    doc = yaml.safe_load(default_params_path().read_text())
    params = doc["/**"]["ros__parameters"]
    names = {f"{g}.{k}" for g, block in params.items() for k in block}
    assert names == {s.name for s in SCHEMA}


def test_roundtrip_yaml(tmp_path, arm):
    changed = arm.with_values({"link1.length": 7.5, "configuration.base": "free"})
    p = tmp_path / "p.yaml"
    p.write_text(changed.to_yaml())
    assert load_params(p).values == changed.values


def test_partial_file_takes_defaults(tmp_path, arm):
    p = tmp_path / "p.yaml"
    p.write_text("/**:\n  ros__parameters:\n    payload:\n      mass: 1000.0\n")
    got = load_params(p)
    assert got.Mp == 1000.0 and got.L1 == arm.L1


@pytest.mark.parametrize("name, value, fragment", [
    ("link1.length", -1.0, "link1.length"),
    ("link1.length", float("nan"), "(0, inf)"),
    ("payload.mass", 0.0, "payload.mass"),
    ("shuttle.mass", math.inf, "shuttle.mass"),
    ("joints.gear_inertia", (1.0, 2.0), "3 finite numbers"),
    ("joints.locked_stiffness", (1.0, -2.0, 3.0), "joints.locked_stiffness (joint 2)"),
    ("configuration.locked", (True, 1, False), "configuration.locked (joint 2)"),
    ("configuration.base", "floating", "'fixed', 'free'"),
    ("configuration.theta_deg", (90.0, 400.0, 0.0), "[-360, 360]"),
    ("link2.length", "7", "link2.length"),
])
def test_bad_values_name_parameter_and_range(arm, name, value, fragment):
    with pytest.raises(ValueError, match=None) as e:
        arm.with_values({name: value})
    assert fragment in str(e.value)
    assert name.split("[")[0] in str(e.value)


def test_unknown_parameter(arm):
    with pytest.raises(ValueError, match="unknown parameter 'link3.length'"):
        arm.with_values({"link3.length": 1.0})


def test_bad_file(tmp_path):
    p = tmp_path / "bad.yaml"
    p.write_text("/**:\n  ros__parameters:\n    link1: {length: [1, 2}\n")
    with pytest.raises(ValueError, match="not valid YAML"):
        load_params(p)
    with pytest.raises(ValueError, match="params file"):
        load_params(tmp_path / "missing.yaml")


def test_joint_notation():
    assert parse_joints("1-0-1") == (True, False, True)
    assert format_joints((False, True, True)) == "0-1-1"
    for bad in ("1-0", "1-0-2", "101", "", "1-0-1-1"):
        with pytest.raises(ValueError, match="joints must be three 0/1 digits"):
            parse_joints(bad)


def test_effective_joint_properties(arm):
    a = arm.with_configuration(locked=(True, False, True))
    assert list(a.joint_stiffness) == [1e6, 1e-3, 2.4e5]
    assert list(a.joint_inertia) == [0.0, 556.0, 0.0]
    assert validate_value("configuration.theta_deg", [90, 0, 0]) == (90.0, 0.0, 0.0)


def test_model_is_immutable_and_validated_on_construction(arm):
    """No assignment changes a model (the shipped data set is one cached instance shared by
    every caller); the with_* methods return a new model and leave the original as it was."""
    import dataclasses
    before = dict(arm.values)
    with pytest.raises(dataclasses.FrozenInstanceError):
        arm.values = {}
    with pytest.raises(AttributeError):
        arm.L1 = 7.0
    with pytest.raises(TypeError):
        arm.values["link1.length"] = 7.0
    with pytest.raises(AttributeError):
        arm.values.update({"link1.length": 7.0})
    other = arm.with_configuration(locked=(False, True, True), base="free", theta_deg=(0, 45, 0))
    assert other is not arm and other != arm
    assert (other.locked, other.base, other.theta_deg) == ((False, True, True), "free", (0.0, 45.0, 0.0))
    changed = arm.with_values({"link1.length": 7.5})
    assert changed.L1 == 7.5 and changed.m1 == arm.m1
    assert dict(arm.values) == before and arm == ArmModel(before)  # the original unchanged
    given = dict(before)
    copy = ArmModel(given)
    given["link1.length"] = 99.0                                  # the caller's dict is not aliased
    assert copy.L1 == before["link1.length"]
    with pytest.raises(ValueError, match="missing parameter"):
        ArmModel({"link1.length": 1.0})


def test_parameter_doc_lists_every_schema_entry_with_unit_and_range():
    import pathlib
    doc = (pathlib.Path(__file__).parents[1] / "msg_docs" / "parameters.md").read_text()
    for spec in SCHEMA:
        row = next((line for line in doc.splitlines() if line.startswith(f"| `{spec.name}` |")), None)
        assert row is not None, spec.name
        assert spec.range_text() in row and (spec.unit or "-") in row
