"""
Helpers for tests over real DDS: node processes and an in-test rclpy client.

Every test session runs in its own ROS_DOMAIN_ID (from domain_coordinator) with
discovery restricted to this host, so parallel runs do not see each other.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def param_args(params: dict) -> list[str]:
    out = []
    for k, v in params.items():
        if isinstance(v, bool):
            v = "true" if v else "false"
        elif isinstance(v, (list, tuple)):
            v = "[" + ",".join(f"'{x}'" if isinstance(x, str) else str(x) for x in v) + "]"
        elif isinstance(v, str) and v == "":
            v = "''"
        out += ["-p", f"{k}:={v}"]
    return out


class NodeProcess:
    """A node started as its own process (``python -m affordance_ros.nodes.<module>``)."""

    def __init__(
        self, module: str, params: dict | None = None, log_dir: Path | None = None, extra_args=()
    ):
        self.module = module
        self.log_path = (
            Path(log_dir or "/tmp") / f"{module}.{os.getpid()}.{time.monotonic_ns()}.log"
        )
        self.log = open(self.log_path, "w")
        cmd = [
            sys.executable,
            "-m",
            f"affordance_ros.nodes.{module}",
            "--ros-args",
            *param_args(params or {}),
            *extra_args,
        ]
        env = dict(os.environ, PYTHONUNBUFFERED="1", RCUTILS_COLORIZED_OUTPUT="0")
        env["PYTHONPATH"] = str(REPO) + os.pathsep + env.get("PYTHONPATH", "")
        self.proc = subprocess.Popen(
            cmd, stdout=self.log, stderr=subprocess.STDOUT, env=env, cwd=REPO
        )

    def output(self) -> str:
        self.log.flush()
        return self.log_path.read_text()

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self, timeout: float = 15.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        self.log.close()
        return self.proc.returncode

    def kill9(self) -> None:
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait()
        self.log.close()


class Client:
    """An rclpy node with its own context for publishing, subscribing and waiting."""

    def __init__(self, name: str = "test_client"):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received: dict[str, list] = {}
        self.spin_hook = (
            None  # called before every spin of spin_until / spin_for (e.g. re-send a message)
        )

    def subscribe(self, msg_type, topic: str, qos, raw: bool = False):
        # kept under the name as given (a test may replace that list) and, for a relative name,
        # also under the fully qualified one (it resolves in this node's namespace) as long as the
        # list is not replaced
        self.received.setdefault(topic, [])
        full = self.node.resolve_topic_name(topic)
        if full != topic:
            self.received[full] = self.received[topic]
        return self.node.create_subscription(
            msg_type, topic, lambda m: self.received[topic].append(m), qos, raw=raw
        )

    def publisher(self, msg_type, topic: str, qos):
        return self.node.create_publisher(msg_type, topic, qos)

    def spin_until(self, condition, timeout: float = 30.0, what: str = "condition") -> None:
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            if self.spin_hook is not None:
                self.spin_hook()
            self.executor.spin_once(timeout_sec=0.05)
            if condition():
                return
        raise TimeoutError(f"timed out after {timeout:.0f} s waiting for {what}")

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.05)

    def wait_for_subscribers(self, pub, count: int = 1, timeout: float = 30.0) -> None:
        self.spin_until(
            lambda: pub.get_subscription_count() >= count,
            timeout,
            f"subscribers on {pub.topic_name}",
        )

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.shutdown(context=self.context)
