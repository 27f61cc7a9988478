#!/usr/bin/env bash
# The test suite, as CI runs it (.ci/run): sets up what is missing (scripts/setup.sh), then runs,
# first the format check and the lint (cargo fmt --check, cargo clippy, ruff) and the training
# package's tests, then, inside a private network namespace with only loopback (DDS stays on
# this machine):
#   1. cargo test --workspace          Rust unit tests, message-definition and kinematics checks,
#                                      launcher tests with real nodes; then the fuzz tests
#                                      (tests/fuzz_*.rs, AFFGRASP_FUZZ_CASES cases each, 2000)
#   2. pytest nodes/sim_bridge/tests   the sim bridge: model, objects, scenes, physics, its ROS node
#      pytest training/egoclips/tests  simulated egocentric clips (egovideo_labels' test data)
#   3. pytest tests/integration        the cell over DDS: launch files, pick and lift, bad input
#   4. pytest tests/bags               rosbag2 bags against rosbags and Foxglove's MCAP reader
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$repo"
source scripts/setup.sh
echo "== format and lint (cargo fmt --check, cargo clippy -D warnings, no DDS in the offline crates)"
if cargo fmt --version >/dev/null 2>&1; then
    cargo fmt --all --check
else
    echo "[test] rustfmt is missing, so the format check is skipped: rustup component add rustfmt" >&2
fi
# `!(x > 0.0)` is how the nodes refuse NaN along with the out-of-range values, on purpose: the
# lint that asks for partial_cmp there is off.
if cargo clippy --version >/dev/null 2>&1; then
    cargo clippy --workspace --all-targets --quiet -- -D warnings -A clippy::neg_cmp_op_on_partial_ord
else
    echo "[test] clippy is missing, so the lint is skipped: rustup component add clippy" >&2
fi
# The offline crates build without DDS: egovideo_labels and affgrasp_text depend on
# affgrasp_core, never on affgrasp_cell (ros2-client, RustDDS). cargo tree reads Cargo.lock only,
# so this is cheap.
for offline in affgrasp_core affgrasp_text egovideo_labels; do
    if dds="$(cargo tree --quiet -p "$offline" -e normal | grep -E 'rustdds|ros2-client')"; then
        echo "[test] DDS in $offline's dependency tree (offline: depend on affgrasp_core, not affgrasp_cell):" >&2
        echo "$dds" >&2
        exit 1
    fi
done
# ... and affgrasp_core compiles so, with the wire types' `dds` feature off (a workspace build
# unifies features and turns it on).
cargo check --quiet -p affgrasp_core
# ruff over every Python file (ruff.toml), from a small venv of its own cached by its version.
echo "== Python lint (ruff check)"
ruff_venv="$cache/ruff-0.14.10"
if [ ! -x "$ruff_venv/bin/ruff" ]; then
    rm -rf "$ruff_venv"
    "$python_bin" -m venv "$ruff_venv"
    "$ruff_venv/bin/pip" install -q --disable-pip-version-check ruff==0.14.10
fi
"$ruff_venv/bin/ruff" check --no-cache .
# The GAT training package's tests (training/tests): its own PyTorch venv, built by train.sh when
# missing and cached under $AFFGRASP_CACHE (outside the checkout); pip needs the network and the
# tests need no DDS, so this runs before the private namespace. A few minutes once the venv exists.
echo "== training tests"
bash scripts/train.sh venv test
exec scripts/netns.sh bash -c '
    set -euo pipefail
    echo "== cargo test"
    cargo test --workspace --quiet -- --test-threads=2 --skip fuzz_
    echo "== fuzz tests (proptest; case counts per target)"
    AFFGRASP_FUZZ_CASES="${AFFGRASP_FUZZ_CASES:-2000}" \
        cargo test --workspace --quiet --test "fuzz_*" -- --test-threads=2 --show-output
    echo "== sim bridge tests"
    "$AFFGRASP_PYTHON" -m pytest -q -p no:cacheprovider nodes/sim_bridge/tests
    echo "== egoclips tests"
    "$AFFGRASP_PYTHON" -m pytest -q -p no:cacheprovider training/egoclips/tests
    echo "== integration tests"
    "$AFFGRASP_PYTHON" -m pytest -q -p no:cacheprovider tests/integration
    echo "== bag interop tests"
    "$AFFGRASP_PYTHON" -m pytest -q -p no:cacheprovider tests/bags
'
