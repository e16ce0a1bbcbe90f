"""
The package's layers, checked on the import statements of every module.

* ``core/`` imports nothing else of the package.
* The robot model (``robot/``) never imports the simulator, and nothing outside
  ``sim/``, ``experiments/``, ``bench/`` and the PyBullet bridge node imports
  ``sim/``: a real robot runs the planner without PyBullet.
* The ROS-free packages import neither rclpy nor message packages nor the
  message converters (``ros_msgs/``); messages live in ``ros_msgs/`` and ``nodes/``.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from ros_harness import REPO

PKG = REPO / "affordance_ros"
SIM_USERS = (
    "affordance_ros.sim",
    "affordance_ros.experiments",
    "affordance_ros.bench",
    "affordance_ros.nodes.pybullet_bridge",
)
ROS_FREE = (
    "core",
    "robot",
    "sim",
    "affordances",
    "evidence",
    "validation",
    "viz",
    "synthetic",
    "perception",
)
ROS_MODULES = ("rclpy", "rosidl_runtime_py", "rosbags", "builtin_interfaces", "rcl_interfaces")


def module_name(path: Path) -> str:
    rel = path.relative_to(REPO).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def imports_of(path: Path) -> set[str]:
    """
    Absolute names of every module a file imports (relative imports resolved.

    lazy imports included).
    """
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module
            out.add(mod)
            out.update(f"{mod}.{a.name}" for a in node.names)  # "from ..robot import skills"
    return out


MODULES = {module_name(p): imports_of(p) for p in sorted(PKG.rglob("*.py"))}


def within(name: str, prefixes) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def test_the_walk_sees_the_package():
    # The checks below are vacuous if the walk finds nothing or resolves relative imports wrongly.
    assert len(MODULES) > 60
    assert "affordance_ros.robot.kinematics" in MODULES["affordance_ros.validation.planning"]
    assert "affordance_ros.robot.skills" in MODULES["affordance_ros.validation.planning"]
    assert "affordance_ros.sim.world" in MODULES["affordance_ros.nodes.pybullet_bridge"]


def test_core_imports_only_core():
    bad = {
        m: sorted(
            i
            for i in imps
            if within(i, ["affordance_ros"]) and not within(i, ["affordance_ros.core"])
        )
        for m, imps in MODULES.items()
        if within(m, ["affordance_ros.core"])
    }
    assert {m: v for m, v in bad.items() if v} == {}


def test_only_the_simulation_side_imports_sim():
    bad = {
        m: sorted(i for i in imps if within(i, ["affordance_ros.sim"]))
        for m, imps in MODULES.items()
        if not within(m, SIM_USERS)
    }
    assert {m: v for m, v in bad.items() if v} == {}


def test_ros_free_packages_import_no_ros():
    def is_ros(name: str) -> bool:
        top = name.split(".")[0]
        return (
            top in ROS_MODULES
            or top.endswith("_msgs")
            or top.endswith("_srvs")
            or within(name, ["affordance_ros.ros_msgs", "affordance_ros.nodes"])
        )

    bad = {
        m: sorted(i for i in imps if is_ros(i))
        for m, imps in MODULES.items()
        if within(m, [f"affordance_ros.{p}" for p in ROS_FREE])
    }
    assert {m: v for m, v in bad.items() if v} == {}


@pytest.mark.parametrize(
    "module",
    [
        "affordance_ros.validation.planning",
        "affordance_ros.robot.reach",
        "affordance_ros.validation.experiments",
    ],
)
def test_the_planner_loads_without_the_simulator(module):
    code = (
        f"import sys, {module}\nloaded = sorted(m for m in sys.modules if m == 'pybullet' or"
        " m.startswith('affordance_ros.sim'))\nprint(loaded)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True, timeout=120
    )
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "[]"
