"""Reachability of grasp poses from the robot model, as a lookup table (a capability map).

Issue 5 asks that poses the robot can never reach (the low drawer handles of
the paper's Fig. 10 for ARMAR-III) be treated as such. The robot decides for
one pose by inverse kinematics with base placement (``sim/reach.py``, about
10 ms when it succeeds and 150 ms when it fails), far too slow for every pose
of every grid. For a holonomic base on open floor, whether a TCP pose can be
reached depends only on

* the TCP height z,
* the elevation e of the approach (the TCP's z axis) above the horizontal, and
* the roll r of the TCP about its approach, measured in the frame the base
  placement uses (yaw = heading of the approach; see
  :meth:`affordance_ros.sim.reach.ReachPlanner.candidates`),

because the base can be put anywhere at that heading. ``sim/capability.py``
fills a table over (z, e, r) once by IK (``python -m
affordance_ros.sim.capability``); this module only reads it and interpolates
(trilinear, periodic in r), which gives a smooth value in [0, 1] rather than a
hard threshold. Furniture that keeps the base away is not in the table: the
validation executor still plans every experiment with the perceived
obstacles, and a pose it cannot reach becomes disbelief (docs in README).

Roll reference: in the placement frame the approach is a = (cos e, 0, sin e);
r is the angle of the TCP's x axis from the placement frame's +y axis about
a, towards a x (+y).
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np


def placement_coordinates(R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(elevation, roll) in radians of TCP rotations ``R`` (N, 3, 3), in the base-placement frame."""
    R = np.asarray(R, dtype=float).reshape(-1, 3, 3)
    a = R[:, :, 2]
    horiz = np.hypot(a[:, 0], a[:, 1])
    yaw = np.where(horiz > 1e-6, np.arctan2(a[:, 1], a[:, 0]), 0.0)
    c, s = np.cos(yaw), np.sin(yaw)
    x = R[:, :, 0]
    # rotate by -yaw about world z: the placement frame
    xb = np.stack([c * x[:, 0] + s * x[:, 1], -s * x[:, 0] + c * x[:, 1], x[:, 2]], axis=1)
    ab = np.stack([c * a[:, 0] + s * a[:, 1], -s * a[:, 0] + c * a[:, 1], a[:, 2]], axis=1)
    elevation = np.arctan2(ab[:, 2], horiz)          # (arcsin loses precision near vertical)
    ref1 = np.array([0.0, 1.0, 0.0])
    ref2 = np.cross(ab, ref1)
    roll = np.arctan2(np.einsum("ij,ij->i", xb, ref2), xb @ ref1)
    return elevation, roll


def tcp_rotation(elevation: float, roll: float) -> np.ndarray:
    """The TCP rotation (placement frame = world at yaw 0) with the given elevation and roll (inverse of above)."""
    a = np.array([np.cos(elevation), 0.0, np.sin(elevation)])
    ref1 = np.array([0.0, 1.0, 0.0])
    ref2 = np.cross(a, ref1)
    x = np.cos(roll) * ref1 + np.sin(roll) * ref2
    y = np.cross(a, x)
    return np.column_stack([x, y, a])


@dataclass
class ReachMap:
    """Fraction of reachable TCP poses on a grid over height, approach elevation and roll."""

    heights: np.ndarray          # (H,) metres, ascending
    elevations: np.ndarray       # (E,) radians, ascending, within [-pi/2, pi/2]
    rolls: np.ndarray            # (R,) radians, evenly spaced over [-pi, pi)
    values: np.ndarray           # (H, E, R) in [0, 1]
    robot: str = ""
    arm: str = ""

    def __post_init__(self):
        self.heights = np.asarray(self.heights, dtype=float)
        self.elevations = np.asarray(self.elevations, dtype=float)
        self.rolls = np.asarray(self.rolls, dtype=float)
        self.values = np.asarray(self.values, dtype=float)
        if self.values.shape != (len(self.heights), len(self.elevations), len(self.rolls)):
            raise ValueError(f"reach map values {self.values.shape} do not match its axes "
                             f"({len(self.heights)}, {len(self.elevations)}, {len(self.rolls)})")
        if len(self.rolls) < 2 or not np.allclose(np.diff(self.rolls), 2 * np.pi / len(self.rolls)):
            raise ValueError("reach map rolls must be evenly spaced over the full circle")

    def lookup(self, R: np.ndarray, z: np.ndarray) -> np.ndarray:
        """Interpolated reachability of TCP poses (rotations (N, 3, 3), heights (N,)); 0 outside the heights."""
        z = np.asarray(z, dtype=float).reshape(-1)
        e, r = placement_coordinates(R)
        ih, wh = _linear(self.heights, z)
        ie, we = _linear(self.elevations, e)
        n = len(self.rolls)
        step = 2 * np.pi / n
        u = ((r - self.rolls[0]) / step) % n
        ir = np.floor(u).astype(int) % n
        wr = u - np.floor(u)
        out = np.zeros(len(z))
        for dh, fh in ((0, 1 - wh), (1, wh)):
            for de, fe in ((0, 1 - we), (1, we)):
                for dr, fr in ((0, 1 - wr), (1, wr)):
                    out += fh * fe * fr * self.values[ih + dh, ie + de, (ir + dr) % n]
        inside = (z >= self.heights[0] - 1e-9) & (z <= self.heights[-1] + 1e-9)
        return np.where(inside, out, 0.0)

    def save(self, path) -> None:
        np.savez_compressed(path, heights=self.heights, elevations=self.elevations, rolls=self.rolls,
                            values=self.values.astype(np.float32), robot=self.robot, arm=self.arm)

    @classmethod
    def load(cls, path) -> "ReachMap":
        with np.load(path) as d:
            return cls(d["heights"], d["elevations"], d["rolls"], d["values"].astype(float),
                       str(d["robot"]), str(d["arm"]))


def _linear(axis: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Lower index and weight of the upper neighbour for linear interpolation, clamped to the axis."""
    x = np.clip(x, axis[0], axis[-1])
    i = np.clip(np.searchsorted(axis, x, side="right") - 1, 0, len(axis) - 2)
    w = (x - axis[i]) / (axis[i + 1] - axis[i])
    return i, np.clip(w, 0.0, 1.0)


@lru_cache(maxsize=8)
def _load_cached(path: str) -> ReachMap:
    return ReachMap.load(path)


@lru_cache(maxsize=32)
def load_reach_map(name: str) -> ReachMap:
    """A map by file name in config/ (e.g. ``reach_armar3_right.npz``) or by path (read once per process)."""
    p = Path(name)
    if not p.is_file():
        from ..paths import config_path

        p = config_path(name)
    if not p.is_file():
        raise FileNotFoundError(f"reach map {name!r} not found (looked in config/); make it with "
                                "python -m affordance_ros.sim.capability")
    return _load_cached(str(p.resolve()))
