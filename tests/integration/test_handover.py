"""Robot-to-person handover, end to end: "hand me the hammer" with a hammer, a spoon and a
person's open hand in the scene. The detector finds the hand as the target; the hammer is grasped
by its head (its functional part, as the paper does), carried over the hand with the handle
pointing at it, held still, and let go only once the hand presses on the handle (the sim's person
reaches for it; the arm feels it in its joint efforts). A knife, whose blade lies flat on the
table, cannot be held by its blade: that handover is refused before anything moves. A real rclpy
client publishes the tasks; the sim's ground truth judges."""
from __future__ import annotations

import numpy as np
import pytest
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from conftest import LAUNCH_DIR
from test_pick import StatusLog, wait_for_robot
from test_tool_use import TRIALS, assert_no_error_lines, scene_with_variant, start_task

SCENE = LAUNCH_DIR / "scenes" / "hammer_handover.yaml"
KNIFE_SCENE = LAUNCH_DIR / "scenes" / "knife_handover.yaml"


@pytest.mark.parametrize("variant,seed", TRIALS)
def test_hand_me_the_hammer_offers_the_handle_and_lets_go_when_the_hand_takes_it(
        launch, client_for, tmp_path, variant, seed):
    scene = scene_with_variant(tmp_path, SCENE.name, "hammer_1", variant)
    c, status, l = start_task(launch, client_for, scene, "hand me the hammer", f"seed:={seed}")

    c.spin_until(lambda: status.find("grasped", "done") or status.failure(), 150, "the grasp")
    assert status.failure() is None, status.text()
    at_grasp = c.trial_outcome()
    assert at_grasp["holding"] == "hammer_1", (at_grasp["finger_contacts"], at_grasp["gripper_opening"])
    # the grasp is inside the functional area: both fingers on the head (one may also brush the
    # handle where it meets the head)
    for finger, geoms in at_grasp["finger_contacts"].items():
        assert any(g.startswith("hammer_1/pound/") for g in geoms), (finger, geoms)

    # the offer: the hammer keeps still for the 2 s, the hand not yet on the handle
    c.spin_until(lambda: status.find("offer", "running") or status.failure(), 90, "the offer")
    assert status.failure() is None, status.text()
    offered = [c.trial_outcome()]
    while not (status.find("offer", "done") or status.failure()):
        c.spin_for(0.2)
        offered.append(c.trial_outcome())
    assert status.failure() is None, status.text()
    path = np.array([o["objects"]["hammer_1"]["position"] for o in offered])
    assert len(offered) >= 5 and np.linalg.norm(path - path[0], axis=1).max() < 0.01, path
    assert all(o["handover"]["hand_1"]["hand_on_handle_n"] == 0.0 for o in offered), offered[-1]["handover"]

    # let go only once the hand touches the handle, the handle over the hand, pointing at it
    c.spin_until(lambda: status.find("release", "running") or status.failure(), 60, "the release")
    assert status.failure() is None, status.text()
    at_release = c.trial_outcome()["handover"]["hand_1"]
    assert at_release["tool"] == "hammer_1" and at_release["held_by_gripper"], at_release
    assert at_release["hand_on_handle_n"] > 0.0, at_release
    assert at_release["handle_to_hand_m"] < 0.08 and at_release["handle_angle_deg"] < 30.0, at_release
    c.spin_until(lambda: status.find("all stages", "done") or status.failure(), 60, "the retreat")
    after = c.trial_outcome()
    assert status.failure() is None, (status.failure().message, after["finger_contacts"], after["gripper_opening"])
    assert after["holding"] is None and after["handover"]["hand_1"]["tool"] == "hammer_1", after["handover"]
    assert_no_error_lines(l)


def test_pass_the_knife_lying_flat_is_refused_at_its_grasp_without_motion(launch, client_for):
    l = launch("full_cell.yaml", f"scene:={KNIFE_SCENE}")
    l.wait_up()
    c = client_for(l)
    states = wait_for_robot(c)
    status = StatusLog(c)
    commands: list[JointTrajectory] = []
    c.node.create_subscription(JointTrajectory, "/arm_controller/joint_trajectory", commands.append, 50)
    before = list(states[-1].position)
    pub = c.node.create_publisher(String, "/affgrasp/task", 10)
    c.wait_matched(pub)
    pub.publish(String(data="pass the knife"))

    failure = c.spin_until(status.failure, 60, "the refusal")
    assert "choose grasp" in failure.message and "no grasp on the cut part" in failure.message, failure.message
    assert "table" in failure.message, failure.message
    c.spin_for(1.0)
    assert commands == [], f"{len(commands)} trajectories were sent for a refused handover"
    after = list(states[-1].position)
    assert max(abs(a - b) for a, b in zip(before, after)) < 1e-3, (before, after)
    assert c.trial_outcome()["handover"]["hand_1"] is None
