#!/usr/bin/env bash
# The main job: the cell in simulation doing a task ("cut cake": detect, choose the knife by GAT,
# grasp it by the handle, saw the cake). Sets up what is missing, then runs
# launch_configs/task_demo.yaml inside a private network namespace (DDS on loopback only).
# Frames of the scene before and after are written as PNGs under out/frames/.
# Extra NAME:=VALUE arguments go to the launch file (see `affgrasp_launch --check`), e.g.
#   scripts/demo.sh task:="pound the nail" scene:=launch_configs/scenes/hammer_nail.yaml
# DEMO=pick_demo runs the simpler scenario: pick a block at a given pose.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
source scripts/setup.sh
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
exec scripts/netns.sh "$AFFGRASP_BIN_DIR/affgrasp_launch" launch_configs/"${DEMO:-task_demo}".yaml "$@"
