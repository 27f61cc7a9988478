"""Grasp recovery, judged by the sim's ground truth. In `knife_cake_moved.yaml` the sim moves the
knife 8 cm across its handle when the first arm trajectory arrives: after the cell perceived it,
before the grasp closes. The first grasp closes on nothing; the executor releases, backs off,
perceives again and grasps the knife where it now lies, then cuts the cake."""
from __future__ import annotations

from conftest import LAUNCH_DIR
from test_pick import StatusLog
from judge import touched
from test_tool_use import run_task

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
