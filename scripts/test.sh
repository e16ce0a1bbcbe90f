#!/usr/bin/env bash
# The README's test command: set everything up from nothing, then run the whole test suite.
# Extra arguments go to pytest (e.g. `bash scripts/test.sh -k fusion`).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bash "$root/scripts/setup_env.sh"
cd "$root"
# DDS isolation for tests that start ROS nodes: stay on this host.
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
export PYTHONHASHSEED=0
exec .venv/bin/python -m pytest "$@"
