#!/usr/bin/env bash
# Runs a command inside a private network namespace that has only the loopback interface, so
# that DDS discovery and traffic never leave this machine (see README, "DDS stays on loopback").
# Every process of one ROS graph must run inside the same namespace: wrap the launcher or the
# test runner, not single nodes. Inside an affgrasp namespace already, it just runs the command.
set -euo pipefail
if [ "$#" -eq 0 ]; then
    echo "usage: scripts/netns.sh COMMAND [ARGS...]" >&2
    exit 2
fi
if [ "${AFFGRASP_NETNS:-}" = "1" ]; then
    exec "$@"
fi
flags=(-n)
if [ "$(id -u)" != "0" ]; then
    flags=(-r -n) # an unprivileged user gets a user namespace that maps it to root
fi
exec unshare "${flags[@]}" bash -c '
    set -e
    ip link set lo up
    ip link set lo multicast on
    ip route add 224.0.0.0/4 dev lo
    export AFFGRASP_NETNS=1
    exec "$0" "$@"' "$@"
