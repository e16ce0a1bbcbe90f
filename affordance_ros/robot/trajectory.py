"""
What the executor sends to a robot driver and reads back from it.

Plain data, no ROS, no simulator: :class:`TrajectoryPoint` is one point of a
joint trajectory (what a trajectory_msgs/JointTrajectory point carries) and
:class:`JointStates` the measured joint state (a sensor_msgs/JointState).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np


@dataclass
class JointStates:
    """Measured state of every movable joint (base joints included for ARMAR-III)."""

    names: list[str]
    positions: np.ndarray
    velocities: np.ndarray
    efforts: np.ndarray  # applied motor force / torque
    stamp: float

    def as_dict(self) -> dict[str, float]:
        return dict(zip(self.names, (float(v) for v in self.positions)))


@dataclass
class TrajectoryPoint:
    """
    One point of a joint trajectory.

    Positions for the trajectory's joint names at a time from its start.
    """

    time_from_start: float
    positions: Sequence[float]
