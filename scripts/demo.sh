#!/usr/bin/env bash
# The main job: the cell in simulation picking an object. Sets up what is missing, then runs
# launch_configs/pick_demo.yaml inside a private network namespace (DDS on loopback only).
# Frames of the scene before and after the pick are written as PNGs under out/frames/.
# Extra NAME:=VALUE arguments go to the launch file (see `affgrasp_launch --check`).
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
source scripts/setup.sh
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-42}"
exec scripts/netns.sh "$AFFGRASP_BIN_DIR/affgrasp_launch" launch_configs/pick_demo.yaml "$@"
