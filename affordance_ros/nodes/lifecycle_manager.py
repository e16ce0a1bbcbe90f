"""
lifecycle_manager: bring the managed nodes of a graph up in order and watch them.

It configures every node of ``node_names`` at once, then activates them one at a time in the
given order (:mod:`affordance_ros.graph.bringup`), through each node's standard
``<node>/change_state`` service. A transition counts as answered by the service's response, by
the node's transition event, or by its ``get_state`` (asked every ``state_poll`` seconds while
the answer is missing: a server can drop a response whose reader it has not yet discovered,
"failed to send response (timeout)" in its log). A failed or timed-out transition is logged with
the node's name and the manager exits 1, which stops the graph in ``run_graph`` (and the launch
file). Once every node is active it stays up and exits 1 if a node leaves the active state on its
own.
"""

from __future__ import annotations

import time

from lifecycle_msgs.msg import State, Transition, TransitionEvent
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.node import Node

from ..graph.bringup import ACTIVATE, CONFIGURE, Bringup
from .common import Param, declare, events_qos, run_until_stopped

NODE = "lifecycle_manager"
DESCRIPTION = __doc__.strip().split("\n\n")[0].split(": ", 1)[1]
PARAMS = [
    Param(
        "node_names",
        [""],
        "managed nodes to bring up, upstream first (relative names resolve in this namespace)",
    ),
    Param(
        "transition_timeout",
        180.0,
        "seconds a node may take for one transition (configure includes model warm-up)",
        (1.0, 3600.0),
    ),
    Param(
        "service_timeout",
        120.0,
        "seconds to wait for a node's lifecycle services to appear (process start-up)",
        (1.0, 3600.0),
    ),
    Param(
        "state_poll",
        2.0,
        "seconds between get_state calls while a transition's answer is missing",
        (0.1, 60.0),
    ),
]
TOPICS = [
    "client <node>/change_state (lifecycle_msgs/ChangeState) of every managed node",
    "client <node>/get_state (lifecycle_msgs/GetState) of every managed node",
    "sub <node>/transition_event (lifecycle_msgs/TransitionEvent) of every managed node",
]
TRANSITION_IDS = {
    CONFIGURE: Transition.TRANSITION_CONFIGURE,
    ACTIVATE: Transition.TRANSITION_ACTIVATE,
}
# The primary state a transition ends in when it succeeds, and when it fails.
GOAL = {CONFIGURE: State.PRIMARY_STATE_INACTIVE, ACTIVATE: State.PRIMARY_STATE_ACTIVE}
FALLBACK = {CONFIGURE: State.PRIMARY_STATE_UNCONFIGURED, ACTIVATE: State.PRIMARY_STATE_INACTIVE}
TRANSITIONAL = {
    CONFIGURE: {State.TRANSITION_STATE_CONFIGURING, State.TRANSITION_STATE_ERRORPROCESSING},
    ACTIVATE: {State.TRANSITION_STATE_ACTIVATING, State.TRANSITION_STATE_ERRORPROCESSING},
}


def settled(transition: str, start_state: int, goal_state: int) -> bool | None:
    """
    Return how a transition event ends ``transition``: True (done), False (failed) or None.

    Only the second half of a transition settles it: from its transitional state (configuring,
    activating, or error processing) to a primary state.
    """
    if start_state not in TRANSITIONAL[transition]:
        return None
    if goal_state == GOAL[transition]:
        return True
    if goal_state in (FALLBACK[transition], State.PRIMARY_STATE_FINALIZED):
        return False
    return None


class LifecycleManager(Node):
    """Send the transitions :class:`Bringup` asks for and report how they went."""

    def __init__(self, **kwargs):
        super().__init__(NODE, **kwargs)
        self.p = declare(self, PARAMS)
        names = [n for n in self.p["node_names"] if n]
        self.bringup = Bringup(names)
        self.exit_code: int | None = None
        self.t_start = time.monotonic()
        self.clients_ = {n: self.create_client(ChangeState, f"{n}/change_state") for n in names}
        self.state_clients = {n: self.create_client(GetState, f"{n}/get_state") for n in names}
        self.pending: dict = {}  # name -> [transition, future, sent at, state future, polled at]
        self.settled: dict = {}  # name -> (transition, ok) from a transition event
        for n in names:
            self.create_subscription(
                TransitionEvent,
                f"{n}/transition_event",
                lambda msg, n=n: self.on_event(n, msg),
                events_qos(),
            )
        self.timer = self.create_timer(0.05, self.tick)
        if not names:
            self.get_logger().warning("node_names is empty: nothing to manage")
            self.exit_code = 0
        else:
            self.get_logger().info(f"bringing up {', '.join(names)}")

    def fail(self, why: str) -> None:
        self.get_logger().error(f"bring-up failed: {why}; stopping")
        self.exit_code = 1

    def tick(self) -> None:
        if self.exit_code is not None or self.bringup.over:
            return
        now = time.monotonic()
        for name, entry in list(self.pending.items()):
            transition, future, t0 = entry[:3]
            ok, detail, how = self.answer(name, entry, now)
            if ok is not None:
                del self.pending[name]
                self.bringup.result(name, transition, ok, detail)
                if ok:
                    self.get_logger().info(f"{name}: {transition} done in {now - t0:.1f} s{how}")
            elif now - t0 > self.p["transition_timeout"]:
                del self.pending[name]
                self.bringup.result(
                    name, transition, False, f"no answer in {self.p['transition_timeout']:g} s"
                )
        if self.bringup.failure:
            self.fail(self.bringup.failure)
            return
        if self.bringup.done:
            self.get_logger().info(
                f"all {len(self.bringup.names)} managed nodes active"
                f" {now - self.t_start:.1f} s after start"
            )
            return
        for name, transition in self.bringup.requests():
            client = self.clients_[name]
            if not client.service_is_ready():
                if now - self.t_start > self.p["service_timeout"]:
                    self.bringup.result(
                        name,
                        transition,
                        False,
                        f"{client.srv_name} did not appear in {self.p['service_timeout']:g} s",
                    )
                continue
            req = ChangeState.Request()
            req.transition.id = TRANSITION_IDS[transition]
            self.bringup.sent(name, transition)
            self.settled.pop(name, None)
            self.pending[name] = [transition, client.call_async(req), now, None, now]
        if self.bringup.failure:
            self.fail(self.bringup.failure)

    def answer(self, name: str, entry: list, now: float):
        """
        Return (ok, detail, how) for a pending transition; ok is None while it is open.

        The response first; else the node's transition event; else its state from get_state,
        asked every ``state_poll`` seconds.
        """
        transition, future, _, state_future, polled = entry
        if future.done():
            exc = future.exception()
            ok = exc is None and bool(future.result().success)
            detail = f"{type(exc).__name__}: {exc}" if exc else "" if ok else "see its log"
            return ok, detail, ""
        if name in self.settled and self.settled[name][0] == transition:
            ok = self.settled.pop(name)[1]
            return ok, "" if ok else "see its log", " (from its transition event; no response)"
        if state_future is not None and state_future.done():
            entry[3] = None
            if state_future.exception() is None:
                state = state_future.result().current_state.id
                if state == GOAL[transition]:
                    return True, "", " (from get_state; no response)"
        elif now - polled > self.p["state_poll"]:  # first ask, or its answer was lost too
            client = self.state_clients[name]
            if client.service_is_ready():
                entry[3], entry[4] = client.call_async(GetState.Request()), now
        return None, "", ""

    def on_event(self, name: str, msg) -> None:
        """Note how a pending transition ended; fail when a node leaves active after bring-up."""
        if name in self.pending:
            ok = settled(self.pending[name][0], msg.start_state.id, msg.goal_state.id)
            if ok is not None:
                self.settled[name] = (self.pending[name][0], ok)
        if not self.bringup.done or self.exit_code is not None:
            return
        if msg.goal_state.id != State.PRIMARY_STATE_ACTIVE:
            self.fail(f"{name} went from {msg.start_state.label} to {msg.goal_state.label}")


def main(argv=None) -> int:
    def work(stopped) -> int:
        from rclpy.executors import SingleThreadedExecutor

        node = LifecycleManager()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        try:
            while not stopped() and node.exit_code is None:
                executor.spin_once(timeout_sec=0.1)
            return 0 if node.exit_code is None else node.exit_code
        finally:
            executor.shutdown()
            node.destroy_node()

    return run_until_stopped(work, NODE, DESCRIPTION, PARAMS, TOPICS, argv)


if __name__ == "__main__":
    raise SystemExit(main())
