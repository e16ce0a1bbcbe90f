"""
Run DDS test files many times in a row while busy processes load every core; report passes.

Each run is a fresh pytest session (its own ROS domain, the files on ``--workers`` xdist
workers) started while ``--burners`` processes spin at full speed, so the nodes under test get
less CPU than they would alone. The report lists every run with its result, its wall time and
the load average, and the failures' test ids, as a Markdown table (``--report``); pytest's
output of run N is in ``--basetemp``/runN.log.

    .venv/bin/python test/stress_runs.py --runs 20 --report /tmp/stress.md [FILE ...]

Without files it runs the DDS tests that synchronize over topics, services and logs:
the executor, extractor, evaluator + fusion, bridge, bag, bag-replay, graph and lifecycle
tests.
"""

from __future__ import annotations

import argparse
import multiprocessing
import os
from pathlib import Path
import re
import subprocess
import sys
import time

REPO = Path(__file__).resolve().parents[1]
DEFAULT_FILES = [
    "test/test_node_validation_executor.py",
    "test/test_node_primitive_extractor.py",
    "test/test_nodes_evaluator_fusion.py",
    "test/test_node_pybullet_bridge.py",
    "test/test_node_bags.py",
    "test/test_bag_replay.py",
    "test/test_graph.py",
    "test/test_lifecycle.py",
]


def burn(stop) -> None:
    """Spin until ``stop`` is set (one core's worth of load)."""
    x = 0
    while not stop.is_set():
        for _ in range(100_000):
            x = (x * 1103515245 + 12345) & 0x7FFFFFFF


def one_run(files, workers: int, basetemp: Path) -> tuple[int, str, float]:
    """Return (exit code, pytest's output, wall seconds) of one pytest session over ``files``."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONHASHSEED="0")
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider"]
    cmd += ["--basetemp", str(basetemp), "-n", str(workers), "--dist", "loadfile", *files]
    basetemp.parent.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    r = subprocess.run(cmd, cwd=REPO, env=env, capture_output=True, text=True, check=False)
    return r.returncode, r.stdout + r.stderr, time.monotonic() - t0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.strip().split("\n\n")[0])
    p.add_argument("files", nargs="*", default=DEFAULT_FILES)
    p.add_argument("--runs", type=int, default=20)
    p.add_argument("--burners", type=int, default=os.cpu_count() or 2)
    p.add_argument("--workers", type=int, default=2, help="pytest-xdist workers per run")
    p.add_argument("--report", type=Path, default=None, help="write the Markdown table here")
    p.add_argument("--basetemp", type=Path, default=Path("/tmp/stress-runs"))
    args = p.parse_args(argv)
    stop = multiprocessing.Event()
    burners = [multiprocessing.Process(target=burn, args=(stop,)) for _ in range(args.burners)]
    for b in burners:
        b.start()
    rows, passed = [], 0
    names = ", ".join(Path(f).name for f in args.files)
    head = (
        f"{args.runs} runs of {len(args.files)} files ({names}), {args.workers} xdist workers,"
        f" {args.burners} busy processes beside them"
    )
    print(head, flush=True)
    try:
        for i in range(1, args.runs + 1):
            code, out, wall = one_run(args.files, args.workers, args.basetemp / f"run{i}")
            load = os.getloadavg()[0]
            found = re.findall(r"^=* ?(\d+ (?:passed|failed|error).*?) in [\d.]+s", out, re.M)
            summary = found[-1] if found else "?"
            failed = sorted(set(re.findall(r"^(?:FAILED|ERROR) (\S+)", out, re.M)))
            passed += code == 0
            (args.basetemp / f"run{i}.log").write_text(out)
            result = "pass" if code == 0 else f"FAIL ({code})"
            rows.append((i, result, summary, wall, load, failed))
            print(f"run {i}: {rows[-1][1]}, {summary}, {wall:.0f} s, load {load:.1f}", flush=True)
            for f in failed:
                print(f"  {f}", flush=True)
            if code != 0 and not failed:
                print(out[-1500:], flush=True)
    finally:
        stop.set()
        for b in burners:
            b.join()
    lines = [
        head + f": {passed} of {len(rows)} passed.",
        "",
        "| run | result | tests | wall s | load (1 min) at end | failed |",
        "|---:|---|---|---:|---:|---|",
    ]
    for i, res, summary, wall, load, failed in rows:
        lines.append(f"| {i} | {res} | {summary} | {wall:.0f} | {load:.1f} | {' '.join(failed)} |")
    text = "\n".join(lines) + "\n"
    print(text)
    if args.report:
        args.report.write_text(text)
    return 0 if passed == len(rows) else 1


if __name__ == "__main__":
    sys.exit(main())
