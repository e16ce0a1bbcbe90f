"""
Hosts on one machine.

Network namespaces joined by a bridge, for running the graph "across machines".

:class:`Hosts` creates one network namespace per host (default
``robot``, ``workstation``, ``pilot``) and one more, ``net``, holding a Linux
bridge; each host has a veth link ``eth0`` (10.17.0.<i>/24) whose other end is
a port ``v<host>`` of that bridge. Names carry the creating process id and a
counter (``afr-<pid>-<n>-robot``), so several sessions on one machine never
collide, and nothing is created in the machine's own namespace: no address
or packet leaves it. Every node runs as its own process inside its host's
namespace (``ip netns exec``).

The link of one host can be taken down and up (:meth:`Hosts.link`), limited in
rate (:meth:`Hosts.limit`, tc tbf on both directions) and made to lose packets
at random (:meth:`Hosts.loss`, iptables' statistic match on eth0). This kernel's
tc has no netem, so there is no delay; tbf's ``latency`` only bounds its queue.

:meth:`Hosts.destroy` kills every process still inside the namespaces (only
those: they were started there) and deletes them; it runs from ``with``
blocks, pytest finalizers and on SIGINT / SIGTERM of the command line.
Leftovers of sessions that died (their creating process is gone) are removed
by ``python -m affordance_ros.bench.hosts cleanup``.

    python -m affordance_ros.bench.hosts up            # create, print the names, wait for Ctrl-C,
    remove
    python -m affordance_ros.bench.hosts cleanup [--all]
    python -m affordance_ros.bench.hosts check         # can namespaces be made here? (exit 1 with
    the reason)

Root (CAP_NET_ADMIN) is needed; ``iptables`` only for :meth:`Hosts.loss`.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

PREFIX = "afr"
HOSTS = ("robot", "workstation", "pilot")
REPO = Path(__file__).resolve().parents[2]
UDP_PROFILE = REPO / "config" / "fastdds_udp.xml"
PACED_PROFILE = REPO / "config" / "fastdds_udp_paced.xml"
PROFILES = {
    "workstation": PACED_PROFILE
}  # the host that publishes the belief grids paces its writers
_counter = itertools.count()


class HostsError(RuntimeError):
    pass


def _run(argv, check=True, input=None) -> subprocess.CompletedProcess:
    try:
        p = subprocess.run(argv, capture_output=True, text=True, input=input, timeout=30)
    except FileNotFoundError as exc:
        raise HostsError(f"{argv[0]} is not installed ({exc})") from None
    if check and p.returncode != 0:
        raise HostsError(
            f"{' '.join(argv)}: exit {p.returncode}: {(p.stderr or p.stdout).strip()}"
        )
    return p


def namespaces() -> list[str]:
    p = _run(["ip", "netns", "list"], check=False)
    return [line.split()[0] for line in p.stdout.splitlines() if line.strip()]


def ns_pids(ns: str) -> list[int]:
    p = _run(["ip", "netns", "pids", ns], check=False)
    return [int(x) for x in p.stdout.split() if x.isdigit()]


def remove_namespace(ns: str) -> list[int]:
    """Kill the processes inside ``ns`` (SIGKILL) and delete it; returns the pids killed."""
    killed = []
    for _ in range(20):
        pids = [p for p in ns_pids(ns) if p != os.getpid()]
        if not pids:
            break
        for pid in pids:
            try:
                os.kill(pid, signal.SIGKILL)
                killed.append(pid)
            except ProcessLookupError:
                pass
        time.sleep(0.05)
    _run(["ip", "netns", "del", ns], check=False)
    return killed


def cleanup(all_sessions: bool = False) -> list[str]:
    """
    Remove the namespaces of sessions whose creating process is gone.

    With ``all_sessions``, remove all namespaces of this prefix.
    """
    gone = []
    for ns in namespaces():
        parts = ns.split("-")
        if len(parts) < 4 or parts[0] != PREFIX or not parts[1].isdigit():
            continue
        owner = int(parts[1])
        if all_sessions or not os.path.exists(f"/proc/{owner}"):
            remove_namespace(ns)
            gone.append(ns)
    return gone


def check_namespaces() -> None:
    """Raise HostsError with the reason when network namespaces cannot be created here."""
    if os.geteuid() != 0:
        raise HostsError(
            f"network namespaces need root (CAP_NET_ADMIN); running as uid {os.geteuid()}"
        )
    probe = f"{PREFIX}-{os.getpid()}-probe{next(_counter)}-x"
    try:
        _run(["ip", "netns", "add", probe])
    finally:
        if probe in namespaces():
            _run(["ip", "netns", "del", probe], check=False)


class Hosts:
    """
    Namespaces ``robot``, ``workstation``, ``pilot`` (or ``names``) on a bridge.

    see the module text.
    """

    def __init__(
        self,
        names=HOSTS,
        *,
        subnet: str = "10.17.0",
        mtu: int = 1500,
        udp_only: bool = True,
        profiles: dict | None = None,
    ):
        self.names = tuple(names)
        self.udp_only = udp_only
        # Fast DDS profile per host (others: UDP_PROFILE)
        self.profiles = {
            h: Path(p) for h, p in (PROFILES if profiles is None else profiles).items()
        }
        self.tag = f"{PREFIX}-{os.getpid()}-{next(_counter)}"
        self.subnet = subnet
        self.mtu = int(mtu)
        self.bridge_ns = f"{self.tag}-net"
        self.created: list[str] = []
        self.procs: list[subprocess.Popen] = []

    # --- names ---------------------------------------------------------------------------------
    def ns(self, host: str) -> str:
        if host not in self.names:
            raise KeyError(f"unknown host {host!r} (hosts: {', '.join(self.names)})")
        return f"{self.tag}-{host}"

    def address(self, host: str) -> str:
        return f"{self.subnet}.{self.names.index(host) + 1}"

    def port(self, host: str) -> str:
        return f"v{host}"[:15]

    # --- life cycle ----------------------------------------------------------------------------
    def create(self) -> "Hosts":
        try:
            self._ns(self.bridge_ns)
            b = ["ip", "-n", self.bridge_ns]
            _run(b + ["link", "add", "br0", "type", "bridge", "mcast_snooping", "0"])
            _run(b + ["link", "set", "br0", "up"])
            for host in self.names:
                ns = self._ns(self.ns(host))
                # Both ends are created inside their namespaces: nothing appears in the machine's
                # own.
                _run([
                    "ip",
                    "link",
                    "add",
                    "eth0",
                    "netns",
                    ns,
                    "mtu",
                    str(self.mtu),
                    "type",
                    "veth",
                    "peer",
                    "name",
                    self.port(host),
                    "netns",
                    self.bridge_ns,
                    "mtu",
                    str(self.mtu),
                ])
                _run(b + ["link", "set", self.port(host), "master", "br0"])
                _run(b + ["link", "set", self.port(host), "up"])
                h = ["ip", "-n", ns]
                _run(h + ["addr", "add", f"{self.address(host)}/24", "dev", "eth0"])
                _run(h + ["link", "set", "lo", "up"])
                _run(h + ["link", "set", "eth0", "up"])
                _run(
                    h + ["route", "add", "224.0.0.0/4", "dev", "eth0"]
                )  # DDS discovery: multicast on eth0
        except BaseException:
            self.destroy()
            raise
        return self

    def _ns(self, name: str) -> str:
        _run(["ip", "netns", "add", name])
        self.created.append(name)
        return name

    def destroy(self) -> None:
        """
        Stop our processes, kill anything left inside, delete the namespaces.

        Our processes get SIGINT, then SIGKILL.
        """
        for p in self.procs:
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGINT)
                except ProcessLookupError:
                    pass
        end = time.monotonic() + 5.0
        for p in self.procs:
            try:
                p.wait(max(0.1, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                p.wait()
        for ns in reversed(self.created):
            remove_namespace(ns)
        self.created.clear()

    def __enter__(self) -> "Hosts":
        return self.create()

    def __exit__(self, *exc) -> None:
        self.destroy()

    # --- processes -----------------------------------------------------------------------------
    def env(self, host: str, base: dict | None = None) -> dict:
        """
        Environment of a DDS process on ``host``.

        UDP only, discovery on the subnet, the host's profile.

        With ``udp_only=False`` (a one-host reference): the package's default profile
        (config/fastdds.xml: shared memory and UDP) and discovery on localhost.
        """
        env = dict(os.environ if base is None else base)
        env.pop("ROS_LOCALHOST_ONLY", None)
        env.pop("FASTDDS_BUILTIN_TRANSPORTS", None)
        env.pop("FASTRTPS_DEFAULT_PROFILES_FILE", None)
        env.update(
            PYTHONUNBUFFERED="1",
            RCUTILS_COLORIZED_OUTPUT="0",
            PYTHONPATH=str(REPO) + os.pathsep + os.environ.get("PYTHONPATH", ""),
        )
        if self.udp_only:
            # AUTO: the publish mode (asynchronous, paced by the profile's flow controller) comes
            # from the XML
            env.update(
                ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET",
                FASTRTPS_DEFAULT_PROFILES_FILE=str(self.profiles.get(host, UDP_PROFILE)),
                RMW_FASTRTPS_PUBLICATION_MODE="AUTO",
            )
        else:
            env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        return env

    def popen(self, host: str, argv, *, env: dict | None = None, **kw) -> subprocess.Popen:
        """
        Start ``argv`` inside ``host``'s namespace (its own process group).

        kept for :meth:`destroy`.
        """
        p = subprocess.Popen(
            ["ip", "netns", "exec", self.ns(host), *argv],
            env=self.env(host, env),
            start_new_session=True,
            cwd=kw.pop("cwd", REPO),
            **kw,
        )
        self.procs.append(p)
        return p

    def exec(self, host: str, argv, check: bool = True) -> subprocess.CompletedProcess:
        return _run(["ip", "netns", "exec", self.ns(host), *argv], check=check)

    # --- the links -----------------------------------------------------------------------------
    def link(self, host: str, up: bool) -> None:
        """Take ``host``'s link down (its bridge port: eth0 loses carrier) or bring it up again."""
        _run(["ip", "-n", self.bridge_ns, "link", "set", self.port(host), "up" if up else "down"])

    def limit(self, host: str, mbit: float | None, latency_ms: float = 200.0) -> None:
        """
        Limit ``host``'s link to ``mbit`` Mbit/s in both directions (tc tbf).

        None removes the limit.
        """
        for ns, dev in ((self.ns(host), "eth0"), (self.bridge_ns, self.port(host))):
            if mbit is None:
                _run(
                    ["ip", "netns", "exec", ns, "tc", "qdisc", "del", "dev", dev, "root"],
                    check=False,
                )
                continue
            rate = float(mbit) * 1e6 / 8  # bytes/s
            burst = max(int(rate / 250), 16 * self.mtu)  # at least one timer tick's worth (HZ 250)
            _run([
                "ip",
                "netns",
                "exec",
                ns,
                "tc",
                "qdisc",
                "replace",
                "dev",
                dev,
                "root",
                "tbf",
                "rate",
                f"{mbit}mbit",
                "burst",
                str(burst),
                "latency",
                f"{latency_ms:g}ms",
            ])

    def loss(self, host: str, fraction: float | None) -> None:
        """
        Drop each packet to and from ``host`` with probability ``fraction`` (None: no loss).

        iptables' statistic match in the raw table's PREROUTING of the receiving namespace: that
        hook sees every IP fragment (no conntrack, so no defragmentation before it), as a radio
        link loses packets, not whole datagrams (INPUT and OUTPUT would only see whole datagrams).
        Packets from ``host`` are dropped where the other hosts receive them.
        """
        for other in self.names:
            self.exec(other, ["iptables", "-t", "raw", "-F", "PREROUTING"])
            if not fraction:
                continue
            match = ["-i", "eth0"] if other == host else ["-i", "eth0", "-s", self.address(host)]
            self.exec(
                other,
                [
                    "iptables",
                    "-t",
                    "raw",
                    "-A",
                    "PREROUTING",
                    *match,
                    "-m",
                    "statistic",
                    "--mode",
                    "random",
                    "--probability",
                    f"{float(fraction):.6f}",
                    "-j",
                    "DROP",
                ],
            )

    def dropped(self, host: str | None = None) -> int:
        """Packets dropped so far by the :meth:`loss` rules (in every host's namespace)."""
        total = 0
        for other in self.names:
            out = self.exec(
                other, ["iptables", "-t", "raw", "-L", "PREROUTING", "-v", "-n", "-x"]
            ).stdout
            total += sum(
                int(line.split()[0])
                for line in out.splitlines()
                if "DROP" in line and "statistic" in line
            )
        return total

    def counters(self, host: str) -> dict:
        """Bytes and packets through ``host``'s eth0 so far (rx / tx, from the kernel)."""
        out = _run(["ip", "-n", self.ns(host), "-j", "-s", "link", "show", "dev", "eth0"]).stdout
        st = json.loads(out)[0]["stats64"]
        return {
            "rx_bytes": st["rx"]["bytes"],
            "tx_bytes": st["tx"]["bytes"],
            "rx_packets": st["rx"]["packets"],
            "tx_packets": st["tx"]["packets"],
        }


DDS_SHM_NAMES = ("/dev/shm/fastrtps_", "/dev/shm/fastdds_")


def shared_memory_files(pid: int) -> list[str]:
    """
    Return the Fast DDS shared-memory files a process maps or holds open.

    These are segments and port files under /dev/shm. A participant with the shared-memory
    transport maps its segment and port files for its whole life (seen with config/fastdds.xml:
    eight fastrtps_* entries); one with UDP only maps none.
    """
    found = set()
    try:
        for line in Path(f"/proc/{pid}/maps").read_text().splitlines():
            parts = line.split(maxsplit=5)
            if len(parts) == 6 and parts[5].startswith(DDS_SHM_NAMES):
                found.add(parts[5])
        for fd in Path(f"/proc/{pid}/fd").iterdir():
            try:
                target = os.readlink(fd)
            except OSError:
                continue
            if target.startswith(DDS_SHM_NAMES):
                found.add(target)
    except (FileNotFoundError, ProcessLookupError):
        pass
    return sorted(found)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="hosts", description=__doc__.strip().split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("up", help="create the hosts, print their names, remove them on Ctrl-C")
    c = sub.add_parser("cleanup", help="remove namespaces left by sessions that died")
    c.add_argument("--all", action="store_true", help="also those of running sessions")
    sub.add_parser("check", help="exit 1 with the reason if namespaces cannot be created")
    args = ap.parse_args(argv)
    try:
        if args.cmd == "check":
            check_namespaces()
            print("network namespaces: ok")
            return 0
        if args.cmd == "cleanup":
            gone = cleanup(args.all)
            print(f"removed {len(gone)} namespace(s)" + (": " + ", ".join(gone) if gone else ""))
            return 0
        stop = {"flag": False}
        for s in (signal.SIGINT, signal.SIGTERM):
            signal.signal(s, lambda *a: stop.__setitem__("flag", True))
        with Hosts() as hosts:
            for h in hosts.names:
                print(f"{h}: ip netns exec {hosts.ns(h)} ...   ({hosts.address(h)})", flush=True)
            print(
                "environment inside: ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET "
                f"FASTRTPS_DEFAULT_PROFILES_FILE={UDP_PROFILE}; Ctrl-C removes everything",
                flush=True,
            )
            while not stop["flag"]:
                time.sleep(0.2)
        return 0
    except HostsError as exc:
        print(f"hosts: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
