#!/usr/bin/env bash
# Records the kept scene bag (tests/data/scenes/pick_block): about 3 s of the simulated cell,
# pick_block scene, camera at 5 Hz, with the camera images, camera info, joint states and clock,
# zstd-compressed chunks. Run from anywhere after `source scripts/setup.sh` and `cargo build`:
#   tests/bags/make_scene_bag.sh [OUT_DIR] [SECONDS]
# DDS stays on loopback: everything runs inside scripts/netns.sh.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
out="${1:-$repo/tests/data/scenes/pick_block}"
seconds="${2:-3}"
bin="${AFFGRASP_BIN_DIR:-$repo/target/debug}"
rm -rf "$out"
mkdir -p "$(dirname "$out")"
export OUT="$out" SECONDS_TO_RECORD="$seconds" BIN="$bin" REPO="$repo"
exec "$repo/scripts/netns.sh" bash -c '
    set -euo pipefail
    export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-91}" FASTDDS_BUILTIN_TRANSPORTS="DEFAULT?sockets_size=4MB"
    log="$(mktemp)"
    "$BIN/affgrasp_launch" "$REPO/launch_configs/cell_sim.yaml" rate:=5.0 >"$log" 2>&1 &
    launch=$!
    trap "kill -INT $launch 2>/dev/null || true; wait $launch 2>/dev/null || true; rm -f $log" EXIT
    for _ in $(seq 1 120); do
        grep -q "all [0-9]* nodes up" "$log" && break
        kill -0 $launch 2>/dev/null || { cat "$log"; exit 1; }
        sleep 0.5
    done
    grep -q "all [0-9]* nodes up" "$log" || { echo "the sim did not come up"; cat "$log"; exit 1; }
    "$BIN/affgrasp_bag" record -o "$OUT" --zstd --zstd-level 19 --duration "$SECONDS_TO_RECORD" \
        /clock /joint_states \
        /camera/color/image_raw /camera/depth/image_raw \
        /camera/color/camera_info /camera/depth/camera_info
    "$BIN/affgrasp_bag" info "$OUT"
'
