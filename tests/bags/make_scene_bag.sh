#!/usr/bin/env bash
# Records a kept scene bag (tests/data/scenes/<scene>): a few seconds of the simulated cell with
# the scene launch_configs/scenes/<scene>.yaml, camera at 5 Hz, with the camera images, camera
# info, joint states and clock, zstd-compressed chunks, after the objects have settled for
# SETTLE seconds of sim time. Run from anywhere after `source scripts/setup.sh` and `cargo build`:
#   tests/bags/make_scene_bag.sh [SCENE (pick_block)] [SECONDS (3)] [SETTLE (0)] [OUT_DIR]
# The kept bags: pick_block (3 s, the interop tests) and knife_cake_clutter (1 s, settle 2 s, the
# replay determinism test and the latency benchmark), recorded with AFFGRASP_CAMERA_MODEL=ideal (the
# default of replay_perception.yaml's camera_model); knife_cake_clutter_rgbd (1 s, settle 2 s, into
# that OUT_DIR) with AFFGRASP_CAMERA_MODEL=rgbd, for the replay test with the sensor model.
# DDS stays on loopback: everything runs inside scripts/netns.sh.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
scene="${1:-pick_block}"
seconds="${2:-3}"
settle="${3:-0}"
out="${4:-$repo/tests/data/scenes/$scene}"
bin="${AFFGRASP_BIN_DIR:-$repo/target/debug}"
rm -rf "$out"
mkdir -p "$(dirname "$out")"
export OUT="$out" SECONDS_TO_RECORD="$seconds" SETTLE="$settle" BIN="$bin" REPO="$repo" \
    SCENE="$repo/launch_configs/scenes/$scene.yaml"
exec "$repo/scripts/netns.sh" bash -c '
    set -euo pipefail
    export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-91}" FASTDDS_BUILTIN_TRANSPORTS="DEFAULT?sockets_size=4MB"
    log="$(mktemp)"
    "$BIN/affgrasp_launch" "$REPO/launch_configs/cell_sim.yaml" rate:=5.0 scene:="$SCENE" >"$log" 2>&1 &
    launch=$!
    trap "kill -INT $launch 2>/dev/null || true; wait $launch 2>/dev/null || true; rm -f $log" EXIT
    for _ in $(seq 1 120); do
        grep -q "all [0-9]* nodes up" "$log" && break
        kill -0 $launch 2>/dev/null || { cat "$log"; exit 1; }
        sleep 0.5
    done
    grep -q "all [0-9]* nodes up" "$log" || { echo "the sim did not come up"; cat "$log"; exit 1; }
    sleep "$SETTLE"
    "$BIN/affgrasp_bag" record -o "$OUT" --zstd --zstd-level 19 --duration "$SECONDS_TO_RECORD" \
        /clock /joint_states \
        /camera/color/image_raw /camera/depth/image_raw \
        /camera/color/camera_info /camera/depth/camera_info
    "$BIN/affgrasp_bag" info "$OUT"
'
