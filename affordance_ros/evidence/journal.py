"""
An append-only journal of accepted selective observations (JSON lines, fsync'ed).

Every accepted observation is written and flushed to disk *before* it is
applied to the belief, so after a crash (even ``kill -9``) replaying the
journal restores exactly the accepted evidence. A record is one line::

    {"seq": 7, "affordance": "g_prismatic", "source": "validation", "stamp": [sec, nanosec], "map":
    "kitchen",
     "observations": [{"positions": [[x, y, z]], "quaternions": [[qx, qy, qz, qw]],
                       "belief": 1.0, "disbelief": 0.0, "eta": 0.6,
                       "sigma_pos": 0.05, "sigma_rot": 0.39, "primitive_id": 20}]}

(``primitive_id``, the primitive the observation was made on, only when known; then also
``"anchor": {"kind": "cylinder", "origin": [x, y, z], "direction": [ax, ay, az], "radius": r,
"stamp": t}``, that primitive's frame in the view the observation was made in, from which
evidence_fusion moves the evidence with the primitive: :mod:`affordance_ros.core.anchor`.)

Evidence belongs to a map: ``map`` names the scene or map the robot was in
(evidence_fusion's ``map_id``; records written before the field read as the
unnamed map ""). evidence_fusion replays only the records of its own map, so
a restart in another scene starts from visual evidence while the other maps'
records stay in the file. Keeping, moving and clearing evidence::

    python -m affordance_ros.evidence.journal PATH                       # what is in it, per map
    python -m affordance_ros.evidence.journal PATH --clear kitchen       # drop one map's records
    python -m affordance_ros.evidence.journal PATH --move kitchen kitchen_b   # relabel (the map
    was renamed)

Floats are written with ``repr`` precision (exact round trip). A last line
cut short by a crash during the write was never acknowledged; it is skipped
with a warning on replay. Any other unreadable line is an error.
"""

from __future__ import annotations

import json
import os
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..core.anchor import Anchor
from ..core.generalization import SelectiveObservation


@dataclass
class Record:
    seq: int
    affordance: str
    observations: list
    source: str = ""
    stamp: tuple = (0, 0)
    id: str = ""  # the sender's request id (acknowledged path), "" for topic messages
    map: str = ""  # the map (scene) the evidence belongs to


def _obs_to_json(o: SelectiveObservation) -> dict:
    d = {
        "positions": o.positions.tolist(),
        "quaternions": o.quaternions.tolist(),
        "belief": o.belief,
        "disbelief": o.disbelief,
        "eta": o.eta,
        "sigma_pos": o.sigma_pos,
        "sigma_rot": o.sigma_rot,
    }
    if o.primitive_id >= 0:
        d["primitive_id"] = o.primitive_id
    if o.anchor is not None:
        d["anchor"] = o.anchor.to_json()
    return d


def _obs_from_json(d: dict) -> SelectiveObservation:
    # Stored values were validated when accepted; rebuilding without renormalizing keeps them
    # exact.
    return SelectiveObservation(
        np.asarray(d["positions"], dtype=np.float64),
        np.asarray(d["quaternions"], dtype=np.float64),
        float(d["belief"]),
        float(d["disbelief"]),
        float(d["eta"]),
        float(d["sigma_pos"]),
        float(d["sigma_rot"]),
        int(d.get("primitive_id", -1)),
        Anchor.from_json(d["anchor"]) if "anchor" in d else None,
    )


class Journal:
    """
    The append-only journal file of accepted observations, one JSON record per line.

    One writer (evidence_fusion) opens it with ``Journal(path)``: a last line cut short by a
    crash is dropped from the file then, so the next record starts on a clean line. Anyone else
    reads it with ``read_only=True``, which never changes the file: a reader that repaired the
    file while the writer appended would cut off the records written in between.
    """

    def __init__(self, path, fsync: bool = True, *, read_only: bool = False):
        self.path = Path(path)
        self.fsync = fsync
        self.read_only = read_only
        if not read_only:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        self.warnings: list[str] = []
        self.records = self._read()
        self.next_seq = self.records[-1].seq + 1 if self.records else 0
        self._fh = None if read_only else open(self.path, "a", encoding="utf-8")

    def _read(self) -> list[Record]:
        if not self.path.exists():
            return []
        raw = self.path.read_bytes()
        lines = raw.split(b"\n")
        out = []
        for i, line in enumerate(lines):
            if not line.strip():
                continue
            last = i == len(lines) - 1  # no newline after it: the write was cut short
            try:
                d = json.loads(line)
                out.append(
                    Record(
                        int(d["seq"]),
                        str(d["affordance"]),
                        [_obs_from_json(o) for o in d["observations"]],
                        str(d.get("source", "")),
                        tuple(d.get("stamp", (0, 0))),
                        str(d.get("id", "")),
                        str(d.get("map", "")),
                    )
                )
            except (ValueError, KeyError, TypeError) as exc:
                if last:
                    self.warnings.append(
                        f"{self.path}: skipped an incomplete last record ({len(line)} bytes):"
                        f" {exc}"
                    )
                    # The writer drops the partial bytes so the next record starts on a clean
                    # line; a reader leaves the file alone (the writer may be mid-write).
                    if not self.read_only:
                        with open(self.path, "r+b") as fh:
                            fh.truncate(len(raw) - len(line))
                    break
                raise ValueError(f"{self.path}: line {i + 1} is corrupt: {exc}") from None
        return out

    def append(
        self,
        affordance: str,
        observations,
        source: str = "",
        stamp=(0, 0),
        *,
        id: str = "",
        sync: bool = True,
        map: str = "",
    ) -> Record:
        """
        Write one record.

        With ``sync`` (the default) it is on disk (flushed, fsync'ed) when this returns.

        ``sync=False`` only buffers it: call :meth:`sync` before acting on the
        record (evidence_fusion writes a whole batch of topic messages, then
        syncs once, then fuses).
        """
        if self._fh is None:
            raise ValueError(f"{self.path}: opened read-only")
        rec = Record(
            self.next_seq,
            affordance,
            list(observations),
            source,
            tuple(int(x) for x in stamp),
            str(id),
            str(map),
        )
        self._fh.write(_record_line(rec))
        self.next_seq += 1
        self.records.append(rec)
        if sync:
            self.sync()
        return rec

    def sync(self) -> None:
        """Flush buffered records to the file and, with ``fsync``, to the disk."""
        self._fh.flush()
        if self.fsync:
            os.fsync(self._fh.fileno())

    def close(self) -> None:
        if self._fh is not None and not self._fh.closed:
            self._fh.close()

    def of_map(self, map_id: str) -> list[Record]:
        """Return the records of one map, in order."""
        return [r for r in self.records if r.map == map_id]

    def rewrite(self, records) -> None:
        """
        Replace the file's records (seq numbers kept) atomically: a temporary file renamed over it.

        Only while no evidence_fusion writes to the same file (the tool's
        commands below are for a stopped graph).
        """
        if self._fh is None:
            raise ValueError(f"{self.path}: opened read-only")
        records = list(records)
        tmp = self.path.with_name(self.path.name + ".tmp")
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.writelines(_record_line(r) for r in records)
            fh.flush()
            os.fsync(fh.fileno())
        self._fh.close()
        os.replace(tmp, self.path)
        self.records = records
        self._fh = open(self.path, "a", encoding="utf-8")


def _record_line(rec: Record) -> str:
    d = {
        "seq": rec.seq,
        "affordance": rec.affordance,
        "source": rec.source,
        "stamp": list(rec.stamp),
        "map": rec.map,
    }
    if rec.id:
        d["id"] = rec.id
    d["observations"] = [_obs_to_json(o) for o in rec.observations]
    return json.dumps(d, separators=(",", ":")) + "\n"


def summary(records) -> list[str]:
    """One line per map: records, observations per affordance, and the primitives they name."""
    from collections import Counter, defaultdict

    by_map: dict = defaultdict(list)
    for r in records:
        by_map[r.map].append(r)
    lines = []
    for m in sorted(by_map):
        recs = by_map[m]
        per = Counter()
        prims = set()
        for r in recs:
            per[r.affordance] += len(r.observations)
            prims.update(o.primitive_id for o in r.observations if o.primitive_id >= 0)
        lines.append(
            f"map {m!r}: {len(recs)} record(s); "
            + ", ".join(f"{a}: {n}" for a, n in sorted(per.items()))
            + (f"; primitives {sorted(prims)}" if prims else "")
        )
    return lines or ["no records"]


def main(argv=None) -> int:
    import argparse

    p = argparse.ArgumentParser(
        prog="python -m affordance_ros.evidence.journal",
        description=(
            "Show, clear or move the evidence of one map in an evidence journal "
            "(stop evidence_fusion first)."
        ),
    )
    p.add_argument("path", type=Path)
    g = p.add_mutually_exclusive_group()
    g.add_argument("--clear", metavar="MAP", help="drop every record of MAP")
    g.add_argument(
        "--move", nargs=2, metavar=("MAP", "NEW_MAP"), help="relabel the records of MAP as NEW_MAP"
    )
    a = p.parse_args(argv)
    path = a.path.expanduser()
    if not path.exists():
        print(f"{path}: no journal", file=sys.stderr)
        return 1
    j = Journal(path, fsync=True, read_only=a.clear is None and a.move is None)
    try:
        for w in j.warnings:
            print(w, file=sys.stderr)
        if a.clear is not None:
            n = len(j.of_map(a.clear))
            j.rewrite(r for r in j.records if r.map != a.clear)
            print(f"cleared {n} record(s) of map {a.clear!r}")
        elif a.move is not None:
            src, dst = a.move
            n = len(j.of_map(src))
            j.rewrite(replace(r, map=dst) if r.map == src else r for r in j.records)
            print(f"moved {n} record(s) from map {src!r} to {dst!r}")
        print("\n".join(summary(j.records)))
    finally:
        j.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
