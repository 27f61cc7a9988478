#!/usr/bin/env bash
# Records a kept task bag (tests/data/scenes/<name>): the whole cell doing a task
# (launch_configs/task_demo.yaml), camera at RATE Hz, from start-up to the launch's end, with what
# a viewer needs to draw it: the camera, TF (/tf, /tf_static), /robot_description, perception's
# markers, the chosen grasp, the task and the status; zstd-compressed chunks. Run from anywhere
# after `source scripts/setup.sh` and `cargo build`:
#   tests/bags/make_task_bag.sh [TASK ("cut cake")] [SCENE (knife_cake)] [RATE (2.0)] [OUT_DIR]
# The kept bag: cut_cake (docs/foxglove), with the default camera (ideal). DDS stays on loopback:
# everything runs inside scripts/netns.sh.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
task="${1:-cut cake}"
scene="${2:-knife_cake}"
rate="${3:-2.0}"
out="${4:-$repo/tests/data/scenes/${task// /_}}"
bin="${AFFGRASP_BIN_DIR:-$repo/target/debug}"
rm -rf "$out"
mkdir -p "$(dirname "$out")"
export OUT="$out" TASK="$task" RATE="$rate" BIN="$bin" REPO="$repo" \
    SCENE="$repo/launch_configs/scenes/$scene.yaml"
exec "$repo/scripts/netns.sh" bash -c '
    set -euo pipefail
    export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-92}" FASTDDS_BUILTIN_TRANSPORTS="DEFAULT?sockets_size=4MB"
    # the recorder first: it subscribes to each topic as its publisher appears
    "$BIN/affgrasp_bag" record -o "$OUT" --zstd --zstd-level 19 \
        /clock /joint_states /tf /tf_static /robot_description \
        /camera/color/image_raw /camera/depth/image_raw \
        /camera/color/camera_info /camera/depth/camera_info \
        /debug_overlay/markers /primitive_executor/chosen_grasp /affgrasp/task /affgrasp/status &
    record=$!
    trap "kill -INT $record 2>/dev/null || true" EXIT
    sleep 1
    rc=0
    "$BIN/affgrasp_launch" "$REPO/launch_configs/task_demo.yaml" task:="$TASK" scene:="$SCENE" \
        rate:="$RATE" || rc=$?
    kill -INT $record
    wait $record
    trap - EXIT
    [ "$rc" = 0 ] || { echo "the task failed (launch exit $rc): the bag is not kept"; rm -rf "$OUT"; exit 1; }
    "$BIN/affgrasp_bag" info "$OUT"
'
