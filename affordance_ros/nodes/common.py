"""
What every affordance_ros node shares: parameter declaration, QoS profiles, the main loop.

Parameters are declared from a list of :class:`Param` (name, default,
description, optional range) with ROS parameter descriptors, so ``ros2 param
describe`` shows them, and each node has a ROS 2 parameter file
``config/<node>.yaml`` with the same defaults (a test keeps the two equal).
"""

from __future__ import annotations

import re
import signal
import sys
import threading
import time
from dataclasses import dataclass
from typing import Callable, Sequence

from ..paths import config_path, load_yaml
from ..ros_msgs import stamps
from ..ros_msgs import graph


@dataclass(frozen=True)
class Param:
    name: str
    default: object
    description: str
    range: tuple | None = None  # (min, max) for numbers
    read_only: bool = False

    @property
    def type_name(self) -> str:
        return type(self.default).__name__


def declare(node, params: Sequence[Param]) -> dict:
    """Declare parameters with descriptors on an rclpy node; return {name: value}."""
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    values = {}
    for p in params:
        desc = ParameterDescriptor(description=p.description, read_only=p.read_only)
        if p.range is not None and isinstance(p.default, bool) is False:
            if isinstance(p.default, float):
                desc.floating_point_range = [
                    FloatingPointRange(
                        from_value=float(p.range[0]), to_value=float(p.range[1]), step=0.0
                    )
                ]
            elif isinstance(p.default, int):
                desc.integer_range = [
                    IntegerRange(from_value=int(p.range[0]), to_value=int(p.range[1]), step=0)
                ]
        values[p.name] = node.declare_parameter(p.name, p.default, desc).value
    return values


def defaults_file(node_name: str) -> dict:
    """Return the ``ros__parameters`` of ``config/<node_name>.yaml``."""
    data = load_yaml(config_path(f"{node_name}.yaml"))
    try:
        return dict(data[node_name]["ros__parameters"])
    except (KeyError, TypeError):
        raise ValueError(
            f"config/{node_name}.yaml: expected {node_name}: {{ros__parameters: ...}}"
        ) from None


# --- QoS -----------------------------------------------------------------------------------


def stamp_seconds(stamp) -> float:
    """Return a builtin_interfaces Time or Duration (``sec``, ``nanosec``) in seconds."""
    return stamps.seconds(stamp)


def latched_qos(depth: int = 1):
    """
    Reliable + transient-local.

    Late subscribers get the last state at once (belief grids, primitives).
    """
    return graph.qos("latched", depth)


def latest_qos():
    """
    Reliable, volatile, depth 1: only the newest message matters (camera clouds).

    no queue builds up.
    """
    return graph.qos("latest")


def observations_qos():
    """
    Reliable, volatile, KEEP_ALL.

    The no-loss contract of the observation topics (README, msg_defs).

    KEEP_ALL on both ends means neither the publisher's history nor the
    subscription's queue ever overwrites a sample: a reliable writer keeps
    every sample until the reader acknowledged it, and a reader that falls
    behind holds the writer back (``publish`` blocks) instead of losing
    evidence. A KEEP_LAST publisher still matches, but its own history can
    drop samples in a burst: publishers of evidence use this profile.
    """
    return graph.qos("observations")


def events_qos(depth: int = 100):
    """Reliable, volatile, deep queue: every message counts (observations, commands)."""
    return graph.qos("events", depth)


class OnDemandPublisher:
    """
    A latched publisher of large display messages, published only while somebody subscribes.

    The version-1 belief grids (every pose, float64 masses) are what RViz and
    the pilot's tools display, but 10x the bytes of the compact layout: they
    are built and sent only when the topic has subscribers. :meth:`offer`
    gives the builder of the current message (sent at once if subscribed);
    :meth:`poll` (a node timer) sends it when a subscriber appeared since.
    """

    def __init__(self, node, msg_type, topic: str, qos):
        self.pub = node.create_publisher(msg_type, topic, qos)
        self.build = None
        self.dirty = False
        self.sent = 0

    def offer(self, build) -> bool:
        self.build, self.dirty = build, True
        return self.poll()

    def poll(self) -> bool:
        if not self.dirty or self.build is None or self.pub.get_subscription_count() == 0:
            return False
        self.pub.publish(self.build())
        self.dirty = False
        self.sent += 1
        return True


# --- main ------------------------------------------------------------------------------------


def use_dds_profile(environ=None) -> str | None:
    """
    Point Fast DDS at ``config/fastdds.xml`` (large shared-memory segment, 50 ms heartbeats).

    Only when the RMW is Fast DDS (the default) and the user has not chosen a
    profile file (``FASTRTPS_DEFAULT_PROFILES_FILE``); must run before
    ``rclpy.init``. Returns the file used, or None. Why: docs/graph.md.
    """
    import os

    env = os.environ if environ is None else environ
    if env.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp") != "rmw_fastrtps_cpp" or env.get(
        "FASTRTPS_DEFAULT_PROFILES_FILE"
    ):
        return None
    path = config_path("fastdds.xml")
    if not path.is_file():
        return None
    env["FASTRTPS_DEFAULT_PROFILES_FILE"] = str(path)
    return str(path)


def usage(
    executable: str, description: str, params: Sequence[Param], topics: Sequence[str] = ()
) -> str:
    lines = [
        (
            f"usage: ros2 run affordance_ros {executable} [--ros-args [-p NAME:=VALUE]... "
            f"[--params-file config/{executable}.yaml] [-r FROM:=TO]...]"
        ),
        "",
        description,
        "",
    ]
    if topics:
        lines += ["topics:"] + [f"  {t}" for t in topics] + [""]
    lines.append("parameters (defaults in config/%s.yaml):" % executable)
    for p in params:
        rng = f" [{p.range[0]}, {p.range[1]}]" if p.range else ""
        lines.append(f"  {p.name} ({p.type_name}, default {p.default!r}{rng}): {p.description}")
    lines.append("  use_sim_time (bool, default False): take time from /clock")
    return "\n".join(lines)


def print_help_if_asked(
    argv, executable: str, description: str, params: Sequence[Param], topics: Sequence[str] = ()
) -> bool:
    """Print the usage and return True when ``-h`` / ``--help`` is among the non-ROS arguments."""
    user_args = argv[1:argv.index("--ros-args")] if "--ros-args" in argv else argv[1:]
    if "-h" in user_args or "--help" in user_args:
        print(usage(executable, description, params, topics))
        return True
    return False


def load_hierarchy(node_name: str, hierarchy_file: str, affordances: Sequence[str]):
    """
    Return the hierarchy of a node's parameters and the affordances it handles.

    The affordances are the closure of the chosen ones. Unknown affordance names stop the node with
    a one-line message.
    """
    from ..affordances.hierarchy import Hierarchy

    hierarchy = Hierarchy.from_yaml(hierarchy_file or None)
    wanted = {n for n in affordances if n}
    unknown = wanted - set(hierarchy.order)
    if unknown:
        raise SystemExit(
            f"{node_name}: unknown affordances {sorted(unknown)} (known:"
            f" {', '.join(hierarchy.order)})"
        )
    return hierarchy, wanted


def run(
    make_node: Callable,
    executable: str,
    description: str,
    params: Sequence[Param],
    topics: Sequence[str] = (),
    argv=None,
) -> int:
    """
    Start a node: ``--help`` prints usage; SIGINT / SIGTERM shut it down cleanly (exit 0).

    The signals only set a flag; the node is spun one callback at a time until
    the flag is set, then destroyed before the context shuts down. (rclpy's own
    SIGINT handler shuts the context down under a running ``take_message``,
    which raised "Unable to convert call argument" and exited 1.) A lifecycle node
    (:class:`.lifecycle.ManagedNode`) configures and activates itself first when its
    ``autostart`` is set, and the process exits 1 if that fails.
    """
    argv = list(sys.argv if argv is None else argv)
    if print_help_if_asked(argv, executable, description, params, topics):
        return 0
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    stop = {"signal": None}
    use_dds_profile()

    def on_signal(signum, frame):
        stop["signal"] = signum

    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    node = executor = None
    try:
        node = make_node()
        # a lifecycle node with autostart configures and activates here; a failure exits 1
        if callable(getattr(node, "start", None)) and not node.start():
            return 1
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while stop["signal"] is None and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except ExternalShutdownException:
        pass
    finally:
        if executor is not None:
            executor.shutdown()
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
        for s, h in old.items():
            signal.signal(s, h)
    return 0


def run_until_stopped(
    work: Callable,
    executable: str,
    description: str,
    params: Sequence[Param],
    topics: Sequence[str] = (),
    argv=None,
    errors: tuple = (),
) -> int:
    """
    Start a node whose ``work(stopped)`` polls ``stopped()`` instead of being interrupted.

    For nodes that must finish what they are doing (a bag write, a publish):
    SIGINT / SIGTERM only set a flag, rclpy's own handlers are off, and the old
    handlers come back afterwards. ``work`` returns the exit code; an exception
    of ``errors`` prints one line and exits 1.
    """
    argv = list(sys.argv if argv is None else argv)
    if print_help_if_asked(argv, executable, description, params, topics):
        return 0
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    stop = {"signal": None}

    def on_signal(signum, frame):
        stop["signal"] = signum

    use_dds_profile()
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        return work(lambda: stop["signal"] is not None or not rclpy.ok())
    except errors as exc:
        print(f"{executable}: error: {exc}", file=sys.stderr)
        return 1
    finally:
        rclpy.try_shutdown()
        for s, h in old.items():
            signal.signal(s, h)


def release_free_memory() -> bool:
    """
    Return the C heap's freed memory to the OS (glibc ``malloc_trim``); False where unavailable.

    Rebuilding the joint beliefs of a new view allocates and frees hundreds of
    MB of temporaries; glibc keeps much of that freed heap mapped, so the
    resident size of a long-running node would stay ~10% above its live state
    (measured: 1060 MB resident for 887 MB of live arrays with 8 x 10^6-pose
    grids). Called after such rebuilds, not per observation.
    """
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("c")
    try:
        trim = ctypes.CDLL(name).malloc_trim if name else None
    except (OSError, AttributeError):
        trim = None
    if trim is None:
        return False
    trim.argtypes, trim.restype = [ctypes.c_size_t], ctypes.c_int
    trim(0)
    return True


_NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?(?![\w.])")


class RateLimiter:
    """
    Log a message at most once per ``period`` per message kind; count the suppressed repeats.

    The kind is the text with its numbers masked (``nan`` and ``inf`` are kept: a NaN target and an
    out-of-range target are different problems), so a controller streaming slightly different
    out-of-limit targets logs one line per period, not one per message.
    """

    def __init__(self, period: float, max_keys: int = 2000):
        self.period = float(period)
        self.max_keys = max_keys
        self.state: dict = {}
        self.suppressed_total = 0
        self.lock = threading.Lock()

    def filter(self, key_text: str, now: float | None = None) -> tuple[bool, int]:
        """(log it?, repeats suppressed since it was last logged)."""
        now = time.monotonic() if now is None else now
        key = _NUMBER.sub("#", key_text)
        with self.lock:
            last, n = self.state.get(key, (None, 0))
            if last is None or now - last >= self.period:
                if len(self.state) >= self.max_keys:
                    self.state.clear()
                self.state[key] = (now, 0)
                return True, n
            self.state[key] = (last, n + 1)
            self.suppressed_total += 1
            return False, n
