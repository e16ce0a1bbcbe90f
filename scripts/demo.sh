#!/usr/bin/env bash
# The README's main command: set everything up from nothing, then run the main job.
# For now that is the synthetic evaluation of Sec. VI-A (Fig. 9); extra arguments are passed on.
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bash "$root/scripts/setup_env.sh"
cd "$root"
exec .venv/bin/python -m affordance_ros.synthetic.evaluation "$@"
