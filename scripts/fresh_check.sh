#!/usr/bin/env bash
# The fresh-machine check: runs the README's two commands as a new user would, in a new clone of
# this checkout's HEAD, with an empty cargo home (the Rust toolchain stays as installed), an empty
# AFFGRASP_CACHE (no venvs, no training data) and an empty pip cache. Prints how long each step
# took and exits non-zero if either command fails. Apt packages are the machine's and stay.
#
#   bash scripts/fresh_check.sh            clone HEAD into a temporary folder, run both commands
#   FRESH_DIR=/path bash scripts/fresh_check.sh   the same under /path (kept afterwards)
#
# Too slow for CI (a cold build, two venvs with PyTorch, the whole suite): run it before resolving
# anything that touches set-up. Only committed work is checked: the clone takes HEAD.
set -euo pipefail
repo="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
log() { printf '[fresh_check] %s\n' "$*" >&2; }

if [ -n "$(git -C "$repo" status --porcelain --untracked-files=no)" ]; then
    log "note: uncommitted changes are not part of the check (it clones HEAD)"
fi
keep=0
if [ -n "${FRESH_DIR:-}" ]; then
    work="$FRESH_DIR"
    keep=1
    if [ -e "$work" ] && [ -n "$(ls -A "$work" 2>/dev/null)" ]; then
        log "FRESH_DIR $work is not empty: a fresh check needs an empty folder"
        exit 2
    fi
    mkdir -p "$work"
else
    work="$(mktemp -d /tmp/affgrasp-fresh.XXXXXX)"
fi
work="$(cd "$work" && pwd)"

git clone --quiet --no-local "$repo" "$work/repo"
rev="$(git -C "$work/repo" rev-parse --short HEAD)"

# A clean environment: the new user's. The toolchain (rustup's proxies on PATH, RUSTUP_HOME) and
# the machine's own cargo configuration stay; every cache the project fills starts empty.
orig_cargo_home="${CARGO_HOME:-$HOME/.cargo}"
mkdir -p "$work/cargo-home" "$work/cache" "$work/pip-cache"
for f in config.toml config; do
    [ -f "$orig_cargo_home/$f" ] && cp "$orig_cargo_home/$f" "$work/cargo-home/$f"
done
unset CARGO_TARGET_DIR AFFGRASP_VENV AFFGRASP_PYTHON AFFGRASP_BIN_DIR ORT_DYLIB_PATH PYTHONPATH \
    AFFGRASP_NETNS GAT_DATA GAT_RUNS AFFGRASP_TEXT_MODEL AFFGRASP_TEXT_PYTHON
export CARGO_HOME="$work/cargo-home" AFFGRASP_CACHE="$work/cache" PIP_CACHE_DIR="$work/pip-cache"
export RUSTUP_HOME="${RUSTUP_HOME:-$HOME/.rustup}"

log "checking $rev in $work (cargo home, cache and pip cache empty)"
declare -a names=() secs=() codes=()
step() { # name command...
    local name="$1" start rc
    shift
    log "$name: $* (log: $work/$name.log)"
    start=$(date +%s)
    set +e
    (cd "$work/repo" && "$@") >"$work/$name.log" 2>&1 </dev/null
    rc=$?
    set -e
    names+=("$name")
    secs+=($(($(date +%s) - start)))
    codes+=("$rc")
    log "$name: exit $rc after $(($(date +%s) - start)) s"
    if [ "$rc" != 0 ]; then
        tail -n 30 "$work/$name.log" >&2
    fi
}
# The README's two commands, in its order: the demo first, then the tests.
step demo bash scripts/demo.sh
step test bash scripts/test.sh

failed=0
printf '\nfresh-machine check of %s on %s (%s cores), %s\n' "$rev" "$(hostname)" "$(nproc)" "$(date -u +'%Y-%m-%d %H:%M UTC')"
printf '| command | exit | minutes |\n|---|---|---|\n'
for i in "${!names[@]}"; do
    printf '| `bash scripts/%s.sh` | %s | %.1f |\n' "${names[$i]}" "${codes[$i]}" "$(awk -v s="${secs[$i]}" 'BEGIN{print s/60}')"
    [ "${codes[$i]}" = 0 ] || failed=1
done
if [ "$failed" = 0 ] && [ "$keep" = 0 ]; then
    rm -rf "$work"
else
    log "kept $work (logs: $work/*.log)"
fi
exit "$failed"
