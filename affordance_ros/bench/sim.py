"""
Benchmark of the simulation core (a script, not a test).

For each robot (ARMAR-III, ARMAR-4) in each scene (kitchen, stepping):

* camera frames per second: :meth:`SimWorld.render_camera` end to end
  (TinyRenderer depth image + metric depth + world-frame organized cloud),
  median over ``--frames`` frames, at each ``--resolutions`` entry;
* physics real-time factor: simulated seconds per wall-clock second of
  :meth:`SimWorld.step` at ``--rate`` Hz, once with the robot holding its
  posture and once while it executes an arm trajectory (all joint motors
  active in both cases);
* the time to build the world (robot + scene) once.

Run: ``python -m affordance_ros.bench.sim`` (``--help`` for options). The
machine matters: report the table together with the CPU it ran on.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from ..robot.trajectory import TrajectoryPoint
from ..sim.world import SimWorld

ROBOTS = ("armar3", "armar4")
SCENES = ("kitchen", "stepping")


def _arm_motion(w: SimWorld, duration: float) -> None:
    """Execute a slow back-and-forth of the right arm's first three joints."""
    arm = w.spec.arms["right"]
    names = arm.joints[:3]
    q = w.joint_states().as_dict()
    lim = w.joint_limits(names)
    mid = [0.5 * (lim[n][0] + lim[n][1]) for n in names]
    start = [q[n] for n in names]
    pts = [TrajectoryPoint(duration * 0.5, mid), TrajectoryPoint(duration, start)]
    w.execute_trajectory(names, pts)


def rtf(w: SimWorld, seconds: float, moving: bool) -> float:
    w.reset()
    if moving:
        _arm_motion(w, seconds)
    n = int(round(seconds * w.physics_rate))
    t0 = time.perf_counter()
    w.step(n)
    return n * w.dt / (time.perf_counter() - t0)


def fps(w: SimWorld, frames: int) -> float:
    w.render_camera()  # warm-up
    times = []
    for _ in range(frames):
        t0 = time.perf_counter()
        w.render_camera()
        times.append(time.perf_counter() - t0)
    return 1.0 / float(np.median(times))


def run(robots, scenes, resolutions, frames: int, seconds: float, rate: float) -> list[dict]:
    rows = []
    for robot in robots:
        for scene in scenes:
            t0 = time.perf_counter()
            w = SimWorld(robot, scene, physics_rate=rate)
            build = time.perf_counter() - t0
            try:
                row = {
                    "robot": robot,
                    "scene": scene,
                    "build_s": build,
                    "rtf_idle": rtf(w, seconds, False),
                    "rtf_moving": rtf(w, seconds, True),
                }
                w.reset()
                for wd, ht in resolutions:
                    w.camera_config.width, w.camera_config.height = wd, ht
                    row[f"fps_{wd}x{ht}"] = fps(w, frames)
                rows.append(row)
            finally:
                w.close()
    return rows


def table(rows, resolutions, rate: float) -> str:
    res = [f"{w}x{h}" for w, h in resolutions]
    head = (
        ["robot", "scene"]
        + [f"camera fps {r}" for r in res]
        + [f"RTF idle @{rate:g} Hz", f"RTF arm moving @{rate:g} Hz", "build (s)"]
    )
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        cells = (
            [r["robot"], r["scene"]]
            + [f"{r[f'fps_{x}']:.1f}" for x in res]
            + [f"{r['rtf_idle']:.1f}", f"{r['rtf_moving']:.1f}", f"{r['build_s']:.2f}"]
        )
        out.append("| " + " | ".join(cells) + " |")
    return "\n".join(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(
        description="Camera fps and physics real-time factor of the simulation core"
    )
    ap.add_argument("--robots", nargs="+", default=list(ROBOTS), choices=ROBOTS)
    ap.add_argument("--scenes", nargs="+", default=list(SCENES), choices=SCENES)
    ap.add_argument(
        "--resolutions",
        nargs="+",
        default=["320x240", "640x480"],
        help="camera sizes WIDTHxHEIGHT",
    )
    ap.add_argument("--frames", type=int, default=10, help="frames per fps measurement (median)")
    ap.add_argument(
        "--seconds", type=float, default=5.0, help="simulated seconds per RTF measurement"
    )
    ap.add_argument("--rate", type=float, default=240.0, help="physics rate, Hz")
    args = ap.parse_args(argv)
    resolutions = [tuple(int(v) for v in r.lower().split("x")) for r in args.resolutions]
    rows = run(args.robots, args.scenes, resolutions, args.frames, args.seconds, args.rate)
    print(
        f"# Simulation benchmark ({platform.processor() or platform.machine()}, python"
        f" {platform.python_version()})\n"
    )
    print(table(rows, resolutions, args.rate))
    print(
        "\nfps: render_camera() end to end (TinyRenderer depth + world-frame organized cloud),"
        f" median of {args.frames} frames. RTF: simulated / wall-clock time over {args.seconds:g}"
        " s of simulation."
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
