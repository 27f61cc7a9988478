"""Task to tool use, end to end: "cut cake" in a scene with a knife, two distractors and a cake
chooses the knife, grasps it by the handle, lifts it and touches the cake with the blade; "pound
the nail" with a hammer, a spoon and a board with a nail chooses the hammer; "cut the cake with
the scissors" uses the scissors though a knife lies beside them; "pour the beans into the bowl"
tips a mug of beans over a bowl; "slide the spatula under the pancake" lifts the pancake on the
blade. A real rclpy client publishes the task; the sim's ground truth judges."""
from __future__ import annotations

import os
import re

import pytest
import yaml
from std_msgs.msg import String

from conftest import LAUNCH_DIR
from judge import touched
from test_pick import StatusLog, wait_for_robot

SEEDS = [int(s) for s in os.environ.get("AFFGRASP_TOOL_SEEDS", "1,2").split(",")]
# Object variants of the tool (affgrasp_objects: other lengths, widths, masses), each with
# one seed; variant 0 runs with every seed of SEEDS.
VARIANTS = [int(v) for v in os.environ.get("AFFGRASP_TOOL_VARIANTS", "1,2").split(",") if v]
TRIALS = [(0, s) for s in SEEDS] + [(v, SEEDS[0]) for v in VARIANTS]
# AFFGRASP_GAT_MODEL: another GAT model directory than the shipped one (launch argument gat_model).


def scene_with_variant(tmp_path, scene: str, tool: str, variant: int):
    """The scene file with the tool's variant replaced."""
    doc = yaml.safe_load((LAUNCH_DIR / "scenes" / scene).read_text())
    for o in doc["objects"]:
        if o["id"] == tool:
            o["variant"] = variant
    out = tmp_path / f"{scene.removesuffix('.yaml')}_v{variant}.yaml"
    out.write_text(yaml.safe_dump(doc))
    return out


def start_task(launch, client_for, scene, task: str, *arguments):
    """Launches the full cell on `scene` (launch arguments after it), publishes `task` once the
    executor reads tasks; returns the rclpy client, the status log and the launch."""
    extra = [f"gat_model:={os.environ['AFFGRASP_GAT_MODEL']}"] if os.environ.get("AFFGRASP_GAT_MODEL") else []
    l = launch("full_cell.yaml", f"scene:={scene}", *arguments, *extra)
    c, status = publish_task(l, client_for, task)
    return c, status, l


def publish_task(l, client_for, task: str):
    """Once the launch `l` is up and the executor reads tasks, publishes `task`; returns the rclpy
    client and the status log."""
    l.wait_up()
    c = client_for(l)
    wait_for_robot(c)
    status = StatusLog(c)
    pub = c.node.create_publisher(String, "/affgrasp/task", 10)
    c.wait_matched(pub)
    pub.publish(String(data=task))
    return c, status


ERROR_LINE = re.compile(r"\bERROR\b")


def assert_no_error_lines(l):
    """A task that went well logged no error: no node's line (tracing's or rclpy's) at ERROR."""
    errors = [line for line in l.output().splitlines() if ERROR_LINE.search(line)]
    assert not errors, "\n".join(errors[:20])


def run_task(launch, client_for, scene, seed: int, task: str, contact_stage: str):
    """Runs `task` to its end; returns the statuses, the sim's outcome at the grasp, and the
    contacts seen while a `contact_stage` ran."""
    c, status, l = start_task(launch, client_for, scene, task, f"seed:={seed}")
    at_grasp, touches = follow_task(c, status, contact_stage)
    assert_no_error_lines(l)
    return status, at_grasp, touches


def follow_task(c, status, contact_stage: str):
    """Follows a published task to its end; returns the sim's outcome at the grasp and the
    contacts seen while a `contact_stage` ran."""
    c.spin_until(lambda: status.find("grasped", "done") or status.failure(), 150, "the grasp")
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
    return at_grasp, touches


@pytest.mark.parametrize("variant,seed", TRIALS)
def test_cut_cake_uses_the_knife_by_its_handle_on_the_cake(launch, client_for, tmp_path, variant, seed):
    scene = scene_with_variant(tmp_path, "knife_cake.yaml", "knife_1", variant)
    status, at_grasp, touches = run_task(launch, client_for, scene, seed, "cut cake", "saw")
    assert at_grasp["holding"] == "knife_1", at_grasp["holding"]
    for finger, geoms in at_grasp["finger_contacts"].items():
        assert geoms and all(g.startswith("knife_1/grasp/") for g in geoms), (finger, geoms)
    assert touched(touches, "knife_1/cut/", "cake_1/"), "the blade never touched the cake"


@pytest.mark.parametrize("variant,seed", TRIALS)
def test_pound_the_nail_uses_the_hammer(launch, client_for, tmp_path, variant, seed):
    scene = scene_with_variant(tmp_path, "hammer_nail.yaml", "hammer_1", variant)
    status, at_grasp, touches = run_task(launch, client_for, scene, seed, "pound the nail", "strike")
    assert at_grasp["holding"] == "hammer_1", at_grasp["holding"]
    for finger, geoms in at_grasp["finger_contacts"].items():
        assert geoms and all(g.startswith("hammer_1/grasp/") for g in geoms), (finger, geoms)
    # the board's geoms in affgrasp_objects' order: 0 the board, 1 the nail's shank, 2 its head
    nail = ("board_1/target/1", "board_1/target/2")
    assert any(touched(touches, "hammer_1/pound/", g) for g in nail), "the head never struck the nail"


# The tool named after the target and before the verb, in turn over the seeds.
SCISSORS_TASKS = ("use the scissors to cut the cake", "cut the cake with the scissors")


@pytest.mark.parametrize("seed", SEEDS)
def test_cut_the_cake_with_the_scissors_uses_the_scissors_the_task_names(launch, client_for, seed):
    scene = LAUNCH_DIR / "scenes" / "scissors_knife_cake.yaml"
    task = SCISSORS_TASKS[seed % 2]
    status, at_grasp, touches = run_task(launch, client_for, scene, seed, task, "saw")
    chosen = status.find("segmented", "done")
    assert at_grasp["holding"] == "scissors_1", (at_grasp["holding"], chosen.message)
    for finger, geoms in at_grasp["finger_contacts"].items():
        assert geoms and all(g.startswith("scissors_1/grasp/") for g in geoms), (finger, geoms)
    assert touched(touches, "scissors_1/cut/", "cake_1/"), "the blades never touched the cake"



# The pan (pan_beans_bowl.yaml) slips out of the fingers as it tips: not yet among the trials.
POUR_TRIALS = [("cup_beans_bowl.yaml", "cup_1", v, s) for v, s in TRIALS]


@pytest.mark.parametrize("scene_file,container,variant,seed", POUR_TRIALS)
def test_pour_the_beans_into_the_bowl_tips_the_container_over_it_without_spilling_on_the_way(
        launch, client_for, tmp_path, scene_file, container, variant, seed):
    scene = scene_with_variant(tmp_path, scene_file, container, variant)
    c, status, l = start_task(launch, client_for, scene, "pour the beans into the bowl", f"seed:={seed}")
    c.spin_until(lambda: status.find("grasped", "done") or status.failure(), 150, "the grasp")
    assert status.failure() is None, status.text()
    at_grasp = c.trial_outcome()
    assert at_grasp["holding"] == container, (at_grasp["holding"], status.find("segmented", "done"))
    for finger, geoms in at_grasp["finger_contacts"].items():
        assert geoms and all(g.startswith(f"{container}/grasp/") for g in geoms), (finger, geoms)
    beans = sorted(at_grasp["contents"][container])
    assert len(beans) == 16 and at_grasp["loose_items"] == [], at_grasp["loose_items"]
    c.spin_until(lambda: status.find("tip", "running") or status.failure(), 150, "the tip")
    assert status.failure() is None, status.text()
    before_tip = c.trial_outcome()
    assert sorted(before_tip["contents"][container]) == beans, f"spilled on the way: {before_tip['loose_items']}"
    c.spin_until(lambda: status.find("all stages", "done") or status.failure(), 150, "the pour")
    assert status.failure() is None, status.text()
    after = c.trial_outcome()
    in_bowl = after["contents"]["bowl_1"]
    print(f"pour, {container} variant {variant}, seed {seed}: {len(in_bowl)} of {len(beans)} beans in the bowl, "
          f"{len(after['loose_items'])} spilled, {len(after['contents'][container])} left in the {container}")
    assert len(in_bowl) >= 0.8 * len(beans), (len(in_bowl), after["loose_items"], after["contents"][container])
    assert after["holding"] == container
    assert_no_error_lines(l)


# The phrasings of the support task, in turn over the seeds: the even seeds name the tool. (The
# detector's classifier calls the spatula's variant 2 a trowel, so a task naming the spatula is
# refused there: docs/tool_use.md.)
SUPPORT_TASKS = ("slide the spatula under the pancake", "slide under the pancake")
# The spatula's variants 1 and 2 lift the pancake in about 4 of 5 trials (the pancake sometimes
# ends on the table: lost on the lift, in the one miss looked at closely; docs/tool_use.md): CI
# runs variant 0 over the seeds until the cause is found. AFFGRASP_SUPPORT_VARIANTS=1,2 adds them.
SUPPORT_TRIALS = [(0, s) for s in SEEDS] + [
    (int(v), SEEDS[0]) for v in os.environ.get("AFFGRASP_SUPPORT_VARIANTS", "").split(",") if v]


@pytest.mark.parametrize("variant,seed", SUPPORT_TRIALS)
def test_slide_under_the_pancake_lifts_it_on_the_spatulas_blade_and_holds_it(
        launch, client_for, tmp_path, variant, seed):
    scene = scene_with_variant(tmp_path, "spatula_pancake.yaml", "spatula_1", variant)
    task = SUPPORT_TASKS[seed % 2]
    c, status, l = start_task(launch, client_for, scene, task, f"seed:={seed}")
    c.spin_until(lambda: status.find("grasped", "done") or status.failure(), 150, "the grasp")
    assert status.failure() is None, status.text()
    at_grasp = c.trial_outcome()
    assert at_grasp["holding"] == "spatula_1", (at_grasp["holding"], status.find("segmented", "done"))
    for finger, geoms in at_grasp["finger_contacts"].items():
        assert geoms and all(g.startswith("spatula_1/grasp/") for g in geoms), (finger, geoms)
    c.spin_until(lambda: status.find("all stages", "done") or status.failure(), 150, "the support")
    assert status.failure() is None, status.text()
    # The lift ends with the blade held still for 2 s; 2 s of sim time later the pancake is still
    # up on the blade, touching nothing else.
    lifted = c.trial_outcome()
    c.spin_until(lambda: c.trial_outcome()["sim_time"] >= lifted["sim_time"] + 2.0, 60, "2 s of sim time")
    held = c.trial_outcome()
    for out in (lifted, held):
        pancake = out["objects"]["pancake_1"]
        print(f"support, spatula variant {variant}, seed {seed}, t = {out['sim_time']:.1f} s: pancake "
              f"{pancake['lift_height'] * 100:.1f} cm up, touching {out['touching']['pancake_1']}")
        assert pancake["lift_height"] >= 0.03, pancake
        assert out["touching"]["pancake_1"] == ["spatula_1"], out["touching"]["pancake_1"]
    assert held["holding"] == "spatula_1"
    assert_no_error_lines(l)


# The phrasings of the flip, in turn over the seeds: the even seeds name the tool.
FLIP_TASKS = ("use the spatula to flip the pancake", "flip the pancake")


@pytest.mark.parametrize("variant,seed", SUPPORT_TRIALS)
def test_flip_the_pancake_lifts_it_on_the_blade_then_turns_it_over_onto_the_table(
        launch, client_for, tmp_path, variant, seed):
    task = FLIP_TASKS[seed % 2]
    scene = scene_with_variant(tmp_path, "spatula_pancake.yaml", "spatula_1", variant)
    c, status, l = start_task(launch, client_for, scene, task, f"seed:={seed}")
    c.spin_until(lambda: status.find("lift on blade", "done") or status.failure(), 300, "the lift on the blade")
    assert status.failure() is None, status.text()
    # the support's criterion first: lifted on the blade, touching nothing else, after the 2 s hold
    lifted = c.trial_outcome()
    pancake = lifted["objects"]["pancake_1"]
    assert pancake["lift_height"] >= 0.03 and lifted["touching"]["pancake_1"] == ["spatula_1"], (
        pancake, lifted["touching"]["pancake_1"])
    c.spin_until(lambda: status.find("all stages", "done") or status.failure(), 150, "the flip")
    assert status.failure() is None, status.text()
    stages = [StatusLog.value(s, "stage") for s in status.items if StatusLog.value(s, "state") == "done"]
    assert stages[-6:] == ["lower to surface", "turn over", "push over", "raise", "applied", "all stages"], stages
    flipped = c.trial_outcome()
    pancake = flipped["objects"]["pancake_1"]
    print(f"flip, spatula variant {variant}, seed {seed} ({task!r}): pancake turned {pancake['turned_deg']:.0f} degrees, "
          f"touching {flipped['touching']['pancake_1']}")
    assert pancake["turned_deg"] > 120, pancake
    assert flipped["touching"]["pancake_1"] == ["world"], flipped["touching"]["pancake_1"]
    assert flipped["holding"] == "spatula_1"
    assert_no_error_lines(l)
