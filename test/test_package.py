"""The package as colcon/rosdep see it: package.xml declares every import, setup.py installs
the launch file, the URDF, the params and the licence, and the launch file starts both nodes
with the shipped params and the use_sim_time wiring (checked with stand-ins for `launch`,
which need not be importable here)."""
import ast
import pathlib
import runpy
import sys
import types
import xml.etree.ElementTree as ET

import pytest

ROOT = pathlib.Path(__file__).parents[1]
#: the project's own packages and the test folder's helper modules (references, fixtures)
LOCAL = {"srms_core", "srms_modal_ros"} | {p.stem for p in (ROOT / "test").rglob("*.py")}
#: rosdep keys of the non-ROS modules (ROS packages are their own key)
ROSDEP = {"numpy": "python3-numpy", "scipy": "python3-scipy", "yaml": "python3-yaml", "pytest": "python3-pytest",
          "hypothesis": "python3-hypothesis", "matplotlib": "python3-matplotlib",
          "setuptools": "python3-setuptools", "numba": "python3-numba", "distributed": "python3-distributed",
          "dask": "python3-dask", "sympy": "python3-sympy"}
#: optional extras, imported lazily with a fallback or a clear error: matplotlib (report figures, 'plots';
#: `srms report` warns when it is missing), numba (the compiled kernel, 'fast'; the numpy path gives the
#: same results), distributed/dask (`sweep --scheduler`, 'scale'; its test is skipped without it)
OPTIONAL = {"matplotlib", "numba", "distributed", "dask"}


def _depends(*kinds):
    root = ET.parse(ROOT / "package.xml").getroot()
    return {e.text for k in kinds for e in root.findall(k)}


def _imports(folder):
    out = {}
    for path in sorted((ROOT / folder).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0:
                names = [node.module]
            else:
                continue
            for n in names:
                top = n.split(".")[0]
                if top not in sys.stdlib_module_names and top not in LOCAL:
                    out.setdefault(top, str(path.relative_to(ROOT)))
    return out


def _key(module):
    return ROSDEP.get(module, module)


@pytest.mark.parametrize("folder, kinds", [("srms_core", ("exec_depend", "depend")),
                                           ("srms_modal_ros", ("exec_depend", "depend")),
                                           ("test", ("exec_depend", "depend", "test_depend"))])
def test_package_xml_declares_every_import(folder, kinds):
    declared = _depends(*kinds)
    missing = {m: where for m, where in _imports(folder).items() if m not in OPTIONAL and _key(m) not in declared}
    assert not missing, f"add to package.xml ({'/'.join(kinds)}): {missing}"
    assert {"pytest", "hypothesis"} <= set(_imports("test"))  # the check sees the test imports


def _setup_kwargs(monkeypatch):
    import setuptools
    got = {}
    monkeypatch.setattr(setuptools, "setup", lambda **kw: got.update(kw))
    monkeypatch.chdir(ROOT)
    runpy.run_path(str(ROOT / "setup.py"))
    return got


def test_setup_installs_launch_urdf_params_license_and_no_obsolete_options(monkeypatch):
    kw = _setup_kwargs(monkeypatch)
    files = {dest: srcs for dest, srcs in kw["data_files"]}
    share = "share/srms_modal_ros"
    assert files[f"{share}/launch"] == ["launch/srms.launch.py"]
    assert files[f"{share}/urdf"] == ["urdf/srms.urdf"]
    assert "srms_core/data/default.yaml" in files[f"{share}/config"]
    assert "LICENSE" in files[share] and "package.xml" in files[share]
    for srcs in files.values():
        assert all((ROOT / s).is_file() for s in srcs)
    assert "tests_require" not in kw  # setuptools warns about it; colcon finds pytest in extras_require
    assert "pytest" in kw["extras_require"]["test"] and "hypothesis" in kw["extras_require"]["test"]
    assert kw["license"] == ET.parse(ROOT / "package.xml").getroot().findtext("license")


class _Recorder:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


def _stub_launch(monkeypatch, share):
    mods = {}
    for name in ("launch", "launch.actions", "launch.substitutions", "launch_ros", "launch_ros.actions",
                 "launch_ros.parameter_descriptions", "ament_index_python", "ament_index_python.packages"):
        mods[name] = types.ModuleType(name)
        monkeypatch.setitem(sys.modules, name, mods[name])
    for mod, cls in (("launch", "LaunchDescription"), ("launch.actions", "DeclareLaunchArgument"),
                     ("launch.substitutions", "LaunchConfiguration"), ("launch.substitutions", "Command"),
                     ("launch_ros.actions", "Node"),
                     ("launch_ros.parameter_descriptions", "ParameterValue")):
        setattr(mods[mod], cls, type(cls, (_Recorder,), {}))
    mods["ament_index_python.packages"].get_package_share_directory = \
        lambda pkg: f"{share}/{pkg}"
    mods["ament_index_python.packages"].get_package_prefix = lambda pkg: share.rsplit("/share", 1)[0]


def test_launch_file_starts_both_nodes_with_shipped_params_and_sim_time(monkeypatch):
    _stub_launch(monkeypatch, "/opt/ws/install/srms_modal_ros/share")
    tree = ast.parse((ROOT / "launch" / "srms.launch.py").read_text())
    imported = {n.module.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)} | \
        {a.name.split(".")[0] for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names}
    assert imported <= {"os", "launch", "launch_ros", "ament_index_python"}
    ld = runpy.run_path(str(ROOT / "launch" / "srms.launch.py"))["generate_launch_description"]()
    actions = ld.args[0]
    args = {a.args[0]: a.kwargs["default_value"] for a in actions if type(a).__name__ == "DeclareLaunchArgument"}
    nodes = {a.kwargs["name"]: a.kwargs for a in actions if type(a).__name__ == "Node"}
    # the shipped params, where setup.py installs them
    assert args["params_file"] == "/opt/ws/install/srms_modal_ros/share/srms_modal_ros/config/default.yaml"
    assert args["use_sim_time"] == "true"
    # both nodes, by their executables (console scripts) and the names their params sections use
    kw = _setup_kwargs(monkeypatch)
    scripts = {s.split("=")[0].strip() for s in kw["entry_points"]["console_scripts"]}
    from srms_core.model.arm import NODE_PARAMETERS
    rsp = nodes.pop("robot_state_publisher")
    assert set(nodes) == set(NODE_PARAMETERS)
    for name, node in nodes.items():
        assert node["package"] == "srms_modal_ros" and node["executable"] in scripts
        first, overrides = node["parameters"]
        assert type(first).__name__ == "LaunchConfiguration" and first.args == ("params_file",)
        assert set(overrides) <= set(NODE_PARAMETERS[name]) | {"use_sim_time"}
    sim, modal = nodes["srms_sim"]["parameters"][1], nodes["srms_modal"]["parameters"][1]
    # use_sim_time wiring: the simulator owns /clock (its own use_sim_time false), the modal node follows it
    assert sim["use_sim_time"] is False
    for value in (sim["publish_clock"], modal["use_sim_time"]):
        assert value.args[0].args == ("use_sim_time",) and value.kwargs == {"value_type": bool}
    assert sim["start_paused"].args[0].args == ("start_paused",)
    # robot_state_publisher: the URDF of the same params file, by the installed srms script (setup.cfg's
    # install_scripts), its own copy of robot_description out of the simulator's way
    assert (rsp["package"], rsp["executable"]) == ("robot_state_publisher", "robot_state_publisher")
    (params,) = rsp["parameters"]
    assert params["use_sim_time"] is modal["use_sim_time"]
    command = params["robot_description"].args[0].args[0]
    script, *words = command[:-1] + [command[-1].args]
    assert script == "/opt/ws/install/srms_modal_ros/lib/srms_modal_ros/srms" and "srms" in scripts
    assert "".join(map(str, words)).split() == ["urdf", "--output", "-", "--params", "('params_file',)"]
    assert rsp["remappings"] == [("robot_description", "robot_state_publisher/robot_description")]


def test_tests_run_the_installed_executables():
    """Under colcon (the package installed in a prefix of AMENT_PREFIX_PATH) the tests start
    <prefix>/lib/srms_modal_ros/<script>, not `python -m` from the source tree."""
    import os
    from installed import console_script
    prefixes = [pathlib.Path(p) for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    ours = [p for p in prefixes if (p / "share" / "srms_modal_ros" / "package.xml").is_file()]
    if "/build/srms_modal_ros/" in os.environ.get("PYTEST_ADDOPTS", ""):  # under colcon test
        assert ours, "colcon test: the install of the build under test was not found"
    for script, module in (("srms", "srms_core"), ("srms_sim_node", "srms_modal_ros.sim_node"),
                           ("srms_modal_node", "srms_modal_ros.modal_node"), ("srms-query", "srms_modal_ros.query")):
        argv = console_script(script, module)
        if ours:
            assert argv == [str(ours[0] / "lib" / "srms_modal_ros" / script)]
        else:
            assert len(argv) == 1 and pathlib.Path(argv[0]).name == script or argv[1:] == ["-m", module]


def test_colcon_test_gets_every_extra_that_make_test_installs(monkeypatch):
    """The extras make installs for the tests (Makefile) are test_depends of package.xml, so
    that colcon test runs the numba, matplotlib and Dask paths instead of skipping them."""
    import re
    extras = _setup_kwargs(monkeypatch)["extras_require"]
    wanted = re.search(r'pip install -q -e "\.\[([^]]+)\]"', (ROOT / "Makefile").read_text()).group(1).split(",")
    modules = {re.split(r"[\[<>=]", req)[0].lower() for e in wanted if e != "ros-wheels" for req in extras[e]}
    modules |= {"distributed"} if "dask" in modules else set()          # dask[distributed]
    declared = _depends("test_depend", "exec_depend", "depend")
    missing = sorted(m for m in modules if _key(m) not in declared)
    assert not missing, f"add to package.xml as test_depend: {missing}"
