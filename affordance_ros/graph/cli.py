"""
run_graph: start the node graph of a YAML file, every node its own process, until Ctrl-C.

    python -m affordance_ros.graph.cli config/graph_kitchen.yaml [--log-dir DIR] [--namespace NS]
        [--set node.param=value ...] [--host robot]   # --host: only the nodes placed on this host

Exit 0 after Ctrl-C / SIGTERM (every node stopped cleanly), 1 if a node died.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import yaml

from ..paths import config_path, load_yaml
from .runner import Graph, NodeSpec, normalize_namespace, run_until_interrupted
from .runner import with_lifecycle_manager


def load_graph(path, namespace: str | None = None) -> list[NodeSpec]:
    """
    Return the NodeSpecs of a graph file (``config/graph_*.yaml``).

    Every node goes into ``namespace`` (else the file's top-level ``namespace``, else "/"); the
    package's topic names are relative, so the whole graph moves with it.
    """
    p = Path(path)
    if not p.exists() and (config_path(p.name)).exists():
        p = config_path(p.name)
    data = load_yaml(p)
    nodes = data.get("nodes")
    if not isinstance(nodes, list) or not nodes:
        raise ValueError(f"{p}: expected a non-empty list under 'nodes'")
    ns = normalize_namespace(
        str(namespace if namespace is not None else data.get("namespace") or "")
    )
    out = []
    for i, n in enumerate(nodes):
        try:
            out.append(
                NodeSpec(
                    str(n["name"]),
                    str(n["executable"]),
                    dict(n.get("parameters") or {}),
                    list(n.get("param_files") or []),
                    dict(n.get("remap") or {}),
                    namespace=ns,
                    host=str(n.get("host") or ""),
                )
            )
        except (KeyError, TypeError) as exc:
            raise ValueError(f"{p}: node {i}: needs name and executable ({exc})") from None
    return out


def graph_nodes(path, namespace: str | None = None, host: str = "", sets=()) -> list[NodeSpec]:
    """
    Return the processes of a graph file as run_graph and the launch file start them.

    ``sets`` are ``node.param=value`` overrides; ``host`` keeps only the nodes placed on it.
    The managed nodes wait for a ``lifecycle_manager`` (:func:`.runner.with_lifecycle_manager`).
    """
    nodes = load_graph(path, namespace)
    apply_overrides(nodes, list(sets))
    if host:
        hosts = sorted({n.host for n in nodes})
        nodes = [n for n in nodes if n.host == host]
        if not nodes:
            raise ValueError(f"no node of the graph is placed on host {host!r} (hosts: {hosts})")
    return with_lifecycle_manager(nodes)


def apply_overrides(nodes: list[NodeSpec], sets: list[str]) -> None:
    by_name = {n.name: n for n in nodes}
    for s in sets:
        key, _, value = s.partition("=")
        name, _, param = key.partition(".")
        if name not in by_name or not param or not _:
            raise ValueError(
                f"--set {s!r}: expected node.parameter=value with a node of the graph"
            )
        by_name[name].params[param] = yaml.safe_load(value)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="run_graph", description=__doc__.strip().split("\n\n")[0])
    ap.add_argument(
        "graph",
        nargs="?",
        default="graph_kitchen.yaml",
        help="graph YAML (default: config/graph_kitchen.yaml)",
    )
    ap.add_argument("--log-dir", default="results/graph_logs")
    ap.add_argument(
        "--namespace",
        default=None,
        help="put every node in this namespace (e.g. robot1: /robot1/primitives, ...)",
    )
    ap.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE")
    ap.add_argument(
        "--source-tree",
        action="store_true",
        help="run python -m from the source even if installed",
    )
    ap.add_argument(
        "--host",
        default="",
        help="run only the nodes whose 'host' is this (one graph file, one run_graph per machine)",
    )
    args = ap.parse_args(argv)
    try:
        nodes = graph_nodes(args.graph, args.namespace, args.host, args.set)
    except (OSError, ValueError) as exc:
        print(f"run_graph: {exc}", file=sys.stderr)
        return 2
    return run_until_interrupted(Graph(nodes, args.log_dir, prefer_install=not args.source_tree))


if __name__ == "__main__":
    raise SystemExit(main())
