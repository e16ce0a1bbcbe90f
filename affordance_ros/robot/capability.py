r"""
Build the reach map (capability map) of an arm by inverse kinematics: see affordances/reach_map.py.

Every cell (height z, approach elevation e, roll r) is one TCP pose; it is 1
when :meth:`ReachPlanner.place_base` finds a base placement (open floor, no
obstacles) from which the arm's IK reaches it within the planner's
tolerances, else 0. The robot model is the same one the validation executor
plans with, so the map is a summary of the executor's own reachability test.

    python -m affordance_ros.robot.capability --robot armar3 --arm right \
        --output config/reach_armar3_right.npz          # about 10 min on 2 cores
"""

from __future__ import annotations

import argparse
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from ..affordances.reach_map import ReachMap, tcp_rotation

DEFAULT_HEIGHTS = (0.1, 1.9, 0.05)  # start, stop (inclusive), step, metres
DEFAULT_ELEVATIONS = 13  # -90 .. 90 deg
DEFAULT_ROLLS = 16


def _row(args) -> np.ndarray:
    robot, arm, z, elevations, rolls = args
    from .kinematics import make_pose
    from .reach import ReachPlanner
    from .spec import load_robot_spec

    planner = ReachPlanner(load_robot_spec(robot))
    out = np.zeros((len(elevations), len(rolls)))
    for i, e in enumerate(elevations):
        for j, r in enumerate(rolls):
            T = make_pose(np.array([2.0, 0.0, z]), tcp_rotation(e, r))
            bp = planner.place_base(T, arm, check_obstacles=False)
            out[i, j] = 1.0 if bp is not None and bp.success else 0.0
    return out


def build(
    robot: str = "armar3",
    arm: str = "right",
    heights=None,
    elevations=None,
    rolls=None,
    workers: int = 2,
) -> ReachMap:
    if heights is None:
        a, b, s = DEFAULT_HEIGHTS
        heights = np.round(np.arange(a, b + s / 2, s), 6)
    elevations = (
        np.linspace(-np.pi / 2, np.pi / 2, DEFAULT_ELEVATIONS)
        if elevations is None
        else elevations
    )
    rolls = (
        (np.arange(DEFAULT_ROLLS) * 2 * np.pi / DEFAULT_ROLLS - np.pi) if rolls is None else rolls
    )
    jobs = [(robot, arm, float(z), np.asarray(elevations), np.asarray(rolls)) for z in heights]
    if workers > 1:
        with ProcessPoolExecutor(workers) as ex:
            rows = list(ex.map(_row, jobs))
    else:
        rows = [_row(j) for j in jobs]
    return ReachMap(
        np.asarray(heights), np.asarray(elevations), np.asarray(rolls), np.stack(rows), robot, arm
    )


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="capability", description=__doc__.strip().split("\n\n")[0])
    p.add_argument("--robot", default="armar3")
    p.add_argument("--arm", default="right")
    p.add_argument("--output", required=True)
    p.add_argument("--workers", type=int, default=2)
    args = p.parse_args(argv)
    t0 = time.monotonic()
    m = build(args.robot, args.arm, workers=args.workers)
    m.save(args.output)
    print(
        f"{args.output}: {m.values.shape} cells, {m.values.mean():.1%} reachable, "
        f"{time.monotonic() - t0:.0f} s"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
