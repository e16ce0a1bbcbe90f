"""
rosbag2 bags without rosbag2: MCAP storage, metadata version 9, written and read with rosbags.

- :mod:`.io`: :class:`~.io.BagWriter`, :class:`~.io.BagReader`, message type resolution, errors
- :mod:`.qos`: offered QoS profiles <-> rclpy, the QoS a recorder / player uses
- :mod:`.timing`: the playback schedule (rate, start offset, loop)

The ``bag_recorder`` and ``bag_player`` nodes (``affordance_ros.nodes``) are
thin rclpy layers over these; see docs/bags.md.  Nothing here imports rclpy at
module level.
"""

from .io import (
    BAG_VERSION,
    BagError,
    BagExistsError,
    BagFormatError,
    BagInfo,
    BagNotFoundError,
    BagReader,
    BagWriter,
    CorruptBagError,
    TopicInfo,
    UnknownMessageTypeError,
    bag_info,
    check_types,
    ensure_type,
    import_msg_class,
    mcap_summary,
    read_messages,
    type_hash,
    typestore,
)
from .qos import EndpointQos, playback_qos, recording_qos
from .timing import Schedule

__all__ = [
    "BAG_VERSION",
    "BagError",
    "BagExistsError",
    "BagFormatError",
    "BagInfo",
    "BagNotFoundError",
    "BagReader",
    "BagWriter",
    "CorruptBagError",
    "EndpointQos",
    "Schedule",
    "TopicInfo",
    "UnknownMessageTypeError",
    "bag_info",
    "check_types",
    "ensure_type",
    "import_msg_class",
    "mcap_summary",
    "playback_qos",
    "read_messages",
    "recording_qos",
    "type_hash",
    "typestore",
]
