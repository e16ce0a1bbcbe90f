"""
Run a graph of nodes, each its own process (the stand-in for ros2 launch here).

* Executables are found as ``ros2 run`` finds them (ament index prefix +
  ``lib/affordance_ros/<exe>``) when a colcon install is on AMENT_PREFIX_PATH;
  otherwise they run as ``python -m affordance_ros.nodes.<exe>`` from the
  source tree (same code).
* Every node's output goes to ``<log_dir>/<name>.log``.
* The lifecycle-managed nodes start unconfigured, and one more process,
  ``lifecycle_manager``, brings them up in the graph's order
  (:func:`with_lifecycle_manager`); if a transition fails it exits 1, which
  stops the graph like any node that dies.
* Ctrl-C (SIGINT) or SIGTERM stops every node cleanly (SIGINT, then SIGKILL
  after a grace period) and the runner exits 0; if any node exits on its own
  while the graph runs, the others are stopped and the runner exits non-zero.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from ..ros2run import executable_path
from .bringup import MANAGED_EXECUTABLES, MANAGER

PACKAGE = "affordance_ros"


@dataclass
class NodeSpec:
    name: str  # process / node name (also the log file name)
    executable: str  # as for `ros2 run affordance_ros <executable>`
    params: dict = field(default_factory=dict)  # -p name:=value
    param_files: list = field(default_factory=list)
    remaps: dict = field(default_factory=dict)  # -r from:=to
    env: dict = field(default_factory=dict)
    namespace: str = ""  # -r __ns:=<namespace>; "" = the default namespace "/"
    host: str = ""  # the machine it runs on (graph files; run_graph --host)


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (list, tuple)):
        return (
            "["
            + ",".join(
                (
                    f"'{x}'"
                    if isinstance(x, str)
                    else repr(float(x)) if isinstance(x, float) else str(x)
                )
                for x in v
            )
            + "]"
        )
    if isinstance(v, str):
        return v if v else "''"
    return repr(v)


def normalize_namespace(ns: str) -> str:
    """``robot1`` / ``/robot1/`` -> ``/robot1``; ValueError for a name ROS would reject."""
    import re

    ns = "/" + ns.strip().strip("/")
    if ns != "/" and not re.fullmatch(r"(/[A-Za-z_][A-Za-z0-9_]*)+", ns):
        raise ValueError(
            f"namespace {ns!r}: tokens of letters, digits and _, not starting with a digit"
        )
    return ns


def command(spec: NodeSpec, prefer_install: bool = True) -> list[str]:
    """Return the command line of one node, ``ros2 run`` style when the package is installed."""
    exe = None
    if prefer_install and os.environ.get("AMENT_PREFIX_PATH"):
        try:
            exe = [str(executable_path(PACKAGE, spec.executable))]
        except (LookupError, ImportError):
            exe = None
    if exe is None:
        exe = [sys.executable, "-m", f"{PACKAGE}.nodes.{spec.executable}"]
    args = ["--ros-args", "-r", f"__node:={spec.name}"]
    if spec.namespace.strip("/"):
        args += ["-r", f"__ns:={normalize_namespace(spec.namespace)}"]
    for f in spec.param_files:
        args += ["--params-file", str(f)]
    for k, v in spec.params.items():
        args += ["-p", f"{k}:={_value(v)}"]
    for a, b in spec.remaps.items():
        args += ["-r", f"{a}:={b}"]
    return exe + args


def with_lifecycle_manager(nodes: list[NodeSpec]) -> list[NodeSpec]:
    """
    Return the nodes with their managed ones waiting for transitions, plus a lifecycle manager.

    Nodes of :data:`MANAGED_EXECUTABLES` start with ``autostart: false`` (unless the graph sets
    ``autostart: true`` for one) and a ``lifecycle_manager`` node brings them up in the graph's
    order; without managed nodes the list comes back unchanged.
    """
    managed = [
        n
        for n in nodes
        if n.executable in MANAGED_EXECUTABLES and n.params.get("autostart") is not True
    ]
    if not managed or any(n.executable == MANAGER for n in nodes):
        return list(nodes)
    out = []
    for n in nodes:
        if n in managed:
            n = NodeSpec(**{**n.__dict__, "params": {**n.params, "autostart": False}})
        out.append(n)
    names = [f"{normalize_namespace(n.namespace).rstrip('/')}/{n.name}" for n in managed]
    out.append(
        NodeSpec(
            MANAGER,
            MANAGER,
            {"node_names": names},
            namespace=managed[0].namespace,
            host=managed[0].host,
        )
    )
    return out


class Graph:
    def __init__(
        self,
        nodes: list[NodeSpec],
        log_dir,
        *,
        prefer_install: bool = True,
        grace: float = 10.0,
        echo=None,
        manage: bool = True,
    ):
        self.nodes = with_lifecycle_manager(nodes) if manage else list(nodes)
        self.log_dir = Path(log_dir)
        self.prefer_install = prefer_install
        self.grace = grace
        self.echo = echo or (lambda line: print(line, flush=True))
        self.procs: dict[str, subprocess.Popen] = {}
        self._logs = {}
        self.failed: str | None = None

    def start(self) -> "Graph":
        self.log_dir.mkdir(parents=True, exist_ok=True)
        for spec in self.nodes:
            cmd = command(spec, self.prefer_install)
            log = open(self.log_dir / f"{spec.name}.log", "w")
            env = dict(os.environ, PYTHONUNBUFFERED="1", RCUTILS_COLORIZED_OUTPUT="0", **spec.env)
            self.procs[spec.name] = subprocess.Popen(
                cmd, stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True
            )
            self._logs[spec.name] = log
            self.echo(f"[graph] started {spec.name}: {' '.join(cmd[:3])} ... (log {log.name})")
        return self

    def dead(self) -> list[tuple[str, int]]:
        return [(n, p.returncode) for n, p in self.procs.items() if p.poll() is not None]

    def check(self) -> None:
        """Raise RuntimeError if a node has exited while the graph should be running."""
        gone = self.dead()
        if gone:
            name, code = gone[0]
            self.failed = name
            tail = (self.log_dir / f"{name}.log").read_text()[-1500:]
            raise RuntimeError(f"node {name} exited with code {code}; last output:\n{tail}")

    def stop(self) -> dict[str, int]:
        for name, p in self.procs.items():
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGINT)
                except ProcessLookupError:
                    pass
        end = time.monotonic() + self.grace
        for name, p in self.procs.items():
            try:
                p.wait(max(0.1, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                self.echo(f"[graph] {name} did not stop within {self.grace:g} s: killed")
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        for log in self._logs.values():
            log.close()
        codes = {n: p.returncode for n, p in self.procs.items()}
        self.echo("[graph] stopped: " + ", ".join(f"{n} ({c})" for n, c in codes.items()))
        return codes

    def __enter__(self):
        return self.start()

    def __exit__(self, *exc):
        self.stop()


def run_until_interrupted(graph: Graph, poll: float = 0.5) -> int:
    """Keep a graph running until Ctrl-C / SIGTERM (exit 0) or until a node dies (exit 1)."""
    stop = {"flag": False}

    def on_signal(signum, frame):
        stop["flag"] = True

    old_int = signal.signal(signal.SIGINT, on_signal)
    old_term = signal.signal(signal.SIGTERM, on_signal)
    graph.start()
    code = 0
    try:
        while not stop["flag"]:
            try:
                graph.check()
            except RuntimeError as exc:
                graph.echo(f"[graph] {exc}")
                code = 1
                break
            time.sleep(poll)
    finally:
        graph.stop()
        signal.signal(signal.SIGINT, old_int)
        signal.signal(signal.SIGTERM, old_term)
    return code
