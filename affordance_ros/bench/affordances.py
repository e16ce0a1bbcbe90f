"""
Benchmark of visual affordance detection (step S4) and of evidence fusion (a script, not a test).

Part 1, the belief evaluator: every affordance of config/affordances.yaml
over the primitives ARMAR-III perceives in the simulated kitchen (640x480
cloud, extractor defaults) at 2.5 cm and 16 orientations. Reports the median
of ``--repeats`` runs of pose sampling, of the evaluation and of both, with the time
of each affordance (as the bottom chart of the paper's Fig. 12), and saves a
bar chart.

Part 2, evidence fusion: one selective observation (a grasp on a handle)
fused into the joint beliefs of every affordance of the same scene, with the
dependent affordances updated and every changed grid serialized to its
PointCloud2 (what evidence_fusion does before publishing); and resident
memory with 10^6-pose grids for 8 affordances.

    python -m affordance_ros.bench.affordances [--repeats 9] [--plot docs/img/affordance_times.png]
"""

from __future__ import annotations

import argparse
import resource
import time

import numpy as np


def kitchen_primitives(width: int = 640, height: int = 480):
    """
    Return the primitives of what ARMAR-III's camera sees from its start pose in the kitchen.

    The camera's points go through the extractor.
    """
    from ..perception import PrimitiveExtractor
    from ..sim import SimWorld

    w = SimWorld("armar3", "kitchen", camera={"width": width, "height": height})
    try:
        fr = w.render_camera(exclude_robot=True)
        return (
            PrimitiveExtractor(track=False)
            .extract(fr.points, sensor_origin=fr.pose[:3, 3])
            .primitives
        )
    finally:
        w.close()


def time_evaluation(h, prims, repeats: int) -> dict:
    from ..affordances import geometry
    from ..affordances.hierarchy import PropertyTable

    samples, totals, per = [], [], {n: [] for n in h.order}
    for _ in range(repeats):
        # Every repeat as a new scene would be: nothing memoized from the previous one (plane
        # edges).
        geometry.clear_caches()
        t0 = time.perf_counter()
        scene = h.sample(prims)
        t1 = time.perf_counter()
        layout = h.layout(scene)
        elementary = {}
        for n in layout:
            if h.affordances[n].elementary is not None:
                ts = time.perf_counter()
                elementary[n] = h.elementary_grid(n, scene, layout[n], 0.5)
                per[n].append(time.perf_counter() - ts)
        props = PropertyTable(
            h.property_masses(scene.primitives), [p.id for p in scene.primitives]
        )
        clock = {"t": time.perf_counter()}

        def hook(name, grid):
            now = time.perf_counter()
            if h.affordances[name].elementary is None:
                per[name].append(now - clock["t"])
            clock["t"] = time.perf_counter()
            return grid

        h.evaluate_rules(layout, elementary, props, hook)
        t2 = time.perf_counter()
        samples.append(t1 - t0)
        totals.append(t2 - t1)
    return {
        "sample": float(np.median(samples)),
        "evaluate": float(np.median(totals)),
        "both": float(np.median(np.add(samples, totals))),
        "per": {n: float(np.median(v)) for n, v in per.items()},
        "poses": len(scene.poses),
        "pairs": len(scene.pairs),
        "grid_sizes": {n: len(layout[n].scene_index) for n in layout},
    }


def time_fusion(h, prims, repeats: int) -> dict:
    from ..affordances.hierarchy import PropertyTable
    from ..core.generalization import SelectiveObservation
    from ..evidence.state import EvidenceState
    from ..ros_msgs.belief_grid import grid_to_msg
    from ..validation.strategy import best_pose

    scene = h.sample(prims)
    visual = h.evaluate(scene)
    layout = h.layout(scene)
    props = PropertyTable(h.property_masses(scene.primitives), [p.id for p in scene.primitives])
    st = EvidenceState(h)
    st.set_properties(props)
    for n in h.order:
        st.offer_visual(n, visual[n], layout[n].scene_index, stamp=1)
    g = visual["g_prismatic"]
    pids = np.unique(g.poses.primitive_ids)
    fuse, publish, changed = [], [], []
    for i in range(repeats):
        t = best_pose(g, int(pids[i % len(pids)]))
        obs = SelectiveObservation.create(
            t.position[0], t.quaternion[0], 1.0, 0.0, 0.8, 0.05, np.pi / 8
        )
        t0 = time.perf_counter()
        names = st.add_observations("g_prismatic", [obs])
        t1 = time.perf_counter()
        for n in names:
            grid_to_msg(st.joint(n), st.states[n].placed.scene_index)
        t2 = time.perf_counter()
        fuse.append(t1 - t0)
        publish.append(t2 - t1)
        changed.append(len(names))
    return {
        "fuse": float(np.median(fuse)),
        "publish": float(np.median(publish)),
        "total": float(np.median(np.add(fuse, publish))),
        "changed": int(np.median(changed)),
        "poses": sum(len(s.joint) for s in st.states.values()),
    }


EIGHT = """
hand: {}
properties:
  horizontal: {function: horizontal, certainty: 0.95}
  vertical: {function: vertical, certainty: 0.95}
  large: {function: large, certainty: 0.9}
  immobile: {function: immobile, certainty: 0.6}
  movable: {rule: NOT immobile}
affordances:
  g_platform: {elementary: platform_grasp, applies_to: [plane]}
  support: {rule: g_platform AND horizontal AND immobile}
  lean: {rule: g_platform AND vertical AND immobile}
  push: {rule: g_platform AND movable}
  lift: {rule: g_platform AND movable AND NOT large}
  climb: {rule: support AND large}
  step: {rule: support AND NOT large}
  wipe: {rule: g_platform AND horizontal}
"""


def memory_with_million_poses() -> dict:
    """
    Measure the resident memory of the fusion state with 8 affordances of 10^6 poses each.

    It is measured after one observation.
    """
    import yaml

    from ..affordances.hierarchy import Hierarchy, PropertyTable
    from ..core.generalization import SelectiveObservation
    from ..core.primitives import Plane
    from ..evidence.state import EvidenceState

    def rss_mb():
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1]) / 1024.0
        return float("nan")

    before = rss_mb()
    h = Hierarchy(yaml.safe_load(EIGHT))
    side = 250 * 0.025
    plane = Plane(
        0,
        np.array([0.0, 0.0, 1.0]),
        0.0,
        np.array([[0, 0, 0], [side, 0, 0], [side, side, 0], [0, side, 0]], dtype=float) - 0.0125,
    )
    scene = h.sample([plane], 0.025, 16)
    visual = h.evaluate(scene)
    layout = h.layout(scene)
    st = EvidenceState(h)
    st.set_properties(PropertyTable(h.property_masses([plane]), [0]))
    for n in h.order:
        st.offer_visual(n, visual[n], layout[n].scene_index, stamp=1)
    del visual
    from ..nodes.common import release_free_memory

    release_free_memory()  # as evidence_fusion does after adopting a view
    t0 = time.perf_counter()
    st.add_observations(
        "g_platform",
        [
            SelectiveObservation.create(
                [3.0, 3.0, 0.0], [1.0, 0, 0, 0], 1.0, 0.0, 0.8, 0.05, np.pi / 8
            )
        ],
    )
    fuse = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return {
        "poses": len(scene.poses),
        "affordances": len(h.order),
        "rss_mb": rss_mb(),
        "before_mb": before,
        "peak_mb": peak,
        "fuse_s": fuse,
    }


def plot(path, per: dict, title: str) -> None:
    from ..core.render import _pyplot

    plt = _pyplot()
    names = list(per)
    fig, ax = plt.subplots(figsize=(9, 3.6))
    ax.bar(range(len(names)), [1e3 * per[n] for n in names], color="C0")
    ax.set_xticks(range(len(names)))
    ax.set_xticklabels(names, rotation=40, ha="right")
    ax.set_ylabel("median time (ms)")
    ax.set_title(title, fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    from ..affordances.hierarchy import Hierarchy

    p = argparse.ArgumentParser(
        prog="benchmark_affordances",
        description=__doc__.strip().split("\n\n")[0],
    )
    p.add_argument("--repeats", type=int, default=9)
    p.add_argument("--plot", default="results/affordance_times.png")
    p.add_argument("--skip-memory", action="store_true")
    args = p.parse_args(argv)
    h = Hierarchy.from_yaml()
    prims = kitchen_primitives()
    r = time_evaluation(h, prims, args.repeats)
    print(
        f"kitchen: {len(prims)} perceived primitives -> {r['poses']:,} poses and {r['pairs']:,}"
        f" pose pairs at 2.5 cm / 16 orientations (median of {args.repeats})"
    )
    print(
        f"\n| step | median time |\n|---|---:|\n| pose sampling | {1e3 * r['sample']:.1f} ms |\n"
        f"| evaluating all {len(h.order)} affordances | {1e3 * r['evaluate']:.1f} ms |\n"
        f"| both (a new scene from primitives to every grid) | {1e3 * r['both']:.1f} ms |"
    )
    print("\n| affordance | poses | median time |\n|---|---:|---:|")
    for n in h.order:
        print(f"| {n} | {r['grid_sizes'][n]:,} | {1e3 * r['per'][n]:.1f} ms |")
    from pathlib import Path

    Path(args.plot).parent.mkdir(parents=True, exist_ok=True)
    plot(
        args.plot,
        r["per"],
        f"Time per affordance, ARMAR-III kitchen ({r['poses']:,} poses; "
        f"evaluation median {1e3 * r['evaluate']:.0f} ms)",
    )
    print(f"\nplot: {args.plot}")
    f = time_fusion(h, prims, args.repeats)
    print(
        f"\nfusion: one observation on g_prismatic -> {f['changed']} affordances updated and"
        f" serialized ({f['poses']:,} poses in all grids): fuse {1e3 * f['fuse']:.1f} ms +"
        f" messages {1e3 * f['publish']:.1f} ms = {1e3 * f['total']:.1f} ms (median)"
    )
    if not args.skip_memory:
        # In a fresh process that imports only what the fusion node imports (not the simulator and
        # Open3D, which this benchmark needed for the kitchen primitives).
        import json
        import subprocess
        import sys

        code = (
            "import json; from affordance_ros.bench.affordances import memory_with_million_poses"
            " as m; print(json.dumps(m()))"
        )
        m = json.loads(
            subprocess.run(
                [sys.executable, "-c", code], capture_output=True, text=True, check=True
            )
            .stdout.strip()
            .splitlines()[-1]
        )
        print(
            f"memory: {m['affordances']} affordances x {m['poses']:,} poses: resident"
            f" {m['rss_mb']:.0f} MB (peak {m['peak_mb']:.0f} MB, {m['before_mb']:.0f} MB before"
            f" building them); one observation fused in {1e3 * m['fuse_s']:.0f} ms"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
