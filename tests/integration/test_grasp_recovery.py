"""Grasp recovery, judged by the sim's ground truth. In `knife_cake_moved.yaml` the sim moves the
knife 8 cm across its handle when the first arm trajectory arrives: after the cell perceived it,
before the grasp closes. The first grasp closes on nothing; the executor releases, backs off,
perceives again and grasps the knife where it now lies, then cuts the cake. In
`hammer_nail_slip.yaml` the hammer slips out in the middle of the strikes: the cell grasps it
again and makes the strikes left."""
from __future__ import annotations

import re

from conftest import LAUNCH_DIR
from test_pick import StatusLog
from judge import touched
from test_tool_use import run_task, start_task

SCENE = LAUNCH_DIR / "scenes" / "knife_cake_moved.yaml"


def test_a_grasp_that_closes_on_nothing_is_tried_again_on_the_object_where_it_now_lies(launch, client_for):
    status, at_grasp, touches = run_task(launch, client_for, SCENE, 0, "cut cake", "saw")
    lines = [s.message for s in status.items]
    retries = [m for m in lines if m.startswith("task: retry: running")]
    assert retries == ["task: retry: running: try 2 of 3 after close gripper: the gripper closed on nothing"], lines
    # then: release, back off, perceive again, grasp
    after = lines[lines.index(retries[0]):]
    firsts = [next(i for i, m in enumerate(after) if m.startswith(f"task: {stage}: done"))
              for stage in ("open gripper", "retreat", "retry", "detected", "grasped")]
    assert firsts == sorted(firsts), lines
    # ground truth: the knife, where the sim moved it, held by its handle, on the cake
    assert at_grasp["holding"] == "knife_1", at_grasp["holding"]
    moved = at_grasp["objects"]["knife_1"]
    for finger, geoms in at_grasp["finger_contacts"].items():
        assert geoms and all(g.startswith("knife_1/grasp/") for g in geoms), (finger, geoms)
    assert touched(touches, "knife_1/cut/", "cake_1/"), "the blade never touched the cake"
    assert StatusLog.value(status.items[-1], "stage") == "all stages", lines
    print("recovered:", *retries, f"knife at {moved['position']}", sep="\n  ")


SLIP_SCENE = LAUNCH_DIR / "scenes" / "hammer_nail_slip.yaml"
SLIPPED = re.compile(r"task: retry: running: try 2 of 3 after (move above target|strike|raise): "
                     r"the object slipped out of the gripper")


def test_a_tool_that_slips_out_in_use_is_grasped_again_and_the_strikes_left_are_made(launch, client_for):
    """In `hammer_nail_slip.yaml` the sim takes the hammer out of the gripper once it has been held
    for 9 s, in the middle of the strikes, and lays it 4 cm from where it lay. The cell backs off,
    looks again, grasps it where it now lies and makes the strikes it had not made."""
    c, status, l = start_task(launch, client_for, SLIP_SCENE, "pound the nail")
    touches = []
    def finished():
        if status.find("all stages", "done") or status.failure():
            return True
        if not status.items:
            return False
        last = status.items[-1]
        retried = any(SLIPPED.match(s.message) for s in status.items)
        if retried and StatusLog.value(last, "stage") == "strike" and StatusLog.value(last, "state") == "running":
            touches.append(c.trial_outcome()["contacts"])
        return False
    c.spin_until(finished, 300, "the task")
    lines = [s.message for s in status.items]
    assert status.failure() is None, status.text()
    assert StatusLog.value(status.items[-1], "stage") == "all stages", lines
    assert "slip: took hammer_1 out of the gripper" in l.output()
    retries = [m for m in lines if m.startswith("task: retry: running")]
    assert len(retries) == 1 and SLIPPED.match(retries[0]), lines
    resumed = [m for m in lines if m.startswith("task: retry: done")]
    assert len(resumed) == 1 and re.search(r"pound resumes, [123] strikes left", resumed[0]), lines
    after = lines[lines.index(retries[0]):]
    firsts = [next(i for i, m in enumerate(after) if m.startswith(f"task: {stage}: done"))
              for stage in ("retreat", "retry", "detected", "grasped", "strike", "applied")]
    assert firsts == sorted(firsts), lines
    # ground truth: held again by its handle where the sim laid it, and the head on the nail
    out = c.trial_outcome()
    assert out["holding"] == "hammer_1", out["holding"]
    for finger, geoms in out["finger_contacts"].items():
        assert geoms and all(g.startswith("hammer_1/grasp/") for g in geoms), (finger, geoms)
    nail = ("board_1/target/1", "board_1/target/2")
    assert any(touched(touches, "hammer_1/pound/", g) for g in nail), "no strike after the regrasp hit the nail"
    print("regrasped:", *retries, *resumed, sep="\n  ")
