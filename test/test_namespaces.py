"""
Two graphs in two namespaces on one DDS domain.

Every name moves with ``__ns``, nothing crosses over.
"""

import numpy as np
import pytest

from affordance_ros.evidence.journal import Journal
from affordance_ros.graph.cli import load_graph
from affordance_ros.graph.runner import NodeSpec, command, normalize_namespace
from affordance_ros.ros_msgs import graph
from affordance_ros.ros_msgs.belief_grid import msg_to_grid, observations_to_msg

from ros_harness import Client, NodeProcess
from test_affordances_hierarchy import ALL, TABLE
from test_nodes_evaluator_fusion import bar_obs, primitives_msg

GLOBAL = {"/rosout", "/parameter_events", "/clock"}
NAMES = ["g_prismatic", "support"]


def test_every_graph_name_is_relative():
    spec = graph.spec()
    for key in spec["topics"]:
        name = graph.topic(key, "support")
        assert not name.startswith("/") and "{" not in name, name
    assert not graph.service("observe").startswith("/")
    with pytest.raises(ValueError, match="affordance"):
        graph.topic("belief")
    with pytest.raises(KeyError, match="graph.yaml"):
        graph.topic("nope")


def test_layout_files_name_topics_only_through_graph_yaml():
    """One source: the layout files refer to graph.yaml's keys instead of repeating names."""
    from affordance_ros.paths import load_yaml, msg_def_path

    keys = set(graph.spec()["topics"]) | set(graph.spec()["services"])
    seen = []

    def walk(node):
        if isinstance(node, dict):
            for k, v in node.items():
                if k in ("topic", "service", "topics"):
                    seen.extend(v if isinstance(v, list) else [v])
                else:
                    walk(v)
        elif isinstance(node, list):
            for v in node:
                walk(v)

    for name in (
        "belief_grid.yaml",
        "compact_grid.yaml",
        "observation.yaml",
        "observe_service.yaml",
    ):
        walk(load_yaml(msg_def_path(name)))
    assert len(seen) >= 10 and set(seen) <= keys, set(seen) - keys


def test_run_graph_puts_every_node_in_the_namespace():
    nodes = load_graph("graph_kitchen.yaml", "robot1/")
    assert nodes and all(n.namespace == "/robot1" for n in nodes)
    cmd = command(nodes[0], prefer_install=False)
    assert cmd[cmd.index("__ns:=/robot1") - 1] == "-r"
    assert "__ns:=/robot1" not in " ".join(
        command(NodeSpec("a", "belief_evaluator"), prefer_install=False)
    )
    assert all(n.namespace == "/" for n in load_graph("graph_kitchen.yaml"))
    assert normalize_namespace("/a/b_2/") == "/a/b_2"
    for bad in ("1robot", "a b", "a//b", "ro-bot"):
        with pytest.raises(ValueError, match="namespace"):
            normalize_namespace(bad)


@pytest.mark.ros
def test_two_graphs_side_by_side_without_crosstalk(tmp_path):
    from sensor_msgs.msg import PointCloud2
    from visualization_msgs.msg import MarkerArray

    from affordance_ros.nodes.common import latched_qos, observations_qos

    scenes = {"/r1": ALL, "/r2": [TABLE]}
    procs = []
    for ns in scenes:
        args = ["-r", f"__ns:={ns}"]
        procs += [
            NodeProcess(
                "belief_evaluator", {"affordances": NAMES, "warm_up": False}, tmp_path, args
            ),
            NodeProcess(
                "evidence_fusion",
                {"affordances": NAMES, "journal_path": str(tmp_path / f"{ns[1:]}.jsonl")},
                tmp_path,
                args,
            ),
        ]
    c = Client("ns_test")
    try:
        pubs = {}
        for ns, prims in scenes.items():
            for n in NAMES:
                c.subscribe(PointCloud2, f"{ns}/affordances/{n}/belief", latched_qos())
                c.subscribe(PointCloud2, f"{ns}/affordances/{n}/accepted", observations_qos())
            pubs[ns] = c.publisher(MarkerArray, f"{ns}/primitives", latched_qos())
            pubs[ns].publish(primitives_msg(prims))
        c.spin_until(
            lambda: all(
                c.received[f"{ns}/affordances/{n}/belief"] for ns in scenes for n in NAMES
            ),
            120,
            "the beliefs of both graphs",
        )
        # each graph evaluated its own scene: the second one has nothing but the table
        for ns, prims in scenes.items():
            ids = set(
                np.unique(
                    msg_to_grid(
                        c.received[f"{ns}/affordances/support/belief"][-1]
                    ).grid.poses.primitive_ids
                )
            )
            assert ids and ids <= {p.id for p in prims}, (ns, ids)
        ids_r1 = set(
            np.unique(
                msg_to_grid(
                    c.received["/r1/affordances/g_prismatic/belief"][-1]
                ).grid.poses.primitive_ids
            )
        )
        assert 3 in ids_r1  # the bar exists only in /r1
        # every topic and service of a node lives in its own namespace (or is one of ROS's global
        # ones)
        for ns in scenes:
            for node in ("belief_evaluator", "evidence_fusion"):
                names = (
                    [t for t, _ in c.node.get_publisher_names_and_types_by_node(node, ns)]
                    + [t for t, _ in c.node.get_subscriber_names_and_types_by_node(node, ns)]
                    + [s for s, _ in c.node.get_service_names_and_types_by_node(node, ns)]
                )
                stray = [t for t in names if not t.startswith(ns + "/") and t not in GLOBAL]
                assert names and not stray, (ns, node, stray)
        services = {s for s, _ in c.node.get_service_names_and_types()}
        assert {"/r1/affordances/observe", "/r2/affordances/observe"} <= services
        assert "/affordances/observe" not in services
        # evidence sent to /r1 is fused there, and only there
        before = {ns: len(c.received[f"{ns}/affordances/g_prismatic/belief"]) for ns in scenes}
        obs_pub = c.publisher(
            PointCloud2, "/r1/affordances/g_prismatic/observation", observations_qos()
        )
        c.wait_for_subscribers(obs_pub)
        assert obs_pub.get_subscription_count() == 1  # the /r1 fusion only
        obs_pub.publish(observations_to_msg([bar_obs()]))
        c.spin_until(
            lambda: c.received["/r1/affordances/g_prismatic/accepted"]
            and len(c.received["/r1/affordances/g_prismatic/belief"]) > before["/r1"],
            30,
            "/r1 fused it",
        )
        assert not c.received["/r2/affordances/g_prismatic/accepted"]
        assert len(c.received["/r2/affordances/g_prismatic/belief"]) == before["/r2"]
        r1, r2 = (Journal(tmp_path / f"{ns}.jsonl", read_only=True).records for ns in ("r1", "r2"))
        assert len(r1) == 1 and r2 == []
        assert all(p.alive() for p in procs)
    finally:
        c.close()
        for p in procs:
            p.stop()
