"""
Test helpers for the pilot console.

A minimal protobuf reader and a Foxglove WebSocket protocol client.

Independent of foxglove-sdk on purpose: what the tests decode is what a
Foxglove or Lichtblick app receives on the wire.
"""

from __future__ import annotations

import json
import struct
import time

import numpy as np

# foxglove.PointCloud / PackedElementField field numbers (foxglove/schemas PointCloud.proto)
PC_FRAME, PC_STRIDE, PC_FIELDS, PC_DATA = 2, 4, 5, 6
PEF_NAME, PEF_OFFSET, PEF_TYPE = 1, 2, 3
NUMERIC = {
    1: "u1",
    2: "i1",
    3: "u2",
    4: "i2",
    5: "u4",
    6: "i4",
    7: "f4",
    8: "f8",
}  # NumericType enum


def _varint(buf: bytes, i: int) -> tuple[int, int]:
    shift = result = 0
    while True:
        b = buf[i]
        i += 1
        result |= (b & 0x7F) << shift
        if not b & 0x80:
            return result, i
        shift += 7


def protobuf_fields(buf: bytes) -> dict[int, list]:
    """{field number: [values]}; length-delimited values as bytes, varints and fixed32 as int."""
    out: dict[int, list] = {}
    i = 0
    while i < len(buf):
        key, i = _varint(buf, i)
        num, wire = key >> 3, key & 7
        if wire == 0:
            v, i = _varint(buf, i)
        elif wire == 1:
            v = buf[i:i + 8]
            i += 8
        elif wire == 2:
            n, i = _varint(buf, i)
            v = bytes(buf[i:i + n])
            i += n
        elif wire == 5:  # fixed32 (point_stride, offset)
            v = int.from_bytes(buf[i:i + 4], "little")
            i += 4
        else:
            raise ValueError(f"wire type {wire}")
        out.setdefault(num, []).append(v)
    return out


def decode_point_cloud(buf: bytes) -> tuple[str, np.ndarray]:
    """(frame_id, structured array) of an encoded foxglove.PointCloud."""
    f = protobuf_fields(buf)
    stride = f[PC_STRIDE][0]
    names, formats, offsets = [], [], []
    for raw in f.get(PC_FIELDS, []):
        pf = protobuf_fields(raw)
        names.append(pf[PEF_NAME][0].decode())
        offsets.append(pf.get(PEF_OFFSET, [0])[0])
        formats.append("<" + NUMERIC[pf[PEF_TYPE][0]])
    dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": stride})
    data = f.get(PC_DATA, [b""])[0]
    return f.get(PC_FRAME, [b""])[0].decode(), np.frombuffer(data, dtype=dtype)


class FoxgloveClient:
    """A synchronous client of the Foxglove WebSocket protocol (the subset the tests use)."""

    SUBPROTOCOLS = ["foxglove.sdk.v1", "foxglove.websocket.v1"]

    def __init__(self, url: str, timeout: float = 10.0):
        from websockets.sync.client import connect

        self.ws = connect(
            url,
            subprotocols=self.SUBPROTOCOLS,
            max_size=None,
            open_timeout=timeout,
            compression=None,
        )
        self.channels: dict[str, dict] = {}  # topic -> advertised channel
        self.sub_topic: dict[int, str] = {}  # subscription id -> topic
        self.messages: dict[str, list] = {}  # topic -> [payload bytes]
        self.statuses: list[dict] = []
        self.server_info: dict | None = None
        self._next_sub = 1
        self._next_chan = 1

    def pump(self, timeout: float = 0.1) -> None:
        try:
            m = self.ws.recv(timeout=timeout)
        except TimeoutError:
            return
        if isinstance(m, str):
            msg = json.loads(m)
            op = msg.get("op")
            if op == "serverInfo":
                self.server_info = msg
            elif op == "advertise":
                for ch in msg["channels"]:
                    self.channels[ch["topic"]] = ch
            elif op == "status":
                self.statuses.append(msg)
        elif m[0] == 1:  # message data: opcode, subscription id u32, log time u64, payload
            (sub_id,) = struct.unpack_from("<I", m, 1)
            topic = self.sub_topic.get(sub_id)
            if topic is not None:
                self.messages.setdefault(topic, []).append(bytes(m[13:]))

    def wait(self, condition, timeout: float = 20.0, what: str = "condition"):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            value = condition()
            if value:
                return value
            self.pump(0.05)
        raise TimeoutError(f"timed out after {timeout:.0f} s waiting for {what}")

    def subscribe(self, topic: str, timeout: float = 20.0) -> None:
        ch = self.wait(lambda: self.channels.get(topic), timeout, f"advertisement of {topic}")
        sid = self._next_sub
        self._next_sub += 1
        self.sub_topic[sid] = topic
        self.ws.send(
            json.dumps({"op": "subscribe", "subscriptions": [{"id": sid, "channelId": ch["id"]}]})
        )

    def advertise(self, topic: str, schema_name: str, encoding: str = "json") -> int:
        cid = self._next_chan
        self._next_chan += 1
        self.ws.send(
            json.dumps({
                "op": "advertise",
                "channels": [
                    {"id": cid, "topic": topic, "encoding": encoding, "schemaName": schema_name}
                ],
            })
        )
        return cid

    def publish(self, channel_id: int, payload: bytes) -> None:
        self.ws.send(struct.pack("<BI", 1, channel_id) + payload)

    def close(self) -> None:
        self.ws.close()
