"""
lifecycle_manager: bring the managed nodes of a graph up in order and watch them.

It configures every node of ``node_names`` at once, then activates them one at a time in the
given order (:mod:`affordance_ros.graph.bringup`), through each node's standard
``<node>/change_state`` service. A failed or timed-out transition is logged with the node's name
and the manager exits 1, which stops the graph in ``run_graph`` (and the launch file). Once every
node is active it stays up and exits 1 if a node leaves the active state on its own.
"""

from __future__ import annotations

import time

from lifecycle_msgs.msg import State, Transition, TransitionEvent
from lifecycle_msgs.srv import ChangeState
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
]
TOPICS = [
    "client <node>/change_state (lifecycle_msgs/ChangeState) of every managed node",
    "sub <node>/transition_event (lifecycle_msgs/TransitionEvent) of every managed node",
]
TRANSITION_IDS = {
    CONFIGURE: Transition.TRANSITION_CONFIGURE,
    ACTIVATE: Transition.TRANSITION_ACTIVATE,
}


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
        self.pending: dict = {}  # name -> (transition, future, sent at)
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
        for name, (transition, future, t0) in list(self.pending.items()):
            if future.done():
                del self.pending[name]
                exc = future.exception()
                ok = exc is None and bool(future.result().success)
                detail = f"{type(exc).__name__}: {exc}" if exc else "" if ok else "see its log"
                self.bringup.result(name, transition, ok, detail)
                if ok:
                    self.get_logger().info(f"{name}: {transition} done in {now - t0:.1f} s")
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
            self.pending[name] = (transition, client.call_async(req), now)
        if self.bringup.failure:
            self.fail(self.bringup.failure)

    def on_event(self, name: str, msg) -> None:
        """Fail when a node leaves the active state after the bring-up."""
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
