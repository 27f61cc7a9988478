#!/usr/bin/env bash
#   scripts/bench.sh [transport] [ARGS]   the image-transport benchmark (below)
#   scripts/bench.sh trials SPEC [ARGS]   seeded whole-task trials judged from ground truth
#                                         (tests/bench/trials.py: out/trials/<spec>/trials.jsonl,
#                                         report.{md,json,png}; resumable; --jobs N --limit-s S
#                                         --real-time-factor X)
#   scripts/bench.sh task [ARGS]          task-to-grasp latency (tests/bench/task_latency.py: per-stage
#                                         p50/p99, task to first arm motion, GAT with and without the
#                                         depth injector, ort 1 and 2 threads, node peak memory, objects
#                                         in view, the idle cell's CPU; out/bench/task_latency.{json,md};
#                                         about 10 minutes; --parts sim,replay,scaling,idle --trials N --runs N)
#
# The image-transport benchmark (libs/affgrasp_cell/benches/image_transport): camera-sized image
# pairs over rclpy -> Rust, Rust -> Rust, Rust -> rclpy, rclpy -> rclpy at 15 and 30 Hz, the sim
# bridge's camera stream and real-time factor, and the peak memory of every node of a running cell.
# Sets up what is missing (scripts/setup.sh), builds the bench outside the namespace (cargo may
# need the network), then runs it inside a private network namespace with only loopback.
# Results: a markdown table on stdout, out/bench/image_transport.{json,md}. About 4-5 minutes.
#
# Settings (environment; see the bench's doc comment for all): BENCH_RATES=15,30
# BENCH_DURATION_S=10 BENCH_PATHS=rclpy-rust,rust-rust,rust-rclpy,rclpy-rclpy BENCH_SIM_RATES=15,30
# BENCH_SIM_DURATION_S=15 BENCH_MEM_DURATION_S=15 BENCH_PARTS=transport,sim,memory BENCH_KEEP_TMP=1
# BENCH_LINKS=loopback (loopback,veth: each transport row again with the subscriber on a second
# host, a network namespace joined by a veth pair).
# Extra arguments go to the bench binary (`scripts/bench.sh --duration 5 --parts transport`).
#
# AFFGRASP_SETUP=0 skips scripts/setup.sh where the environment is already there: then
# AFFGRASP_PYTHON must name a python with rclpy and MuJoCo, and the cell is built here.
set -euo pipefail
mode=transport
case "${1:-}" in
    transport|task|trials) mode="$1"; shift ;;
esac
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
if [ "${AFFGRASP_SETUP:-1}" = "0" ]; then
    if [ -z "${AFFGRASP_PYTHON:-}" ] || ! "$AFFGRASP_PYTHON" -c 'import rclpy, mujoco' 2>/dev/null; then
        echo "[bench] AFFGRASP_SETUP=0 needs AFFGRASP_PYTHON: a python with rclpy and mujoco" >&2
        exit 1
    fi
    target="${CARGO_TARGET_DIR:-$repo/target}"
    export AFFGRASP_BIN_DIR="${AFFGRASP_BIN_DIR:-$target/debug}"
    export MUJOCO_GL="${MUJOCO_GL:-osmesa}"
    export ROS_DISTRO=kilted
    echo "[bench] building the Rust nodes (cargo build --workspace --bins)" >&2
    cargo build --quiet --workspace --bins
else
    source scripts/setup.sh
fi
if [ "$mode" = trials ]; then
    # each trial runs in a network namespace of its own (the runner itself speaks no DDS)
    exec "$AFFGRASP_PYTHON" tests/bench/trials.py "$@"
fi
if [ "$mode" = task ]; then
    exec scripts/netns.sh "$AFFGRASP_PYTHON" tests/bench/task_latency.py "$@"
fi
echo "[bench] building the bench (cargo bench --no-run, release profile)" >&2
cargo bench --quiet -p affgrasp_cell --bench image_transport --no-run
exec scripts/netns.sh cargo bench --quiet --offline -p affgrasp_cell --bench image_transport -- "$@"
