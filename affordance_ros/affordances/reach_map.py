"""
Reachability of grasp poses from the robot model, as a lookup table (a capability map).

Poses the robot can never reach (the low drawer handles of the paper's
Fig. 10 for ARMAR-III) are no grasp affordance for it. The robot decides for
one pose by inverse kinematics with base placement (``robot/reach.py``, about
10 ms when it succeeds and 150 ms when it fails), far too slow for every pose
of every grid. For a holonomic base on open floor, whether a TCP pose can be
reached depends only on

* the TCP height z,
* the elevation e of the approach (the TCP's z axis) above the horizontal, and
* the roll r of the TCP about its approach, measured in the frame the base
  placement uses (yaw = heading of the approach; see
  :meth:`affordance_ros.robot.reach.ReachPlanner.candidates`),

because the base can be put anywhere at that heading. ``robot/capability.py``
fills a table over (z, e, r) once by IK (``python -m
affordance_ros.robot.capability``); this module only reads it and interpolates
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
    """
    Return (elevation, roll) in radians of TCP rotations ``R`` (N, 3, 3).

    Both are in the base-placement frame.
    """
    R = np.asarray(R, dtype=float).reshape(-1, 3, 3)
    a, x = R[:, :, 2], R[:, :, 0]
    horiz = np.hypot(a[:, 0], a[:, 1])
    # The placement frame is world turned by -yaw, yaw the heading of the approach (0 when it is
    # vertical): cos and sin of the yaw are the approach's horizontal direction.
    level = horiz > 1e-6
    safe = np.where(level, horiz, 1.0)
    c, s = np.where(level, a[:, 0] / safe, 1.0), np.where(level, a[:, 1] / safe, 0.0)
    elevation = np.arctan2(a[:, 2], horiz)  # (arcsin loses precision near vertical)
    # The approach in that frame is ab = (c a_x + s a_y, 0, a_z); the roll is the angle of the
    # TCP's x axis xb (also in that frame) from +y about ab, towards ab x (+y) = (-ab_z, 0, ab_x).
    ab_x = c * a[:, 0] + s * a[:, 1]
    xb_x, xb_y = c * x[:, 0] + s * x[:, 1], c * x[:, 1] - s * x[:, 0]
    roll = np.arctan2(x[:, 2] * ab_x - xb_x * a[:, 2], xb_y)
    return elevation, roll


def tcp_rotation(elevation: float, roll: float) -> np.ndarray:
    """
    Return the TCP rotation with the given elevation and roll (inverse of the function above).

    The rotation is in the placement frame (= world at yaw 0).
    """
    a = np.array([np.cos(elevation), 0.0, np.sin(elevation)])
    ref1 = np.array([0.0, 1.0, 0.0])
    ref2 = np.cross(a, ref1)
    x = np.cos(roll) * ref1 + np.sin(roll) * ref2
    y = np.cross(a, x)
    return np.column_stack([x, y, a])


@dataclass
class ReachMap:
    """Fraction of reachable TCP poses on a grid over height, approach elevation and roll."""

    heights: np.ndarray  # (H,) metres, ascending
    elevations: np.ndarray  # (E,) radians, ascending, within [-pi/2, pi/2]
    rolls: np.ndarray  # (R,) radians, evenly spaced over [-pi, pi)
    values: np.ndarray  # (H, E, R) in [0, 1]
    robot: str = ""
    arm: str = ""

    def __post_init__(self):
        self.heights = np.asarray(self.heights, dtype=float)
        self.elevations = np.asarray(self.elevations, dtype=float)
        self.rolls = np.asarray(self.rolls, dtype=float)
        self.values = np.asarray(self.values, dtype=float)
        if self.values.shape != (len(self.heights), len(self.elevations), len(self.rolls)):
            raise ValueError(
                f"reach map values {self.values.shape} do not match its axes "
                f"({len(self.heights)}, {len(self.elevations)}, {len(self.rolls)})"
            )
        if len(self.rolls) < 2 or not np.allclose(
            np.diff(self.rolls), 2 * np.pi / len(self.rolls)
        ):
            raise ValueError("reach map rolls must be evenly spaced over the full circle")

    def lookup(self, R: np.ndarray, z: np.ndarray) -> np.ndarray:
        """
        Interpolated reachability of TCP poses (rotations (N, 3, 3), heights (N,)).

        0 outside the heights.
        """
        z = np.asarray(z, dtype=float).reshape(-1)
        e, r = placement_coordinates(R)
        ih, wh = _linear(self.heights, z)
        ie, we = _linear(self.elevations, e)
        n = len(self.rolls)
        u = ((r - self.rolls[0]) * (n / (2 * np.pi))) % n
        ir = np.clip(np.floor(u).astype(np.intp), 0, n - 1)
        wr = u - ir
        # Trilinear, as lerps along roll, then elevation, then height, on a table whose roll axis
        # repeats its first entry at the end (periodic), read with flat indices.
        table = np.concatenate([self.values, self.values[:, :, :1]], axis=2)
        se, sh = table.shape[2], table.shape[1] * table.shape[2]
        base = ih * sh + ie * se + ir
        flat = table.reshape(-1)

        def along_roll(offset):
            lo = np.take(flat, base + offset)
            return lo + wr * (np.take(flat, base + offset + 1) - lo)

        def lerp(a, b, w):
            return a + w * (b - a)

        out = lerp(
            lerp(along_roll(0), along_roll(se), we),
            lerp(along_roll(sh), along_roll(sh + se), we),
            wh,
        )
        inside = (z >= self.heights[0] - 1e-9) & (z <= self.heights[-1] + 1e-9)
        return np.where(inside, out, 0.0)

    def save(self, path) -> None:
        np.savez_compressed(
            path,
            heights=self.heights,
            elevations=self.elevations,
            rolls=self.rolls,
            values=self.values.astype(np.float32),
            robot=self.robot,
            arm=self.arm,
        )

    @classmethod
    def load(cls, path) -> "ReachMap":
        with np.load(path) as d:
            return cls(
                d["heights"],
                d["elevations"],
                d["rolls"],
                d["values"].astype(float),
                str(d["robot"]),
                str(d["arm"]),
            )


def _linear(axis: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """
    Return the lower index and the weight of the upper neighbour for linear interpolation.

    ``x`` is clamped to the axis.
    """
    x = np.clip(x, axis[0], axis[-1])
    i = np.clip(np.searchsorted(axis, x, side="right") - 1, 0, len(axis) - 2)
    w = (x - axis[i]) / (axis[i + 1] - axis[i])
    return i, np.clip(w, 0.0, 1.0)


@lru_cache(maxsize=8)
def _load_cached(path: str) -> ReachMap:
    return ReachMap.load(path)


@lru_cache(maxsize=32)
def load_reach_map(name: str) -> ReachMap:
    """
    Return a map by file name in config/ (e.g. ``reach_armar3_right.npz``) or by path.

    The map is read once per process.
    """
    p = Path(name)
    if not p.is_file():
        from ..paths import config_path

        p = config_path(name)
    if not p.is_file():
        raise FileNotFoundError(
            f"reach map {name!r} not found (looked in config/); make it with "
            "python -m affordance_ros.robot.capability"
        )
    return _load_cached(str(p.resolve()))
