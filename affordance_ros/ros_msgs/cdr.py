"""
A reader of serialized sensor_msgs/PointCloud2 (CDR, as DDS carries it).

It does not build the rclpy message.

Why: ``evidence_fusion`` takes thousands of one-observation messages per
second. rclpy turns each into a Python PointCloud2 (a PointField object per
field, the data copied into an ``array.array``), and the echo on
``/affordances/<name>/accepted`` serializes it again; both cost more than
fusing the observation. A subscription with ``raw=True`` hands over the
serialized bytes instead; :func:`read_pointcloud2` reads the few fields the
readers need from them (the data stay a zero-copy ``memoryview``) and the
bytes can be published again unchanged.

The result, :class:`RawCloud`, has the attributes of a PointCloud2 that the
readers of this package use (``header.stamp.sec``, ``header.frame_id``,
``height``, ``width``, ``fields`` with ``name / offset / datatype / count``,
``is_bigendian``, ``point_step``, ``row_step``, ``data``, ``is_dense``), so
every reader that takes a message takes it; ``raw`` holds the serialized
bytes.

Encoding (OMG CDR, XCDR1 as Fast DDS writes ROS 2 messages): a 4-byte
encapsulation header (``00 01`` = little endian, ``00 00`` = big endian,
two option bytes), then the fields in order, each primitive aligned to its
size counted from the end of that header; a string is a uint32 length
(including the terminating NUL) and the bytes; a sequence a uint32 count and
its elements. Anything that does not fit (a short buffer, an unknown
encapsulation, a length beyond the buffer) raises :class:`CdrError`.
No rclpy import.
"""

from __future__ import annotations

import struct
from typing import NamedTuple


class CdrError(ValueError):
    """Bytes that are not a serialized PointCloud2."""


class Stamp(NamedTuple):
    sec: int
    nanosec: int


class Header(NamedTuple):
    stamp: Stamp
    frame_id: str


class Field(NamedTuple):
    name: str
    offset: int
    datatype: int
    count: int


class RawCloud(NamedTuple):
    header: Header
    height: int
    width: int
    fields: tuple
    is_bigendian: bool
    point_step: int
    row_step: int
    data: memoryview
    is_dense: bool
    raw: bytes


class _Reader:
    __slots__ = ("buf", "pos", "end", "order")

    def __init__(self, buf: memoryview, order: str):
        self.buf, self.pos, self.end, self.order = buf, 4, len(buf), order

    def _take(self, size: int, align: int) -> int:
        pos = self.pos + (-(self.pos - 4) % align)
        if pos + size > self.end:
            raise CdrError(f"serialized PointCloud2 ends at byte {self.end}, needs {pos + size}")
        self.pos = pos + size
        return pos

    def u32(self) -> int:
        return struct.unpack_from(self.order + "I", self.buf, self._take(4, 4))[0]

    def i32(self) -> int:
        return struct.unpack_from(self.order + "i", self.buf, self._take(4, 4))[0]

    def u8(self) -> int:
        return self.buf[self._take(1, 1)]

    def string(self) -> str:
        n = self.u32()
        if n == 0:
            return ""
        start = self._take(n, 1)
        try:
            return bytes(self.buf[start:start + n - 1]).decode("utf-8")
        except UnicodeDecodeError as exc:
            raise CdrError(f"string is not UTF-8: {exc}") from None

    def octets(self) -> memoryview:
        n = self.u32()
        start = self._take(n, 1)
        return self.buf[start:start + n]


#: The middle of recently read messages (height .. row_step), parsed: (alignment, bytes, parsed
#: values).
_BLOCKS: list = []
_MAX_BLOCKS = 8


def read_pointcloud2(raw) -> RawCloud:
    """
    Read the fields of a serialized sensor_msgs/PointCloud2.

    ``raw`` is the ``bytes`` from a ``raw=True`` subscription.

    The part between the frame id and the data (height, width, the field
    list, is_bigendian, point_step, row_step) is the same in every message of
    one stream; its bytes and what they mean are remembered for the last
    few layouts, so a message whose bytes there equal a remembered block is
    read with a comparison instead of parsing the field list again.
    """
    raw = bytes(raw) if not isinstance(raw, bytes) else raw
    buf = memoryview(raw)
    if len(buf) < 4 or buf[0] != 0 or buf[1] not in (0, 1):
        raise CdrError("not CDR-encapsulated data (expected 00 00 or 00 01 first)")
    r = _Reader(buf, "<" if buf[1] == 1 else ">")
    stamp = Stamp(r.i32(), r.u32())
    frame = r.string()
    start = r.pos
    for align, block, parsed in _BLOCKS:
        if align == (start - 4) % 4 + 4 * (r.order == ">") and raw.startswith(block, start):
            r.pos = start + len(block)
            height, width, fields, big, point_step, row_step = parsed
            break
    else:
        height, width = r.u32(), r.u32()
        n_fields = r.u32()
        if (
            n_fields > (r.end - r.pos) // 13
        ):  # each field takes at least 13 bytes: a guard against a bad count
            raise CdrError(f"{n_fields} fields cannot fit in {r.end - r.pos} bytes")
        fields = []
        for _ in range(n_fields):
            name = r.string()
            offset = r.u32()
            datatype = r.u8()
            fields.append(Field(name, offset, datatype, r.u32()))
        fields = tuple(fields)
        big = bool(r.u8())
        point_step, row_step = r.u32(), r.u32()
        r._take(0, 4)  # the data's length is 4-aligned: the block ends before it
        _BLOCKS.insert(
            0,
            (
                (start - 4) % 4 + 4 * (r.order == ">"),
                raw[start:r.pos],
                (height, width, fields, big, point_step, row_step),
            ),
        )
        del _BLOCKS[_MAX_BLOCKS:]
    data = r.octets()
    dense = bool(r.u8())
    return RawCloud(
        Header(stamp, frame), height, width, fields, big, point_step, row_step, data, dense, raw
    )
