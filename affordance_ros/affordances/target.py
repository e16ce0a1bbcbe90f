"""
Where a rule is evaluated: the poses of one affordance, one hand of a pair inside both() (step 4).

:class:`Target` gathers what a rule needs at its poses: operands' masses
(certainly false where an operand has no pose), per-primitive properties
expanded block by block, the span of pose pairs; results shared by the
rules of one domain are memoized for one evaluation.
"""

from __future__ import annotations

import numpy as np

from ..core.belief import BeliefGrid, Masses
from ..core.logic import INTO
from . import geometry
from .index import IndexMap, Placed, PropertyTable, as_slice, consecutive_start, runs

CHUNK = 8192
"""Rows per piece where a computation over pose pairs runs in cache-sized pieces."""


def certain_false(n) -> Masses:
    return Masses(np.zeros(n), np.ones(n), np.zeros(n))


def fit_masses(f, certainty: float) -> Masses:
    f = np.asarray(f, dtype=np.float64)
    return Masses(certainty * f, certainty * (1.0 - f), np.full(f.shape, 1.0 - certainty))


class Target:
    """
    Where a rule is evaluated.

    The poses of one affordance (one hand of a pair inside both()).
    """

    def __init__(
        self,
        placed: Placed,
        props: PropertyTable,
        hand: int | None,
        _rows=None,
        memo: dict | None = None,
    ):
        self.placed, self.props, self.which = placed, props, hand
        self._rows = _rows
        # Results by (what, operand, the array it was computed for), kept with that array so that a
        # recycled id() cannot match: rules on one domain (support, lean, push on the planes'
        # poses) need the same operands and properties. Only valid while the operands do not
        # change, i.e. within one evaluate_rules.
        self.memo = {} if memo is None else memo

    def hand(self, i: int) -> "Target":
        return Target(self.placed, self.props, i, self._rows, self.memo)

    def _recall(self, key, source, compute):
        hit = self.memo.get((key, id(source)))
        if hit is None or hit[0] is not source:
            hit = (source, compute())
            self.memo[key, id(source)] = hit
        return hit[1]

    @property
    def scene_index(self) -> np.ndarray:
        idx = self.placed.scene_index
        if idx.ndim == 1 or self.which is None:
            return idx
        return idx[:, self.which]

    def property(self, name, masses: Masses | None = None) -> Masses:
        """
        Return a per-primitive property at these poses.

        ``masses``: per-primitive masses given by the caller (a combination of properties, ``name``
        its key) instead of the table's.
        """
        ids = self.placed.poses.primitive_ids
        if self._rows is None:
            self._rows = self._recall(("rows",), ids, lambda: self.props.rows(ids))
        m = self.props.masses[name] if masses is None else masses
        return self._recall(("property", name), ids, lambda: self._property(m))

    def combine(self, op, head: Masses, key, per: Masses) -> Masses:
        """
        Return ``op(head, per-primitive masses per at these poses)``, written block by block.

        One primitive's poses share its values, so it is written without expanding ``per`` to the
        poses; ``key`` names ``per`` for the expanded fallback (poses not in blocks, or an operator
        without a block kernel).
        """
        ids = self.placed.poses.primitive_ids
        if self._rows is None:
            self._rows = self._recall(("rows",), ids, lambda: self.props.rows(ids))
        kernel = INTO.get(op)
        n = len(self._rows)
        if (
            kernel is None
            or np.shape(head.belief) != (n,)
            or not (n == 0 or self._rows.min() >= 0)
        ):
            return op(head, self.property(key, masses=per))
        first, length = self._recall(("runs",), self._rows, lambda: runs(self._rows))
        if len(first) > 64:
            return op(head, self.property(key, masses=per))
        out = Masses(np.empty(n), np.empty(n), np.empty(n))
        pb, pd = per.belief.tolist(), per.disbelief.tolist()
        for a, m, row in zip(first.tolist(), length.tolist(), self._rows[first].tolist()):
            s = slice(a, a + m)
            kernel(
                head.belief[s],
                head.disbelief[s],
                pb[row],
                pd[row],
                out.belief[s],
                out.disbelief[s],
                out.uncertainty[s],
            )
        return out

    def _property(self, m: Masses) -> Masses:
        ok = self._rows >= 0
        if len(ok) == 0 or ok.all():
            first, length = self._recall(("runs",), self._rows, lambda: runs(self._rows))
            if len(first) > 64:
                return Masses(*(np.take(x, self._rows) for x in m))
            # Poses come in blocks per primitive: fill each block with its primitive's value.
            out = Masses(*(np.empty(len(ok)) for _ in m))
            for a, n, row in zip(first.tolist(), length.tolist(), self._rows[first].tolist()):
                for o, x in zip(out, m):
                    o[a:a + n] = x[row]
            return out
        r = np.where(ok, self._rows, 0)
        return Masses(
            np.where(ok, m.belief[r], 0.0),
            np.where(ok, m.disbelief[r], 0.0),
            np.where(ok, m.uncertainty[r], 1.0),
        )

    def gather(self, grid: BeliefGrid, index_map: IndexMap) -> Masses:
        """
        Return an operand's masses at this target's poses.

        Certainly false where the operand has no pose.
        """
        mine = self.scene_index
        if mine is index_map.source or (
            len(mine) == index_map.n and np.array_equal(mine, index_map.source)
        ):
            return grid.masses  # same poses in the same order
        return self._recall(
            ("gather", id(grid), id(index_map), self.which),
            self.placed.scene_index,
            lambda: self._gather(grid, index_map, mine),
        )

    def part(self, grid: BeliefGrid, index_map: IndexMap) -> tuple | None:
        """
        Return which rows of these poses the operand's poses are, when that is known cheaply.

        ``(lo, hi, src)`` when the operand's only poses here are rows lo:hi (its rows
        src:src + hi - lo), (0, 0, 0) when it has none here, None when neither is known cheaply (or
        it covers these poses).
        """
        mine = self.scene_index
        if index_map.start is None or mine is index_map.source or len(grid) != index_map.n:
            return None
        lo_map, hi_map = index_map.start, index_map.start + index_map.n
        start = self._recall(
            ("start", self.which), self.placed.scene_index, lambda: consecutive_start(mine)
        )
        if start is not None:
            lo, hi = max(start, lo_map), min(start + len(mine), hi_map)
            if lo >= hi:
                return 0, 0, 0
            if lo == start and hi == start + len(mine) and len(mine) == index_map.n:
                return None  # the same poses
            return lo - start, hi - start, lo - lo_map
        if len(mine) == 0:
            return 0, 0, 0
        first, last = self._recall(
            ("range", self.which),
            self.placed.scene_index,
            lambda: (int(mine.min()), int(mine.max())),
        )
        return (0, 0, 0) if last < lo_map or first >= hi_map else None

    def _gather(self, grid: BeliefGrid, index_map: IndexMap, mine: np.ndarray) -> Masses:
        start = self._recall(
            ("start", self.which), self.placed.scene_index, lambda: consecutive_start(mine)
        )
        if start is not None and index_map.start is not None and len(grid):
            # Both are runs of consecutive scene indices (say, plane and cylinder poses for lift,
            # and cylinder poses for g_prismatic): the operand covers one slice of this target.
            lo, hi = max(start, index_map.start), min(
                start + len(mine), index_map.start + index_map.n
            )
            out = certain_false(len(mine))
            if lo < hi:
                for o, x in zip(out, grid.masses):
                    o[lo - start:hi - start] = x[lo - index_map.start:hi - index_map.start]
            return out
        src = index_map.lookup(mine)
        ok = src >= 0
        if len(grid) == 0:
            return certain_false(len(src))
        if len(ok) == 0 or ok.all():
            return Masses(
                np.take(grid.belief, src),
                np.take(grid.disbelief, src),
                np.take(grid.uncertainty, src),
            )
        # Certainly false, then the operand's masses where it has poses (often one block of rows).
        out = certain_false(len(src))
        hit = np.flatnonzero(ok)
        if len(hit) == 0:
            return out
        rows = src[hit]
        if consecutive_start(hit) is not None and consecutive_start(rows) is not None:
            hit, rows = as_slice(hit), as_slice(rows)
        for o, x in zip(out, grid.masses):
            o[hit] = x[rows]
        return out

    def pair_property(self, spec: dict) -> Masses:
        return self._recall(
            ("pair", id(spec)), self.placed.poses, lambda: self._pair_property(spec)
        )

    def _pair_property(self, spec: dict) -> Masses:
        # Separations from the poses as belief grids carry them (float32,
        # msg_defs/belief_grid.yaml), so the fusion node, which re-derives rules from received
        # grids, gets bit-identical values.
        pos = self.placed.poses.positions
        sep = np.empty(len(pos))
        for a in range(
            0, len(pos), CHUNK
        ):  # in pieces that stay in the CPU cache (the same operations)
            p = pos[a:a + CHUNK]
            diff = p[:, 0].astype(np.float32).astype(np.float64)
            diff -= p[:, 1].astype(np.float32)  # float32 -> float64 is exact: the same difference
            diff *= diff
            np.sqrt(
                (diff[:, 0] + diff[:, 1]) + diff[:, 2], out=sep[a:a + CHUNK]
            )  # np.linalg.norm's order
        params = spec.get("params", {})
        lo, hi, w = (
            float(params.get("min", 0.2)),
            float(params.get("max", 0.6)),
            float(params.get("width", 0.02)),
        )
        f = geometry.smooth_step(sep, lo, w) * geometry.smooth_step(-sep, -hi, w)
        return fit_masses(f, float(spec.get("certainty", 1.0)))
