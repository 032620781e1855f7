"""Architecture: the core never imports ROS (checked in a fresh interpreter)."""
import os
import pathlib
import pkgutil
import subprocess
import sys

import srms_core


def test_core_imports_no_ros():
    mods = [m.name for m in pkgutil.walk_packages(srms_core.__path__, "srms_core.") if not m.name.endswith("__main__")]
    code = ("import importlib, sys\n"
            f"for m in {mods!r}: importlib.import_module(m)\n"
            "bad = sorted(k for k in sys.modules if k.split('.')[0] in ('rclpy', 'rcl_interfaces', 'std_msgs'))\n"
            "print(','.join(bad))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=os.environ.copy(),
                         timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == ""
    assert len(mods) >= 60


#: the simulator node translates, its logic lives in plain classes (pacing, batching, rebuild,
#: diagnostics, command shaping): as the rclpy examples keep their nodes
MAX_NODE_LINES = 250


def test_the_nodes_are_thin():
    root = pathlib.Path(__file__).parents[1] / "srms_modal_ros"
    lines = {p.name: len(p.read_text().splitlines()) for p in (root / "sim_node.py", root / "modal_node.py")}
    assert all(n <= MAX_NODE_LINES for n in lines.values()), lines
