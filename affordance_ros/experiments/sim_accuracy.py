"""
Perception accuracy on the simulator's scenes.

For each scene (kitchen with ARMAR-III, stepping with ARMAR-4) the robot's
camera renders the scene from several base poses; every noise-free point is
labelled with the true primitive it lies on (within 3 mm); the extractor
runs on the cloud; :func:`evaluation.evaluate` matches its output to the
truth (handle bars: radius within 5 mm and axis within 5 deg; surfaces of at
least 0.1 m^2 visible: normal within 3 deg; precision of everything found).

    python -m affordance_ros.experiments.sim_accuracy [--views 4] [--width 640 --height 480]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from ..perception.evaluation import Criteria, Evaluation, evaluate, format_table, truth_from_points
from ..perception.extraction import PrimitiveExtractor

# Base poses (x, y, yaw) per scene: the start pose and a few nearby views.
VIEWS = {
    "kitchen": [
        (0.3, 0.0, 0.0),
        (0.8, -0.8, 0.0),
        (0.8, 0.8, 0.0),
        (1.0, 0.0, 0.0),
        (0.5, 0.5, 0.2),
        (0.5, -0.5, -0.2),
    ],
    "stepping": [
        (0.0, 0.0, 0.0),
        (0.0, -1.0, 0.0),
        (0.0, 1.0, 0.0),
        (0.6, 0.0, 0.0),
        (0.0, 2.0, 0.0),
        (0.0, -2.0, 0.0),
    ],
}
ROBOT = {"kitchen": "armar3", "stepping": "armar4"}
LEAN = {
    "stepping": {"torso_pitch_joint": 0.4}
}  # ARMAR-4 leans to see the ground in front of its feet


def evaluate_scene(
    scene: str,
    views: int,
    width: int,
    height: int,
    label_distance: float = 0.003,
    criteria: Criteria | None = None,
) -> Evaluation:
    from ..sim import SimWorld

    c = criteria or Criteria()
    world = SimWorld(ROBOT[scene], scene, camera={"width": width, "height": height})
    extractor = PrimitiveExtractor(track=False)
    total = Evaluation()
    try:
        gt = world.ground_truth()
        prims = [p.primitive for p in gt.primitives]
        labels = [p.role for p in gt.primitives]
        index = {p.id: i for i, p in enumerate(prims)}
        from ..sim.ground_truth import distance_to_primitives

        for x, y, yaw in VIEWS[scene][:views]:
            world.reset()
            world.reset_base(x, y, yaw)
            if scene in LEAN:
                world.set_joint_targets(LEAN[scene])
            world.run_until_idle(3.0)
            frame = world.render_camera(exclude_robot=True)
            pts = frame.points.reshape(-1, 3)
            valid = np.all(np.isfinite(pts), axis=1)
            d, pid = distance_to_primitives(pts[valid], prims, max_distance=label_distance)
            point_index = np.array([index.get(int(i), -1) for i in pid])
            truth = truth_from_points(
                prims,
                labels,
                pts[valid],
                point_index,
                view_point=frame.pose[:3, 3],
                max_incidence_deg=c.plane_max_incidence_deg,
            )
            t0 = time.perf_counter()
            result = extractor.extract(frame.points, sensor_origin=frame.pose[:3, 3])
            elapsed = time.perf_counter() - t0
            ev = evaluate(truth, result.primitives, c, view_point=frame.pose[:3, 3])
            ev.times.append(elapsed)
            total.extend(ev)
    finally:
        world.close()
    return total


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="perception_accuracy",
        description=__doc__.strip().split("\n\n")[0],
    )
    p.add_argument("--scenes", nargs="+", default=["kitchen", "stepping"], choices=sorted(VIEWS))
    p.add_argument("--views", type=int, default=4, help="camera views per scene (at most 6)")
    p.add_argument("--width", type=int, default=640)
    p.add_argument("--height", type=int, default=480)
    args = p.parse_args(argv)
    rows = []
    for scene in args.scenes:
        ev = evaluate_scene(scene, args.views, args.width, args.height)
        rows.append((
            f"{scene} ({ROBOT[scene]}, {args.views} views, {args.width}x{args.height})",
            ev.summary(),
        ))
    print(format_table(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
