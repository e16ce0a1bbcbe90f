"""
The pilot page in headless Chromium against pilot_console over DDS.

The Chromium is the system's, driven by playwright-core. The test plays the executor: it takes the
page's request on /affordances/support/validate and answers with a changed belief, which must show
on the page. The page must be built (scripts/setup_env.sh: web/dist).
``PILOT_SCREENSHOT_DIR=docs/img`` keeps the screenshots (pilot_console.png,
pilot_console_kitchen.png) there.
"""

import json
import os
import queue
import shutil
import subprocess
import threading
import time

import numpy as np
import pytest

from affordance_ros.affordances.hierarchy import Hierarchy
from affordance_ros.core.belief import BeliefGrid
from affordance_ros.ros_msgs.belief_grid import grid_to_msg

from ros_harness import REPO, Client, NodeProcess
from test_affordances_hierarchy import ALL
from test_node_pilot_console import TOKEN, console_port

pytestmark = pytest.mark.ros
SCRIPT = REPO / "web" / "test" / "pilot_page.mjs"
CHROMIUM = os.environ.get("CHROMIUM", "/usr/bin/chromium")


@pytest.fixture(scope="module", autouse=True)
def page_built():
    missing = [
        str(p)
        for p in (
            REPO / "web/dist/index.html",
            REPO / "web/node_modules/playwright-core",
            CHROMIUM,
        )
        if not os.path.exists(p)
    ]
    assert not missing, f"run scripts/setup_env.sh first (missing: {missing})"
    assert shutil.which("node"), "node is needed for the browser test"


class Browser:
    """The driver script as a process; its JSON lines arrive on a queue."""

    def __init__(self, *args):
        self.proc = subprocess.Popen(
            ["node", str(SCRIPT), *map(str, args)],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            cwd=REPO / "web",
        )
        self.events: queue.Queue = queue.Queue()
        self.lines: list[str] = []
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stdout:
            self.lines.append(line)
            try:
                self.events.put(json.loads(line))
            except ValueError:
                pass

    def next(self, timeout=60.0, spin=None):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if spin:
                spin()
            try:
                ev = self.events.get(timeout=0.02)
            except queue.Empty:
                continue
            if ev.get("event") == "console":
                continue
            assert ev.get("event") != "error", "".join(self.lines)
            return ev
        raise TimeoutError("the browser said nothing:\n" + "".join(self.lines))

    def close(self):
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(10)


def support_grid():
    h = Hierarchy.from_yaml()
    return h.evaluate(h.sample(ALL), eta=0.5, only={"support"})["support"]


def test_click_a_pose_ask_for_validation_and_see_the_belief_change(tmp_path):
    from geometry_msgs.msg import PoseStamped
    from sensor_msgs.msg import PointCloud2
    from std_msgs.msg import Header
    from visualization_msgs.msg import MarkerArray

    from affordance_ros.nodes.common import latched_qos
    from affordance_ros.ros_msgs.primitives import primitives_to_marker_array

    grid = support_grid()
    proc = NodeProcess(
        "pilot_console",
        {"port": 0, "affordances": ["support"], "camera_topic": ""},
        log_dir=tmp_path,
    )
    ros = Client("pilot_page_test")
    pub = ros.publisher(PointCloud2, "/affordances/support/belief", latched_qos())
    requests = ros.subscribe(PoseStamped, "/affordances/support/validate", 10)
    pub.publish(grid_to_msg(grid))
    prim_pub = ros.publisher(MarkerArray, "/primitives", latched_qos())
    prim_pub.publish(primitives_to_marker_array(ALL, header=Header(frame_id="world")))
    shot = os.path.join(
        os.environ.get("PILOT_SCREENSHOT_DIR") or str(tmp_path), "pilot_console.png"
    )
    browser = None
    try:
        port = console_port(proc)
        ros.spin_until(
            lambda: requests.get_publisher_count() >= 1, 30, "the console's request publisher"
        )
        browser = Browser("validate", f"http://127.0.0.1:{port}/", shot)

        def spin():
            return ros.executor.spin_once(timeout_sec=0.01)

        ev = browser.next(spin=spin)
        assert ev["event"] == "belief" and ev["n"] == len(grid)
        ev = browser.next(spin=spin)
        assert ev["event"] == "selected"
        picked = ev["pose"]["position"]
        ev = browser.next(spin=spin)
        assert ev["event"] == "requested" and ev["status"].startswith("validation of support")
        ros.spin_until(
            lambda: ros.received["/affordances/support/validate"], 15, "the request on ROS"
        )
        req = ros.received["/affordances/support/validate"][0]
        assert (req.pose.position.x, req.pose.position.y, req.pose.position.z) == pytest.approx(
            (picked["x"], picked["y"], picked["z"]), abs=1e-6
        )
        # The "executor" tries it: the poses within 3 cm become certain a+.
        p = np.array([req.pose.position.x, req.pose.position.y, req.pose.position.z])
        near = np.linalg.norm(grid.poses.positions[:, 0, :] - p, axis=1) < 0.03
        b, d, u = grid.belief.copy(), grid.disbelief.copy(), grid.uncertainty.copy()
        b[near], d[near], u[near] = 1.0, 0.0, 0.0
        pub.publish(grid_to_msg(BeliefGrid(grid.poses, b, d, u)))
        ev = browser.next(spin=spin)
        assert ev["event"] == "changed" and ev["masses"][0] > 0.95, ev
        ev = browser.next(spin=spin)
        assert ev["event"] == "screenshot" and os.path.getsize(shot) > 10_000
        assert browser.proc.wait(30) == 0, "".join(browser.lines)
    finally:
        if browser:
            browser.close()
        ros.close()
        proc.stop()


def test_the_page_is_refused_without_the_token(tmp_path):
    token_file = tmp_path / "token"
    token_file.write_text(TOKEN)
    proc = NodeProcess(
        "pilot_console",
        {"host": "0.0.0.0", "port": 0, "camera_topic": "", "token_file": str(token_file)},
        log_dir=tmp_path,
    )
    try:
        port = console_port(proc)
        for url, status, runs in (
            (f"http://127.0.0.1:{port}/", 401, False),
            (f"http://127.0.0.1:{port}/?token=not-the-token-0123456789", 401, False),
            (f"http://127.0.0.1:{port}/?token={TOKEN}", 200, True),
        ):
            browser = Browser("refused", url)
            try:
                ev = browser.next()
                assert ev["event"] == "loaded" and (ev["status"], ev["hasPilot"]) == (
                    status,
                    runs,
                ), (url, ev)
                assert browser.proc.wait(30) == 0
            finally:
                browser.close()
    finally:
        proc.stop()
    assert TOKEN not in proc.log_path.read_text()


def test_evidence_from_the_page_moves_the_fused_belief(tmp_path):
    """
    The real evaluator and fusion: the pilot clicks a pose and says a-.

    fusion's new belief shows it.
    """
    from std_msgs.msg import Header
    from visualization_msgs.msg import MarkerArray

    from affordance_ros.nodes.common import latched_qos
    from affordance_ros.ros_msgs.primitives import primitives_to_marker_array

    procs = [
        NodeProcess("belief_evaluator", {"affordances": ["support"]}, log_dir=tmp_path),
        NodeProcess(
            "evidence_fusion",
            {"affordances": ["support"], "journal_path": str(tmp_path / "j.jsonl")},
            log_dir=tmp_path,
        ),
        NodeProcess(
            "pilot_console",
            {"port": 0, "affordances": ["support"], "camera_topic": ""},
            log_dir=tmp_path,
        ),
    ]
    ros = Client("pilot_page_fusion_test")
    pub = ros.publisher(MarkerArray, "/primitives", latched_qos())
    pub.publish(primitives_to_marker_array(ALL, header=Header(frame_id="world")))
    browser = None
    try:
        port = console_port(procs[2])
        browser = Browser("evidence", f"http://127.0.0.1:{port}/", "", 0)

        def spin():
            return ros.executor.spin_once(timeout_sec=0.01)

        ev = browser.next(timeout=120, spin=spin)
        assert ev["event"] == "selected"
        ev = browser.next(timeout=90, spin=spin)
        assert ev["event"] == "changed" and ev["masses"][1] > 0.3, ev
        assert any(m.startswith("evidence a- on support") for m in ev["status"]), ev["status"]
        assert browser.proc.wait(30) == 0, "".join(browser.lines)
    finally:
        if browser:
            browser.close()
        ros.close()
        for p in procs:
            p.stop()


def test_the_executor_takes_the_page_request_and_is_paused_and_resumed(tmp_path):
    """
    The real validation_executor takes the page's request and is paused and resumed.

    With no driver: it queues the request, its services answer, its status shows.
    """
    from sensor_msgs.msg import PointCloud2

    from affordance_ros.nodes.common import latched_qos

    h = Hierarchy.from_yaml()
    grid = h.evaluate(h.sample(ALL), eta=0.5, only={"g_prismatic"})["g_prismatic"]
    procs = [
        NodeProcess(
            "validation_executor", {"mode": "on_request", "status_period": 0.2}, log_dir=tmp_path
        ),
        NodeProcess(
            "pilot_console",
            {"port": 0, "affordances": ["g_prismatic"], "camera_topic": "", "summary_period": 0.2},
            log_dir=tmp_path,
        ),
    ]
    ros = Client("pilot_page_executor_test")
    pub = ros.publisher(PointCloud2, "/affordances/g_prismatic/belief", latched_qos())
    pub.publish(grid_to_msg(grid))
    browser = None
    try:
        port = console_port(procs[1])
        ros.spin_until(
            lambda: ros.node.count_subscribers("/affordances/g_prismatic/validate") >= 1,
            60,
            "the executor's request subscription",
        )
        browser = Browser("request", f"http://127.0.0.1:{port}/?affordance=g_prismatic")

        def spin():
            return ros.executor.spin_once(timeout_sec=0.01)

        ev = browser.next(timeout=90, spin=spin)
        assert ev["event"] == "selected"
        p = ev["pose"]["position"]
        ev = browser.next(timeout=60, spin=spin)
        assert ev["event"] == "paused" and "(paused)" in ev["state"]
        ev = browser.next(timeout=60, spin=spin)
        assert ev["event"] == "resumed"
        assert "pause: paused" in ev["status"] and "resume: resumed" in ev["status"], ev["status"]
        assert browser.proc.wait(30) == 0, "".join(browser.lines)
        want = f"pilot request: validate near ({p['x']:.2f}, {p['y']:.2f}, {p['z']:.2f})"
        end = time.monotonic() + 15
        while want not in procs[0].output() and time.monotonic() < end:
            time.sleep(0.05)
        assert want in procs[0].output(), procs[0].output()[-2000:]
    finally:
        if browser:
            browser.close()
        ros.close()
        for proc in procs:
            proc.stop()


def test_the_page_shows_a_recorded_kitchen_session(tmp_path):
    """
    bags/kitchen_armar3 replayed as recorded bytes.

    The page draws its belief, primitives and camera cloud.
    """
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import PointCloud2
    from visualization_msgs.msg import MarkerArray

    from affordance_ros.bags.io import read_messages
    from affordance_ros.nodes.common import latched_qos, latest_qos
    from affordance_ros.ros_msgs.belief_grid import msg_to_grid
    from affordance_ros.ros_msgs.primitives import primitives_from_msg

    belief_topic = "/affordances/g_prismatic/belief"
    recorded: dict = {}
    for topic, _, _, data in read_messages(
        REPO / "bags" / "kitchen_armar3", [belief_topic, "/primitives", "/camera/points"]
    ):
        recorded.setdefault(topic, []).append(data)
    proc = NodeProcess(
        "pilot_console", {"port": 0, "affordances": ["g_prismatic"]}, log_dir=tmp_path
    )
    ros = Client("pilot_page_bag_test")
    belief_pub = ros.publisher(PointCloud2, belief_topic, latched_qos())
    prim_pub = ros.publisher(MarkerArray, "/primitives", latched_qos())
    cam_pub = ros.publisher(PointCloud2, "/camera/points", latest_qos())
    belief_pub.publish(recorded[belief_topic][-1])
    prim_pub.publish(recorded["/primitives"][-1])
    shot = os.path.join(
        os.environ.get("PILOT_SCREENSHOT_DIR") or str(tmp_path), "pilot_console_kitchen.png"
    )
    browser = None
    try:
        port = console_port(proc)
        ros.spin_until(
            lambda: cam_pub.get_subscription_count() >= 1, 30, "the console's camera subscription"
        )
        browser = Browser(
            "shot", f"http://127.0.0.1:{port}/?affordance=g_prismatic&zoom=2.4", shot
        )
        last = {"t": 0.0}

        def spin():  # the camera publishes at 2 Hz, like a driver
            ros.executor.spin_once(timeout_sec=0.01)
            if time.monotonic() - last["t"] > 0.5:
                cam_pub.publish(recorded["/camera/points"][0])
                last["t"] = time.monotonic()

        ev = browser.next(timeout=90, spin=spin)
        grid = msg_to_grid(deserialize_message(recorded[belief_topic][-1], PointCloud2)).grid
        prims, _ = primitives_from_msg(
            deserialize_message(recorded["/primitives"][-1], MarkerArray)
        )
        assert (
            ev["event"] == "shown" and ev["n"] == len(grid) and ev["primitives"] == len(prims)
        ), ev
        assert ev["camera"] > 10_000
        ev = browser.next(timeout=60, spin=spin)
        assert ev["event"] == "screenshot" and os.path.getsize(shot) > 10_000
        assert browser.proc.wait(30) == 0, "".join(browser.lines)
    finally:
        if browser:
            browser.close()
        ros.close()
        proc.stop()
