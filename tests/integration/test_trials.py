"""The trial runner (tests/bench/trials.py, `scripts/bench.sh trials`) through its command line:
bad spec files are refused naming file and line with no trial started; the smoke set's 10 whole
tasks run, each in a network namespace of its own, judged from ground truth (the segmenter's areas
against the sim's part labels too), and a second run resumes from the results file without running
any trial again."""
from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys

import pytest

from conftest import REPO

RUNNER = REPO / "tests" / "bench" / "trials.py"
SMOKE = REPO / "launch_configs" / "trials" / "smoke.yaml"


def runner(*args, timeout=60):
    env = dict(os.environ)
    return subprocess.run([sys.executable, str(RUNNER), *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=env)


@pytest.mark.parametrize("entry,message", [
    ('{task: "cut cake", scene: knife_cake.yaml, affordance: slice}', "unknown affordance 'slice'"),
    ('{task: "cut cake", scene: knife_cake.yaml, affordance: cut, variants: {spoon_9: [1]}}',
     "variants: 'spoon_9' is not an object of knife_cake.yaml"),
    ('{task: "cut cake", scene: knife_cake.yaml, affordance: cut, seeds: [1, 1]}', "is listed twice"),
    ('{task: "cut cake", scene: nowhere.yaml, affordance: cut}', "file not found"),
    ('{task: "cut cake", scene: knife_cake.yaml, affordance: cut, colour: red}', "unknown key(s) ['colour']"),
    ('{task: "cut cake", scene: knife_cake.yaml, affordance: cut, criterion: flip}', "criterion 'flip' is not one of"),
    ('{task: "", scene: knife_cake.yaml, affordance: cut}', "`task` must be a non-empty string"),
    ('{task: "cut cake", scene: knife_cake.yaml, affordance: cut, tool: bottle_1}', "tool: 'bottle_1' is not a tool"),
    ('{task: "cut cake", scene: knife_cake.yaml, affordance: cut, jitter: {xy: 0.5}}', "`jitter` must map xy"),
])
def test_a_bad_spec_names_its_line_and_starts_no_trial(tmp_path, entry, message):
    spec = tmp_path / "bad.yaml"
    spec.write_text("# a spec\ntrials:\n  - {task: \"cut cake\", scene: knife_cake.yaml, affordance: cut}\n"
                    f"  - {entry}\n")
    r = runner(spec, "--out", tmp_path / "out")
    assert r.returncode == 2, r.stdout + r.stderr
    assert f"{spec}:4: " in r.stderr and message in r.stderr, r.stderr
    assert not (tmp_path / "out").exists(), "a trial started"


@pytest.mark.parametrize("top,message", [
    ("baselines: [grasp_everything]\n", "2: `baselines` must list distinct names of whole_object, no_depth, classifier_only"),
    ("baselines: [no_depth, no_depth]\n", "2: `baselines` must list distinct names"),
    ("baselines: no_depth\n", "2: `baselines` must list"),
    ("colour: red\n", "unknown top-level key(s) ['colour']"),
])
def test_a_bad_baseline_list_is_refused_and_starts_no_trial(tmp_path, top, message):
    spec = tmp_path / "bad.yaml"
    spec.write_text(f"# a spec\n{top}trials:\n  - {{task: \"cut cake\", scene: knife_cake.yaml, affordance: cut}}\n")
    r = runner(spec, "--out", tmp_path / "out")
    assert r.returncode == 2, r.stdout + r.stderr
    assert f"{spec}:" in r.stderr and message in r.stderr, r.stderr
    assert not (tmp_path / "out").exists(), "a trial started"


@pytest.mark.parametrize("name,floor", [("accuracy", 120), ("robustness", 60), ("generalization", 40)])
def test_each_of_the_paper_s_sets_holds_its_trials_and_runs_every_baseline_on_them(name, floor):
    sys.path.insert(0, str(RUNNER.parent))
    import trials as runner_module

    listed = runner_module.load_spec(REPO / "launch_configs" / "trials" / f"{name}.yaml")
    cell = [t for t in listed if t["system"] == "cell"]
    assert len(cell) >= floor, len(cell)
    for b in runner_module.BASELINES:
        same = {t["id"] + f"|baseline {b}": (t["seed"], t["layout"], t["variant"]) for t in cell}
        assert {t["id"]: (t["seed"], t["layout"], t["variant"]) for t in listed if t["system"] == b} == same, b


def test_a_baseline_runs_the_same_trial_with_the_cell_changed_and_is_reported_beside_it(tmp_path):
    """`whole_object` launches the cell with the grasp proposer sampling over the whole object
    (a launch argument the launcher and the node's config both check: a wrong one would crash the
    trial); the report gives its counts beside the cell's."""
    spec = tmp_path / "one.yaml"
    spec.write_text("baselines: [whole_object]\n"
                    'trials:\n  - {task: "cut cake", scene: knife_cake.yaml, affordance: cut, seeds: [3]}\n')
    out = tmp_path / "out"
    r = runner(spec, "--out", out, timeout=900)
    assert r.returncode == 0, r.stderr[-3000:]
    trials = {t["system"]: t for t in map(json.loads, (out / "trials.jsonl").read_text().splitlines())}
    assert set(trials) == {"cell", "whole_object"}, trials
    cell, base = trials["cell"], trials["whole_object"]
    assert base["id"] == cell["id"] + "|baseline whole_object" and base["seed"] == cell["seed"] == 3
    for t in (cell, base):
        assert not (t["cause"] or "").startswith(("trial crashed", "timeout")), t["cause"]
    assert cell["interaction"], cell
    summary = json.loads((out / "report.json").read_text())["summary"]
    assert summary["all"]["trials"] == 1 and summary["baselines"]["whole_object"]["all"]["trials"] == 1, summary
    assert "| whole_object | all | 1 |" in (out / "report.md").read_text()


def test_the_smoke_set_runs_judged_by_ground_truth_and_resumes(tmp_path):
    out = tmp_path / "smoke"
    r = runner(SMOKE, "--out", out, timeout=3600)
    print(r.stdout, r.stderr[-3000:], sep="\n")
    assert r.returncode == 0, r.stderr[-3000:]
    trials = [json.loads(l) for l in (out / "trials.jsonl").read_text().splitlines()]
    assert len(trials) == 10
    for t in trials:
        assert t["right_tool"] and t["grasp"] and t["interaction"] and not t["collateral"], t
        # the segmenter's areas lie on the tool the arm then held, each scored against its true part
        assert t["chosen"] == t["held"], t
        assert 0.0 <= t["iou_grasp"] <= 1.0 and 0.0 <= t["iou_functional"] <= 1.0, t
        # knife, scissors, hammer: both areas match their parts (the mug's small handle is borderline)
        if t["affordance"] != "contain":
            assert t["correct_affordance"], t
    report = json.loads((out / "report.json").read_text())["summary"]["all"]
    assert report["trials"] == 10 and report["interaction"]["k"] == 10, report
    assert report["correct_affordance"]["k"] >= 8, report
    assert len(list((out / "parts").glob("*.png"))) == 10
    assert (out / "report.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # a second run finds every trial in the results file and runs none
    again = runner(SMOKE, "--out", out, timeout=120)
    assert again.returncode == 0 and "10 already in" in again.stderr and "0 to run" in again.stderr, again.stderr
    assert len((out / "trials.jsonl").read_text().splitlines()) == 10


def test_a_trial_past_its_time_limit_is_killed_and_counted_as_a_timeout(tmp_path):
    spec = tmp_path / "one.yaml"
    spec.write_text('trials:\n  - {task: "cut cake", scene: knife_cake.yaml, affordance: cut}\n')
    r = runner(spec, "--out", tmp_path / "out", "--limit-s", "15", timeout=300)
    assert r.returncode == 0, r.stderr[-3000:]
    (t,) = [json.loads(l) for l in (tmp_path / "out" / "trials.jsonl").read_text().splitlines()]
    assert t["cause"] == "timeout" and not t["interaction"], t


def _trials_module():
    """tests/bench/trials.py, imported from its file."""
    spec = importlib.util.spec_from_file_location("trials", RUNNER)
    trials = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(trials)
    return trials


# What the judges' tests share: an object's pose at rest, the spatula held by
# its handle after the pick, a task that ended with every stage done, the segmenter's areas on it.
AT_REST = {"position": [0.4, 0.0, 0.02], "quaternion": [1.0, 0.0, 0.0, 0.0]}
SPATULA_GRASPED = {"holding": "spatula_1", "finger_contacts": {"left_finger_link": ["spatula_1/grasp/0"],
                                                               "right_finger_link": ["spatula_1/grasp/0"]}}
ALL_DONE = {"stage": "all stages", "state": "done"}
SPATULA_PARTS = {"chosen": "spatula_1", "iou_grasp": 0.9, "iou_functional": 0.9}


def test_the_judge_counts_a_stroke_the_sim_recorded_that_polling_missed():
    """A saw stroke shorter than the runner's poll (a sim faster than real time) is in the sim's
    record of touching geoms: the interaction counts; a record the scene held before the task
    (the knife resting against the cake) does not, nor a touch by the handle."""
    trials = _trials_module()

    objects = {"knife_1": {"type": "knife", **AT_REST}, "cake_1": {"type": "cake", **AT_REST}}
    grasped = {"holding": "knife_1", "finger_contacts": {"left_finger_link": ["knife_1/grasp/0"],
                                                         "right_finger_link": ["knife_1/grasp/0"]}}
    blade = {"geom1": "cake_1/body/0", "geom2": "knife_1/cut/0"}
    handle = {"geom1": "cake_1/body/0", "geom2": "knife_1/grasp/0"}
    trial = {"task": "cut cake", "affordance": "cut", "target": "cake_1", "tool": None}
    final = ALL_DONE
    parts = {"chosen": "knife_1", "iou_grasp": 0.9, "iou_functional": 0.9}

    def interaction(before_record, after_record):
        before = {"objects": objects, "touched_geoms": before_record}
        after = {"objects": objects, "touched_geoms": after_record, "loose_items": [], "contents": {}}
        r = trials.judge(trial, before, grasped, None, [[], []], after, {}, final, False, [], 1.0, parts)
        return r["interaction"], r["cause"]

    assert interaction([], [blade]) == (True, None)
    assert interaction([blade], [blade]) == (False, "primitive missed the target")
    assert interaction([], [handle]) == (False, "primitive missed the target")


def test_the_support_judge_wants_the_target_up_on_the_tool_alone_at_the_end_and_later():
    """Support: the pancake counts as lifted when it is >= 3 cm up touching only the spatula when
    the task ends and 2 s later; on the table, still touching it, or fallen off later, it does not."""
    trials = _trials_module()

    rest, grasped = AT_REST, SPATULA_GRASPED
    trial = {"task": "slide the spatula under the pancake", "affordance": "support", "target": "pancake_1",
             "tool": None}
    final, parts = ALL_DONE, SPATULA_PARTS

    def outcome(lift, touching):
        objects = {"spatula_1": {"type": "spatula", **rest, "lift_height": 0.1},
                   "pancake_1": {"type": "pancake", **rest, "lift_height": lift}}
        return {"objects": objects, "touching": {"pancake_1": touching}, "loose_items": [], "contents": {}}

    def interaction(after, later):
        before = outcome(0.0, ["world"])
        r = trials.judge(trial, before, grasped, None, [], after, {}, final, False, [], 1.0, parts, later)
        return r["interaction"], r["cause"]

    on_blade = outcome(0.07, ["spatula_1"])
    assert interaction(on_blade, on_blade) == (True, None)
    assert interaction(on_blade, outcome(0.0, ["world"]))[0] is False  # fell off in the 2 s
    assert interaction(outcome(0.02, ["spatula_1"]), on_blade)[0] is False  # too low
    assert interaction(outcome(0.07, ["spatula_1", "world"]), on_blade)[0] is False  # on the table too
    assert interaction(on_blade, None) == (False, "primitive missed the target")  # never looked again


def test_the_flip_judge_wants_the_target_up_on_the_blade_then_on_the_table_turned_over():
    """Flip: the pancake counts as flipped when it was >= 3 cm up on the spatula alone at the end
    of the lift's hold and ends on the table alone, its up axis turned > 120 degrees."""
    trials = _trials_module()

    rest, grasped = AT_REST, SPATULA_GRASPED
    trial = {"task": "flip the pancake", "affordance": "support", "criterion": "flip", "target": "pancake_1",
             "tool": None}
    final, parts = ALL_DONE, SPATULA_PARTS

    def outcome(lift, touching, turned=0.0):
        objects = {"spatula_1": {"type": "spatula", **rest, "lift_height": 0.1},
                   "pancake_1": {"type": "pancake", **rest, "lift_height": lift, "turned_deg": turned}}
        return {"objects": objects, "touching": {"pancake_1": touching}, "loose_items": [], "contents": {}}

    def interaction(on_blade, after):
        before = outcome(0.0, ["world"])
        r = trials.judge(trial, before, grasped, None, [], after, {}, final, False, [], 1.0, parts, None, on_blade)
        return r["interaction"], r["cause"]

    up, flipped = outcome(0.06, ["spatula_1"]), outcome(0.0, ["world"], 179.0)
    assert interaction(up, flipped) == (True, None)
    assert interaction(up, outcome(0.0, ["world"], 4.0))[0] is False  # set down unturned
    assert interaction(up, outcome(0.0, ["world"], 95.0))[0] is False  # left on its edge
    assert interaction(up, outcome(0.0, ["spatula_1", "world"], 170.0))[0] is False  # leaning on the blade
    assert interaction(outcome(0.02, ["spatula_1"]), flipped)[0] is False  # never lifted 3 cm
    assert interaction(outcome(0.06, ["spatula_1", "world"]), flipped)[0] is False  # pushed, not lifted
    assert interaction(None, flipped) == (False, "primitive missed the target")  # never looked on the blade
