#!/usr/bin/env bash
# The README's test command: set everything up from nothing, then run the whole test suite.
# The test files run on one pytest-xdist worker per core (at most 4), each file whole on one
# worker, each worker in its own ROS domain. Extra arguments go to pytest and win (e.g.
# `bash scripts/test.sh -k fusion`, `bash scripts/test.sh -n 0` for one process).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bash "$root/scripts/setup_env.sh"
cd "$root"
# DDS isolation for tests that start ROS nodes: stay on this host.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export PYTHONHASHSEED=0
exec .venv/bin/python -m pytest -n auto --maxprocesses 4 --dist loadfile "$@"
