"""
Across machines: the graph on three network-namespace hosts.

The graph on three hosts (network namespaces), a slow pilot link, faults.

The harness first (namespaces, links, loss, removal, leftovers), then the kitchen
graph placed on ``robot`` / ``workstation`` / ``pilot`` with DDS over UDP only and
the short forms of scenarios a-f of ``affordance_ros.bench.across_hosts`` (the
benchmark runs the same functions and prints the timings; here only behaviour is
asserted). The scenarios run as one test, in order, on one deployment.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from affordance_ros.bench import hosts as hostlib
from affordance_ros.bench.across_hosts import (
    Deployment,
    observation_poses,
    scenario_a,
    scenario_c,
    scenario_d,
    scenario_e,
    scenario_link,
)

from netns_harness import hosts_fixture, make_hosts  # noqa: F401  (fixture)
from ros_harness import REPO

pytestmark = [pytest.mark.ros, pytest.mark.slow]

RECEIVER = """
import socket, sys
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
s.bind(("0.0.0.0", 5555))
print("bound", flush=True)
s.settimeout(float(sys.argv[1]))
n = 0
try:
    while True:
        s.recv(2048)
        n += 1
except socket.timeout:
    pass
print(n, flush=True)
"""
SENDER = """
import socket, sys, time
s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
for i in range(int(sys.argv[2])):
    try:
        s.sendto(b"x" * 200, (sys.argv[1], 5555))
    except OSError:
        pass
    time.sleep(0.001)
"""


def udp_count(h: hostlib.Hosts, src: str, dst: str, count: int, quiet: float = 1.0) -> int:
    """
    Count the datagrams from ``src`` that ``dst`` received.

    The receiver stops after ``quiet`` s without one.
    """
    rx = h.popen(
        dst, [sys.executable, "-c", RECEIVER, str(quiet)], stdout=subprocess.PIPE, text=True
    )
    assert rx.stdout.readline().strip() == "bound"
    h.popen(src, [sys.executable, "-c", SENDER, h.address(dst), str(count)]).wait(30)
    out, _ = rx.communicate(timeout=30)
    return int(out.split()[-1])


@pytest.mark.timeout(120)
def test_hosts_links_loss_and_removal():
    h = make_hosts()
    try:
        names = [h.ns(n) for n in h.names]
        assert set(names) | {h.bridge_ns} <= set(hostlib.namespaces())
        assert all(f"-{os.getpid()}-" in n for n in names)
        # nothing of ours in the machine's own namespace
        own = subprocess.run(["ip", "-o", "link"], capture_output=True, text=True).stdout
        assert "vrobot" not in own and "vpilot" not in own
        assert udp_count(h, "robot", "pilot", 50) == 50
        h.link("pilot", False)
        assert udp_count(h, "robot", "pilot", 50, quiet=0.5) == 0
        h.link("pilot", True)
        assert udp_count(h, "robot", "pilot", 50) == 50
        # random loss on the pilot's link: what arrived and what the rule dropped add up to what
        # was sent
        h.loss("pilot", 0.5)
        got = udp_count(h, "robot", "pilot", 400)
        dropped = h.dropped("pilot")
        assert 0 < got < 400 and got + dropped == 400, (got, dropped)
        h.loss("pilot", None)
        assert h.dropped("pilot") == 0 and udp_count(h, "robot", "pilot", 50) == 50
        # a rate limit is installed on both ends of the link
        h.limit("pilot", 20)
        assert "tbf" in h.exec("pilot", ["tc", "qdisc", "show", "dev", "eth0"]).stdout
        sleeper = h.popen("workstation", [sys.executable, "-c", "import time; time.sleep(300)"])
        end = time.monotonic() + 30  # until `ip netns exec` has entered the namespace
        while sleeper.pid not in hostlib.ns_pids(h.ns("workstation")) and time.monotonic() < end:
            time.sleep(0.05)
        assert sleeper.pid in hostlib.ns_pids(h.ns("workstation"))
    finally:
        h.destroy()
    assert not set(names) & set(hostlib.namespaces())
    assert sleeper.poll() is not None


@pytest.mark.timeout(120)
def test_interrupted_and_killed_sessions_leave_nothing():
    env = dict(os.environ, PYTHONPATH=str(REPO))
    cmd = [sys.executable, "-m", "affordance_ros.bench.hosts", "up"]
    for how in (signal.SIGINT, signal.SIGKILL):
        p = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, env=env)
        try:
            lines = [p.stdout.readline() for _ in range(3)]
            made = [ln.split()[4] for ln in lines]
            assert all(n.startswith(f"afr-{p.pid}-") for n in made), (p.pid, lines)
            assert set(made) <= set(hostlib.namespaces())
            p.send_signal(how)
            p.wait(30)
        finally:
            if p.poll() is None:
                p.kill()
        if how == signal.SIGINT:
            assert p.returncode == 0
        else:
            # killed: its namespaces stay until a cleanup, which leaves those of live sessions
            # alone
            assert set(made) <= set(hostlib.namespaces())
            mine = hostlib.Hosts(("alive",)).create()
            try:
                out = subprocess.run(
                    [*cmd[:-1], "cleanup"], capture_output=True, text=True, env=env
                ).stdout
                assert "removed 4 namespace(s)" in out, out
                assert mine.ns("alive") in hostlib.namespaces()
            finally:
                mine.destroy()
        assert not set(made) & set(hostlib.namespaces())


# --- the kitchen graph on three hosts -----------------------------------------------------------


@pytest.fixture()
def kitchen(hosts_fixture, tmp_path_factory):  # noqa: F811
    tmp = tmp_path_factory.mktemp("across")
    # sensor_timeout 30 s: on a 2-core machine at load 30 /joint_states went silent for 5 s and
    # every experiment aborted ("the driver does not answer"); the link faults are what this module
    # tests
    dep = Deployment(
        hosts_fixture,
        tmp / "logs",
        overrides={"validation_executor": {"max_experiments": 1, "sensor_timeout": 30.0}},
    )
    dep.start_all()
    pilot, ws = dep.probe("pilot", "pilot_probe"), dep.probe("workstation", "ws_probe")
    try:
        yield dep, pilot, ws, tmp
    finally:
        codes = dep.stop()
    assert all(c == 0 for c in codes.values()), codes  # Ctrl-C at the end: every node exits 0


def check_a_kitchen_graph_across_three_hosts_udp_only(dep, pilot, ws, tmp):
    r = scenario_a(dep, pilot, ws)
    names = pilot.find(lambda e: e["ev"] == "start")["names"]
    assert len(names) == 15
    # every node and both probes: no Fast DDS shared-memory file mapped or open (UDP only) ...
    assert len(r["shared_memory"]) == 7 and not any(r["shared_memory"].values()), r[
        "shared_memory"
    ]
    # ... while a participant with the package's default profile maps them (the check can see them)
    probe = (
        "import os, time, rclpy; from affordance_ros.nodes.common import use_dds_profile;"
        " use_dds_profile(); rclpy.init(); n = rclpy.create_node('shm_probe'); time.sleep(0.5);"
        " from affordance_ros.bench.hosts import shared_memory_files;"
        " print(len(shared_memory_files(os.getpid())))"
    )
    out = subprocess.run(
        [sys.executable, "-c", probe],
        capture_output=True,
        text=True,
        timeout=60,
        env=dict(os.environ, PYTHONPATH=str(REPO)),
    )
    assert int(out.stdout.split()[-1]) > 0, out
    # the pilot's grids came over its link: its eth0 received at least their bytes
    assert r["counters"]["pilot"]["rx_bytes"] >= r["all_beliefs_bytes"] > 10_000_000
    assert r["executor_state"].startswith(("waiting: ", "reach check", "planning"))
    assert (
        r["render_code"] == 0
        and r["rendered"]
        and r["rendered"][0].endswith("g_prismatic_belief.png")
    )


def check_d_workstation_link_down_during_an_experiment_fused_exactly_once(dep, pilot, ws, tmp):
    r = scenario_d(dep, pilot, ws, tmp, timeout=480)
    assert (
        r["executor_retries"] >= 1 or r["service_lost"]
    ), r  # no answer while down: retried, or waited
    assert r["journal_records_with_id"] == 1, r  # ... and its observation is journaled once
    assert r["journal_records_added"] == 1, r
    assert r["ws_accepted_echoes"] == 1, r  # fused once: one accepted echo
    assert r["pilot_accepted_echoes"] <= 1, r  # (volatile: the pilot may have been rematching)
    assert all(dep.alive().values()), dep.alive()


def check_e_fusion_killed_and_restarted_restores_from_the_journal(dep, pilot, ws, tmp):
    r = scenario_e(dep, pilot, ws, tmp)
    assert r["exit_code"] == -signal.SIGKILL
    assert all(r["others_alive_after_kill"].values()) and all(r["others_alive_now"].values()), r
    assert r["journal_records"] >= 1 and r["restored_records"] == r["journal_records"], r
    assert r["differs_from_before"] == [], r  # the pilot's beliefs after = before the kill


def check_c_pilot_link_down_then_current_again(dep, pilot, ws, tmp):
    # 4 s down (the benchmark holds it 10 s): what is checked is that nothing reaches the pilot
    # while it is cut off and that it catches up after, not how long the outage lasts
    poses = observation_poses(ws, tmp, 2)
    r = scenario_c(dep, pilot, ws, tmp, poses, down=4.0)
    assert r["changes_at_workstation"] > 0 and r["changes_at_pilot_while_down"] == 0, r
    assert r["down_s"] >= 4.0
    assert (
        r["pilot_updates_after_up"] + r["pilot_full_after_up"] > 0
    ), r  # and wait_same saw it current


def check_b_pilot_on_a_20_mbit_link(dep, pilot, ws, tmp):
    poses = observation_poses(ws, tmp, 2)
    r = scenario_link(dep, "20", poses, mbit=20)
    assert r["bytes"] > 10_000_000 and r["rx_bytes"] >= r["bytes"], r
    assert r["latency"]["n"] == 2
    # the limit was in place: 20 Mbit/s cannot carry these bytes faster (a bound of the link, not a
    # timing claim)
    assert r["all_beliefs_s"] >= 0.9 * r["bytes"] * 8 / 20e6, r


def check_f_five_percent_loss_on_the_pilot_link(dep, pilot, ws, tmp):
    poses = observation_poses(ws, tmp, 2)
    r = scenario_link(dep, "loss", poses, loss=0.05)
    assert r["dropped_packets"] > 0, r  # the kernel did drop packets ...
    assert (
        r["bytes"] > 10_000_000 and r["latency"]["n"] == 2
    ), r  # ... and reliable topics still delivered


@pytest.mark.timeout(1800)
def test_the_kitchen_graph_across_three_hosts_through_every_scenario(kitchen):
    """
    Scenarios a, d, e, c, b and f of the benchmark, in this order, on one deployment.

    They are one story, each step starting from what the one before left: the graph up with every
    belief at both probes (a), the executor's single experiment fused once across a workstation
    outage (d), that journal record restored after fusion is killed (e), then the pilot's link
    down, limited and lossy (c, b, f). As one test it cannot be run out of order (``--shuffle``
    reorders tests), and a deployment costs about a minute to start.
    """
    for check in (
        check_a_kitchen_graph_across_three_hosts_udp_only,
        check_d_workstation_link_down_during_an_experiment_fused_exactly_once,
        check_e_fusion_killed_and_restarted_restores_from_the_journal,
        check_c_pilot_link_down_then_current_again,
        check_b_pilot_on_a_20_mbit_link,
        check_f_five_percent_loss_on_the_pilot_link,
    ):
        check(*kitchen)
