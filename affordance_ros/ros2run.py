"""
What `ros2 run PACKAGE EXECUTABLE` resolves to, without ros2cli.

ros2cli looks the package up in the ament index (AMENT_PREFIX_PATH, set by
sourcing a colcon install's setup script) and runs the executable file of that
name under ``<prefix>/lib/<package>/``. The graph runner and the tests use
this to start nodes exactly as a ROS user would.
"""

from __future__ import annotations

import os
from pathlib import Path


def executable_path(package: str, executable: str) -> Path:
    """Path of the executable that ``ros2 run package executable`` would start."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix

    try:
        prefix = get_package_prefix(package)
    except PackageNotFoundError:
        raise LookupError(
            f"package {package!r} is not in the ament index (AMENT_PREFIX_PATH="
            f"{os.environ.get('AMENT_PREFIX_PATH', '')!r}); source the install's setup script"
        ) from None
    path = Path(prefix) / "lib" / package / executable
    if not path.is_file() or not os.access(path, os.X_OK):
        available = (
            sorted(p.name for p in (Path(prefix) / "lib" / package).glob("*"))
            if (Path(prefix) / "lib" / package).is_dir()
            else []
        )
        raise LookupError(f"no executable {executable!r} in {path.parent} (found: {available})")
    return path
