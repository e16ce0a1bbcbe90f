"""
Sending observations over the acknowledged path (``/affordances/observe``) until confirmed.

Used by validation_executor (and usable by a pilot's node): :meth:`send`
queues an observation message under a fresh request id; the sender calls the
service, one request at a time, and retries the same request (same id, so the
fusion node never fuses it twice) until the answer says accepted. A
rejection is final (the reason is logged): the same data would be rejected
again. Layout of the request: ``msg_defs/observe_service.yaml``.
"""

from __future__ import annotations

import time
import uuid
from collections import deque


class AcknowledgedSender:
    def __init__(
        self,
        node,
        affordance: str,
        *,
        service: str | None = None,
        retry_period: float = 1.0,
        timeout: float = 5.0,
    ):
        from rcl_interfaces.srv import SetParameters
        from rclpy.clock import Clock, ClockType

        from ..ros_msgs.observe import SERVICE

        self.node = node
        self.affordance = affordance
        self.timeout = float(timeout)
        self.client = node.create_client(SetParameters, service or SERVICE)
        self.queue: deque = deque()  # (request id, message, attempts)
        self.inflight = None  # (future, sent at)
        self.confirmed = 0
        self.rejected: list[str] = []
        self._prefix = f"{node.get_name()}-{uuid.uuid4().hex[:12]}"
        self._count = 0
        self._warned = False
        # steady clock: a simulated clock that stops must not stop the retries
        node.create_timer(retry_period, self._tick, clock=Clock(clock_type=ClockType.STEADY_TIME))

    @property
    def unconfirmed(self) -> int:
        return len(self.queue)

    def send(self, msg) -> str:
        """Queue one observation message (msg_defs/observation.yaml); returns its request id."""
        self._count += 1
        rid = f"{self._prefix}-{self._count}"
        self.queue.append([rid, msg, 0])
        self._try()
        return rid

    def _try(self) -> None:
        from ..ros_msgs.observe import make_request

        if self.inflight is not None or not self.queue:
            return
        if not self.client.service_is_ready():
            if not self._warned:
                self.node.get_logger().warning(
                    f"{self.client.srv_name} not available yet; "
                    f"{len(self.queue)} observation message(s) wait for it"
                )
                self._warned = True
            return
        item = self.queue[0]
        item[2] += 1
        future = self.client.call_async(make_request([(self.affordance, item[0], item[1])]))
        self.inflight = (future, time.monotonic())
        future.add_done_callback(lambda f, rid=item[0]: self._done(f, rid))

    def _done(self, future, rid: str) -> None:
        if self.inflight is None or self.inflight[0] is not future or future.cancelled():
            return
        self.inflight = None
        try:
            result = future.result().results[0]
        except Exception as exc:  # no answer or a malformed one: try again later
            self.node.get_logger().warning(
                f"observation {rid}: no usable answer ({exc}); retrying"
            )
            return
        self.queue.popleft()
        if result.successful:
            self.confirmed += 1
            self.node.get_logger().info(f"observation {rid} confirmed: {result.reason}")
        else:
            self.rejected.append(result.reason)
            self.node.get_logger().error(
                f"observation {rid} rejected, not sent again: {result.reason}"
            )
        self._try()

    def _tick(self) -> None:
        if self.inflight is not None and time.monotonic() - self.inflight[1] > self.timeout:
            future, _ = self.inflight
            self.inflight = None
            self.client.remove_pending_request(future)
            future.cancel()
            self.node.get_logger().warning(
                f"observation {self.queue[0][0]}: no answer within {self.timeout:g} s; "
                f"retrying (attempt {self.queue[0][2] + 1})"
            )
        if self.inflight is None and self.queue:
            self._warned = self._warned and not self.client.service_is_ready()
            self._try()
