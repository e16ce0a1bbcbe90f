"""
Benchmark: the kitchen graph across three hosts, a slow pilot link, network faults.

The hosts are network namespaces. Every node is its own process inside its host's
namespace (:mod:`affordance_ros.bench.hosts`): ``robot`` runs pybullet_bridge, primitive_extractor
and validation_executor; ``workstation`` runs belief_evaluator and evidence_fusion (with a journal)
and a reference subscriber; ``pilot`` runs :mod:`affordance_ros.bench.pilot_probe` (a subscriber to
every belief) and render_beliefs. DDS between hosts is UDP only (``config/fastdds_udp.xml``),
discovery by multicast over the bridge.

Scenarios, each a function used by this script and,
in short form, by ``test/test_across_hosts.py``:

a. the graph runs across the hosts: experiments are fused, the pilot has every belief;
b. the pilot's link limited (tc tbf): time until a late-joining pilot has every
   belief, and observation -> updated belief at the pilot;
c. the pilot's link down for 10 s and up: the pilot catches up without restarts;
d. the workstation's link down during an experiment: the executor's observation
   is fused exactly once when the link is back;
e. evidence_fusion killed (-9) and restarted: the state comes back from the journal;
f. 5 % random packet loss on the pilot's link (iptables statistic match).

    # every scenario, 100 and 20 Mbit/s, and one host:
    python -m affordance_ros.bench.across_hosts
    python -m affordance_ros.bench.across_hosts --rates 20 --repeat 3 --out /tmp/across.json

Timings are printed, never asserted (the test asserts the behaviour).
"""

from __future__ import annotations

import argparse
import json
import os
import queue
import re
import statistics
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np

from ..graph.cli import load_graph
from ..graph.runner import command
from .hosts import UDP_PROFILE, Hosts, shared_memory_files

REPO = Path(__file__).resolve().parents[2]
PLACEMENT = {
    "pybullet_bridge": "robot",
    "primitive_extractor": "robot",
    "validation_executor": "robot",
    "belief_evaluator": "workstation",
    "evidence_fusion": "workstation",
}
ARM_PHASES = ("pre-grasp", "approach", "hand", "retreat", "home", "fingers")


class Probe:
    """A :mod:`pilot_probe` process: its JSON events, collected by a reader thread."""

    def __init__(self, popen: subprocess.Popen, name: str):
        self.proc, self.name = popen, name
        self.events: list[dict] = []
        self.lines: queue.Queue = queue.Queue()
        self._lock = threading.Lock()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self):
        for line in self.proc.stdout:
            try:
                ev = json.loads(line)
            except ValueError:
                continue
            with self._lock:
                self.events.append(ev)

    def snapshot(self) -> list[dict]:
        with self._lock:
            return list(self.events)

    def find(self, pred, start: int = 0):
        for ev in self.snapshot()[start:]:
            if pred(ev):
                return ev
        return None

    def wait(self, pred, timeout: float, what: str, start: int = 0) -> dict:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            ev = self.find(pred, start)
            if ev is not None:
                return ev
            if self.proc.poll() is not None:
                raise RuntimeError(
                    f"{self.name} exited ({self.proc.returncode}) while waiting for {what}"
                )
            time.sleep(0.02)
        raise TimeoutError(f"{self.name}: timed out after {timeout:.0f} s waiting for {what}")

    def send(self, line: str) -> int:
        """Send a command; returns the event index from which its answer is to be looked for."""
        n = len(self.snapshot())
        self.proc.stdin.write(line + "\n")
        self.proc.stdin.flush()
        return n

    def dump(self, path: Path, timeout: float = 30.0) -> dict:
        k = self.send(f"dump {path}")
        self.wait(lambda e: e["ev"] == "dumped" and e["path"] == str(path), timeout, "the dump", k)
        with np.load(path) as z:
            return {k: z[k] for k in z.files}

    def stop(self) -> int:
        if self.proc.poll() is None:
            try:
                self.proc.stdin.write("quit\n")
                self.proc.stdin.flush()
            except (BrokenPipeError, ValueError):
                pass
            try:
                self.proc.wait(15)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return self.proc.returncode


class Deployment:
    """
    The kitchen graph placed on hosts (``placement``: node -> host).

    Every node runs as its own process.
    """

    def __init__(
        self,
        hosts: Hosts,
        log_dir: Path,
        *,
        placement=None,
        graph="graph_kitchen.yaml",
        overrides: dict | None = None,
    ):
        self.hosts = hosts
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.journal = self.log_dir / "journal.jsonl"
        self.specs = {s.name: s for s in load_graph(graph)}
        # the graph file's own placement (its 'host' keys), as run_graph --host would start it
        self.placement = dict(
            placement or {s.name: s.host or PLACEMENT[s.name] for s in self.specs.values()}
        )
        base = {
            "pybullet_bridge": {"camera_rate": 0.2},
            "evidence_fusion": {"journal_path": str(self.journal), "status_period": 1.0},
            "validation_executor": {"status_period": 0.5},
        }
        for name, params in {**base, **(overrides or {})}.items():
            self.specs[name].params.update(params)
        self.procs: dict[str, subprocess.Popen] = {}
        self.logs: dict[str, Path] = {}
        self.probes: list[Probe] = []

    def start(self, name: str) -> subprocess.Popen:
        spec = self.specs[name]
        n = sum(1 for k in self.logs if k.startswith(name))
        path = self.log_dir / (f"{name}.log" if n == 0 else f"{name}.{n}.log")
        self.logs[name if n == 0 else f"{name}.{n}"] = path
        log = open(path, "w")
        self.procs[name] = self.hosts.popen(
            self.placement[name],
            command(spec, prefer_install=False),
            stdout=log,
            stderr=subprocess.STDOUT,
        )
        log.close()
        return self.procs[name]

    def start_all(self) -> "Deployment":
        self.t0 = time.monotonic()
        for name in self.specs:
            self.start(name)
        return self

    def log(self, name: str) -> str:
        """Every log of ``name`` (restarts included), oldest first."""
        return "".join(
            p.read_text(errors="replace") for k, p in self.logs.items() if k.split(".")[0] == name
        )

    def probe(self, host: str, name: str = "pilot_probe", names: str = "") -> Probe:
        name = re.sub(r"\W", "_", name)  # a valid node name
        argv = [sys.executable, "-m", "affordance_ros.bench.pilot_probe", "--node-name", name]
        if names:
            argv += ["--names", names]
        p = self.hosts.popen(
            host,
            argv,
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            stderr=open(self.log_dir / f"{name}.err", "w"),
            text=True,
            bufsize=1,
        )
        probe = Probe(p, name)
        self.probes.append(probe)
        return probe

    def alive(self) -> dict[str, bool]:
        return {n: p.poll() is None for n, p in self.procs.items()}

    def wait_log(self, name: str, pattern: str, timeout: float, start: int = 0) -> re.Match:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            m = re.search(pattern, self.log(name)[start:])
            if m:
                return m
            p = self.procs.get(name)
            if p is not None and p.poll() is not None:
                raise RuntimeError(
                    f"{name} exited ({p.returncode}) while waiting for /{pattern}/:\n"
                    + self.log(name)[-2000:]
                )
            time.sleep(0.1)
        raise TimeoutError(
            f"{name}: no /{pattern}/ in its log within {timeout:.0f} s:\n" + self.log(name)[-2000:]
        )

    def shared_memory(self) -> dict[str, list[str]]:
        """
        Return the Fast DDS shared-memory files held by every running node and probe.

        Empty lists mean UDP only.
        """
        out = {n: shared_memory_files(p.pid) for n, p in self.procs.items() if p.poll() is None}
        out.update({
            pr.name: shared_memory_files(pr.proc.pid)
            for pr in self.probes
            if pr.proc.poll() is None
        })
        return out

    def stop(self) -> dict[str, int]:
        for pr in self.probes:
            pr.stop()
        for p in self.procs.values():
            if p.poll() is None:
                os.killpg(p.pid, 2)
        codes = {}
        for n, p in self.procs.items():
            try:
                codes[n] = p.wait(20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, 9)
                codes[n] = p.wait()
        return codes


# --- helpers ------------------------------------------------------------------------------------


def journal_records(path: Path) -> list[dict]:
    if not Path(path).exists():
        return []
    return [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]


def same_beliefs(a: dict, b: dict, atol: float = 1e-6) -> list[str]:
    """Names whose belief or disbelief differ between two probe dumps (or that only one has)."""
    names = {k.split("/")[0] for k in a} | {k.split("/")[0] for k in b}
    bad = []
    for n in sorted(names):
        for part in ("belief", "disbelief"):
            x, y = a.get(f"{n}/{part}"), b.get(f"{n}/{part}")
            if (
                x is None
                or y is None
                or x.shape != y.shape
                or not np.allclose(x, y, atol=atol, rtol=0)
            ):
                bad.append(n)
                break
    return bad


def wait_same(p: Probe, q: Probe, tmp: Path, timeout: float, what: str) -> float:
    """Seconds until the dumps of two probes hold the same beliefs (polled every 0.5 s)."""
    t0 = time.monotonic()
    end = t0 + timeout
    i = 0
    while True:
        i += 1
        a, b = p.dump(tmp / f"{p.name}.{i}.npz"), q.dump(tmp / f"{q.name}.{i}.npz")
        bad = same_beliefs(a, b)
        if not bad and a:
            return time.monotonic() - t0
        if time.monotonic() > end:
            raise TimeoutError(
                f"{what}: {p.name} and {q.name} still differ on {bad} after {timeout:.0f} s"
            )
        time.sleep(0.5)


def observation_poses(ws: Probe, tmp: Path, count: int) -> list:
    """
    Return ``count`` g_prismatic poses (position, quaternion) spread over the believed ones.

    The poses are taken from a probe's dump.
    """
    d = ws.dump(tmp / "poses.npz")
    order = np.argsort(-d["g_prismatic/belief"], kind="stable")
    rows = order[np.linspace(0, min(len(order) - 1, 2000), count).astype(int)]
    return [(d["g_prismatic/positions"][r], d["g_prismatic/quaternions"][r]) for r in rows]


def observation_latency(pilot: Probe, poses: list, timeout: float = 60.0) -> list[float]:
    """
    Measure observation from the pilot -> the updated g_prismatic belief at the pilot, per pose.

    The result is in seconds, one for each pose.
    """
    out = []
    for i, (pos, q) in enumerate(poses):
        obs = {
            "name": "g_prismatic",
            "position": [float(v) for v in pos],
            "quaternion": [float(v) for v in q],
            "belief": 1.0 if i % 2 == 0 else 0.0,
            "disbelief": 0.0 if i % 2 == 0 else 1.0,
            "eta": 0.3,
            "sigma_pos": 0.03,
            "sigma_rot": 0.2,
        }
        k = pilot.send("observe " + json.dumps(obs))
        sent = pilot.wait(lambda e: e["ev"] == "observed", timeout, "the observation sent", k)
        got = pilot.wait(
            lambda e: e["ev"] == "change"
            and e["name"] == "g_prismatic"
            and e["t"] >= sent["sent"],
            timeout,
            "the updated g_prismatic belief",
            k,
        )
        out.append(got["t"] - sent["sent"])
    return out


def late_join(dep: Deployment, host: str, name: str, timeout: float) -> dict:
    """
    Return a fresh pilot probe on ``host``.

    Seconds from its start to every belief complete, bytes received.

    ``complete`` is False (and ``seconds`` the time waited) when not every belief arrived within
    ``timeout``.
    """
    pr = dep.probe(host, name)
    start = pr.wait(lambda e: e["ev"] == "start", 120, "the probe's start")
    try:
        done = pr.wait(lambda e: e["ev"] == "all", timeout, "every belief")
    except TimeoutError:
        return {
            "probe": pr,
            "complete": False,
            "seconds": time.monotonic() - start["t"],
            "bytes": None,
            "grids": len({e["name"] for e in pr.snapshot() if e["ev"] == "change"}),
        }
    return {
        "probe": pr,
        "complete": True,
        "seconds": done["t"] - start["t"],
        "bytes": done["bytes"],
        "grids": 15,
    }


def _stats(xs) -> dict:
    xs = list(xs)
    return {
        "n": len(xs),
        "median": statistics.median(xs) if xs else None,
        "max": max(xs) if xs else None,
        "values": xs,
    }


# --- the scenarios -------------------------------------------------------------------------------


def scenario_a(dep: Deployment, pilot: Probe, ws: Probe, timeout: float = 300.0) -> dict:
    """
    Return the graph across the hosts.

    Every belief at the pilot, UDP only, an experiment fused, render_beliefs.
    """
    t_all = pilot.wait(lambda e: e["ev"] == "all", timeout, "every belief at the pilot")
    ws.wait(lambda e: e["ev"] == "all", timeout, "every belief at the workstation")
    shm = dep.shared_memory()
    st = pilot.wait(
        lambda e: e["ev"] == "status"
        and e["state"].startswith(("waiting: ", "reach check", "planning")),
        timeout,
        "the executor at work (its status at the pilot)",
    )
    out = dep.log_dir / "render"
    log = open(dep.log_dir / "render_beliefs.log", "w")
    r = dep.hosts.popen(
        "pilot",
        [
            sys.executable,
            "-m",
            "affordance_ros.nodes.render_beliefs",
            "--ros-args",
            "-p",
            "affordances:=['g_prismatic']",
            "-p",
            f"output_dir:={out}",
            "-p",
            "timeout:=60.0",
        ],
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    code = r.wait(120)
    log.close()
    return {
        "all_beliefs_s": t_all["t"] - dep.t0,
        "all_beliefs_bytes": t_all["bytes"],
        "executor_working_s": st["t"] - dep.t0,
        "executor_state": st["state"],
        "shared_memory": shm,
        "render_code": code,
        "rendered": sorted(str(p) for p in out.glob("*.png")),
        "counters": {h: dep.hosts.counters(h) for h in dep.hosts.names},
    }


def scenario_d(
    dep: Deployment,
    pilot: Probe,
    ws: Probe,
    tmp: Path,
    phase: str = "home",
    hold: float = 7.0,
    timeout: float = 300.0,
) -> dict:
    """
    Run scenario d: the workstation's link down during an experiment.

    The link is down from the arm's ``phase`` of an experiment until ``hold`` s after its outcome.
    Taken down late in the experiment (the participants' 20 s lease has not run out when the
    outcome is sent), the executor's service request goes out while the link is down, gets no
    answer within 5 s and is sent again with the same request id; longer down, the service
    disappears and the observation waits for it. Either way it must be fused once when the link is
    back.
    """
    k, kw = len(pilot.snapshot()), len(ws.snapshot())
    pilot.wait(
        lambda e: e["ev"] == "status" and phase in e["state"],
        timeout,
        f"the experiment's '{phase}' phase",
        k,
    )
    pos = len(dep.log("validation_executor"))
    fpos = len(dep.log("evidence_fusion"))
    records_before = len(journal_records(dep.journal))
    dep.hosts.link("workstation", False)
    t_down = time.monotonic()
    try:
        outcome = dep.wait_log(
            "validation_executor", r"experiment (\d+) on primitive \d+: ([a-z_]+)", timeout, pos
        )
        t_outcome = time.monotonic()
        time.sleep(hold)  # the scenario: the link stays down this long after the outcome
    finally:
        dep.hosts.link("workstation", True)
    t_up = time.monotonic()
    m = dep.wait_log("validation_executor", r"observation (\S+) confirmed", 120, pos)
    rid = m.group(1)
    t_confirmed = time.monotonic()
    end = time.monotonic() + 60
    while (
        not any(r.get("id") == rid for r in journal_records(dep.journal))
        and time.monotonic() < end
    ):
        time.sleep(0.1)
    records = journal_records(dep.journal)
    mine = [r for r in records if r.get("id") == rid]
    stamp = mine[0]["stamp"] if mine else None
    # The echo is volatile: the workstation's own subscriber sees every one; the pilot only those
    # published after its subscription matched again (a lease that ran out while the link was down
    # is rediscovered).
    ws.wait(
        lambda e: e["ev"] == "accepted" and e["stamp"] == stamp,
        120,
        "the accepted echo at the workstation",
        kw,
    )
    consistent_s = wait_same(pilot, ws, tmp, 120, "after the workstation's link came back")
    ws_accepted = [e for e in ws.snapshot()[kw:] if e["ev"] == "accepted" and e["stamp"] == stamp]
    pilot_accepted = [
        e for e in pilot.snapshot()[k:] if e["ev"] == "accepted" and e["stamp"] == stamp
    ]
    exlog = dep.log("validation_executor")[pos:]
    return {
        "experiment": int(outcome.group(1)),
        "outcome": outcome.group(2),
        "request_id": rid,
        "link_down_s": t_up - t_down,
        "down_before_outcome_s": t_outcome - t_down,
        "service_lost": "not available yet" in exlog,
        "confirmed_after_up_s": t_confirmed - t_up,
        "consistent_after_confirm_s": consistent_s,
        "journal_records_with_id": len(mine),
        "journal_records_added": len(records) - records_before,
        "ws_accepted_echoes": len(ws_accepted),
        "pilot_accepted_echoes": len(pilot_accepted),
        "executor_retries": len(re.findall(r"retrying \(attempt", exlog)),
        "fusion_not_fused_again": len(
            re.findall(r"not fused again", dep.log("evidence_fusion")[fpos:])
        ),
    }


def scenario_e(
    dep: Deployment, pilot: Probe, ws: Probe, tmp: Path, timeout: float = 180.0
) -> dict:
    """
    evidence_fusion killed with SIGKILL and started again on the workstation.

    The journal restores it.
    """
    wait_same(pilot, ws, tmp, 120, "before the kill")
    before = pilot.dump(tmp / "before_kill.npz")
    n_records = len(journal_records(dep.journal))
    k = len(pilot.snapshot())
    fusion = dep.procs["evidence_fusion"]
    fusion.kill()
    fusion.wait()
    t_kill = time.monotonic()
    dead = fusion.returncode
    others = {n: a for n, a in dep.alive().items() if n != "evidence_fusion"}
    pos = len(dep.log("evidence_fusion"))
    dep.start("evidence_fusion")
    m = dep.wait_log(
        "evidence_fusion", r"restored (\d+) observation\(s\) from (\d+) record", 60, pos
    )
    restored = [int(m.group(1)), int(m.group(2))]
    got = pilot.wait(
        lambda e: e["ev"] == "change" and e["name"] == "g_prismatic" and e["full"],
        timeout,
        "the restarted fusion's g_prismatic at the pilot",
        k,
    )
    consistent_s = wait_same(pilot, ws, tmp, 120, "after the restart")
    after = pilot.dump(tmp / "after_restart.npz")
    return {
        "exit_code": dead,
        "others_alive_after_kill": others,
        "others_alive_now": {n: a for n, a in dep.alive().items() if n != "evidence_fusion"},
        "journal_records": n_records,
        "restored_observations": restored[0],
        "restored_records": restored[1],
        "kill_to_pilot_s": got["t"] - t_kill,
        "consistent_after_s": consistent_s,
        "differs_from_before": same_beliefs(before, after),
    }


def scenario_c(
    dep: Deployment, pilot: Probe, ws: Probe, tmp: Path, poses: list, down: float = 10.0
) -> dict:
    """
    Return the pilot's link down for ``down`` s while the belief changes.

    then up: time until the pilot is current.
    """
    wait_same(pilot, ws, tmp, 120, "before the pilot's link went down")
    dep.hosts.link("pilot", False)
    t_down = time.monotonic()
    try:
        k_ws, k_p = len(ws.snapshot()), len(pilot.snapshot())
        for i, (pos, q) in enumerate(poses):  # the workstation's probe states evidence meanwhile
            ws.send(
                "observe " + json.dumps({
                    "name": "g_prismatic",
                    "position": [float(v) for v in pos],
                    "quaternion": [float(v) for v in q],
                    "belief": float(i % 2 == 0),
                    "disbelief": float(i % 2 == 1),
                    "eta": 0.3,
                })
            )
        ws.wait(
            lambda e: e["ev"] == "change" and e["name"] == "g_prismatic",
            60,
            "a change at the workstation",
            k_ws,
        )
        rest = down - (time.monotonic() - t_down)
        if rest > 0:
            time.sleep(rest)  # the scenario: the link stays down this long
        changes_ws = sum(1 for e in ws.snapshot()[k_ws:] if e["ev"] == "change")
        changes_pilot_down = sum(1 for e in pilot.snapshot()[k_p:] if e["ev"] == "change")
    finally:
        dep.hosts.link("pilot", True)
    t_up = time.monotonic()
    caught = wait_same(pilot, ws, tmp, 120, "after the pilot's link came back")
    return {
        "down_s": t_up - t_down,
        "changes_at_workstation": changes_ws,
        "changes_at_pilot_while_down": changes_pilot_down,
        "current_after_up_s": caught,
        "pilot_updates_after_up": sum(
            1 for e in pilot.snapshot()[k_p:] if e["ev"] == "change" and not e["full"]
        ),
        "pilot_full_after_up": sum(
            1 for e in pilot.snapshot()[k_p:] if e["ev"] == "change" and e["full"]
        ),
    }


def scenario_link(
    dep: Deployment,
    label: str,
    poses: list,
    *,
    mbit=None,
    loss=None,
    host="pilot",
    timeout: float = 300.0,
) -> dict:
    """
    Return a late-joining pilot on a limited (``mbit``) or lossy (``loss``) link.

    Time to every belief, latency.
    """
    if mbit is not None:
        dep.hosts.limit(host, mbit)
    if loss is not None:
        dep.hosts.loss(host, loss)
    c0 = dep.hosts.counters(host)
    try:
        lj = late_join(dep, host, f"pilot_{label}", timeout)
        lat = observation_latency(lj["probe"], poses, timeout) if lj["complete"] else []
        lj["probe"].stop()
        dropped = dep.hosts.dropped(host) if loss else 0
    finally:
        if mbit is not None:
            dep.hosts.limit(host, None)
        if loss is not None:
            dep.hosts.loss(host, None)
    c1 = dep.hosts.counters(host)
    return {
        "label": label,
        "mbit": mbit,
        "loss": loss,
        "complete": lj["complete"],
        "grids": lj["grids"],
        "all_beliefs_s": lj["seconds"],
        "bytes": lj["bytes"],
        "latency": _stats(lat),
        "dropped_packets": dropped,
        "rx_bytes": c1["rx_bytes"] - c0["rx_bytes"],
        "rx_packets": c1["rx_packets"] - c0["rx_packets"],
    }


# --- the command line ----------------------------------------------------------------------------


def across(
    tmp: Path,
    rates,
    repeat: int,
    n_obs: int,
    loss: float,
    log,
    *,
    profile=None,
    only: str = "adecbf",
    join_timeout: float = 120.0,
) -> dict:
    """
    Return the three-host runs.

    ``profile``: the workstation's Fast DDS profile (default: the paced one).
    """
    profiles = {"workstation": Path(profile).resolve()} if profile else None
    with Hosts(profiles=profiles) as hosts:
        res: dict = {"profile": {h: str(hosts.profiles.get(h, UDP_PROFILE)) for h in hosts.names}}
        dep = Deployment(
            hosts, tmp / "three_hosts", overrides={"validation_executor": {"max_experiments": 1}}
        )
        dep.start_all()
        pilot, ws = dep.probe("pilot", "pilot_probe"), dep.probe("workstation", "ws_probe")
        try:
            res["a"] = scenario_a(dep, pilot, ws)
            log(f"a: {json.dumps({k: v for k, v in res['a'].items() if k != 'counters'})}")
            if "d" in only:
                res["d"] = scenario_d(dep, pilot, ws, tmp)
                log(f"d: {json.dumps(res['d'])}")
            if "e" in only:
                res["e"] = scenario_e(dep, pilot, ws, tmp)
                log(f"e: {json.dumps(res['e'])}")
            poses = observation_poses(ws, tmp, n_obs)
            if "c" in only:
                res["c"] = scenario_c(dep, pilot, ws, tmp, poses[:2])
                log(f"c: {json.dumps(res['c'])}")
            res["b"], res["f"] = [], []
            for _ in range(repeat if "b" in only else 0):
                for mbit in [None, *rates]:
                    r = scenario_link(
                        dep, f"{mbit or 'free'}", poses, mbit=mbit, timeout=join_timeout
                    )
                    res["b"].append(r)
                    log(f"b: {json.dumps(r)}")
            for _ in range(repeat if "f" in only else 0):
                r = scenario_link(dep, "loss", poses, loss=loss, timeout=join_timeout)
                res["f"].append(r)
                log(f"f: {json.dumps(r)}")
        finally:
            res["exit_codes"] = dep.stop()
    return res


def one_host(tmp: Path, repeat: int, n_obs: int, log) -> dict:
    """
    Run the same graph and pilot in one namespace with the default profile.

    The default profile is shared memory + UDP.
    """
    res: dict = {}
    with Hosts(("one",), udp_only=False) as hosts:
        dep = Deployment(
            hosts,
            tmp / "one_host",
            placement={n: "one" for n in PLACEMENT},
            overrides={"validation_executor": {"max_experiments": 1}},
        )
        dep.start_all()
        ws = dep.probe("one", "ws_probe")
        try:
            ws.wait(lambda e: e["ev"] == "all", 300, "every belief")
            res["shared_memory"] = dep.shared_memory()
            # as on three hosts, where b runs after d's experiment: measure once the executor is
            # done
            dep.wait_log("validation_executor", r"validation finished", 900)
            poses = observation_poses(ws, tmp, n_obs)
            res["b"] = [scenario_link(dep, "one_host", poses, host="one") for _ in range(repeat)]
            for r in res["b"]:
                log(f"one host: {json.dumps(r)}")
        finally:
            res["exit_codes"] = dep.stop()
    return res


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="across_hosts", description=__doc__.strip().split("\n\n")[0])
    ap.add_argument(
        "--rates", default="100,20", help="pilot link rates in Mbit/s (comma-separated)"
    )
    ap.add_argument("--repeat", type=int, default=2, help="late joins per link setting")
    ap.add_argument("--observations", type=int, default=6, help="pilot observations per late join")
    ap.add_argument("--loss", type=float, default=0.05, help="random loss on the pilot's link (f)")
    ap.add_argument("--no-one-host", action="store_true", help="skip the one-host reference")
    ap.add_argument("--only-one-host", action="store_true", help="only the one-host reference")
    ap.add_argument(
        "--profile",
        type=Path,
        default=None,
        help=(
            "Fast DDS profile of the workstation (default "
            "config/fastdds_udp_paced.xml; config/fastdds_udp.xml for the unpaced comparison)"
        ),
    )
    ap.add_argument("--only", default="adecbf", help="scenarios to run (a always runs)")
    ap.add_argument(
        "--join-timeout",
        type=float,
        default=120.0,
        help="seconds a late pilot waits for every belief",
    )
    ap.add_argument("--out", type=Path, default=None, help="write every figure as JSON here")
    ap.add_argument(
        "--tmp", type=Path, default=None, help="logs and dumps (default: a new temporary folder)"
    )
    args = ap.parse_args(argv)
    import tempfile

    tmp = args.tmp or Path(tempfile.mkdtemp(prefix="across_hosts_"))
    tmp.mkdir(parents=True, exist_ok=True)
    os.environ.setdefault("ROS_DOMAIN_ID", "17")

    def log(line):
        print(line, flush=True)

    log(f"logs in {tmp}")
    rates = [float(r) for r in args.rates.split(",") if r]
    res = (
        {"three_hosts": {"b": [], "f": [], "profile": {}}}
        if args.only_one_host
        else {
            "three_hosts": across(
                tmp,
                rates,
                args.repeat,
                args.observations,
                args.loss,
                log,
                profile=args.profile,
                only=args.only,
                join_timeout=args.join_timeout,
            )
        }
    )
    if not args.no_one_host:
        res["one_host"] = one_host(tmp, args.repeat, args.observations, log)
    if args.out:
        args.out.write_text(json.dumps(res, indent=1, default=str))
    print_table(res)
    return 0


def print_table(res: dict) -> None:
    rows = []
    for r in (
        res["three_hosts"]["b"] + res["three_hosts"]["f"] + res.get("one_host", {}).get("b", [])
    ):
        name = {
            "one_host": "one host (shared memory)",
            "free": "3 hosts, pilot link unlimited",
            "loss": f"3 hosts, pilot link {100 * (r['loss'] or 0):g} % packet loss",
        }.get(r["label"], f"3 hosts, pilot link {r['label']} Mbit/s")
        rows.append((name, r))
    print(f"\nFast DDS profiles of the 3 hosts: {res['three_hosts']['profile']}")
    print(
        "| setting | every belief at a late pilot (s) | MB of beliefs / MB on the pilot's eth0 |"
        " observation -> belief at the pilot, median / max (ms) | packets dropped"
        " |\n|---|---:|---:|---:|---:|"
    )
    for name, r in rows:
        if r["complete"]:
            s = f"{r['all_beliefs_s']:.1f}"
            lat = f"{1e3 * r['latency']['median']:.0f} / {1e3 * r['latency']['max']:.0f}"
            mb = f"{r['bytes'] / 1e6:.1f} / {r['rx_bytes'] / 1e6:.1f}"
        else:
            s = f"not complete after {r['all_beliefs_s']:.0f} ({r['grids']} of 15 grids)"
            lat, mb = "-", f"- / {r['rx_bytes'] / 1e6:.1f}"
        print(f"| {name} | {s} | {mb} | {lat} | {r['dropped_packets']} |")


if __name__ == "__main__":
    raise SystemExit(main())
