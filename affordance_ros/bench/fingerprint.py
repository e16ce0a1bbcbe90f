"""
Fingerprints of what a refactor must not change: perception, visual grids and fused beliefs.

On the simulated kitchen as ARMAR-III's camera sees it from its start pose (640x480):
the extracted primitives, the visual grid of every affordance of config/affordances.yaml
and the joint beliefs after five selective observations on g_prismatic, each reduced
to a SHA-256 of its arrays. With ``--baseline TREE`` the same script runs in another
checkout (for example ``git worktree add /tmp/base <commit>``) in a fresh process and
the fingerprints are compared: a refactor that claims to change nothing a user sees
must print "identical". CPU times of the three steps are printed beside each other,
as ratios against the baseline of the same run, never asserted.

    python -m affordance_ros.bench.fingerprint [--baseline /tmp/base] [--rounds 3]
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]


def _sha(arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(str(a.dtype).encode() + str(a.shape).encode())
        h.update(a.tobytes())
    return h.hexdigest()[:16]


def _primitive_arrays(p):
    out = [np.asarray([p.id])]
    for name in sorted(vars(p)):
        v = getattr(p, name)
        if isinstance(v, (int, float, np.ndarray, list, tuple)) and not isinstance(v, bool):
            try:
                out.append(np.asarray(v, dtype=float))
            except (TypeError, ValueError):
                continue
    return out


def fingerprints() -> dict:
    """Return the fingerprints of this checkout and the CPU seconds of each step."""
    from ..affordances.hierarchy import Hierarchy, PropertyTable
    from ..core.generalization import SelectiveObservation
    from ..evidence.state import EvidenceState
    from ..validation.strategy import best_pose
    from .affordances import kitchen_primitives

    out = {"cpu": {}}
    t0 = time.process_time()
    prims = kitchen_primitives()
    out["cpu"]["perception"] = time.process_time() - t0
    out["primitives"] = {
        f"{type(p).__name__} {p.id}": _sha(_primitive_arrays(p)) for p in prims
    }
    h = Hierarchy.from_yaml()
    t0 = time.process_time()
    scene = h.sample(prims)
    visual = h.evaluate(scene)
    out["cpu"]["evaluation"] = time.process_time() - t0
    out["visual"] = {
        n: _sha([g.poses.positions, g.poses.quaternions, g.belief, g.disbelief])
        for n, g in visual.items()
    }
    layout = h.layout(scene)
    st = EvidenceState(h)
    st.set_properties(
        PropertyTable(h.property_masses(scene.primitives), [p.id for p in scene.primitives])
    )
    for n in h.order:
        st.offer_visual(n, visual[n], layout[n].scene_index, stamp=1)
    g = visual["g_prismatic"]
    pids = np.unique(g.poses.primitive_ids)
    t0 = time.process_time()
    for i in range(5):
        t = best_pose(g, int(pids[i % len(pids)]))
        obs = SelectiveObservation.create(
            t.position[0], t.quaternion[0], float(i % 2), float(1 - i % 2), 0.8, 0.05, np.pi / 8
        )
        st.add_observations("g_prismatic", [obs])
    out["cpu"]["fusion"] = time.process_time() - t0
    out["joint"] = {n: _sha([st.joint(n).belief, st.joint(n).disbelief]) for n in h.order}
    return out


PROBE = """
import importlib.util, json, sys
spec = importlib.util.spec_from_file_location("affordance_ros.bench._fingerprint", sys.argv[1])
mod = importlib.util.module_from_spec(spec)
spec.loader.exec_module(mod)
print(json.dumps(mod.fingerprints()))
"""


def run_in(tree: Path) -> dict:
    """
    Run this file's measurement in a fresh process on the checkout ``tree``.

    The package is imported from ``tree``, this module from here, so a baseline older than this
    script can be measured.
    """
    env = dict(os.environ, PYTHONPATH=str(tree))
    r = subprocess.run(
        [sys.executable, "-c", PROBE, str(Path(__file__).resolve())],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    if r.returncode != 0:
        raise RuntimeError(f"{tree}: exit {r.returncode}\n{r.stderr[-2000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def compare(a: dict, b: dict) -> list[str]:
    """Return the differences between two fingerprint sets (an empty list: identical)."""
    problems = []
    for part in ("primitives", "visual", "joint"):
        if set(a[part]) != set(b[part]):
            problems.append(
                f"{part}: names differ ({sorted(set(a[part]) ^ set(b[part]))})"
            )
        for k in sorted(set(a[part]) & set(b[part])):
            if a[part][k] != b[part][k]:
                problems.append(f"{part}: {k} differs")
    return problems


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="benchmark_fingerprint", description=__doc__.strip().split("\n\n")[0]
    )
    p.add_argument("--baseline", type=Path, default=None, help="another checkout to compare")
    p.add_argument("--rounds", type=int, default=3, help="alternating runs per tree")
    args = p.parse_args(argv)
    if args.baseline is None:
        r = fingerprints()
        for part in ("primitives", "visual", "joint"):
            print(f"{part}: {_sha([np.frombuffer(json.dumps(r[part]).encode(), np.uint8)])}")
        print("cpu s: " + ", ".join(f"{k} {v:.3f}" for k, v in r["cpu"].items()))
        return 0
    runs = {"this": [], "baseline": []}
    for i in range(args.rounds):
        order = (("this", REPO), ("baseline", args.baseline))
        for name, tree in order if i % 2 == 0 else order[::-1]:
            runs[name].append(run_in(tree))
    problems = []
    for r in runs["this"][1:] + runs["baseline"]:
        problems += compare(runs["this"][0], r)
    n = {k: len(runs["this"][0][k]) for k in ("primitives", "visual", "joint")}
    print(
        f"{n['primitives']} primitives, {n['visual']} visual grids, {n['joint']} joint beliefs "
        f"after 5 observations, {args.rounds} runs per tree: "
        + ("identical" if not problems else "DIFFERENT")
    )
    for line in sorted(set(problems)):
        print("  " + line)
    print("| step | CPU s, this tree (median) | baseline | ratio |")
    print("|---|---:|---:|---:|")
    for step in runs["this"][0]["cpu"]:
        a = statistics.median(r["cpu"][step] for r in runs["this"])
        b = statistics.median(r["cpu"][step] for r in runs["baseline"])
        print(f"| {step} | {a:.3f} | {b:.3f} | {a / b:.2f} |")
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
