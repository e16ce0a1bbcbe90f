"""
Compact belief grids <-> sensor_msgs/PointCloud2.

The layout is version 2, ``msg_defs/compact_grid.yaml``. The scene's pose grid travels once
(latched), each affordance's grid is a list of runs over it, masses are two float32 per row and
updates carry only changed rows. :class:`SceneGrids` assembles belief grids from these pieces;
:class:`BeliefTracker` keeps one affordance's grid current from the latched full masses and the
update stream. No rclpy import at module level.
"""

from __future__ import annotations

import hashlib
import struct
from functools import lru_cache
from typing import NamedTuple

import numpy as np

from ..core.belief import BeliefGrid, PoseGrid
from ..core.errors import BeliefError
from ..paths import load_yaml, msg_def_path
from . import stamps
from .belief_grid import GridMessageError
from .pointcloud import _point_field_msgs, packed_fields, structured_dtype

POSE_GRID, PAIRS, LAYOUT, MASSES, UPDATE = 1, 2, 3, 4, 5
KIND_NAMES = {
    POSE_GRID: "pose_grid",
    PAIRS: "pairs",
    LAYOUT: "layout",
    MASSES: "masses",
    UPDATE: "update",
}


@lru_cache(maxsize=None)
def spec() -> dict:
    return load_yaml(msg_def_path("compact_grid.yaml"))


@lru_cache(maxsize=None)
def _trailer():
    t = spec()["trailer"]
    fmt = t["struct"]
    assert struct.calcsize(fmt) == t["bytes"]
    return fmt, int(t["bytes"]), t["fields"][0]["value"].encode("ascii")


VERSION = 2


@lru_cache(maxsize=None)
def fields(kind: int, bimanual: bool = False) -> tuple:
    k = spec()["kinds"][KIND_NAMES[kind]]
    entries = (
        k["fields_bimanual" if bimanual else "fields_unimanual"] if kind == LAYOUT else k["fields"]
    )
    return tuple((e["name"], e["datatype"], 1) for e in entries)


class Meta(NamedTuple):
    kind: int
    scene: int
    seq: int
    base: int
    stamp: tuple  # (sec, nanosec)
    frame_id: str


_stamp_tuple = stamps.key


def _build(
    kind: int,
    columns: dict,
    n: int,
    *,
    bimanual=False,
    scene=0,
    seq=0,
    base=0,
    frame_id="world",
    stamp=None,
):
    from sensor_msgs.msg import PointCloud2

    specs = packed_fields(fields(kind, bimanual))
    dtype = structured_dtype(specs)
    arr = np.empty(n, dtype=dtype)
    for name in dtype.names:
        arr[name] = columns[name]
    fmt, size, magic = _trailer()
    msg = PointCloud2()
    msg.header.frame_id = frame_id
    if stamp is not None:
        msg.header.stamp = stamp
    msg.height, msg.width = 1, int(n)
    msg.fields = _point_field_msgs(specs)
    msg.is_bigendian = False
    msg.point_step = dtype.itemsize
    msg.row_step = dtype.itemsize * int(n) + size
    msg.is_dense = True
    msg.data = arr.tobytes() + struct.pack(
        fmt, magic, VERSION, kind, 0, int(scene), int(seq), int(base)
    )
    return msg


def read(msg, kind: int | None = None, *, max_points: int = 50_000_000):
    """
    (structured array of the rows, :class:`Meta`) of a version-2 message.

    GridMessageError otherwise.

    ``kind`` is the expected kind (any when None). The field list must be
    exactly the documented one.
    """
    fmt, size, magic = _trailer()
    try:
        data = msg.data
        buf = data if isinstance(data, (bytes, bytearray, memoryview)) else memoryview(data)
        nbytes = len(buf)
        width, height = int(msg.width), int(msg.height)
        names = [f.name for f in msg.fields]
    except (AttributeError, TypeError) as exc:
        raise GridMessageError(f"compact grid: not a PointCloud2 ({exc})") from None
    if nbytes < size or bytes(buf[nbytes - size:nbytes - size + 4]) != magic:
        hint = (
            " (x, y, z per point: a version-1 grid, read it with belief_grid.msg_to_grid)"
            if "x" in names and "belief" in names
            else ""
        )
        raise GridMessageError(
            f"compact grid: no {magic.decode()} trailer: not a layout-2 message{hint}"
        )
    _, version, got_kind, _, scene, seq, base = struct.unpack(fmt, bytes(buf[nbytes - size:]))
    if version != VERSION:
        raise GridMessageError(
            f"compact grid: layout version {version} is unknown (this reader knows {VERSION})"
        )
    if got_kind not in KIND_NAMES:
        raise GridMessageError(f"compact grid: unknown message kind {got_kind}")
    if kind is not None and got_kind != kind:
        raise GridMessageError(
            f"compact grid: a {KIND_NAMES[got_kind]} message where a {KIND_NAMES[kind]} "
            "was expected"
        )
    choices = [fields(got_kind, False)] + ([fields(got_kind, True)] if got_kind == LAYOUT else [])
    got = [(f.name, int(f.datatype), int(f.count), int(f.offset)) for f in msg.fields]
    layout = None
    for cand in choices:
        specs = packed_fields(cand)
        if got == [(s.name, s.datatype, s.count, s.offset) for s in specs]:
            layout = specs
    if layout is None:
        raise GridMessageError(
            f"compact grid: {KIND_NAMES[got_kind]} fields {names} are not the layout-2 fields "
            f"{[c[0] for c in choices[0]]}"
        )
    dtype = structured_dtype(layout)
    if height != 1 or width > max_points or bool(msg.is_bigendian):
        raise GridMessageError(
            f"compact grid: must be unorganized, little endian, at most {max_points} rows "
            f"(height {height}, width {width})"
        )
    if (
        int(msg.point_step) != dtype.itemsize
        or int(msg.row_step) != dtype.itemsize * width + size
        or nbytes != int(msg.row_step)
    ):
        raise GridMessageError(
            f"compact grid: point_step / row_step / data size do not match {width} rows of "
            f"{dtype.itemsize} bytes plus the {size}-byte trailer"
        )
    arr = np.frombuffer(buf, dtype=dtype, count=width)
    meta = Meta(
        got_kind, scene, seq, base, _stamp_tuple(msg.header.stamp), str(msg.header.frame_id)
    )
    return arr, meta


# --- builders --------------------------------------------------------------------------------


def scene_id(pose_msg_data: bytes, pairs_data: bytes) -> int:
    h = hashlib.blake2b(digest_size=8)
    h.update(pose_msg_data)
    h.update(pairs_data)
    return int.from_bytes(h.digest(), "little")


def scene_messages(poses: PoseGrid, pairs, *, frame_id="world", stamp=None):
    """
    Build the messages of a scene's unimanual pose grid and pose pairs.

    Return (pose grid message, pairs message, scene id).
    """
    if poses.n_effectors != 1:
        raise GridMessageError("the scene pose grid is unimanual (pairs index into it)")
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    cols = {"primitive_id": poses.primitive_ids}
    for i, c in enumerate(("x", "y", "z")):
        cols[c] = poses.positions[:, 0, i]
    for i, c in enumerate(("qx", "qy", "qz", "qw")):
        cols[c] = poses.quaternions[:, 0, i]
    pose_msg = _build(POSE_GRID, cols, len(poses), frame_id=frame_id, stamp=stamp)
    pair_msg = _build(
        PAIRS,
        {"pose_index": pairs[:, 0], "pose_index2": pairs[:, 1]},
        len(pairs),
        frame_id=frame_id,
        stamp=stamp,
    )
    fmt, size, _ = _trailer()
    sid = scene_id(bytes(pose_msg.data[:-size]), bytes(pair_msg.data[:-size]))
    for m, kind in ((pose_msg, POSE_GRID), (pair_msg, PAIRS)):
        m.data = bytes(m.data[:-size]) + struct.pack(
            fmt, _trailer()[2], VERSION, kind, 0, sid, 0, 0
        )
    return pose_msg, pair_msg, sid


def runs(index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return (starts, counts) of the maximal runs of consecutive values in ``index``."""
    idx = np.asarray(index, dtype=np.int64).reshape(-1)
    if idx.size == 0:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64)
    breaks = np.flatnonzero(np.diff(idx) != 1) + 1
    starts = np.concatenate([[0], breaks])
    ends = np.concatenate([breaks, [idx.size]])
    return idx[starts], ends - starts


def expand_runs(starts, counts) -> np.ndarray:
    starts = np.asarray(starts, dtype=np.int64)
    counts = np.asarray(counts, dtype=np.int64)
    total = int(counts.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64)
    offsets = np.arange(total) - np.repeat(np.cumsum(counts) - counts, counts)
    return np.repeat(starts, counts) + offsets


def pair_rows(scene_index: np.ndarray, pairs: np.ndarray) -> np.ndarray:
    """
    Return the rows of ``pairs`` holding each (first, second) pose pair of a bimanual grid.

    Raise GridMessageError if a pair is absent.
    """
    pairs = np.asarray(pairs, dtype=np.int64).reshape(-1, 2)
    idx = np.asarray(scene_index, dtype=np.int64).reshape(-1, 2)
    if len(idx) == 0:
        return np.zeros(0, dtype=np.int64)
    span = int(max(pairs.max(initial=0), idx.max(initial=0))) + 1
    keys = pairs[:, 0] * span + pairs[:, 1]
    order = np.argsort(keys, kind="stable")
    want = idx[:, 0] * span + idx[:, 1]
    pos = np.searchsorted(keys[order], want)
    pos = np.minimum(pos, len(order) - 1)
    found = keys[order][pos] == want if len(order) else np.zeros(len(want), dtype=bool)
    if not np.all(found):
        raise GridMessageError(
            f"{int((~found).sum())} pose pair(s) of the grid are not among the scene's pairs"
        )
    return order[pos]


def layout_msg(
    scene_index, *, bimanual: bool, pairs=None, scene: int, frame_id="world", stamp=None
):
    """
    Build the message of the runs of one affordance's grid.

    The runs are over the pose grid (unimanual) or the pairs (bimanual).
    """
    rows = (
        pair_rows(scene_index, pairs)
        if bimanual
        else np.asarray(scene_index, dtype=np.int64).reshape(-1)
    )
    s, c = runs(rows)
    names = [f[0] for f in fields(LAYOUT, bimanual)]
    return _build(
        LAYOUT,
        {names[0]: s, names[1]: c},
        len(s),
        bimanual=bimanual,
        scene=scene,
        frame_id=frame_id,
        stamp=stamp,
    )


def masses_msg(belief, disbelief, *, scene: int, seq: int = 0, frame_id="world", stamp=None):
    return _build(
        MASSES,
        {"belief": belief, "disbelief": disbelief},
        len(belief),
        scene=scene,
        seq=seq,
        frame_id=frame_id,
        stamp=stamp,
    )


def update_msg(
    rows, belief, disbelief, *, scene: int, seq: int, base: int, frame_id="world", stamp=None
):
    return _build(
        UPDATE,
        {"row": rows, "belief": belief, "disbelief": disbelief},
        len(rows),
        scene=scene,
        seq=seq,
        base=base,
        frame_id=frame_id,
        stamp=stamp,
    )


def masses_from(arr) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """
    float64 (belief, disbelief, uncertainty) of float32 rows.

    GridMessageError on invalid masses.
    """
    tol = float(spec()["reading"]["sum_tolerance"])
    b = arr["belief"].astype(np.float64)
    d = arr["disbelief"].astype(np.float64)
    bad = ~(np.isfinite(b) & np.isfinite(d)) | (b < 0) | (d < 0) | (b > 1) | (d > 1)
    s = b + d
    bad |= s > 1.0 + tol
    if np.any(bad):
        i = int(np.flatnonzero(bad)[0])
        raise GridMessageError(
            f"compact grid: {int(bad.sum())} row(s) with invalid masses (row {i}: "
            f"belief {b[i]!r}, disbelief {d[i]!r}; each in [0, 1], sum <= 1 + {tol:g})"
        )
    over = s > 1.0
    if np.any(over):
        b[over] /= s[over]
        d[over] /= s[over]
    u = 1.0 - b - d
    np.maximum(u, 0.0, out=u)
    return b, d, u


# --- assembling grids ------------------------------------------------------------------------


class Scene(NamedTuple):
    scene: int
    positions: np.ndarray  # (N, 3) float64
    quaternions: np.ndarray  # (N, 4) float64, unit
    primitive_ids: np.ndarray  # (N,)
    pairs: np.ndarray | None  # (P, 2) or None until the pairs message arrived


def scene_from_msg(msg) -> Scene:
    arr, meta = read(msg, POSE_GRID)
    pos = np.stack([arr[c].astype(np.float64) for c in ("x", "y", "z")], axis=1)
    q = np.stack([arr[c].astype(np.float64) for c in ("qx", "qy", "qz", "qw")], axis=1)
    tol = float(spec()["reading"]["quaternion_tolerance"])
    norm = np.linalg.norm(q, axis=1)
    bad = ~np.isfinite(norm) | (np.abs(norm - 1.0) > tol) | ~np.all(np.isfinite(pos), axis=1)
    if np.any(bad):
        raise GridMessageError(
            f"pose grid: {int(bad.sum())} pose(s) with a non-finite position or a quaternion "
            f"not of unit length within {tol:g}"
        )
    return Scene(meta.scene, pos, q / norm[:, None], arr["primitive_id"].astype(np.int32), None)


def pairs_from_msg(msg) -> tuple[int, np.ndarray]:
    arr, meta = read(msg, PAIRS)
    return meta.scene, np.stack(
        [arr["pose_index"].astype(np.int64), arr["pose_index2"].astype(np.int64)], axis=1
    )


def layout_from_msg(msg) -> tuple[Meta, bool, np.ndarray]:
    """(meta, bimanual, rows over the pose grid or the pairs)."""
    arr, meta = read(msg, LAYOUT)
    bimanual = arr.dtype.names[0] == "pair_start"
    return meta, bimanual, expand_runs(arr[arr.dtype.names[0]], arr[arr.dtype.names[1]])


class SceneGrids:
    """
    Pose grids, pairs and layouts by scene id.

    builds belief grids from masses that refer to them.
    """

    def __init__(self, keep: int = 3):
        self.keep = keep
        self.scenes: dict[int, Scene] = {}
        self.pairs: dict[int, np.ndarray] = {}
        self.layouts: dict[tuple, tuple] = {}  # (name, scene) -> (bimanual, rows)
        self._poses: dict[tuple, tuple] = (
            {}
        )  # (name, scene) -> (PoseGrid, scene index), built once
        self._order: list[int] = []

    def _touch(self, sid: int) -> None:
        if sid in self._order:
            self._order.remove(sid)
        self._order.append(sid)
        for old in self._order[: -self.keep]:
            self.scenes.pop(old, None)
            self.pairs.pop(old, None)
            for key in [k for k in self.layouts if k[1] == old]:
                del self.layouts[key]
                self._poses.pop(key, None)
        self._order = self._order[-self.keep:]

    def add_poses(self, msg) -> int:
        sc = scene_from_msg(msg)
        self.scenes[sc.scene] = sc
        self._touch(sc.scene)
        return sc.scene

    def add_pairs(self, msg) -> int:
        sid, pairs = pairs_from_msg(msg)
        self.pairs[sid] = pairs
        self._touch(sid)
        return sid

    def add_layout(self, name: str, msg) -> int:
        meta, bimanual, rows = layout_from_msg(msg)
        key = (name, meta.scene)
        old = self.layouts.get(key)
        if old is None or old[0] != bimanual or not np.array_equal(old[1], rows):
            self._poses.pop(key, None)
        self.layouts[key] = (bimanual, rows)
        return meta.scene

    def ready(self, name: str, sid: int) -> bool:
        if sid not in self.scenes or (name, sid) not in self.layouts:
            return False
        return not self.layouts[name, sid][0] or sid in self.pairs

    def scene_index(self, name: str, sid: int) -> np.ndarray:
        """Scene pose indices of the grid's rows: (N,) or (N, 2)."""
        bimanual, rows = self.layouts[name, sid]
        n_poses = len(self.scenes[sid].positions)
        if bimanual:
            pairs = self.pairs[sid]
            if rows.size and (rows.max() >= len(pairs)):
                raise GridMessageError(
                    f"{name}: layout refers to pair {int(rows.max())}, the scene has {len(pairs)}"
                )
            idx = pairs[rows].reshape(len(rows), 2)
        else:
            idx = rows
        if idx.size and (idx.min() < 0 or idx.max() >= n_poses):
            raise GridMessageError(
                f"{name}: layout refers to pose {int(idx.max())}, the pose grid has {n_poses}"
            )
        return idx

    def poses(self, name: str, sid: int) -> tuple[PoseGrid, np.ndarray]:
        """
        (PoseGrid, scene index) of an affordance's grid.

        built once per scene and layout (then shared, with the KD-trees and position groups cached
        on it: a new stamp of the same view costs nothing).
        """
        cached = self._poses.get((name, sid))
        if cached is not None:
            return cached
        sc = self.scenes[sid]
        idx = self.scene_index(name, sid)
        bimanual = self.layouts[name, sid][0]
        take = idx.reshape(len(idx), 2 if bimanual else 1)
        try:
            pg = PoseGrid.create(
                sc.positions[take], sc.quaternions[take], sc.primitive_ids[take[:, 0]]
            )
        except BeliefError as exc:
            raise GridMessageError(f"{name}: {exc}") from None
        self._poses[name, sid] = (pg, idx)
        return pg, idx

    def grid(self, name: str, masses_msg_) -> tuple[BeliefGrid, np.ndarray, Meta]:
        """
        (BeliefGrid, scene index, meta) of a masses message.

        GridMessageError if it does not fit.
        """
        arr, meta = read(masses_msg_, MASSES)
        if not self.ready(name, meta.scene):
            raise GridMessageError(
                f"{name}: pose grid, pairs or layout of scene {meta.scene:016x} not received"
            )
        pg, idx = self.poses(name, meta.scene)
        if len(arr) != len(pg):
            raise GridMessageError(f"{name}: {len(arr)} masses for a layout of {len(pg)} rows")
        b, d, u = masses_from(arr)
        return BeliefGrid(pg, b, d, u, validate=False), idx, meta


class BeliefTracker:
    """
    One affordance's masses kept current from full (latched) grids and updates.

    Full grids and updates may arrive in any order.

    Full grids and updates carry a state number ``seq``; an update goes from
    state ``base`` to ``seq``. A full grid newer than the current state is
    adopted; an update applies when its ``base`` is the current state; older
    messages are ignored; updates that arrive early (their base not reached
    yet, e.g. before the full grid a late joiner gets from the latched topic)
    wait until they apply. So the result is the newest state whatever the
    order in which the two topics deliver.
    """

    def __init__(self):
        self.scene = None
        self.seq = -1
        self.stamp = None
        self.belief = None
        self.disbelief = None
        self.pending: dict[int, tuple] = {}  # base -> (seq, rows, b, d, scene)
        self.applied_updates = 0

    def on_full(self, msg) -> bool:
        arr, meta = read(msg, MASSES)
        if meta.seq <= self.seq:
            return False
        b, d, _ = masses_from(arr)
        self.scene, self.seq, self.stamp = meta.scene, meta.seq, meta.stamp
        self.belief, self.disbelief = b, d
        self._drain()
        return True

    def on_update(self, msg) -> bool:
        arr, meta = read(msg, UPDATE)
        if meta.seq <= self.seq:
            return False
        b, d, _ = masses_from(arr)
        self.pending[meta.base] = (meta.seq, arr["row"].astype(np.int64), b, d, meta.scene)
        before = self.seq
        self._drain()
        return self.seq != before

    def _drain(self) -> None:
        for base in [k for k in self.pending if k < self.seq]:
            del self.pending[base]
        while self.seq in self.pending and self.belief is not None:
            seq, rows, b, d, scene = self.pending.pop(self.seq)
            if scene != self.scene or (rows.size and rows.max() >= len(self.belief)):
                # Cannot belong to this grid (a publisher bug); the next full grid repairs it.
                continue
            self.belief[rows] = b
            self.disbelief[rows] = d
            self.seq = seq
            self.applied_updates += 1

    @property
    def uncertainty(self):
        return None if self.belief is None else np.maximum(1.0 - self.belief - self.disbelief, 0.0)
