"""
Pytest side of the hosts harness (affordance_ros.bench.hosts).

Three network namespaces per test module.

``hosts_fixture`` creates ``robot``, ``workstation`` and ``pilot`` (names with
this process id, so concurrent sessions never collide) and removes them, with
every process still inside, when the module ends: also when a test fails, and
on Ctrl-C (pytest runs finalizers on KeyboardInterrupt; SIGTERM is turned into
one here). Leftovers of sessions that died are removed first
(``hosts.cleanup()`` only touches namespaces whose creating process is gone).
Where namespaces cannot be made, the tests FAIL with the reason: they never
skip (CI runs as root on this kind of machine).
"""

from __future__ import annotations

import signal

import pytest

from affordance_ros.bench import hosts as hostlib


def make_hosts(names=hostlib.HOSTS, **kw) -> hostlib.Hosts:
    try:
        hostlib.cleanup()
        hostlib.check_namespaces()
        return hostlib.Hosts(names, **kw).create()
    except hostlib.HostsError as exc:
        pytest.fail(
            f"cannot create the network namespaces these tests need ({exc}); run them as root "
            "on a Linux machine with iproute2 (scripts/setup_env.sh installs iptables)",
            pytrace=False,
        )


def _sigterm_as_interrupt(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


@pytest.fixture(scope="module")
def hosts_fixture():
    old = signal.signal(signal.SIGTERM, _sigterm_as_interrupt)
    h = make_hosts()
    try:
        yield h
    finally:
        h.destroy()
        signal.signal(signal.SIGTERM, old)
