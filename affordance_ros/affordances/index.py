"""
Where an affordance's poses are in the scene, and how rows are found by scene index.

:class:`Placed` (an affordance's pose grid and the scene indices of its
poses), :class:`IndexMap` (rows by scene index) and :class:`PropertyTable`
(per-primitive property masses) are what the evaluator and the evidence
state (:mod:`affordance_ros.evidence.state`) share. Scenes keep each
primitive's (and each kind's) poses together, so index arrays are often one
run of consecutive integers: :func:`as_slice` turns those into slices
(views instead of copies).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.belief import PoseGrid


def consecutive_start(idx: np.ndarray) -> int | None:
    """Return the first of a 1-D array of consecutive integers (i, i + 1, ...), else None."""
    if (
        idx.ndim != 1
        or len(idx) == 0
        or idx[-1] - idx[0] != len(idx) - 1
        or not np.all(np.diff(idx) == 1)
    ):
        return None
    return int(idx[0])


def as_slice(idx):
    """
    Return a slice for a 1-D array of consecutive integers, else ``idx`` as it is.

    Consecutive integers: i, i + 1, ...
    """
    start = consecutive_start(idx) if isinstance(idx, np.ndarray) else None
    return idx if start is None else slice(start, start + len(idx))


def runs(values: np.ndarray):
    """(first index, length) of every run of equal consecutive values of a 1-D array."""
    first = (
        np.flatnonzero(np.concatenate([[True], values[1:] != values[:-1]]))
        if len(values)
        else np.zeros(0, dtype=np.intp)
    )
    return first, np.diff(np.append(first, len(values)))


@dataclass
class Placed:
    """
    An affordance's pose grid and the scene indices of its poses.

    (N,) or, for pose pairs, (N, 2).
    """

    poses: PoseGrid
    scene_index: np.ndarray

    def subset(self, rows: np.ndarray) -> "Placed":
        return Placed(self.poses.subset(rows), self.scene_index[rows])


class IndexMap:
    """
    Rows of a grid by scene index (or index pair): lookup returns -1 where absent.

    Single indices use a dense inverse table (O(1) per lookup), or just an
    offset when they are one run of consecutive indices (the poses of a
    primitive kind usually are); index pairs use sorted keys and binary search.
    """

    def __init__(self, scene_index: np.ndarray):
        idx = np.asarray(scene_index, dtype=np.int64)
        self.source = scene_index
        self.n = len(idx)
        self.start = None
        self.single = idx.ndim == 1
        self.dense = None
        if idx.ndim == 1:
            self.start = consecutive_start(idx)  # row = scene index - start
            if self.start is None:
                self.dense = np.full(int(idx.max()) + 1 if len(idx) else 0, -1, dtype=np.intp)
                self.dense[idx] = np.arange(len(idx))
        else:
            keys = self._keys(idx)
            self.order = np.argsort(keys, kind="stable")
            self.sorted = keys[self.order]

    @staticmethod
    def _keys(idx: np.ndarray) -> np.ndarray:
        return idx[:, 0] * (1 << 31) + idx[:, 1]

    def lookup(self, scene_index: np.ndarray) -> np.ndarray:
        q = np.asarray(scene_index, dtype=np.int64)
        if self.single:
            if q.ndim != 1:
                raise ValueError("a map of single indices cannot look up index pairs")
            if self.start is not None:
                row = q - self.start
                if len(q) and row.min() >= 0 and row.max() < self.n:
                    return row
                return np.where((row >= 0) & (row < self.n), row, -1)
            if len(q) and len(self.dense) and q.min() >= 0 and q.max() < len(self.dense):
                return np.take(self.dense, q)
            ok = (q >= 0) & (q < len(self.dense))
            return np.where(ok, self.dense[np.where(ok, q, 0)] if len(self.dense) else -1, -1)
        keys = self._keys(q)
        if len(self.sorted) == 0:
            return np.full(len(keys), -1, dtype=np.intp)
        pos = np.clip(np.searchsorted(self.sorted, keys), 0, len(self.sorted) - 1)
        return np.where(self.sorted[pos] == keys, self.order[pos], -1)


@dataclass
class PropertyTable:
    """Per-primitive property masses, aligned with ``ids``."""

    masses: dict
    ids: list

    def rows(self, primitive_ids: np.ndarray) -> np.ndarray:
        ids = np.asarray(self.ids, dtype=np.int64)
        if ids.size == 0:
            return np.full(len(primitive_ids), -1, dtype=np.intp)
        return IndexMap(ids).lookup(primitive_ids)
