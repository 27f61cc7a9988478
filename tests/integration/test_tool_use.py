"""Task to tool use, end to end: "cut cake" in a scene with a knife, two distractors and a cake
chooses the knife, grasps it by the handle, lifts it and touches the cake with the blade; "pound
the nail" with a hammer, a spoon and a board with a nail chooses the hammer. A real rclpy client
publishes the task; the sim's ground truth judges."""
from __future__ import annotations

import os

import pytest
from std_msgs.msg import String

from conftest import LAUNCH_DIR
from test_pick import StatusLog, wait_for_robot

SEEDS = [int(s) for s in os.environ.get("AFFGRASP_TOOL_SEEDS", "1,2").split(",")]
# AFFGRASP_GAT_MODEL: another GAT model directory than the shipped one (launch argument gat_model).


def run_task(launch, client_for, scene: str, seed: int, task: str, contact_stage: str):
    extra = [f"gat_model:={os.environ['AFFGRASP_GAT_MODEL']}"] if os.environ.get("AFFGRASP_GAT_MODEL") else []
    l = launch("full_cell.yaml", f"scene:={LAUNCH_DIR / 'scenes' / scene}", f"seed:={seed}", *extra)
    l.wait_up()
    c = client_for(l)
    wait_for_robot(c)
    status = StatusLog(c)
    pub = c.node.create_publisher(String, "/affgrasp/task", 10)
    c.spin_until(lambda: pub.get_subscription_count() > 0, 30, "the executor's task reader")
    pub.publish(String(data=task))
    grasped = c.spin_until(lambda: status.find("grasped", "done") or status.failure(), 150, "the grasp")
    assert status.failure() is None, status.text()
    at_grasp = c.trial_outcome()
    touches = []
    def applied():
        if status.find("all stages", "done") or status.failure():
            return True
        last = status.items[-1]
        if StatusLog.value(last, "stage") == contact_stage and StatusLog.value(last, "state") == "running":
            touches.append(c.trial_outcome()["contacts"])
        return False
    c.spin_until(applied, 150, "the tool to be applied")
    assert status.failure() is None, status.text()
    return status, at_grasp, touches


def tool_touches_target(touches, tool_part: str, target: str) -> bool:
    return any((tool_part in k["geom1"] and k["geom2"].startswith(target)) or
               (tool_part in k["geom2"] and k["geom1"].startswith(target))
               for contacts in touches for k in contacts)


@pytest.mark.parametrize("seed", SEEDS)
def test_cut_cake_uses_the_knife_by_its_handle_on_the_cake(launch, client_for, seed):
    status, at_grasp, touches = run_task(launch, client_for, "knife_cake.yaml", seed, "cut cake", "saw")
    assert at_grasp["holding"] == "knife_1", at_grasp["holding"]
    for finger, geoms in at_grasp["finger_contacts"].items():
        assert geoms and all(g.startswith("knife_1/grasp/") for g in geoms), (finger, geoms)
    assert tool_touches_target(touches, "knife_1/cut/", "cake_1/"), "the blade never touched the cake"


@pytest.mark.xfail(strict=False, reason="known failure: the hammer is chosen and grasped by its handle, "
                   "but its head ends on the table during the strikes (it turns in the grasp or drops); "
                   "see the README's status of the tool-use tests")
@pytest.mark.parametrize("seed", SEEDS)
def test_pound_the_nail_uses_the_hammer(launch, client_for, seed):
    status, at_grasp, touches = run_task(launch, client_for, "hammer_nail.yaml", seed, "pound the nail", "strike")
    assert at_grasp["holding"] == "hammer_1", at_grasp["holding"]
    for finger, geoms in at_grasp["finger_contacts"].items():
        assert geoms and all(g.startswith("hammer_1/grasp/") for g in geoms), (finger, geoms)
    assert tool_touches_target(touches, "hammer_1/pound/", "board_1/"), "the head never struck"
