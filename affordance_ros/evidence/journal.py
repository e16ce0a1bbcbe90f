"""An append-only journal of accepted selective observations (JSON lines, fsync'ed).

Every accepted observation is written and flushed to disk *before* it is
applied to the belief, so after a crash (even ``kill -9``) replaying the
journal restores exactly the accepted evidence. A record is one line::

    {"seq": 7, "affordance": "g_prismatic", "source": "validation", "stamp": [sec, nanosec],
     "observations": [{"positions": [[x, y, z]], "quaternions": [[qx, qy, qz, qw]],
                       "belief": 1.0, "disbelief": 0.0, "eta": 0.6,
                       "sigma_pos": 0.05, "sigma_rot": 0.39, "primitive_id": 20}]}

(``primitive_id``, the primitive the observation was made on, only when known.)

Floats are written with ``repr`` precision (exact round trip). A last line
cut short by a crash during the write was never acknowledged; it is skipped
with a warning on replay. Any other unreadable line is an error.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.generalization import SelectiveObservation


@dataclass
class Record:
    seq: int
    affordance: str
    observations: list
    source: str = ""
    stamp: tuple = (0, 0)
    id: str = ""              # the sender's request id (acknowledged path), "" for topic messages


def _obs_to_json(o: SelectiveObservation) -> dict:
    d = {"positions": o.positions.tolist(), "quaternions": o.quaternions.tolist(), "belief": o.belief,
         "disbelief": o.disbelief, "eta": o.eta, "sigma_pos": o.sigma_pos, "sigma_rot": o.sigma_rot}
    if o.primitive_id >= 0:
        d["primitive_id"] = o.primitive_id
    return d


def _obs_from_json(d: dict) -> SelectiveObservation:
    # Stored values were validated when accepted; rebuilding without renormalizing keeps them exact.
    return SelectiveObservation(np.asarray(d["positions"], dtype=np.float64), np.asarray(d["quaternions"], dtype=np.float64),
                                float(d["belief"]), float(d["disbelief"]), float(d["eta"]), float(d["sigma_pos"]),
                                float(d["sigma_rot"]), int(d.get("primitive_id", -1)))


class Journal:
    def __init__(self, path, fsync: bool = True):
        self.path = Path(path)
        self.fsync = fsync
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.warnings: list[str] = []
        self.records = self._read()
        self.next_seq = self.records[-1].seq + 1 if self.records else 0
        self._fh = open(self.path, "a", encoding="utf-8")

    def _read(self) -> list[Record]:
        if not self.path.exists():
            return []
        raw = self.path.read_bytes()
        lines = raw.split(b"\n")
        out = []
        for i, line in enumerate(lines):
            if not line.strip():
                continue
            last = i == len(lines) - 1    # no newline after it: the write was cut short
            try:
                d = json.loads(line)
                out.append(Record(int(d["seq"]), str(d["affordance"]), [_obs_from_json(o) for o in d["observations"]],
                                  str(d.get("source", "")), tuple(d.get("stamp", (0, 0))), str(d.get("id", ""))))
            except (ValueError, KeyError, TypeError) as exc:
                if last:
                    self.warnings.append(f"{self.path}: skipped an incomplete last record ({len(line)} bytes): {exc}")
                    # Drop the partial bytes so the next record starts on a clean line.
                    with open(self.path, "r+b") as fh:
                        fh.truncate(len(raw) - len(line))
                    break
                raise ValueError(f"{self.path}: line {i + 1} is corrupt: {exc}") from None
        return out

    def append(self, affordance: str, observations, source: str = "", stamp=(0, 0), *, id: str = "",
               sync: bool = True) -> Record:
        """Write one record; with ``sync`` (the default) it is on disk (flushed, fsync'ed) when this returns.

        ``sync=False`` only buffers it: call :meth:`sync` before acting on the
        record (evidence_fusion writes a whole batch of topic messages, then
        syncs once, then fuses).
        """
        rec = Record(self.next_seq, affordance, list(observations), source, tuple(int(x) for x in stamp), str(id))
        d = {"seq": rec.seq, "affordance": affordance, "source": source, "stamp": list(rec.stamp)}
        if rec.id:
            d["id"] = rec.id
        d["observations"] = [_obs_to_json(o) for o in rec.observations]
        self._fh.write(json.dumps(d, separators=(",", ":")) + "\n")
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
        if not self._fh.closed:
            self._fh.close()
