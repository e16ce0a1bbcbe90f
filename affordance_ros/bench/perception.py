"""
Benchmark: 640 x 480 organized clouds -> primitives, simulated and real.

The simulated cloud is the synthetic kitchen of :mod:`affordance_ros.perception.synthetic`
(ray-cast boxes, cylinders and spheres with depth noise) packed into a
sensor_msgs/PointCloud2 with float32 x, y, z, as the node receives it. Each
repetition parses the message, extracts the primitives (with id tracking, as
the node does) and encodes them as a MarkerArray; the median time of every
stage and of the whole is printed.

``--real`` adds the shipped real clouds (test/data/real, Kinect v1-class,
with the ``kinect_v1`` sensor preset), each run the same way in the same
process, and reports their median and worst time beside the simulated cloud's,
which is the same-run baseline (ratios real / simulated). ``--first-call``
starts a fresh process per cloud and reports the first extraction after the
node's warm-up against the later ones (and without the warm-up).

    python -m affordance_ros.bench.perception --repeats 30
    python -m affordance_ros.bench.perception --repeats 15 --real --first-call
    python -m affordance_ros.bench.perception --repeats 5 --real --baseline ../wt-base

``--baseline TREE`` times ``PrimitiveExtractor.extract`` on each real cloud with this tree's code
and with the code of another checkout, in alternating fresh processes of the same run (same load),
and prints both with their ratios (wall median, wall worst, CPU median).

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


def run(
    repeats: int = 20,
    warmup: int = 2,
    seed: int = 0,
    noise=(0.0005, 0.001),
    width: int = 640,
    height: int = 480,
) -> dict:
    """
    Time ``repeats`` extractions of one synthetic kitchen cloud.

    returns medians in milliseconds.
    """
    from ..perception.extraction import STAGES, PrimitiveExtractor
    from ..perception.params import load_params
    from ..perception.synthetic import kitchen_camera, kitchen_scene, render
    from ..ros_msgs.pointcloud import create_xyz_cloud, extract_from_msg
    from ..ros_msgs.primitives import primitives_to_marker_array

    camera = kitchen_camera(width=width, height=height)
    frame = render(kitchen_scene(seed), camera, noise_a=noise[0], noise_b=noise[1], rng=seed)
    msg = create_xyz_cloud(frame.points, frame_id="world")
    # every repetition extracts (a repeat of a bit-identical cloud is otherwise reused: timed
    # separately below)
    params = load_params(
        overrides={"sensor_origin": [float(v) for v in camera.position], "reuse_identical": False}
    )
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
        raise AssertionError(
            "repetitions gave different primitives (the pipeline should be deterministic)"
        )
    # the same message again with reuse_identical (a new stamp of an unchanged view): compared, not
    # extracted
    reuse = PrimitiveExtractor(params.replace(reuse_identical=True), track=True)
    extract_from_msg(reuse, msg)
    reused = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        again = extract_from_msg(reuse, msg)
        primitives_to_marker_array(again.primitives)
        reused.append(time.perf_counter() - t0)
        if _signature(again) != signatures[0] or not again.stats.get("reused_identical"):
            raise AssertionError("a reused result differs from the extracted one")
    med = {s: 1000 * statistics.median(v) for s, v in per_stage.items() if v}
    return {
        "points": int(width * height),
        "repeats": repeats,
        "noise": list(noise),
        "seed": seed,
        "median_ms": 1000 * statistics.median(totals),
        "min_ms": 1000 * min(totals),
        "max_ms": 1000 * max(totals),
        "stages_median_ms": med,
        "reused_median_ms": 1000 * statistics.median(reused),
        "planes": len(result.planes),
        "cylinders": len(result.cylinders),
        "spheres": len(result.spheres),
        "stats": {
            k: float(v) if isinstance(v, (float, np.floating)) else int(v)
            for k, v in result.stats.items()
        },
    }


def run_real(names, repeats: int = 15, warmup: int = 2, sensor: str = "kinect_v1") -> list[dict]:
    """
    Time each shipped real cloud like :func:`run` (message in, markers out).

    medians and maxima in ms.
    """
    from ..perception.extraction import PrimitiveExtractor
    from ..perception.params import load_params
    from ..perception.pcd import read_pcd, xyz_array
    from ..perception.real_clouds import REAL
    from ..ros_msgs.pointcloud import create_xyz_cloud, extract_from_msg
    from ..ros_msgs.primitives import primitives_to_marker_array

    params = load_params(sensor=sensor).replace(reuse_identical=False)
    out = []
    for name in names:
        msg = create_xyz_cloud(xyz_array(read_pcd(REAL / name)), frame_id="camera_optical")
        extractor = PrimitiveExtractor(params, track=True)
        for _ in range(warmup):
            extract_from_msg(extractor, msg)
        totals, signatures, stages = [], [], {}
        for _ in range(repeats):
            t0 = time.perf_counter()
            result = extract_from_msg(extractor, msg)
            primitives_to_marker_array(result.primitives)
            totals.append(time.perf_counter() - t0)
            signatures.append(_signature(result))
            for s, v in result.timings.items():
                stages.setdefault(s, []).append(v)
        if any(sig != signatures[0] for sig in signatures):
            raise AssertionError(f"{name}: repetitions gave different primitives")
        out.append({
            "cloud": name,
            "median_ms": 1000 * statistics.median(totals),
            "max_ms": 1000 * max(totals),
            "stages_median_ms": {s: 1000 * statistics.median(v) for s, v in stages.items()},
            "planes": len(result.planes),
            "cylinders": len(result.cylinders),
            "spheres": len(result.spheres),
        })
    return out


_FIRST_CALL = """
import sys, time
t0 = time.perf_counter()
from affordance_ros.perception.extraction import PrimitiveExtractor
from affordance_ros.perception.params import load_params
from affordance_ros.perception.pcd import read_pcd, xyz_array
from affordance_ros.perception.warmup import warm_up
params = load_params(sensor="kinect_v1").replace(reuse_identical=False)
xyz = xyz_array(read_pcd(sys.argv[1]))
t1 = time.perf_counter()
if sys.argv[2] == "1":
    warm_up(params)
t2 = time.perf_counter()
ex = PrimitiveExtractor(params)
times = []
for _ in range(4):
    t = time.perf_counter(); ex.extract(xyz); times.append(time.perf_counter() - t)
print(t2 - t1, *times)
"""


_TIMED = """
import json, sys, time
from affordance_ros.perception.extraction import PrimitiveExtractor
from affordance_ros.perception.params import load_params
from affordance_ros.perception.pcd import read_pcd, xyz_array
params = load_params(sensor="kinect_v1").replace(reuse_identical=False)
xyz = xyz_array(read_pcd(sys.argv[1]))
ex = PrimitiveExtractor(params, track=True)
for _ in range(int(sys.argv[3])):
    ex.extract(xyz)
wall, cpu = [], []
for _ in range(int(sys.argv[2])):
    c = time.process_time()
    t = time.perf_counter()
    r = ex.extract(xyz)
    wall.append(time.perf_counter() - t)
    cpu.append(time.process_time() - c)
sig = [(p.kind, p.inliers, round(float(p.residual), 9)) for p in r.primitives]
print(json.dumps({"wall": wall, "cpu": cpu, "signature": sig}))
"""


def _timed_child(tree, cloud, repeats: int, warmup: int) -> dict:
    """Time ``extract`` on one organized cloud in a fresh process running the code of ``tree``."""
    import os
    import subprocess

    env = dict(os.environ, PYTHONPATH=str(tree))
    proc = subprocess.run(
        [sys.executable, "-c", _TIMED, str(cloud), str(repeats), str(warmup)],
        capture_output=True,
        text=True,
        check=True,
        cwd=str(tree),
        env=env,
    )
    return json.loads(proc.stdout)


def against_baseline(names, baseline, repeats: int = 10, rounds: int = 3, warmup: int = 2):
    """
    Time each real cloud with this tree's code and with ``baseline``'s, alternately, in one run.

    ``PrimitiveExtractor.extract`` on the organized (480, 640, 3) array with the ``kinect_v1``
    preset (the sensor preset of the graph for these clouds). Per cloud, ``rounds`` times: a fresh
    process of the baseline tree (a checkout of another commit, for example a ``git worktree``),
    then one of this tree, each timing ``repeats`` extractions after ``warmup``; so both see the
    same load. Returns per cloud the medians and maxima of wall and CPU time (ms) of both and
    whether they gave the same primitives (kind, inliers, residual).
    """
    import os
    from pathlib import Path

    from ..perception.real_clouds import REAL

    here = Path(__file__).resolve().parents[2]
    out = []
    for name in names:
        runs = {"this": [], "base": []}
        for _ in range(rounds):
            for key, tree in (("base", Path(baseline)), ("this", here)):
                runs[key].append(_timed_child(tree, REAL / name, repeats, warmup))
        row = {"cloud": name, "load": os.getloadavg()[0]}
        for key, rs in runs.items():
            wall = [1000 * v for r in rs for v in r["wall"]]
            cpu = [1000 * v for r in rs for v in r["cpu"]]
            row[key] = {
                "median_ms": statistics.median(wall),
                "max_ms": max(wall),
                "cpu_median_ms": statistics.median(cpu),
            }
        row["same_primitives"] = runs["this"][0]["signature"] == runs["base"][0]["signature"]
        out.append(row)
    return out


def format_baseline(rows, baseline) -> str:
    lines = [
        "",
        f"same run, this tree against {baseline} (alternating fresh processes):",
        "",
        (
            "| cloud | median (ms) | worst (ms) | baseline median (ms) | baseline worst (ms) |"
            " median ratio | worst ratio | CPU ratio | same primitives | load |"
        ),
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        a, b = r["this"], r["base"]
        lines.append(
            f"| {r['cloud']} | {a['median_ms']:.0f} | {a['max_ms']:.0f} | {b['median_ms']:.0f} |"
            f" {b['max_ms']:.0f} | {a['median_ms'] / b['median_ms']:.2f} |"
            f" {a['max_ms'] / b['max_ms']:.2f} | {a['cpu_median_ms'] / b['cpu_median_ms']:.2f} |"
            f" {'yes' if r['same_primitives'] else 'no'} | {r['load']:.1f} |"
        )
    return "\n".join(lines)


def first_call(names, warm: bool = True) -> list[dict]:
    """
    Per cloud, in a fresh process.

    (warm-up time,) first extraction, median of the next three (ms).
    """
    import subprocess

    from ..perception.real_clouds import REAL

    out = []
    for name in names:
        proc = subprocess.run(
            [sys.executable, "-c", _FIRST_CALL, str(REAL / name), "1" if warm else "0"],
            capture_output=True,
            text=True,
            check=True,
        )
        w, first, *later = (float(v) for v in proc.stdout.split())
        out.append({
            "cloud": name,
            "warm_up": warm,
            "warm_up_ms": 1000 * w,
            "first_ms": 1000 * first,
            "later_median_ms": 1000 * statistics.median(later),
            "ratio": first / statistics.median(later),
        })
    return out


def format_real(sim: dict, real: list[dict], first: list[dict]) -> str:
    lines = [
        "",
        f"same run, baseline = the simulated cloud above ({sim['median_ms']:.1f} ms median):",
        "",
        (
            "| cloud | median (ms) | worst (ms) | median / simulated | planes | cylinders |"
            " spheres | slowest stages (ms) |"
        ),
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in real:
        top = sorted(r["stages_median_ms"].items(), key=lambda kv: -kv[1])[:3]
        lines.append(
            f"| {r['cloud']} | {r['median_ms']:.0f} | {r['max_ms']:.0f} |"
            f" {r['median_ms'] / sim['median_ms']:.2f} | {r['planes']} | {r['cylinders']} |"
            f" {r['spheres']} | "
            + ", ".join(f"{k} {v:.0f}" for k, v in top)
            + " |"
        )
    if first:
        lines += [
            "",
            (
                "| cloud | warm-up at start | warm-up (ms) | first cloud (ms) | later clouds,"
                " median (ms) | first / later |"
            ),
            "|---|---|---|---|---|---|",
        ]
        for r in first:
            lines.append(
                f"| {r['cloud']} | {'yes' if r['warm_up'] else 'no'} | {r['warm_up_ms']:.0f} | "
                f"{r['first_ms']:.0f} | {r['later_median_ms']:.0f} | {r['ratio']:.2f} |"
            )
    return "\n".join(lines)


def format_report(r: dict) -> str:
    lines = [
        (
            f"primitive extraction, {r['points']:,} points (synthetic kitchen, seed {r['seed']},"
            f" noise {r['noise'][0] * 1000:g} mm + {r['noise'][1] * 1000:g} mm/m^2 z^2),"
            f" {r['repeats']} repetitions"
        ),
        f"result: {r['planes']} planes, {r['cylinders']} cylinders, {r['spheres']} spheres",
        "",
        "| stage | median (ms) |",
        "|---|---|",
    ]
    for s, v in r["stages_median_ms"].items():
        lines.append(f"| {s} | {v:.1f} |")
    lines.append(
        f"| **total** (parse + extract + markers) | **{r['median_ms']:.1f}** "
        f"(min {r['min_ms']:.1f}, max {r['max_ms']:.1f}) |"
    )
    lines.append(
        f"| the same message again, reused (reuse_identical) | {r['reused_median_ms']:.1f} |"
    )
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.strip().split("\n")[0])
    ap.add_argument("--repeats", type=int, default=20)
    ap.add_argument("--warmup", type=int, default=2)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--noise",
        type=float,
        nargs=2,
        default=(0.0005, 0.001),
        metavar=("A", "B"),
        help="depth noise sigma = A + B z^2 (metres)",
    )
    ap.add_argument("--width", type=int, default=640)
    ap.add_argument("--height", type=int, default=480)
    ap.add_argument(
        "--real", action="store_true", help="also time the shipped real clouds (test/data/real)"
    )
    ap.add_argument(
        "--first-call",
        action="store_true",
        help=(
            "with --real: first extraction after start, with and without warm-up, fresh processes"
        ),
    )
    ap.add_argument(
        "--baseline",
        metavar="TREE",
        help=(
            "with --real: also time the real clouds with the code of this checkout (e.g. a git"
            " worktree of an older commit), alternating with this tree's, and print the ratios"
        ),
    )
    ap.add_argument(
        "--rounds", type=int, default=3, help="with --baseline: alternations per cloud"
    )
    ap.add_argument("--json", help="also write the numbers to this file")
    args = ap.parse_args(argv)
    r = run(args.repeats, args.warmup, args.seed, tuple(args.noise), args.width, args.height)
    print(format_report(r))
    if args.real:
        from ..perception.real_clouds import CLOUDS

        r["real"] = run_real(CLOUDS, args.repeats, args.warmup)
        r["first_call"] = (
            first_call(["office1.pcd"], True) + first_call(["office1.pcd"], False)
            if args.first_call
            else []
        )
        print(format_real(r, r["real"], r["first_call"]))
        if args.baseline:
            r["baseline"] = against_baseline(
                CLOUDS, args.baseline, args.repeats, args.rounds, args.warmup
            )
            print(format_baseline(r["baseline"], args.baseline))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(r, fh, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
