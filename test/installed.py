"""The package's executables as the tests run them: the installed ones when the package is
installed, so that the tests exercise what a user runs.

Order: a ROS install (``<prefix>/lib/srms_modal_ros/<name>`` for each prefix of
AMENT_PREFIX_PATH, as ``ros2 run`` finds them), then the console script next to this
interpreter (``pip install``), else ``python -m module`` from the source tree.

``colcon test`` runs pytest in the source folder with the environment of the package's
dependencies only (the workspace need not be sourced). The install of the build under
test is then found from the paths colcon passes to pytest (PYTEST_ADDOPTS: the cache
folder in the build base), and added to AMENT_PREFIX_PATH and PYTHONPATH of this process,
so that the tests' subprocesses run it as after ``source install/setup.bash``.
"""
from __future__ import annotations

import os
import re
import shutil
import sys
from pathlib import Path

PACKAGE = "srms_modal_ros"


def _prepend(var: str, path: Path) -> None:
    parts = [p for p in os.environ.get(var, "").split(os.pathsep) if p]
    if str(path) not in parts:
        os.environ[var] = os.pathsep.join([str(path)] + parts)


def _colcon_install() -> Path | None:
    """The install prefix of the colcon build under test (isolated or merged layout)."""
    m = re.search(r"cache_dir=(\S+)", os.environ.get("PYTEST_ADDOPTS", ""))
    if not m:
        return None
    build_base = Path(m.group(1).strip('"')).parent  # <ws>/build/srms_modal_ros
    if build_base.name != PACKAGE:
        return None
    ws = build_base.parent.parent
    for prefix in (ws / "install" / PACKAGE, ws / "install"):
        if (prefix / "share" / PACKAGE / "package.xml").is_file():
            return prefix
    return None


_prefix = _colcon_install()
if _prefix is not None:
    _prepend("AMENT_PREFIX_PATH", _prefix)
    _prepend("PYTHONPATH", _prefix / "lib" / f"python{sys.version_info[0]}.{sys.version_info[1]}" / "site-packages")


def ros_installed(name: str) -> Path | None:
    for prefix in filter(None, os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)):
        exe = Path(prefix) / "lib" / PACKAGE / name
        if exe.is_file() and os.access(exe, os.X_OK):
            return exe
    return None


def console_script(name: str, module: str) -> list[str]:
    exe = ros_installed(name) or shutil.which(name, path=str(Path(sys.executable).parent))
    return [str(exe)] if exe else [sys.executable, "-m", module]
