"""The repository documents itself: data-set provenance inside the repository, a licence
matching package.xml, and msg_docs/json.md describing the keys the reports really have."""
import pathlib
import re
import xml.etree.ElementTree as ET

from srms_core import api, default_model
from srms_core.model.arm import SCHEMA, default_params_path

ROOT = pathlib.Path(__file__).parents[1]
TEXT_SUFFIXES = {".py", ".md", ".yaml", ".xml", ".cfg", ".txt", ".sh", ""}


def _tracked_text_files():
    skip = {".git", ".venv", "build", "install", "log", "__pycache__", ".pytest_cache", ".hypothesis"}
    for p in ROOT.rglob("*"):
        if p.is_file() and not (set(p.relative_to(ROOT).parts) & skip) and p.suffix in TEXT_SUFFIXES \
                and not p.name.endswith(".egg-info"):
            yield p


def test_no_reference_to_files_outside_the_repository():
    bad = [str(p.relative_to(ROOT)) for p in _tracked_text_files()
           if p.name != "test_docs.py" and "shared/notes" in p.read_text(errors="replace")]
    assert not bad


def _numbers(text):
    return {float(x) for x in re.findall(r"(?<![\w.])[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?", text)}


def test_dataset_provenance_lists_every_default_value():
    doc = (ROOT / "msg_docs" / "dataset.md").read_text()
    table = doc.split("## Values", 1)[1].split("\n\n", 2)[1]  # the value table
    documented = _numbers(table)
    arm = default_model()
    for spec in SCHEMA:
        v = arm.values[spec.name]
        for x in (v if isinstance(v, tuple) else (v,)):
            if isinstance(x, (bool, str)) or x == 0.0:  # brakes/base: configuration; 0: "joint 3: none"
                continue
            assert x in documented, (spec.name, x)
    # the data file and the README point at it
    assert "msg_docs/dataset.md" in default_params_path().read_text()
    assert "msg_docs/dataset.md" in (ROOT / "README.md").read_text()


def test_license_file_matches_package_xml_and_setup():
    lic = ET.parse(ROOT / "package.xml").getroot().findtext("license")
    assert lic == "Apache-2.0"
    text = (ROOT / "LICENSE").read_text()
    assert "Apache License" in text and "Version 2.0, January 2004" in text
    assert 'license="Apache-2.0"' in (ROOT / "setup.py").read_text()


def _doc_keys(section_title):
    doc = (ROOT / "msg_docs" / "json.md").read_text()
    body = doc.split(f"## `{section_title}`", 1)[1].split("\n## ", 1)[0]
    return {m.group(1): m.group(2) for m in re.finditer(r"^\| `([^`]+)` \|[^|]*\| (.*) \|$", body, re.M)}


def test_json_doc_frequencies_keys_are_the_output_keys():
    rep = api.frequencies_report(default_model(), 2)
    assert set(_doc_keys("srms.frequencies/1")) == set(rep) - {"schema", "inputs"}


def test_json_doc_modes_keys_are_the_output_keys_and_fixed_base_shuttle_motion():
    arm = default_model()
    rep = api.modes_report(arm, 2, "paper", n_samples=3)
    doc = _doc_keys("srms.modes/1")
    top = {k for k in doc if not k.startswith(("modes[", "..."))}
    as_frequencies = set(_doc_keys("srms.frequencies/1"))  # "Everything in srms.frequencies/1, plus"
    assert {"omega_rad_s", "near_zero_rad_s", "count_checked", "warnings"} <= as_frequencies
    assert top | {"modes"} == set(rep) - {"schema", "inputs"} - as_frequencies
    mode = {k.split(".", 1)[1] for k in doc if k.startswith("modes[i].") and not k.startswith("modes[i].links")}
    assert mode == set(rep["modes"][0]) - {"index", "links"}
    link = {k[3:] for k in doc if k.startswith("...")} | {"x_m"}
    assert link == set(rep["modes"][0]["links"][0]) - {"link"}
    # fixed base: the documented zeros are what the report holds
    assert "fixed base: zeros" in doc["modes[i].shuttle_motion"]
    assert all(m["shuttle_motion"] == [0.0, 0.0, 0.0] for m in rep["modes"])
    free = api.modes_report(arm.with_configuration(base="free"), 1, n_samples=3)
    assert any(abs(v) > 1e-6 for v in free["modes"][0]["shuttle_motion"])



#: options of README's commands that read a file
_INPUT_OPTIONS = ("--params", "--measured", "--params-file", "--study", "--command-file", "--from-calibration")


def test_readme_commands_read_only_files_that_exist():
    """Every input file a README command names is shipped, or written by a README command
    before it (``--output F``, ``> F``); the no-ROS install gets the extras make installs."""
    text = (ROOT / "README.md").read_text()
    commands = [line for block in re.findall(r"```sh\n(.*?)```", text, re.S) for line in block.splitlines()]
    assert len(commands) >= 20
    written, missing = set(), []
    for line in commands:
        words = line.split("#", 1)[0].replace("\\", " ").split()
        for opt, value in zip(words, words[1:]):
            if opt in _INPUT_OPTIONS and value not in written and not (ROOT / value).is_file() \
                    and not value.startswith("src/srms/"):             # the colcon workspace's clone
                missing.append(f"{opt} {value}")
            if opt in ("--output", ">"):
                written.add(value)
    assert not missing, missing
    extras = re.search(r'pip install -q -e "\.\[([^]]+)\]"', (ROOT / "Makefile").read_text()).group(1)
    assert f'pip install -e ".[{extras}]"' in text


def test_ros_doc_lists_every_interface_package_the_nodes_use():
    """msg_docs/ros.md's interface list equals the message and service packages that
    srms_modal_ros imports, and package.xml declares each of them."""
    used = set()
    for path in (ROOT / "srms_modal_ros").glob("*.py"):
        used |= set(re.findall(r"^\s*from (\w+)\.(?:msg|srv) import", path.read_text(), re.M))
    doc = (ROOT / "msg_docs" / "ros.md").read_text()
    listed = re.search(r"Only interfaces from common_interfaces and rclpy are used \(([^)]*)\)", doc).group(1)
    assert {w.strip() for w in listed.replace("\n", " ").split(",")} == used
    depends = {e.text for e in ET.parse(ROOT / "package.xml").getroot() if e.tag.endswith("depend")}
    assert used <= depends, used - depends


def test_json_doc_shape_keys_are_the_output_keys():
    from srms_core.api.shaping import shape_report
    rep = shape_report(default_model().with_configuration(locked=(True, False, True)), 2, "zvd", 2)
    assert set(_doc_keys("srms.shape/1")) == set(rep) - {"schema", "inputs"}
