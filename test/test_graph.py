"""The graph runner (each node its own process) and the ROS 2 launch file."""

import ast
import importlib
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from affordance_ros.graph.cli import load_graph

from test_package import console_scripts

REPO = Path(__file__).resolve().parents[1]
GRAPHS = sorted((REPO / "config").glob("graph_*.yaml"))


def test_launch_file_parses_and_reads_the_graph_files():
    src = (REPO / "launch" / "affordance_graph.launch.py").read_text()
    tree = ast.parse(src)
    names = {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}
    assert {"LaunchDescription", "Node", "DeclareLaunchArgument", "OpaqueFunction"} <= names
    assert any(
        isinstance(n, ast.FunctionDef) and n.name == "generate_launch_description"
        for n in tree.body
    )
    assert '"affordance_ros"' in src and "graph_kitchen.yaml" in src
    assert (REPO / "config" / "graph_kitchen.yaml").is_file()


@pytest.mark.parametrize("path", GRAPHS, ids=[p.name for p in GRAPHS])
def test_graph_files_name_existing_executables_and_parameters(path):
    exes = set(console_scripts())
    for spec in load_graph(path):
        assert spec.executable in exes, spec.executable
        mod = importlib.import_module(f"affordance_ros.nodes.{spec.executable}")
        declared = {p.name for p in mod.PARAMS} | {"use_sim_time"}
        unknown = set(spec.params) - declared
        assert not unknown, f"{path.name}: {spec.name}: unknown parameters {sorted(unknown)}"


def start_runner(tmp_path, graph_text):
    g = tmp_path / "graph.yaml"
    g.write_text(graph_text)
    env = dict(os.environ, PYTHONPATH=str(REPO))
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "affordance_ros.graph.cli",
            str(g),
            "--log-dir",
            str(tmp_path / "logs"),
            "--source-tree",
        ],
        cwd=tmp_path,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


SMALL = (
    "nodes:\n"
    "  - {name: belief_evaluator, executable: belief_evaluator,"
    " parameters: {affordances: [g_prismatic]}}\n"
    "  - {name: evidence_fusion, executable: evidence_fusion,"
    " parameters: {affordances: [g_prismatic], journal_path: ''}}\n"
)


def child_pids(tmp_path, runner):
    """Find the processes whose parent is the runner, from /proc."""
    pids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == runner.pid:
            pids.append(int(stat.parent.name))
    return pids


def wait_for_logs(tmp_path, names, timeout=30):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if all(
            (tmp_path / "logs" / f"{n}.log").exists()
            and "[INFO]" in (tmp_path / "logs" / f"{n}.log").read_text()
            for n in names
        ):
            return
        time.sleep(0.2)
    raise TimeoutError("nodes did not start")


@pytest.mark.ros
def test_ctrl_c_stops_every_node_cleanly(tmp_path):
    runner = start_runner(tmp_path, SMALL)
    wait_for_logs(tmp_path, ["belief_evaluator", "evidence_fusion"])
    pids = child_pids(tmp_path, runner)
    assert len(pids) >= 2
    runner.send_signal(signal.SIGINT)
    out, _ = runner.communicate(timeout=30)
    assert runner.returncode == 0, out
    assert "belief_evaluator (0)" in out and "evidence_fusion (0)" in out
    end = time.monotonic() + 10.0  # the runner has reaped them; /proc may lag a moment
    while [p for p in pids if os.path.exists(f"/proc/{p}")] and time.monotonic() < end:
        time.sleep(0.05)
    assert not [p for p in pids if os.path.exists(f"/proc/{p}")]


@pytest.mark.ros
def test_a_dying_node_stops_the_graph_with_an_error(tmp_path):
    runner = start_runner(tmp_path, SMALL)
    wait_for_logs(tmp_path, ["belief_evaluator", "evidence_fusion"])
    victim = [p for p in child_pids(tmp_path, runner)]
    os.kill(victim[0], signal.SIGKILL)
    out, _ = runner.communicate(timeout=30)
    assert runner.returncode == 1, out
    assert "exited with code" in out


def test_bad_graph_file(tmp_path):
    g = tmp_path / "bad.yaml"
    g.write_text("nodes: [{name: x}]\n")
    proc = subprocess.run(
        [sys.executable, "-m", "affordance_ros.graph.cli", str(g)],
        capture_output=True,
        text=True,
        env=dict(os.environ, PYTHONPATH=str(REPO)),
    )
    assert proc.returncode == 2 and "needs name and executable" in proc.stderr


def test_graph_file_places_nodes_on_hosts(tmp_path):
    hosts = {s.name: s.host for s in load_graph(REPO / "config" / "graph_kitchen.yaml")}
    assert hosts == {
        "pybullet_bridge": "robot",
        "primitive_extractor": "robot",
        "validation_executor": "robot",
        "belief_evaluator": "workstation",
        "evidence_fusion": "workstation",
    }
    from affordance_ros.bench.across_hosts import PLACEMENT

    assert hosts == PLACEMENT
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "affordance_ros.graph.cli",
            "graph_kitchen.yaml",
            "--host",
            "pilot",
        ],
        capture_output=True,
        text=True,
        env=dict(os.environ, PYTHONPATH=str(REPO)),
    )
    assert proc.returncode == 2 and "no node of the graph is placed on host 'pilot'" in proc.stderr
    assert "robot" in proc.stderr and "workstation" in proc.stderr
