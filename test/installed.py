"""The package's executables as the tests run them: the installed ones when the package is
installed, so that the tests exercise what a user runs.

Order: a ROS install (colcon: ``<prefix>/lib/srms_modal_ros/<name>`` for each prefix of
AMENT_PREFIX_PATH, as ``ros2 run`` finds them), then the console script next to this
interpreter (``pip install``), else ``python -m module`` from the source tree.
"""
from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

PACKAGE = "srms_modal_ros"


def ros_installed(name: str) -> Path | None:
    for prefix in filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
        exe = Path(prefix) / "lib" / PACKAGE / name
        if exe.is_file() and os.access(exe, os.X_OK):
            return exe
    return None


def console_script(name: str, module: str) -> list[str]:
    exe = ros_installed(name) or shutil.which(name, path=str(Path(sys.executable).parent))
    return [str(exe)] if exe else [sys.executable, "-m", module]
