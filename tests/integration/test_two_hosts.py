"""A cell on two hosts: the perception chain (perception.yaml: detector, segmenter, grasp proposer,
overlay) under a launcher of its own in a network namespace of its own, joined to this test's
namespace by a veth pair, as two machines on a LAN; the sim bridge, the executor and their
launcher (cell_sim.yaml) here. Discovery crosses the link by multicast, the camera goes out over
it and the perception services answer over it; "cut cake" is judged by the sim's ground truth.
Nothing leaves the two namespaces: the pair is their only link and ends with them.

The link runs at MTU 65535, as the loopback does: at MTU 1500 RustDDS 0.15.1 packs large
messages into datagrams by the path MTU, and its readers failed to parse the detector's reply
("RTPS deserialize error"), so the task failed at `detect` (docs/limitations.md, "Two hosts and
secured DDS")."""
from __future__ import annotations

import os
import re
import subprocess
import time
from pathlib import Path

from std_msgs.msg import String

from cell_harness import ProcessOutput
from conftest import LAUNCH_DIR, next_domain
from judge import touched
from test_pick import StatusLog, wait_for_robot
from test_tool_use import assert_no_error_lines, follow_task

LINK_MTU = int(os.environ.get("AFFGRASP_LINK_MTU", "65535"))  # other values: to see the limitation below
CONTROL, PERCEPTION = ("ctl0", "10.77.0.1/24"), ("per0", "10.77.0.2/24")

# Runs in the new namespace: loopback as scripts/netns.sh makes it, then the link once this side
# has moved it in, then the command.
HOST_SETUP = """set -e
ip link set lo up; ip link set lo multicast on; ip route add 224.0.0.0/4 dev lo
until ip link show "$LINK" >/dev/null 2>&1; do sleep 0.05; done
ip link set "$LINK" mtu "$MTU"; ip addr add "$ADDR" dev "$LINK"; ip link set "$LINK" up
exec "$@"
"""


def netns_of(pid) -> str:
    return os.readlink(f"/proc/{pid}/ns/net")


def ip(*args: str):
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


class PerceptionHost(ProcessOutput):
    """perception.yaml's launcher in a network namespace of its own, linked to this one."""

    def __init__(self, domain: int):
        self.domain = domain
        # its Rust nodes announce the link's address only, as on a real host (docs/conventions.md)
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), LINK=PERCEPTION[0], ADDR=PERCEPTION[1], MTU=str(LINK_MTU),
                   AFFGRASP_DDS_INTERFACES=PERCEPTION[1].split("/")[0])
        launcher = Path(os.environ["AFFGRASP_BIN_DIR"]) / "affgrasp_launch"
        super().__init__(["unshare", "-n", "bash", "-c", HOST_SETUP, "perception_host", launcher,
                          LAUNCH_DIR / "perception.yaml"], env)
        here = netns_of("self")
        deadline = time.monotonic() + 10
        while netns_of(self.proc.pid) == here:  # unshare has not run yet
            assert time.monotonic() < deadline and self.proc.poll() is None, self.output()
            time.sleep(0.01)
        try:
            ip("link", "add", CONTROL[0], "type", "veth", "peer", "name", PERCEPTION[0])
            ip("link", "set", PERCEPTION[0], "netns", str(self.proc.pid))
            ip("link", "set", CONTROL[0], "mtu", str(LINK_MTU))
            ip("addr", "add", CONTROL[1], "dev", CONTROL[0])
            ip("link", "set", CONTROL[0], "up")
        except BaseException:
            self.stop()
            raise

    def pid_of(self, node: str) -> int:
        line = next(x for x in self.lines if x.startswith(f"[launch] started {node} (pid "))
        return int(line.split("(pid ")[1].split(")")[0])

    def stop(self, timeout: float = 20):
        super().stop(timeout)
        # the pair ends with the namespace; deleting this end too leaves this one as it was
        subprocess.run(["ip", "link", "del", CONTROL[0]], capture_output=True)


def link_bytes_sent() -> int:
    """Bytes this side of the link has sent (/proc/net/dev is this namespace's; /sys/class/net is
    the namespace's that mounted sysfs)."""
    for line in Path("/proc/self/net/dev").read_text().splitlines():
        name, _, counters = line.partition(":")
        if name.strip() == CONTROL[0]:
            return int(counters.split()[8])
    raise AssertionError(f"no {CONTROL[0]} here")


def test_cut_cake_with_perception_on_another_host(launch, client_for):
    domain = next_domain()
    host = PerceptionHost(domain)
    try:
        # the link is up before this side's participants start: they list their interfaces once
        host.wait_until(lambda lines: any(re.search(r"\[launch\] all \d+ nodes up", x) for x in lines), 90,
                        lambda: "the perception host did not come up:\n" + host.output())
        l = launch("cell_sim.yaml", f"scene:={LAUNCH_DIR / 'scenes' / 'knife_cake.yaml'}", domain=domain)
        l.wait_up()
        for node in ("detector", "gat_segmenter", "grasp_proposer"):
            assert netns_of(host.pid_of(node)) != netns_of("self"), f"{node} runs on this host"
        c = client_for(l)
        wait_for_robot(c)
        status = StatusLog(c)
        pub = c.node.create_publisher(String, "/affgrasp/task", 10)
        # The executor's reader. This client may not see the other host at all: an rclpy
        # participant made in a process whose first participants predate the link did not
        # discover across it (this test failed so after test_graph.py in one pytest run), and
        # the cell's own processes, started after the link, are what the test is about.
        c.wait_matched(pub)
        sent = link_bytes_sent()
        pub.publish(String(data="cut cake"))
        at_grasp, touches = follow_task(c, status, "saw")
        assert at_grasp["holding"] == "knife_1", at_grasp["holding"]
        assert touched(touches, "knife_1/cut/", "cake_1/"), "the blade never touched the cake"
        # the camera crossed the link: megabytes of frames went out to the perception host
        assert link_bytes_sent() - sent > 5_000_000, link_bytes_sent() - sent
        assert_no_error_lines(l)
        assert_no_error_lines(host)
    except AssertionError:
        print("--- the perception host's last 200 lines:\n" + "\n".join(host.lines[-200:]))
        raise
    finally:
        host.stop()
