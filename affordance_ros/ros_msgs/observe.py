"""
The acknowledged observation path: observations inside rcl_interfaces/srv/SetParameters.

Layout (``msg_defs/observe_service.yaml``): every ``Parameter`` of the request
is one observation message. Its ``name`` is ``<affordance>/<request id>``, its
value a ``PARAMETER_BYTE_ARRAY`` holding the CDR-serialized
sensor_msgs/PointCloud2 in the layout of ``msg_defs/observation.yaml`` (the
same message that would go on ``/affordances/<affordance>/observation``). The
response has one ``SetParametersResult`` per parameter, in order:
``successful`` true once the observations are in the journal (accepted),
false with the reason otherwise (rejected). The request id makes retries
safe: a parameter whose id was accepted before is answered successful again
and not fused a second time.

No rclpy import at module level (the message classes are imported lazily).
"""

from __future__ import annotations

from typing import NamedTuple

from . import graph
from .belief_grid import GridMessageError

SERVICE = graph.service("observe")
LAYOUT = "affordance_ros/observe_service"
VERSION = 1
BYTE_ARRAY = 5  # rcl_interfaces/msg/ParameterType.PARAMETER_BYTE_ARRAY


class Entry(NamedTuple):
    affordance: str
    request_id: str
    msg: object  # sensor_msgs/msg/PointCloud2


def make_request(entries):
    """Return a SetParameters request from ``(affordance, request_id, PointCloud2)`` triples."""
    from rcl_interfaces.msg import Parameter, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from rclpy.serialization import serialize_message

    req = SetParameters.Request()
    for affordance, request_id, msg in entries:
        if not affordance or "/" in affordance or not request_id:
            raise GridMessageError(
                f"observe: bad affordance {affordance!r} or request id {request_id!r}"
            )
        value = ParameterValue(type=BYTE_ARRAY)
        value.byte_array_value = serialize_message(msg)
        req.parameters.append(Parameter(name=f"{affordance}/{request_id}", value=value))
    return req


def parse_parameter(param) -> Entry:
    """One request parameter -> :class:`Entry`; :class:`GridMessageError` says what is wrong."""
    from rclpy.serialization import deserialize_message
    from sensor_msgs.msg import PointCloud2

    affordance, sep, request_id = str(param.name).partition("/")
    if not sep or not affordance or not request_id:
        raise GridMessageError(
            f"observe: parameter name {param.name!r} is not '<affordance>/<request id>'"
        )
    if param.value.type != BYTE_ARRAY:
        raise GridMessageError(
            f"observe: {param.name}: value type {param.value.type} is not PARAMETER_BYTE_ARRAY "
            f"({BYTE_ARRAY}, a serialized sensor_msgs/PointCloud2)"
        )
    data = param.value.byte_array_value
    raw = data if isinstance(data, (bytes, bytearray)) else b"".join(data)
    try:
        msg = deserialize_message(raw, PointCloud2)
    except Exception as exc:  # rclpy raises several kinds for malformed CDR
        raise GridMessageError(
            f"observe: {param.name}: not a serialized sensor_msgs/PointCloud2 ({exc})"
        ) from None
    return Entry(affordance, request_id, msg)
