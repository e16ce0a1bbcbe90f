"""
Lifecycle-managed nodes: configure loads, activate connects, failures are failed transitions.

The extractor, the evaluator, the fusion node and the executor are ``rclpy.lifecycle`` nodes with
the standard states (unconfigured, inactive, active, finalized) and the standard services
(``<node>/change_state``, ``<node>/get_state``, ...):

* configure: read the parameters, load models, open files (hierarchy, warm-up, journal);
* activate: create the publishers, subscriptions and timers (the node is live);
* deactivate: destroy what activate created (the node keeps its state and can be activated again);
* cleanup: drop what configure loaded.

An exception in a transition is logged and makes the transition fail; the node stays in the state
it was in. With ``autostart`` (the default) a node configures and activates itself at start, so
``ros2 run affordance_ros belief_evaluator`` works alone. ``run_graph`` and the launch file start
the managed nodes with ``autostart: false`` and bring them up in order with
``lifecycle_manager``.
"""

from __future__ import annotations

import time

from rclpy.lifecycle import LifecycleNode, TransitionCallbackReturn

from .common import Param, declare

AUTOSTART = Param(
    "autostart",
    True,
    "configure and activate at start; false: wait for lifecycle transitions (run_graph, launch)",
    read_only=True,
)


class ManagedNode(LifecycleNode):
    """
    Base of the lifecycle-managed nodes.

    Subclasses declare their parameters through ``params`` and implement :meth:`configure`
    and :meth:`activate` (optionally :meth:`deactivate` and :meth:`cleanup`). Everything
    :meth:`activate` creates on the node (publishers, subscriptions, timers, services,
    clients) is destroyed on deactivate, so a node can be deactivated and activated again.
    """

    def __init__(self, name: str, params, **kwargs):
        super().__init__(name, **kwargs)
        self.params_spec = list(params)
        if AUTOSTART.name not in {p.name for p in self.params_spec}:
            self.params_spec.append(AUTOSTART)
        declare(self, self.params_spec)
        self.p: dict = {}
        self._live: list = []

    # -- what a node implements ----------------------------------------------------------------
    def configure(self) -> None:
        """Read parameters and load what the node needs; raise to fail the transition."""

    def activate(self) -> None:
        """Create the node's publishers, subscriptions and timers; raise to fail."""

    def deactivate(self) -> None:
        """Stop work before the entities of :meth:`activate` are destroyed."""

    def cleanup(self) -> None:
        """Drop what :meth:`configure` loaded."""

    # -- the lifecycle callbacks ---------------------------------------------------------------
    def read_parameters(self) -> dict:
        """Return the current values of the node's declared parameters."""
        return {p.name: self.get_parameter(p.name).value for p in self.params_spec}

    @property
    def autostart(self) -> bool:
        return bool(self.get_parameter(AUTOSTART.name).value)

    def _entities(self) -> list:
        return [
            *self.publishers,
            *self.subscriptions,
            *self.timers,
            *self.services,
            *self.clients,
        ]

    def _destroy(self, entities) -> None:
        for e in entities:
            for destroy in (
                self.destroy_publisher,
                self.destroy_subscription,
                self.destroy_timer,
                self.destroy_service,
                self.destroy_client,
            ):
                try:
                    if destroy(e):
                        break
                except (TypeError, AttributeError):
                    continue

    def _run(self, what: str, fn) -> TransitionCallbackReturn:
        t0 = time.perf_counter()
        try:
            fn()
        except (Exception, SystemExit) as exc:  # a failed transition is reported, never raised
            self.get_logger().error(f"{what} failed: {type(exc).__name__}: {exc}")
            return TransitionCallbackReturn.FAILURE
        self.get_logger().info(f"{what}: done in {1e3 * (time.perf_counter() - t0):.0f} ms")
        return TransitionCallbackReturn.SUCCESS

    def on_configure(self, state) -> TransitionCallbackReturn:
        def configure():
            self.p = self.read_parameters()
            self.configure()

        return self._run("configure", configure)

    def on_activate(self, state) -> TransitionCallbackReturn:
        before = {id(e) for e in self._entities()}
        result = self._run("activate", self.activate)
        created = [e for e in self._entities() if id(e) not in before]
        if result == TransitionCallbackReturn.SUCCESS:
            self._live = created
        else:
            self._destroy(created)
        return result

    def on_deactivate(self, state) -> TransitionCallbackReturn:
        result = self._run("deactivate", self.deactivate)
        self._destroy(self._live)
        self._live = []
        return result

    def on_cleanup(self, state) -> TransitionCallbackReturn:
        return self._run("cleanup", self.cleanup)

    def on_shutdown(self, state) -> TransitionCallbackReturn:
        if self._live:
            self._run("deactivate", self.deactivate)
            self._destroy(self._live)
            self._live = []
        self._run("cleanup", self.cleanup)
        return TransitionCallbackReturn.SUCCESS

    def start(self) -> bool:
        """
        Configure and activate now when ``autostart`` is set (a node started by hand).

        Return False when a transition failed (the node logged why); True otherwise, also when
        the node waits for a lifecycle manager.
        """
        if not self.autostart:
            self.get_logger().info("unconfigured: waiting for configure (autostart is false)")
            return True
        ok = TransitionCallbackReturn.SUCCESS
        return self.trigger_configure() == ok and self.trigger_activate() == ok
