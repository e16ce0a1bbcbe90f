#!/usr/bin/env bash
# The README's main command: set everything up from nothing, then run the whole node graph on the
# embedded PyBullet simulation (ARMAR-III in the kitchen): perception, visual affordance detection,
# evidence fusion and a bounded number of validation experiments, each node its own process over DDS.
# Writes belief PNGs, the F1 / uncertainty CSV and plot, and a rosbag2 bag of the session to
# results/demo/. The pilot's console runs in the graph: open http://localhost:8765/ during the run
# (PILOT_PORT=... to change the port). Extra arguments go to the experiment command (e.g. --experiments 40).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
bash "$root/scripts/setup_env.sh"
cd "$root"
rm -rf results/demo/session_bag
export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST
# Nodes start as `ros2 run` would start them: from the colcon install (ament index + lib/affordance_ros/).
set +u
. install/setup.sh
set -u
exec .venv/bin/python -m affordance_ros.experiments.validation_session --scene kitchen --experiments 20 \
  --output results/demo --record-bag results/demo/session_bag --isolated \
  --set pybullet_bridge.camera_rate=0.1 --pilot-console "${PILOT_PORT:-8765}" "$@"
