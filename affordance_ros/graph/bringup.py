"""
The order in which a lifecycle manager brings managed nodes up (no ROS here).

Every node is configured first, all at once: configuring is where nodes load models and warm up,
which takes seconds and does not depend on the other nodes. Then the nodes are activated one at
a time, in the order given (upstream first: extractor, evaluator, fusion, executor), so a node's
subscriptions are live before the node downstream starts to publish to it. The first failed or
timed-out transition stops the bring-up; the manager reports it and the graph stops.
"""

from __future__ import annotations

from dataclasses import dataclass, field

CONFIGURE, ACTIVATE = "configure", "activate"

# The executables whose node is lifecycle-managed (test/test_lifecycle.py checks both directions).
MANAGED_EXECUTABLES = (
    "primitive_extractor",
    "belief_evaluator",
    "evidence_fusion",
    "validation_executor",
)
MANAGER = "lifecycle_manager"


@dataclass
class Bringup:
    """
    Bring-up state of an ordered list of managed nodes.

    Call :meth:`requests` for the transitions to send now, :meth:`sent` when one is sent and
    :meth:`result` with its outcome; :attr:`failure` is set by the first failure.
    """

    names: list[str]
    state: dict = field(default_factory=dict)  # name -> unconfigured/configuring/inactive/...
    failure: str | None = None

    def __post_init__(self):
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"node names repeat: {self.names}")
        for n in self.names:
            self.state.setdefault(n, "unconfigured")

    @property
    def done(self) -> bool:
        """Return True when every node is active."""
        return self.failure is None and all(s == "active" for s in self.state.values())

    @property
    def over(self) -> bool:
        """Return True when nothing more will be sent (all active, or a failure)."""
        return self.done or self.failure is not None

    def requests(self) -> list[tuple[str, str]]:
        """Return the transitions (name, configure|activate) that may be sent now."""
        if self.over:
            return []
        out = [(n, CONFIGURE) for n in self.names if self.state[n] == "unconfigured"]
        if any(s in ("unconfigured", "configuring") for s in self.state.values()):
            return out
        for n in self.names:
            s = self.state[n]
            if s == "activating":
                return []
            if s == "inactive":
                return [(n, ACTIVATE)]
        return []

    def sent(self, name: str, transition: str) -> None:
        """Record that ``transition`` was sent to ``name``."""
        want = {CONFIGURE: "unconfigured", ACTIVATE: "inactive"}[transition]
        if self.state[name] != want:
            raise ValueError(f"{transition} sent to {name} in state {self.state[name]}")
        self.state[name] = {CONFIGURE: "configuring", ACTIVATE: "activating"}[transition]

    def result(self, name: str, transition: str, ok: bool, detail: str = "") -> None:
        """Record the outcome of a transition of ``name``."""
        if ok:
            self.state[name] = {CONFIGURE: "inactive", ACTIVATE: "active"}[transition]
            return
        self.state[name] = "failed"
        if self.failure is None:
            why = f": {detail}" if detail else ""
            self.failure = f"{name} failed to {transition}{why}"
