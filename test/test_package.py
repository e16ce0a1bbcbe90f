"""
The ament_python package.

Metadata, a colcon build, and `ros2 run` resolution of every executable.
"""

import ast
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
PKG = "affordance_ros"


def console_scripts() -> list[str]:
    tree = ast.parse((REPO / "setup.py").read_text())
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Assign)
            and getattr(node.targets[0], "id", None) == "CONSOLE_SCRIPTS"
        ):
            return [ast.literal_eval(elt).split("=")[0].strip() for elt in node.value.elts]
    raise AssertionError("CONSOLE_SCRIPTS not found in setup.py")


def imported_ros_packages() -> set[str]:
    names = set()
    for path in (REPO / PKG).rglob("*.py"):
        for m in re.finditer(
            r"^\s*(?:from|import)\s+([a-z_]+(?:_msgs|_srvs)|rclpy)\b", path.read_text(), re.M
        ):
            names.add(m.group(1))
    return names


def test_package_xml_is_format_3_and_declares_dependencies():
    root = ET.parse(REPO / "package.xml").getroot()
    assert root.tag == "package" and root.get("format") == "3"
    assert root.findtext("name") == PKG
    assert root.find("export/build_type").text == "ament_python"
    execs = {e.text for e in root.findall("exec_depend")}
    assert "rclpy" in execs
    missing = imported_ros_packages() - execs
    assert not missing, f"imported but not exec_depend in package.xml: {sorted(missing)}"
    assert "python3-pytest" in {e.text for e in root.findall("test_depend")}


def test_layout():
    for name in (
        "package.xml",
        "setup.py",
        "setup.cfg",
        "README.md",
        f"resource/{PKG}",
        ".ci/run",
        "requirements.txt",
    ):
        assert (REPO / name).is_file(), name
    for name in (PKG, "msg_defs", "config", "test", "bags"):
        assert (REPO / name).is_dir(), name
    cfg = (REPO / "setup.cfg").read_text()
    assert f"script_dir=$base/lib/{PKG}" in cfg and f"install_scripts=$base/lib/{PKG}" in cfg


def test_core_imports_no_rclpy():
    offenders = [
        str(p.relative_to(REPO))
        for sub in ("core", "synthetic")
        for p in (REPO / PKG / sub).rglob("*.py")
        if re.search(r"^\s*(from|import)\s+rclpy", p.read_text(), re.M)
    ]
    assert not offenders


@pytest.fixture(scope="module")
def colcon_install(tmp_path_factory):
    ws = tmp_path_factory.mktemp("ws")
    env = dict(os.environ)
    bindir = Path(sys.executable).parent
    env["PATH"] = f"{bindir}{os.pathsep}{env.get('PATH', '')}"
    listing = subprocess.run(
        [str(bindir / "colcon"), "list", "--base-paths", str(REPO)],
        env=env,
        cwd=ws,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert re.search(rf"^{PKG}\s+\S+\s+\(ros\.ament_python\)$", listing, re.M), listing
    build = subprocess.run(
        [
            str(bindir / "colcon"),
            "--log-base",
            str(ws / "log"),
            "build",
            "--base-paths",
            str(REPO),
            "--build-base",
            str(ws / "build"),
            "--install-base",
            str(ws / "install"),
        ],
        env=env,
        cwd=ws,
        capture_output=True,
        text=True,
    )
    assert build.returncode == 0, build.stdout + build.stderr
    return ws / "install", env


def test_install_contains_data_files(colcon_install):
    install, _ = colcon_install
    share = install / PKG / "share" / PKG
    assert (install / PKG / "share/ament_index/resource_index/packages" / PKG).is_file()
    assert (share / "package.xml").is_file()
    for sub in ("config", "msg_defs"):
        want = {
            p.name
            for p in (REPO / sub).iterdir()
            if p.is_file() and (sub != "config" or p.suffix == ".yaml")
        }
        have = {p.name for p in (share / sub).iterdir()}
        assert want <= have, (sub, want - have)


@pytest.mark.parametrize("exe", console_scripts())
def test_ros2_run_resolves_and_starts(colcon_install, exe, tmp_path):
    install, env = colcon_install
    script = (
        f". '{install}/setup.sh' && "
        f"exe=$(python -c 'from affordance_ros.ros2run import executable_path; "
        f'print(executable_path("{PKG}", "{exe}"))\') && '
        f'case "$exe" in \'{install}\'/*) ;; *) echo "resolved outside the install: $exe"; exit'
        " 3;; esac && "
        f'"$exe" --help'
    )
    # Outside the source tree, with only the install on the path: exactly what `ros2 run` sees.
    env = {k: v for k, v in env.items() if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH")}
    proc = subprocess.run(
        ["bash", "-c", script], env=env, cwd=tmp_path, capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "usage:" in proc.stdout.lower()


def test_ros2run_reports_missing_executable(colcon_install, tmp_path):
    install, env = colcon_install
    script = (
        f". '{install}/setup.sh' && python -c 'from affordance_ros.ros2run import"
        " executable_path; "
        f'executable_path("{PKG}", "no_such_node")\''
    )
    proc = subprocess.run(
        ["bash", "-c", script], env=env, cwd=tmp_path, capture_output=True, text=True
    )
    assert proc.returncode != 0 and "no executable 'no_such_node'" in proc.stderr
