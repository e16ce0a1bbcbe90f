"""
The pilot's RViz config parses and names only topics the graph publishes.

The config is config/pilot.rviz (RViz itself is not installable here).
"""

import importlib
import pkgutil
import re

import yaml

import affordance_ros.nodes as nodes_pkg
from affordance_ros.affordances.hierarchy import Hierarchy
from affordance_ros.paths import config_path


def published_topics() -> set[str]:
    names = Hierarchy.from_yaml().order
    out = set()
    for m in pkgutil.iter_modules(nodes_pkg.__path__):
        mod = importlib.import_module(f"affordance_ros.nodes.{m.name}")
        for line in getattr(mod, "TOPICS", []):
            hit = re.match(r"pub (\S+)", line)
            if hit:
                topic = hit.group(1)
                out |= (
                    {topic.replace("<name>", n) for n in names} if "<name>" in topic else {topic}
                )
    return out


def topics_in(node) -> list[str]:
    found = []
    if isinstance(node, dict):
        for k, v in node.items():
            if k == "Topic" and isinstance(v, dict):
                found.append(v["Value"])
            else:
                found += topics_in(v)
    elif isinstance(node, list):
        for v in node:
            found += topics_in(v)
    return found


def test_rviz_config_parses_and_names_existing_topics():
    cfg = yaml.safe_load(config_path("pilot.rviz").read_text())
    vm = cfg["Visualization Manager"]
    assert vm["Global Options"]["Fixed Frame"] == "world"
    topics = topics_in(vm["Displays"])
    assert "/affordances/markers" in topics and "/primitives" in topics
    known = published_topics()
    # /camera/points and /primitives come from nodes that document them in their TOPICS too.
    missing = [t for t in topics if t not in known]
    assert not missing, f"topics no node publishes: {missing} (known: {sorted(known)[:8]}...)"
    for d in vm["Displays"]:
        if "Topic" in d and (
            "/belief" in d["Topic"]["Value"]
            or d["Topic"]["Value"] in ("/primitives", "/affordances/markers")
        ):
            assert d["Topic"]["Durability Policy"] == "Transient Local", d["Name"]
