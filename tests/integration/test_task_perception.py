"""Tasks that perception must turn down, with the whole cell running (full_cell.yaml, the hammer
scene: a hammer, a spoon and a board with a nail): a target that is not in the scene, a verb that no
object in view affords, a tool the task names that is not in view (or that the cell does not know),
camera topics that went silent, and a task sent while another one runs.
Each gets its status with the reason; none moves the arm except the one task that was accepted."""
from __future__ import annotations

from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from std_msgs.msg import String

from conftest import LAUNCH_DIR
from test_pick import StatusLog
from test_task import TaskSession


def set_camera(client, enabled: bool):
    req = SetParameters.Request()
    req.parameters = [Parameter(name="camera_enabled",
                                value=ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=enabled))]
    r = client.call(SetParameters, "/sim_bridge/set_parameters", req)
    assert r.results[0].successful, r.results[0].reason


def test_perception_refusals_say_why_and_do_not_move_the_arm(launch, client_for):
    t = TaskSession(launch, client_for, "full_cell.yaml", f"scene:={LAUNCH_DIR / 'scenes' / 'hammer_nail.yaml'}")
    c, status, commands, pub = t.client, t.status, t.commands, t.pub

    # the target is not in the scene
    s = t.refusal("cut the cake", timeout=60)
    assert StatusLog.value(s, "stage") == "detect" and "no `cake` in the scene" in s.message, s.message

    # the target is there, but neither the hammer nor the spoon affords cutting
    s = t.refusal("cut the board", timeout=60)
    assert StatusLog.value(s, "stage") == "segment" and "cut" in s.message, s.message
    # nor does either hold anything to pour
    s = t.refusal("pour the beans onto the board", timeout=60)
    assert StatusLog.value(s, "stage") == "segment" and "contain" in s.message, s.message

    # a tool the task names is used or the task is refused, though another tool affords the verb
    s = t.refusal("pound the nail with the screwdriver", timeout=60)
    assert StatusLog.value(s, "stage") == "segment" and StatusLog.value(s, "state") == "refused", s.message
    assert "`screwdriver`" in s.message and "hammer" in s.message, s.message
    # a tool no word of the library's comes close to is refused as it is read, with suggestions
    s = t.refusal("hit the nail using a lightsaber", timeout=60)
    assert StatusLog.value(s, "stage") == "parse" and StatusLog.value(s, "state") == "refused", s.message
    assert '"lightsaber" is not a tool the cell knows' in s.message and "did you mean" in s.message, s.message
    # the named spoon is there but does not afford pounding
    s = t.refusal("pound the nail with the spoon", timeout=60)
    assert StatusLog.value(s, "stage") == "segment" and "pound" in s.message, s.message

    # the camera goes silent: the detector says so instead of using an old frame
    set_camera(c, False)
    c.spin_for(3.0)  # longer than the perception nodes' max_frame_age_s (1 s)
    s = t.refusal("pound the nail", timeout=60)
    assert StatusLog.value(s, "stage") == "detect" and "silent" in s.message, s.message
    c.spin_for(0.5)
    assert commands == [], "a refused task moved the arm"

    # the camera comes back; a task is accepted, and one sent while it runs is refused
    set_camera(c, True)
    c.spin_for(2.0)
    n = len(status.items)
    pub.publish(String(data="pound the nail"))
    c.spin_until(lambda: any(StatusLog.value(x, "stage") == "accept" and StatusLog.value(x, "state") == "done"
                             for x in status.items[n:]), 30, "the task to be accepted")
    s = t.refusal("cut the board", timeout=30)
    assert StatusLog.value(s, "stage") == "accept" and "busy" in s.message, s.message
    def chosen_or_failed():
        return next((x for x in status.items[n:] if StatusLog.value(x, "stage") == "grasp chosen"
                     or (StatusLog.value(x, "state") == "failed")), None)
    first = c.spin_until(chosen_or_failed, 90, "the first task to choose its grasp")
    assert StatusLog.value(first, "stage") == "grasp chosen", first.message
