"""The documentation's examples run: the doctests of the package facade, the simulator and the
sweep's chunk solver, and every script in examples/ that needs no ROS (those that do run under
the ROS test environment: test/ros/test_examples_ros.py), each within a time bound."""
import doctest
import importlib
import pathlib
import subprocess
import sys

import pytest

ROOT = pathlib.Path(__file__).parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))
#: modules whose docstring examples are run
DOCTESTED = ["srms_core", "srms_core.sim.simulator", "srms_core.studies.sweep"]
#: the time [s] an example script may take before it counts as hung (typically 1-3 s; a cold
#: numba cache compiles the kernels first); hung doctests fail by pytest-timeout (setup.cfg)
TIME_LIMIT_S = 300.0


def needs_ros(script: pathlib.Path) -> bool:
    """True when the script imports rclpy or the ROS package (it runs in test/ros/)."""
    text = script.read_text()
    return "import rclpy" in text or "srms_modal_ros" in text


@pytest.mark.parametrize("name", DOCTESTED)
def test_docstring_examples_run(name):
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE, verbose=False)
    assert result.attempted > 0, f"{name} has no docstring example"
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples of {name} failed"


def test_every_example_script_is_run_somewhere():
    assert EXAMPLES, "examples/ is empty"
    for script in EXAMPLES:
        assert needs_ros(script) or script in PLAIN, script


PLAIN = [s for s in EXAMPLES if not needs_ros(s)]


@pytest.mark.parametrize("script", PLAIN, ids=lambda s: s.name)
def test_example_script_runs(script):
    """The script runs to its end with status 0 (an example that checks its own result, as
    examples/shaped_slew.py does, fails here when the result is wrong)."""
    done = subprocess.run([sys.executable, str(script)], cwd=ROOT, capture_output=True, text=True,
                          timeout=TIME_LIMIT_S)
    assert done.returncode == 0, done.stderr[-2000:]
