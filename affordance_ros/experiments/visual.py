"""
Visual-only F1 of g_prismatic on a recorded session, with and without the reach map.

Reads the perceived primitives from a bag (the last ``/primitives``
message), evaluates ``g_prismatic`` with the hierarchy of
``config/affordances.yaml`` as it is and with its ``reach_map`` removed (the
hand alone), and scores both against the simulator's ground truth
(:mod:`.truth`, IK per pose). No ROS graph runs; about a minute.

    python -m affordance_ros.experiments.visual --bag bags/kitchen_armar3
"""

from __future__ import annotations

import argparse
import copy

SCENES = {"kitchen": "armar3"}


def primitives_from_bag(bag):
    from rclpy.serialization import deserialize_message

    from ..ros_msgs.primitives import primitives_from_msg
    from ..bags.io import import_msg_class, read_messages

    msgs = read_messages(bag, ["/primitives"])
    if not msgs:
        raise SystemExit(f"{bag}: no /primitives message")
    _, msgtype, _, raw = msgs[-1]
    prims, _ = primitives_from_msg(deserialize_message(raw, import_msg_class(msgtype)))
    return prims


def compare(bag, scene: str = "kitchen", eta: float = 0.5) -> list[dict]:
    from ..affordances.hierarchy import Hierarchy
    from ..sim import SimWorld
    from .scoring import pose_truth, reach_checker, scores

    prims = primitives_from_bag(bag)
    world = SimWorld(SCENES[scene], scene, camera={"width": 16, "height": 12})
    gt = world.ground_truth()
    reachable = reach_checker(world, SCENES[scene])
    world.close()
    with_map = Hierarchy.from_yaml()
    hand_only = copy.deepcopy(with_map)
    hand_only.affordances["g_prismatic"].params.pop("reach_map", None)
    rows, truth = [], None
    for label, h in (
        ("hand and reach map (config/affordances.yaml)", with_map),
        ("hand only", hand_only),
    ):
        grid = h.evaluate(h.sample(prims), eta=eta)["g_prismatic"]
        if truth is None:
            truth = pose_truth("g_prismatic", grid, prims, gt, reachable=reachable)
        rows.append({"variant": label, **scores(grid, truth)})
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="visual_f1", description=__doc__.strip().split("\n\n")[0])
    p.add_argument("--bag", default="bags/kitchen_armar3")
    p.add_argument("--scene", choices=sorted(SCENES), default="kitchen")
    args = p.parse_args(argv)
    rows = compare(args.bag, args.scene)
    print("| g_prismatic, visual only | F1 | TP | FP | FN | poses |")
    print("|---|---:|---:|---:|---:|---:|")
    for r in rows:
        print(
            f"| {r['variant']} | {r['f1']:.3f} | {r['tp']} | {r['fp']} | {r['fn']} |"
            f" {r['poses']} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
