"""Benchmark: one 640 x 480 organized cloud -> primitives (issue 4, section 4).

The cloud is the synthetic kitchen of :mod:`affordance_ros.perception.synthetic`
(ray-cast boxes, cylinders and spheres with depth noise) packed into a
sensor_msgs/PointCloud2 with float32 x, y, z, as the node receives it. Each
repetition parses the message, extracts the primitives (with id tracking, as
the node does) and encodes them as a MarkerArray; the median time of every
stage and of the whole is printed.

    python -m affordance_ros.bench.perception --repeats 30

The script checks that every repetition gives the same primitives (the
pipeline is deterministic); it never asserts on timings.
"""
from __future__ import annotations

import argparse
import json
import statistics
import sys
import time

import numpy as np


def _signature(result) -> list:
    return [(p.kind, p.id, p.inliers, round(float(p.residual), 9)) for p in result.primitives]


def run(repeats: int = 20, warmup: int = 2, seed: int = 0, noise=(0.0005, 0.001), width: int = 640,
        height: int = 480) -> dict:
    """Time ``repeats`` extractions of one synthetic kitchen cloud; returns medians in milliseconds."""
    from ..perception.extraction import STAGES, PrimitiveExtractor
    from ..perception.params import load_params
    from ..perception.synthetic import kitchen_camera, kitchen_scene, render
    from ..ros_msgs.pointcloud import create_xyz_cloud, extract_from_msg
    from ..ros_msgs.primitives import primitives_to_marker_array

    camera = kitchen_camera(width=width, height=height)
    frame = render(kitchen_scene(seed), camera, noise_a=noise[0], noise_b=noise[1], rng=seed)
    msg = create_xyz_cloud(frame.points, frame_id="world")
    params = load_params(overrides={"sensor_origin": [float(v) for v in camera.position]})
    extractor = PrimitiveExtractor(params, track=True)
    for _ in range(warmup):
        extract_from_msg(extractor, msg)
    totals, per_stage, signatures = [], {s: [] for s in ("parse", *STAGES, "to_markers")}, []
    result = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        result = extract_from_msg(extractor, msg)
        t1 = time.perf_counter()
        primitives_to_marker_array(result.primitives)
        t2 = time.perf_counter()
        totals.append(t2 - t0)
        for s, v in result.timings.items():
            per_stage[s].append(v)
        per_stage["to_markers"].append(t2 - t1)
        signatures.append(_signature(result))
    if any(sig != signatures[0] for sig in signatures):
        raise AssertionError("repetitions gave different primitives (the pipeline should be deterministic)")
    med = {s: 1000 * statistics.median(v) for s, v in per_stage.items() if v}
    return {
        "points": int(width * height), "repeats": repeats, "noise": list(noise), "seed": seed,
        "median_ms": 1000 * statistics.median(totals), "min_ms": 1000 * min(totals),
        "max_ms": 1000 * max(totals), "stages_median_ms": med,
        "planes": len(result.planes), "cylinders": len(result.cylinders), "spheres": len(result.spheres),
        "stats": {k: (float(v) if isinstance(v, (float, np.floating)) else int(v)) for k, v in result.stats.items()},
    }


def format_report(r: dict) -> str:
    lines = [f"primitive extraction, {r['points']:,} points (synthetic kitchen, seed {r['seed']}, noise "
             f"{r['noise'][0] * 1000:g} mm + {r['noise'][1] * 1000:g} mm/m^2 z^2), {r['repeats']} repetitions",
             f"result: {r['planes']} planes, {r['cylinders']} cylinders, {r['spheres']} spheres", "",
             "| stage | median (ms) |", "|---|---|"]
    for s, v in r["stages_median_ms"].items():
        lines.append(f"| {s} | {v:.1f} |")
    lines.append(f"| **total** (parse + extract + markers) | **{r['median_ms']:.1f}** "
                 f"(min {r['min_ms']:.1f}, max {r['max_ms']:.1f}) |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--warmup", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--noise", type=float, nargs=2, default=(0.0005, 0.001), metavar=("A", "B"),
                    help="depth noise sigma = A + B z^2 (metres)")
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument("--json", help="also write the numbers to this file")
    args = ap.parse_args(argv)
    r = run(args.repeats, args.warmup, args.seed, tuple(args.noise), args.width, args.height)
    print(format_report(r))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(r, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
