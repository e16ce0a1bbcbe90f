"""
Lifecycle-managed nodes: the bring-up order, the graph runner's manager, transitions over DDS.

The pure part (:mod:`affordance_ros.graph.bringup`) is checked against every order in which
transitions may complete; the nodes are checked as processes over real DDS through their
standard ``change_state`` / ``get_state`` services, and the graph runner with its
``lifecycle_manager`` process.
"""

import ast
import importlib
import inspect
from pathlib import Path
import time

from hypothesis import given, settings
from hypothesis import strategies as st
import pytest

from affordance_ros.graph.bringup import ACTIVATE, CONFIGURE, MANAGED_EXECUTABLES, MANAGER, Bringup
from affordance_ros.graph.runner import Graph, NodeSpec, run_until_interrupted
from affordance_ros.graph.runner import with_lifecycle_manager

from ros_harness import Client, NodeProcess
from test_nodes_evaluator_fusion import primitives_msg

# -- the bring-up order (no ROS) -------------------------------------------------------------


def drive(bringup, pick, outcome):
    """Send what the bring-up asks for, complete pending transitions in the order ``pick`` says."""
    log, pending = [], []
    while not bringup.over:
        for name, t in bringup.requests():
            bringup.sent(name, t)
            pending.append((name, t))
            log.append(("sent", name, t))
        assert pending, "the bring-up is stuck with nothing pending"
        name, t = pending.pop(pick(len(pending)))
        ok = outcome(name, t)
        bringup.result(name, t, ok)
        log.append(("done", name, t, ok))
    return log


@settings(max_examples=200, deadline=None)
@given(n=st.integers(1, 6), data=st.data())
def test_configure_all_then_activate_in_order_whatever_order_answers_come_in(n, data):
    names = [f"n{i}" for i in range(n)]
    b = Bringup(names)
    log = drive(b, lambda k: data.draw(st.integers(0, k - 1)), lambda name, t: True)
    assert b.done and b.failure is None
    sent = [e for e in log if e[0] == "sent"]
    assert [e[1] for e in sent if e[2] == CONFIGURE] == names
    assert [e[1] for e in sent if e[2] == ACTIVATE] == names
    # nothing is activated before every node is configured, and one activation at a time
    first_activate = next(i for i, e in enumerate(log) if e[0] == "sent" and e[2] == ACTIVATE)
    assert all(("done", m, CONFIGURE, True) in log[:first_activate] for m in names)
    for i, e in enumerate(log):
        if e[0] == "sent" and e[2] == ACTIVATE:
            previous = names[: names.index(e[1])]
            assert all(("done", m, ACTIVATE, True) in log[:i] for m in previous)


@settings(max_examples=200, deadline=None)
@given(n=st.integers(1, 6), bad=st.data(), data=st.data())
def test_the_first_failure_stops_the_bring_up(n, bad, data):
    names = [f"n{i}" for i in range(n)]
    victim = (
        names[bad.draw(st.integers(0, n - 1))],
        bad.draw(st.sampled_from([CONFIGURE, ACTIVATE])),
    )
    b = Bringup(names)
    log = drive(b, lambda k: data.draw(st.integers(0, k - 1)), lambda name, t: (name, t) != victim)
    assert not b.done and b.failure == f"{victim[0]} failed to {victim[1]}"
    assert b.requests() == []
    if victim[1] == CONFIGURE:
        assert not any(e[0] == "sent" and e[2] == ACTIVATE for e in log)
    else:
        later = names[names.index(victim[0]) + 1:]
        assert not any(e[0] == "sent" and e[2] == ACTIVATE and e[1] in later for e in log)


def test_bringup_rejects_repeated_names_and_out_of_order_transitions():
    with pytest.raises(ValueError):
        Bringup(["a", "a"])
    b = Bringup(["a", "b"])
    with pytest.raises(ValueError):
        b.sent("a", ACTIVATE)
    b.sent("a", CONFIGURE)
    with pytest.raises(ValueError):
        b.sent("a", CONFIGURE)
    b.result("a", CONFIGURE, False, "no model")
    assert b.failure == "a failed to configure: no model" and b.over


def test_the_runner_adds_a_manager_for_the_managed_nodes_in_graph_order():
    nodes = [
        NodeSpec("bridge", "pybullet_bridge"),
        NodeSpec("ext", "primitive_extractor", {"max_frames": 1}, namespace="r1"),
        NodeSpec("ev", "belief_evaluator", namespace="r1"),
        NodeSpec("fu", "evidence_fusion", {"autostart": True}, namespace="r1"),
        NodeSpec("exe", "validation_executor", namespace="r1"),
    ]
    out = with_lifecycle_manager(nodes)
    by = {n.name: n for n in out}
    assert [n.name for n in out] == ["bridge", "ext", "ev", "fu", "exe", MANAGER]
    assert by[MANAGER].params["node_names"] == ["/r1/ext", "/r1/ev", "/r1/exe"]
    assert by[MANAGER].namespace == "r1"
    assert by["ext"].params == {"max_frames": 1, "autostart": False}
    assert by["ev"].params == {"autostart": False} and by["exe"].params == {"autostart": False}
    assert by["fu"].params == {"autostart": True} and "autostart" not in by["bridge"].params
    assert nodes[1].params == {"max_frames": 1}, "the caller's specs are not changed"
    plain = [NodeSpec("bridge", "pybullet_bridge"), NodeSpec("pcd", "pcd_publisher")]
    assert with_lifecycle_manager(plain) == plain


def test_run_graph_and_the_launch_file_start_the_same_processes():
    from affordance_ros.graph.cli import graph_nodes

    nodes = graph_nodes("graph_kitchen.yaml")
    manager = nodes[-1]
    assert manager.executable == MANAGER
    assert manager.params["node_names"] == [
        "/primitive_extractor",
        "/belief_evaluator",
        "/evidence_fusion",
        "/validation_executor",
    ]
    robot = graph_nodes("graph_kitchen.yaml", namespace="r2", host="robot")
    assert [n.name for n in robot] == [
        "pybullet_bridge",
        "primitive_extractor",
        "validation_executor",
        MANAGER,
    ]
    assert robot[-1].params["node_names"] == ["/r2/primitive_extractor", "/r2/validation_executor"]
    launch = Path(__file__).resolve().parents[1] / "launch" / "affordance_graph.launch.py"
    tree = ast.parse(launch.read_text())
    assert "graph_nodes" in {n.id for n in ast.walk(tree) if isinstance(n, ast.Name)}


def test_the_managed_executables_are_exactly_the_lifecycle_nodes():
    from affordance_ros.nodes.lifecycle import ManagedNode

    tree = ast.parse((Path(__file__).resolve().parents[1] / "setup.py").read_text())
    scripts = next(
        ast.literal_eval(n.value)
        for n in ast.walk(tree)
        if isinstance(n, ast.Assign) and getattr(n.targets[0], "id", None) == "CONSOLE_SCRIPTS"
    )
    managed = set()
    for entry in scripts:
        exe, target = (s.strip() for s in entry.split("="))
        mod = importlib.import_module(target.split(":")[0])
        classes = [
            c for _, c in inspect.getmembers(mod, inspect.isclass) if c.__module__ == mod.__name__
        ]
        if any(issubclass(c, ManagedNode) for c in classes):
            managed.add(exe)
    assert managed == set(MANAGED_EXECUTABLES)


# -- over DDS ---------------------------------------------------------------------------------


class Lifecycle:
    """get_state / change_state of one node, from the test's client."""

    def __init__(self, client: Client, node: str):
        from lifecycle_msgs.srv import ChangeState, GetState

        self.client = client
        self.get = client.node.create_client(GetState, f"/{node}/get_state")
        self.change = client.node.create_client(ChangeState, f"/{node}/change_state")
        client.spin_until(
            lambda: self.get.service_is_ready() and self.change.service_is_ready(),
            60,
            f"the lifecycle services of {node}",
        )

    def call(self, cli, req, timeout=120):
        fut = cli.call_async(req)
        self.client.spin_until(fut.done, timeout, f"an answer of {cli.srv_name}")
        return fut.result()

    def state(self) -> str:
        from lifecycle_msgs.srv import GetState

        return self.call(self.get, GetState.Request()).current_state.label

    def transition(self, tid, timeout=120) -> bool:
        """
        Return whether the transition succeeded.

        Its response, or, should a loaded server drop it, the node's state having reached the
        transition's goal (asked every 2 s).
        """
        from lifecycle_msgs.msg import Transition
        from lifecycle_msgs.srv import ChangeState, GetState

        goal = {
            Transition.TRANSITION_CONFIGURE: "inactive",
            Transition.TRANSITION_ACTIVATE: "active",
            Transition.TRANSITION_DEACTIVATE: "inactive",
            Transition.TRANSITION_CLEANUP: "unconfigured",
        }[tid]
        req = ChangeState.Request()
        req.transition.id = tid
        fut = self.change.call_async(req)
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            try:
                self.client.spin_until(fut.done, 2.0, "")
                return fut.result().success
            except TimeoutError:
                pass
            probe = self.get.call_async(GetState.Request())
            try:
                self.client.spin_until(probe.done, 2.0, "")
            except TimeoutError:
                continue
            if probe.result().current_state.label == goal:
                return True
        raise TimeoutError(f"no answer of {self.change.srv_name} in {timeout} s")


@pytest.mark.ros
def test_an_unmanaged_start_waits_and_transitions_connect_and_disconnect_it(tmp_path):
    from lifecycle_msgs.msg import Transition
    from sensor_msgs.msg import PointCloud2
    from visualization_msgs.msg import MarkerArray

    from affordance_ros.nodes.common import latched_qos

    proc = NodeProcess(
        "belief_evaluator",
        {"autostart": False, "warm_up": False, "affordances": ["g_prismatic"]},
        log_dir=tmp_path,
    )
    client = Client("lifecycle_test")
    try:
        pub = client.publisher(MarkerArray, "/primitives", latched_qos())
        topic = "/affordances/g_prismatic/visual_masses"
        client.subscribe(PointCloud2, topic, latched_qos())
        lc = Lifecycle(client, "belief_evaluator")
        assert lc.state() == "unconfigured"
        assert pub.get_subscription_count() == 0, "subscribed before activation"
        assert lc.transition(Transition.TRANSITION_CONFIGURE)
        assert lc.state() == "inactive"
        assert pub.get_subscription_count() == 0, "subscribed while inactive"
        assert lc.transition(Transition.TRANSITION_ACTIVATE)
        assert lc.state() == "active"
        client.wait_for_subscribers(pub)
        pub.publish(primitives_msg())
        client.spin_until(lambda: client.received[topic], 60, "the visual masses")
        assert lc.transition(Transition.TRANSITION_DEACTIVATE)
        assert lc.state() == "inactive"
        client.spin_until(
            lambda: pub.get_subscription_count() == 0, 30, "the subscription to go away"
        )
        # activated again: connected again, and it evaluates a new scene
        n = len(client.received[topic])
        assert lc.transition(Transition.TRANSITION_ACTIVATE)
        client.wait_for_subscribers(pub)
        pub.publish(primitives_msg(stamp_sec=9))
        client.spin_until(lambda: len(client.received[topic]) > n, 60, "masses after reactivation")
        out = proc.output()
        assert "unconfigured: waiting for configure" in out
        for what in ("configure", "activate", "deactivate"):
            assert f"{what}: done in" in out
    finally:
        client.close()
        assert proc.stop() == 0


@pytest.mark.ros
def test_a_bad_configuration_is_a_failed_transition_not_a_dead_node(tmp_path):
    from lifecycle_msgs.msg import Transition

    proc = NodeProcess(
        "belief_evaluator",
        {"autostart": False, "warm_up": False, "affordances": ["no_such_affordance"]},
        log_dir=tmp_path,
    )
    client = Client("lifecycle_bad")
    try:
        lc = Lifecycle(client, "belief_evaluator")
        assert not lc.transition(Transition.TRANSITION_CONFIGURE)
        assert lc.state() == "unconfigured"
        assert proc.alive()
        out = proc.output()
        assert "configure failed" in out and "no_such_affordance" in out
    finally:
        client.close()
        assert proc.stop() == 0


@pytest.mark.ros
def test_a_node_started_by_hand_with_a_bad_configuration_exits_1(tmp_path):
    proc = NodeProcess(
        "belief_evaluator",
        {"warm_up": False, "affordances": ["no_such_affordance"]},
        log_dir=tmp_path,
    )
    assert proc.proc.wait(120) == 1
    assert "configure failed" in proc.output() and "no_such_affordance" in proc.output()
    proc.log.close()


@pytest.mark.ros
def test_the_graph_brings_managed_nodes_up_in_order(tmp_path):
    from sensor_msgs.msg import PointCloud2
    from visualization_msgs.msg import MarkerArray

    from affordance_ros.nodes.common import latched_qos

    nodes = [
        NodeSpec(
            "belief_evaluator",
            "belief_evaluator",
            {"warm_up": False, "affordances": ["g_prismatic"]},
        ),
        NodeSpec(
            "evidence_fusion",
            "evidence_fusion",
            {"affordances": ["g_prismatic"], "journal_path": str(tmp_path / "j.jsonl")},
        ),
    ]
    graph = Graph(nodes, tmp_path / "logs", prefer_install=False, echo=lambda line: None)
    client = Client("lifecycle_graph")
    try:
        graph.start()
        log = tmp_path / "logs" / f"{MANAGER}.log"
        end = time.monotonic() + 180
        while "all 2 managed nodes active" not in (log.read_text() if log.exists() else ""):
            graph.check()
            assert time.monotonic() < end, log.read_text()
            time.sleep(0.2)
        text = log.read_text()
        assert text.index("belief_evaluator: activate done") < text.index(
            "evidence_fusion: activate done"
        )
        configured = max(
            text.index(f"{n}: configure done") for n in ("belief_evaluator", "evidence_fusion")
        )
        assert configured < text.index("belief_evaluator: activate done"), text
        topic = "/affordances/g_prismatic/belief_masses"
        client.subscribe(PointCloud2, topic, latched_qos())
        pub = client.publisher(MarkerArray, "/primitives", latched_qos())
        pub.publish(primitives_msg())
        client.spin_until(lambda: client.received[topic], 90, "the joint belief")
    finally:
        client.close()
        codes = graph.stop()
    assert codes == {"belief_evaluator": 0, "evidence_fusion": 0, MANAGER: 0}


@pytest.mark.ros
def test_the_graph_stops_when_a_managed_node_fails_to_configure(tmp_path):
    nodes = [
        NodeSpec(
            "belief_evaluator", "belief_evaluator", {"warm_up": False, "affordances": ["nope"]}
        ),
        NodeSpec(
            "evidence_fusion",
            "evidence_fusion",
            {"affordances": ["g_prismatic"], "journal_path": str(tmp_path / "j.jsonl")},
        ),
    ]
    lines = []
    graph = Graph(nodes, tmp_path / "logs", prefer_install=False, echo=lines.append)
    assert run_until_interrupted(graph) == 1
    text = (tmp_path / "logs" / f"{MANAGER}.log").read_text()
    assert "belief_evaluator failed to configure" in text
    assert any(f"node {MANAGER} exited with code 1" in line for line in lines)


MUTE_SERVER = r"""
import sys, threading, time
import rclpy
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from lifecycle_msgs.msg import State, Transition, TransitionEvent
from lifecycle_msgs.srv import ChangeState, GetState

mode = sys.argv[1]  # "event": only transition events tell; "get_state": only get_state tells
rclpy.init()
node = rclpy.create_node("mute")
group = ReentrantCallbackGroup()
state = {"id": State.PRIMARY_STATE_UNCONFIGURED}
STEPS = {
    Transition.TRANSITION_CONFIGURE: (
        State.PRIMARY_STATE_UNCONFIGURED, State.TRANSITION_STATE_CONFIGURING,
        State.PRIMARY_STATE_INACTIVE),
    Transition.TRANSITION_ACTIVATE: (
        State.PRIMARY_STATE_INACTIVE, State.TRANSITION_STATE_ACTIVATING,
        State.PRIMARY_STATE_ACTIVE),
}
events = node.create_publisher(TransitionEvent, "mute/transition_event", 10)
released = threading.Event()


def change(req, res):
    start, middle, goal = STEPS[req.transition.id]
    print(f"change_state {req.transition.id}: no response will be sent", flush=True)
    for a, b in ((start, middle), (middle, goal)):
        state["id"] = b
        if mode == "event":
            ev = TransitionEvent()
            ev.start_state.id, ev.goal_state.id = a, b
            events.publish(ev)
    while not released.wait(0.2) and rclpy.ok():  # never answered while the test runs
        pass
    res.success = True
    return res


def get(req, res):
    res.current_state.id = state["id"]
    return res


node.create_service(ChangeState, "mute/change_state", change, callback_group=group)
if mode == "get_state":
    node.create_service(GetState, "mute/get_state", get, callback_group=group)
ex = MultiThreadedExecutor(num_threads=6)
ex.add_node(node)
try:
    ex.spin()
except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
    pass
finally:
    released.set()
"""


@pytest.mark.ros
@pytest.mark.parametrize(
    "mode, how", [("event", "from its transition event"), ("get_state", "from get_state")]
)
def test_a_transition_whose_response_is_lost_is_settled_by_its_event_or_state(
    tmp_path, mode, how
):
    """
    A node that makes its transitions but never answers change_state (a dropped response).

    The manager settles each transition from the node's transition event, or from its
    ``get_state`` when no event comes, and brings it up; before, it waited for
    ``transition_timeout`` and failed.
    """
    import os
    import subprocess
    import sys

    script = tmp_path / "mute.py"
    script.write_text(MUTE_SERVER)
    with open(tmp_path / "mute.log", "w") as log:
        server = subprocess.Popen(
            [sys.executable, str(script), mode],
            stdout=log,
            stderr=subprocess.STDOUT,
            env=dict(os.environ, PYTHONUNBUFFERED="1"),
        )
    manager = NodeProcess(
        MANAGER,
        {"node_names": ["mute"], "state_poll": 0.5, "transition_timeout": 120.0},
        log_dir=tmp_path,
    )
    try:
        end = time.monotonic() + 120
        while "all 1 managed nodes active" not in manager.output():
            assert manager.alive(), manager.output()
            assert time.monotonic() < end, manager.output()
            time.sleep(0.2)
        out = manager.output()
        for what in ("configure", "activate"):
            assert f"mute: {what} done in" in out and f"({how}; no response)" in out, out
        assert (tmp_path / "mute.log").read_text().count("no response will be sent") == 2
    finally:
        manager.stop()
        server.terminate()  # its callbacks return once rclpy shuts down on the signal
        try:
            server.wait(30)
        except subprocess.TimeoutExpired:
            server.kill()
            server.wait(30)
            log_text = (tmp_path / "mute.log").read_text()
            raise AssertionError(f"the mute server ignored SIGTERM:\n{log_text}")
