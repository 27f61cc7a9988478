"""Faults injected into the whole running cell: perception nodes killed while a task needs them
(and while it no longer does), the launcher's respawn, and packet loss and delay on the loopback.

A node killed while its request is outstanding fails that task at its stage, with a status that
names the lost service, and the arm gets no command; the launcher starts the node again
(`respawn: true` in perception.yaml) and the next task succeeds. To kill a node exactly while
the executor waits for it, the test stops it (SIGSTOP) before the task and SIGKILLs it once the
request has gone out: the answer can never come first.
"""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

from std_msgs.msg import String

from test_pick import SCENES, StatusLog
from test_task import TaskSession

SERVICES = {
    "detector": ("detect", "/detector/detect_objects", "parse"),
    "gat_segmenter": ("segment", "/gat_segmenter/segment_affordances", "detected"),
    "grasp_proposer": ("choose grasp", "/grasp_proposer/propose_grasps", "segmented"),
}
TASK = "cut cake"


def pid_of(launch, node: str) -> int:
    """The pid of the node's newest process, from the launcher's `started NODE (pid N)` lines."""
    pids = re.findall(rf"\[launch\] started {node} \(pid (\d+)\)", launch.output())
    assert pids, f"no pid logged for {node}:\n{launch.output()}"
    return int(pids[-1])


def ready_lines(launch, node: str) -> int:
    return len(re.findall(rf"^\[{node}\] .*ready: ", launch.output(), re.MULTILINE))


def publish(t: TaskSession, text: str) -> int:
    n = len(t.status.items)
    t.pub.publish(String(data=text))
    return n


def wait_status(t: TaskSession, since: int, predicate, timeout: float, what: str):
    return t.client.spin_until(lambda: next((s for s in t.status.items[since:] if predicate(s)), None),
                               timeout, what)


def stage_is(stage: str, *states: str):
    return lambda s: StatusLog.value(s, "stage") == stage and StatusLog.value(s, "state") in states


def final(s) -> bool:
    return StatusLog.value(s, "state") in ("failed", "refused", "stopped") or stage_is("all stages", "done")(s)


def test_a_perception_node_lost_mid_task_fails_its_stage_naming_the_service_and_respawns(launch, client_for):
    t = TaskSession(launch, client_for, "full_cell.yaml", f"scene:={SCENES / 'knife_cake.yaml'}")
    c, lf = t.client, t.launch
    for node, (stage, service, before) in SERVICES.items():
        readies = ready_lines(lf, node)
        pid = pid_of(lf, node)
        os.kill(pid, signal.SIGSTOP)  # hung: it will not answer what the executor asks next
        moves = len(t.commands)
        n = publish(t, TASK)
        wait_status(t, n, stage_is(before, "done"), 60, f"the stage before {stage}")
        c.spin_for(0.3)  # the request is out, to a node that cannot answer it
        os.kill(pid, signal.SIGKILL)
        s = wait_status(t, n, final, 60, f"the task to fail at {stage}")
        assert stage_is(stage, "failed")(s), s.message
        assert service in s.message and "lost" in s.message, s.message
        c.spin_for(0.5)
        assert len(t.commands) == moves, f"the arm got a command after {node} was lost"
        before_q = list(t.states[-1].position)
        c.spin_for(0.5)
        drift = max(abs(a - b) for a, b in zip(before_q, t.states[-1].position))
        assert drift < 1e-3, f"the arm is not at rest: it moved {drift:.4f} rad in 0.5 s"
        # The launcher starts it again; the new process serves.
        lf.wait_for(rf"\[launch\] warning: node {node} exited with signal 9 \(SIGKILL\) after .*; respawn 1 in 1\.0 s",
                    10)
        lf.wait_for(rf"\[launch\] started {node} \(pid \d+\), respawn 1: ", 10)
        c.spin_until(lambda: ready_lines(lf, node) > readies, 90, f"the respawned {node} to be ready")
        assert pid_of(lf, node) != pid

    # Every node respawned: the next task succeeds. A node killed once its stage is past does not
    # disturb the motion (it is respawned beside it).
    n = publish(t, TASK)
    wait_status(t, n, stage_is("grasp chosen", "done"), 90, "the grasp to be chosen")
    os.kill(pid_of(lf, "grasp_proposer"), signal.SIGKILL)
    s = wait_status(t, n, final, 240, "the task to finish")
    assert stage_is("all stages", "done")(s), t.status.text()
    assert "stopping" not in lf.output(), "the launch stopped"


def test_packet_loss_and_delay_on_the_loopback(launch, client_for, tmp_path):
    """5 % of the packets dropped and 20 ms of delay on every other, on `lo` of the namespace the
    whole cell runs in (tests/integration/loopback_impairment.py: NFQUEUE, as the kernel has no
    netem). The task either succeeds or fails with a clear status."""
    tool = subprocess.Popen([sys.executable, str(Path(__file__).with_name("loopback_impairment.py")),
                             "--loss", "0.05", "--delay-ms", "20", "--seed", "3"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        assert tool.stdout.readline().startswith("impairing lo"), "the impairment did not start"
        t = TaskSession(launch, client_for, "full_cell.yaml", f"scene:={SCENES / 'knife_cake.yaml'}")
        n = publish(t, TASK)
        try:
            s = wait_status(t, n, final, 400, "the task to end")
        except AssertionError as e:
            tail = "\n".join(t.launch.output().splitlines()[-80:])
            raise AssertionError(f"{e}\nstatuses since the task:\n{t.status.text()}\nthe launch's last lines:\n{tail}") from None
        statuses = [x.message for x in t.status.items[n:]]
        print("under 5 % loss and 20 ms delay:", *statuses, sep="\n  ")
        if not stage_is("all stages", "done")(s):
            # a clear failure: a named stage and a reason
            assert StatusLog.value(s, "stage") and len(s.message.split(": ")) >= 4, s.message
    finally:
        tool.send_signal(signal.SIGINT)
        out, _ = tool.communicate(timeout=10)
    stats = json.loads(out.strip().splitlines()[-1])
    print("impairment:", stats)
    assert stats["packets"] > 1000 and stats["dropped"] > 0, stats
