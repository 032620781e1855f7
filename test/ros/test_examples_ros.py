"""The example scripts that drive the ROS nodes (examples/slew_demo.py, which ``make demo``
runs) run to the end in the isolated ROS environment of these tests (ros_helpers sets
LOCALHOST discovery, a random ROS_DOMAIN_ID and a temporary ROS_LOG_DIR, as test/run_tests.sh
does), within a time bound."""
import os
import pathlib
import subprocess
import sys

import pytest

from . import ros_helpers  # noqa: F401 -- sets the isolation environment the child inherits

ROOT = pathlib.Path(__file__).parents[2]
ROS_EXAMPLES = sorted(s for s in (ROOT / "examples").glob("*.py")
                      if "import rclpy" in s.read_text() or "srms_modal_ros" in s.read_text())
#: wall time [s] of one script (slew_demo: 400 simulator steps over ROS, typically 10-20 s)
TIME_LIMIT_S = 180.0


@pytest.mark.parametrize("script", ROS_EXAMPLES, ids=lambda s: s.name)
def test_ros_example_script_runs(script):
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))
    done = subprocess.run([sys.executable, str(script)], cwd=ROOT, capture_output=True, text=True,
                          timeout=TIME_LIMIT_S, env=env)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip(), "no output"
