#!/usr/bin/env bash
# Runs a command inside a private network namespace that has only the loopback interface, so
# that DDS discovery and traffic never leave this machine (see docs/conventions.md, "DDS stays on loopback").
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
# Multicast routed to lo (discovery as on a LAN). AFFGRASP_NETNS_MULTICAST=off, an experiment: lo
# without multicast and ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, so that discovery goes by unicast
# to 127.0.0.1 and Fast DDS sends the camera by unicast to each reader instead of multicasting it to
# every RustDDS participant (docs/limitations.md: DDS multicast). Not the default: a
# second debug_overlay started beside the launch never received the detections in that mode.
case "${AFFGRASP_NETNS_MULTICAST:-on}" in
    on) mc='ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo' ;;
    off) mc='export ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST' ;;
    *) echo "AFFGRASP_NETNS_MULTICAST must be on or off, not ${AFFGRASP_NETNS_MULTICAST}" >&2; exit 2 ;;
esac
AFFGRASP_NETNS_MC="$mc" exec unshare "${flags[@]}" bash -c '
    set -e
    ip link set lo up
    eval "$AFFGRASP_NETNS_MC"; unset AFFGRASP_NETNS_MC
    export AFFGRASP_NETNS=1
    # No network in here: cargo must not try to download (scripts/setup.sh fetched every crate).
    export CARGO_NET_OFFLINE=true
    exec "$0" "$@"' "$@"
