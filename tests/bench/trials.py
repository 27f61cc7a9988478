"""The trial runner (not a test): seeded trials of whole tasks from a spec file, each judged from the
sim's ground truth, as the paper's robot evaluations count them.

    scripts/bench.sh trials launch_configs/trials/smoke.yaml [--jobs N] [--out DIR] [--limit-s S]
        [--real-time-factor X]

A spec lists entries; each entry is a task on a scene over seeds and tool variants:

    trials:
      - {task: "cut cake", scene: knife_cake.yaml, affordance: cut, seeds: [1, 2], variants: {knife_1: [1, 2]}}

`scene` is a file of launch_configs/scenes (or a path); `jitter: {xy: M, yaw: RAD}` moves and turns
each object of it by up to that much, drawn from each seed (a layout the scene loader accepts,
written to the trial's line as `layout`); `affordance` is the verb's, which names the
right tools (every scene object whose library type affords it), or `tool` names the one right tool
(a task that names its tool: "cut the cake with the scissors"); `seeds` run with the scene's own
variants, and each variant of `variants` runs with the first seed. Every trial is a launch of the
whole cell (full_cell.yaml) in a network namespace and on a DDS domain of its own
(scripts/netns.sh), a real rclpy client publishing the task; up to `--jobs` run at once. A trial
past `--limit-s` is killed and counted as failed with the cause "timeout". `--real-time-factor`
sets every trial's sim time per wall time (launch argument `real_time_factor`; 1 by default, 0 as
fast as the simulator can), and the report gives the trials per hour; a resumed run keeps the
factor it was started with only if it is given again (and so for `--launch-arg NAME:=VALUE`, a
full_cell.yaml argument for every trial).

A spec may also list `baselines` beside `trials`: each trial then runs again, on the same scene,
seed and layout, with the cell changed as the baseline says (launch arguments of full_cell.yaml),
and the report gives each baseline's counts beside the cell's:

    baselines: [whole_object, no_depth, classifier_only]

- `whole_object`: the grasp proposer samples over the whole object (both predicted parts), as
  grasp-only systems do, with no graspable area;
- `no_depth`: the GAT without its depth feature injector (RGB only);
- `classifier_only`: the object is the detector's classifier's most confident tool of the verb,
  not the GAT's best-scoring one (the GAT still finds its parts, and cannot refuse it).

Each trial writes one JSON line to DIR/trials.jsonl: its id, task, scene, seed, variant, the held
object, each stage's last state, the counts below and the failure cause. A run that is killed picks
up from that file: trials already in it are not run again. At the end the run writes
DIR/report.md, DIR/report.json and DIR/report.png, and per trial DIR/parts/<trial>.png, the judge's view
of the predicted areas over the true parts.

Counted per trial (ground truth only):
- correct affordance, as the paper counts it: the object the segmenter's areas lie on is a right
  tool, and its predicted graspable and functional areas each overlap that object's true part with
  IoU >= 0.5 (the first `/gat_segmenter/affordance_masks` of the task, recorded by `affgrasp_bag
  record`, against the sim's part labels `/sim_bridge/part_labels` rendered before the task, the
  scene still: tests/bench/part_iou.py);
- right tool: the object held after the pick is one the task's affordance names;
- grasp: the right tool is held after the lift and the hold, with every finger contact on its
  graspable part;
- interaction: every stage done and the task's criterion: cut and pound, the tool's functional part
  touched the target during the task (the sim's record of touching geoms, kept in sim time, and the
  contacts polled while the primitive ran); pour, >= 80 % of the container's items in the target
  and none spilled before the tip; support, the target >= 3 cm up resting on the tool alone when
  the task ends and 2 s of sim time later; an entry's `criterion: flip` (support), the target
  >= 3 cm up on the tool alone at the end of the lift's hold (the last look while `lift on blade`
  ran), and at the end on the table alone with its up axis turned > 120 degrees;
- collateral: another object than the tool and the target moved > 2 cm or tipped > 20 degrees.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import yaml

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "integration"))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from cell_harness import readers_matched  # noqa: E402
from judge import collateral, touched  # noqa: E402
from part_iou import IOU_FLOOR, first_segmentation, judge_parts, labels_from_json, overlay  # noqa: E402
from task_latency import BIN, LAUNCH, READY_NODES, REPO, Launch  # noqa: E402

SCENES = LAUNCH / "scenes"
MASKS_TOPIC = "/gat_segmenter/affordance_masks"
NO_PARTS = {"chosen": None, "iou_grasp": None, "iou_functional": None}  # no masks were published
ENTRY_KEYS = {"task", "scene", "affordance", "tool", "seeds", "variants", "jitter", "criterion"}
# criteria an entry may ask for instead of its affordance's own, each with that affordance
CRITERIA = {"flip": "support"}
SPEC_KEYS = {"trials", "baselines"}
CELL = "cell"
# the baselines a spec can name: full_cell.yaml's launch arguments that make each
BASELINES = {
    "whole_object": ["grasp_area:=whole_object"],
    "no_depth": ["gat_depth:=false"],
    "classifier_only": ["object_choice:=classifier", "gat_min_score:=0.0"],
}
LAYOUT_DRAWS = 100  # draws of a jittered layout before the entry is refused
AFFORDANCES = {"cut", "pound", "contain", "scoop", "support", "screw", "stick"}
# the stages while which the tool is on the target, per affordance
# support: how high the target must end up on the blade (m), and how long it stays there (s)
SUPPORT_LIFT = 0.03
SUPPORT_HOLD_S = 2.0
# flip: how far the target's up axis must end turned from the start (degrees)
FLIP_TURNED_DEG = 120.0
CONTACT_STAGES = {"cut": {"saw"}, "pound": {"strike"}, "contain": {"pour", "drain"}}
POURED = 0.8
# the geoms of a target type that the tool must touch (`<id>/<these>`); any of its geoms otherwise
TARGET_GEOMS = {"board_with_nail": ("target/1", "target/2")}  # the nail's shank and head


class SpecError(Exception):
    pass


def log(msg: str):
    print(f"[trials] {msg}", file=sys.stderr, flush=True)


# ------------------------------------------------------------------------------------ the spec
def load_spec(path: Path) -> list[dict]:
    """The trials of a spec file, each a dict; SpecError naming the file and line of a bad entry.
    Scenes are loaded (object types, ids, placement) before any trial starts."""
    from sim_bridge.scene import SceneError, load_scene

    try:
        text = path.read_text()
        root = yaml.compose(text)
    except (OSError, yaml.YAMLError) as e:
        raise SpecError(f"{path}: {e}") from e
    doc = yaml.safe_load(text)
    if not isinstance(doc, dict) or not isinstance(doc.get("trials"), list) or not doc["trials"]:
        raise SpecError(f"{path}: the top level must be a mapping with a non-empty `trials` list")
    unknown = set(doc) - SPEC_KEYS
    if unknown:
        raise SpecError(f"{path}: unknown top-level key(s) {sorted(unknown)} (allowed: {sorted(SPEC_KEYS)})")
    baselines = doc.get("baselines", []) or []
    if not isinstance(baselines, list) or len(set(map(str, baselines))) != len(baselines) or any(
            not isinstance(b, str) or b not in BASELINES for b in baselines):
        line = next(k for k, _ in root.value if k.value == "baselines").start_mark.line + 1
        raise SpecError(f"{path}:{line}: `baselines` must list distinct names of {', '.join(BASELINES)}, "
                        f"got {baselines!r}")
    nodes = next(v for k, v in root.value if k.value == "trials").value
    trials, seen = [], set()
    for entry, node in zip(doc["trials"], nodes):
        where = f"{path}:{node.start_mark.line + 1}"

        def err(msg):
            raise SpecError(f"{where}: {msg}")

        if not isinstance(entry, dict):
            err("an entry must be a mapping")
        unknown = set(entry) - ENTRY_KEYS
        if unknown:
            err(f"unknown key(s) {sorted(unknown)} (allowed: {sorted(ENTRY_KEYS)})")
        for k in ("task", "scene", "affordance"):
            if not isinstance(entry.get(k), str) or not entry[k].strip():
                err(f"`{k}` must be a non-empty string")
        if entry["affordance"] not in AFFORDANCES:
            err(f"unknown affordance {entry['affordance']!r} (known: {', '.join(sorted(AFFORDANCES))})")
        scene_path = Path(entry["scene"]) if "/" in entry["scene"] else SCENES / entry["scene"]
        try:
            scene = load_scene(scene_path)
        except SceneError as e:
            err(str(e))
        criterion = entry.get("criterion")
        if criterion is not None and CRITERIA.get(criterion) != entry["affordance"]:
            err(f"criterion {criterion!r} is not one of affordance {entry['affordance']!r} "
                f"(known: {', '.join(f'{c} ({a})' for c, a in CRITERIA.items())})")
        tool = entry.get("tool")
        if tool is not None and (tool not in scene.by_id or scene.by_id[tool].spec.category != "tool"):
            err(f"tool: {tool!r} is not a tool of {scene_path.name}")
        seeds = entry.get("seeds", [0])
        if not (isinstance(seeds, list) and seeds and all(isinstance(s, int) and not isinstance(s, bool)
                                                          for s in seeds)):
            err(f"`seeds` must be a non-empty list of integers, got {seeds!r}")
        variants = entry.get("variants", {}) or {}
        if not isinstance(variants, dict):
            err("`variants` must map an object id to a list of variants")
        for oid, vs in variants.items():
            if oid not in scene.by_id:
                err(f"variants: {oid!r} is not an object of {scene_path.name}")
            if not (isinstance(vs, list) and all(isinstance(v, int) and 0 <= v <= 2 for v in vs)):
                err(f"variants of {oid!r} must be a list of 0, 1 or 2, got {vs!r}")
        jitter = entry.get("jitter")
        if jitter is not None and not (isinstance(jitter, dict) and set(jitter) <= {"xy", "yaw"} and all(
                isinstance(x, (int, float)) and not isinstance(x, bool) and 0 <= x <= 0.2 for x in jitter.values())):
            err(f"`jitter` must map xy (m) and yaw (rad) to numbers in [0, 0.2], got {jitter!r}")
        runs = [(s, None, None) for s in seeds] + [(seeds[0], oid, v) for oid, vs in variants.items() for v in vs]
        for seed, oid, v in runs:
            tid = f"{entry['task']}|{scene_path.name}|seed {seed}" + (f"|{oid} v{v}" if oid else "")
            if tid in seen:
                err(f"trial {tid!r} is listed twice")
            seen.add(tid)
            layout = None
            if jitter:
                layout = jittered_layout(scene_path, seed, jitter.get("xy", 0.0), jitter.get("yaw", 0.0))
                if layout is None:
                    err(f"no layout of {scene_path.name} jittered by {jitter} keeps every object on the table, "
                        f"clear of the others and of the robot in {LAYOUT_DRAWS} draws (seed {seed})")
            trials.append({"id": tid, "task": entry["task"], "scene": str(scene_path), "target": scene.target,
                           "tool": tool, "criterion": criterion,
                           "affordance": entry["affordance"], "seed": seed, "variant": [oid, v] if oid else None,
                           "layout": layout, "system": CELL})
    return trials + [{**t, "id": f"{t['id']}|baseline {b}", "system": b} for b in baselines for t in trials]


def jittered_layout(scene_path: Path, seed: int, xy: float, yaw: float) -> dict | None:
    """The scene's objects each moved by up to `xy` (m) in x and y and turned by up to `yaw` (rad),
    drawn from `seed`, as {id: [x, y, yaw]}: the first draw the scene loader accepts (every object
    on the table, clear of the others and of the robot base), or None."""
    import numpy as np
    from sim_bridge.scene import SceneError, parse_scene

    doc = yaml.safe_load(scene_path.read_text())
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, 17])
    for _ in range(LAYOUT_DRAWS):
        layout = {o["id"]: [round(float(o["xyz"][0] + rng.uniform(-xy, xy)), 4),
                            round(float(o["xyz"][1] + rng.uniform(-xy, xy)), 4),
                            round(float(o.get("yaw", 0.0) + rng.uniform(-yaw, yaw)), 4)] for o in doc["objects"]}
        try:
            parse_scene(with_layout(doc, layout), str(scene_path), seed)
        except SceneError:
            continue
        return layout
    return None


def with_layout(doc: dict, layout: dict | None) -> dict:
    """A scene document with its objects placed at `layout` ({id: [x, y, yaw]})."""
    import copy

    doc = copy.deepcopy(doc)
    for o in doc["objects"]:
        if layout and o["id"] in layout:
            x, y, a = layout[o["id"]]
            o["xyz"] = [x, y, o["xyz"][2]]
            o["yaw"] = a
    return doc


# ------------------------------------------------------------------------------------ one trial
def scene_file(trial: dict, tmp: Path) -> Path:
    """The trial's scene, with its tool variant and its jittered layout applied."""
    if not trial["variant"] and not trial.get("layout"):
        return Path(trial["scene"])
    doc = with_layout(yaml.safe_load(Path(trial["scene"]).read_text()), trial.get("layout"))
    for o in doc["objects"]:
        if trial["variant"] and o["id"] == trial["variant"][0]:
            o["variant"] = trial["variant"][1]
    out = tmp / "scene.yaml"
    out.write_text(yaml.safe_dump(doc))
    return out


def right_tools(outcome: dict, affordance: str) -> set[str]:
    import affgrasp_objects as objlib

    tools = {t for t in objlib.types() + objlib.held_out_types() if objlib.type_info(t).category == "tool"
             and objlib.type_info(t).affordance == affordance}
    return {oid for oid, o in outcome["objects"].items() if o["type"] in tools}


def run_one(trial: dict, domain: int, limit_s: float, overlay_png: str | None = None,
            real_time_factor: float = 1.0, launch_args: tuple[str, ...] = ()) -> dict:
    """One launch of the whole cell, the task published once, judged from ground truth."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticStatus
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import String
    from std_srvs.srv import Trigger

    t_start = time.monotonic()
    tmp = Path(tempfile.mkdtemp(prefix="trial_"))
    l = Launch(LAUNCH / "full_cell.yaml", [f"scene:={scene_file(trial, tmp)}", f"seed:={trial['seed']}",
                                           f"real_time_factor:={float(real_time_factor)}", *launch_args,
                                           *BASELINES.get(trial.get("system", CELL), [])], domain)
    ctx = rclpy.Context()
    recorder = None
    stages: dict[str, str] = {}
    statuses: list[str] = []
    final: dict = {}
    try:
        l.wait_up()
        rclpy.init(context=ctx, domain_id=domain)
        node = rclpy.create_node("trial_runner", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        outcome_cli = node.create_client(Trigger, "/sim_bridge/trial_outcome")
        labels_cli = node.create_client(Trigger, "/sim_bridge/part_labels")

        def on_status(s):
            kv = {k.key: k.value for k in s.values}
            if kv.get("goal") != "task":
                return
            statuses.append(s.message)
            stages[kv["stage"]] = kv["state"]
            if kv["state"] in ("failed", "refused", "stopped") or (kv["stage"], kv["state"]) == ("all stages", "done"):
                final.setdefault("stage", kv["stage"])
                final.setdefault("state", kv["state"])
                final.setdefault("detail", kv.get("detail", ""))

        node.create_subscription(DiagnosticStatus, "/affgrasp/status", on_status, 50)
        pub = node.create_publisher(String, "/affgrasp/task", 10)

        def spin_until(pred, timeout):
            deadline = time.monotonic() + timeout
            while time.monotonic() < deadline:
                ex.spin_once(timeout_sec=0.02)
                if pred():
                    return True
            return False

        def call(cli, what: str) -> dict:
            fut = cli.call_async(Trigger.Request())
            if not spin_until(fut.done, 20) or not fut.result().success:
                raise RuntimeError(f"no {what} from the sim")
            return json.loads(fut.result().message)

        def outcome() -> dict:
            return call(outcome_cli, "trial outcome")

        if not spin_until(lambda: readers_matched(node, pub) and outcome_cli.service_is_ready(), 60):
            raise RuntimeError("the task's readers or the sim's outcome service did not appear")
        l.wait_ready(READY_NODES)
        recorder = Recorder(tmp / "masks", domain)
        before = outcome()
        # the parts in view, the scene as the segmenter will see it (nothing moves before the pick)
        part_labels = call(labels_cli, "part labels")
        pub.publish(String(data=trial["task"]))
        deadline = t_start + limit_s
        at_grasp, at_tip, on_blade, touches = None, None, None, []
        contact_stages = CONTACT_STAGES.get(trial["affordance"], set())
        while not final and time.monotonic() < deadline:
            spin_until(lambda: bool(final), 0.2)
            if at_grasp is None and stages.get("hold") == "done":
                at_grasp = outcome()
            if at_tip is None and stages.get("tip") == "running":
                at_tip = outcome()
            if trial.get("criterion") == "flip" and stages.get("lift on blade") == "running":
                on_blade = outcome()
            if any(stages.get(s) == "running" for s in contact_stages):
                touches.append(outcome()["contacts"])
        timed_out = not final
        after = outcome()
        later = None
        if trial["affordance"] == "support" and not trial.get("criterion") and final.get("state") == "done":
            # what the blade lifted is still on it 2 s of sim time later
            spin_until(lambda: outcome()["sim_time"] >= after["sim_time"] + SUPPORT_HOLD_S, 30)
            later = outcome()
        node.destroy_node()
    finally:
        if recorder is not None:
            recorder.stop()
        if ctx.ok():
            rclpy.shutdown(context=ctx)
        l.stop()
    seg = first_segmentation(tmp / "masks")
    shutil.rmtree(tmp, ignore_errors=True)
    parts = NO_PARTS
    if seg is not None:
        labels, legend = labels_from_json(part_labels)
        parts = judge_parts(seg, labels, legend)
        if overlay_png:
            overlay(seg, labels, legend, parts["chosen"], Path(overlay_png))
    return judge(trial, before, at_grasp, at_tip, touches, after, stages, final, timed_out, statuses,
                 time.monotonic() - t_start, parts, later, on_blade)


class Recorder:
    """`affgrasp_bag record` of the segmenter's masks, in the trial's namespace and domain; up once
    it has subscribed."""

    def __init__(self, out: Path, domain: int, timeout: float = 30.0):
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain))
        self.proc = subprocess.Popen([str(BIN / "affgrasp_bag"), "record", MASKS_TOPIC, "-o", str(out)],
                                     stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
        self.lines: list[str] = []
        threading.Thread(target=lambda: self.lines.extend(l.rstrip() for l in self.proc.stdout),
                         daemon=True).start()
        deadline = time.monotonic() + timeout
        while not any("recording" in l and MASKS_TOPIC in l for l in self.lines):
            if time.monotonic() > deadline or self.proc.poll() is not None:
                self.stop()
                raise RuntimeError("the mask recorder did not subscribe:\n" + "\n".join(self.lines[-20:]))
            time.sleep(0.05)
        time.sleep(1.0)  # for the segmenter's writer to match the new reader

    def stop(self):
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(20)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def judge(trial, before, at_grasp, at_tip, touches, after, stages, final, timed_out, statuses, seconds,
          parts, later=None, on_blade=None) -> dict:
    right = {trial["tool"]} if trial.get("tool") else right_tools(before, trial["affordance"])
    correct_affordance = bool(parts["chosen"] in right and parts["iou_grasp"] >= IOU_FLOOR
                              and parts["iou_functional"] >= IOU_FLOOR) if parts["chosen"] else False
    held = (at_grasp or {}).get("holding")
    target = trial["target"]
    right_tool = held in right
    grasp = bool(right_tool and at_grasp and at_grasp["finger_contacts"]
                 and all(geoms and all(g.startswith(f"{held}/grasp/") for g in geoms)
                         for geoms in at_grasp["finger_contacts"].values()))
    done = final.get("stage") == "all stages" and final.get("state") == "done"
    detail = {}
    if trial["affordance"] == "contain":
        # >= 80 % of the items end in the target, none spilled on the way (before the tip)
        n0 = len(before["contents"].get(held, [])) if held else 0
        poured = len(after["contents"].get(target, [])) if target else 0
        spilled_on_way = len(at_tip["loose_items"]) if at_tip else None
        detail = {"items": n0, "in_target": poured, "spilled_on_the_way": spilled_on_way,
                  "spilled": len(after["loose_items"])}
        on_target = n0 > 0 and poured >= POURED * n0 and spilled_on_way == 0
    elif trial.get("criterion") == "flip":
        # up on the blade alone at the end of the lift's hold, then on the table alone, turned over
        up = (on_blade or {}).get("objects", {}).get(target, {}).get("lift_height", 0.0)
        turned = after["objects"].get(target, {}).get("turned_deg", 0.0)
        detail = {"lift_m": round(up, 3), "on_blade_touching": (on_blade or {}).get("touching", {}).get(target),
                  "turned_deg": round(turned, 1), "touching": after.get("touching", {}).get(target)}
        on_target = bool(held and target) and up >= SUPPORT_LIFT and detail["on_blade_touching"] == [held] \
            and turned > FLIP_TURNED_DEG and detail["touching"] == ["world"]
    elif trial["affordance"] == "support":
        # the target up off the table on the tool alone at the end and 2 s later
        ends = [o for o in (after, later) if o is not None]
        lifts = [o["objects"].get(target, {}).get("lift_height", 0.0) for o in ends]
        detail = {"lift_m": [round(x, 3) for x in lifts],
                  "touching": [o.get("touching", {}).get(target) for o in ends]}
        on_target = bool(held and target) and later is not None and all(
            x >= SUPPORT_LIFT for x in lifts) and all(t == [held] for t in detail["touching"])
    else:
        ttype = before["objects"].get(target, {}).get("type") if target else None
        geoms = TARGET_GEOMS.get(ttype, ("",))
        # the contacts polled while the primitive ran, and those the sim recorded (in sim time,
        # every few steps) since the task began: polling alone misses short ones on a fast sim
        seen = {(k["geom1"], k["geom2"]) for k in before.get("touched_geoms", [])}
        recorded = [k for k in after.get("touched_geoms", []) if (k["geom1"], k["geom2"]) not in seen]
        on_target = bool(held and target) and any(
            touched([*touches, recorded], f"{held}/{trial['affordance']}/", f"{target}/{g}") for g in geoms)
    interaction = done and grasp and on_target
    hit = collateral(before, after, {held or "", target or ""})
    if timed_out:
        cause = "timeout"
    elif final.get("state") in ("failed", "refused", "stopped"):
        cause = f"{final['stage']}: {final['detail']}"
    elif not right_tool:
        cause = "wrong object"
    elif not grasp:
        cause = "grasp off the graspable part"
    elif not on_target:
        cause = "primitive missed the target"
    elif hit:
        cause = "collateral"
    elif not correct_affordance:
        cause = f"wrong part: IoU {parts['iou_grasp']} graspable, {parts['iou_functional']} functional"
    else:
        cause = None
    return {**trial, **parts, "correct_affordance": correct_affordance, "held": held, "right_tool": right_tool, "grasp": grasp, "interaction": interaction,
            "collateral": hit, "detail": detail, "stages": stages, "cause": cause, "seconds": round(seconds, 1),
            "statuses": statuses[-3:]}


def run_in_netns(trial: dict, domain: int, limit_s: float, overlay_png: Path, real_time_factor: float,
                 launch_args: list[str]) -> dict:
    """run_one in a network namespace of its own (this script again, under scripts/netns.sh); killed
    at the time limit (plus start-up and shut-down slack) and then counted as a timeout."""
    env = {k: v for k, v in os.environ.items() if k != "AFFGRASP_NETNS"}
    cmd = [str(REPO / "scripts" / "netns.sh"), sys.executable, __file__, "--one",
           json.dumps({"trial": trial, "domain": domain, "limit_s": limit_s, "overlay": str(overlay_png),
                       "real_time_factor": real_time_factor, "launch_args": launch_args})]
    t0 = time.monotonic()
    try:
        p = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=limit_s + 90,
                           start_new_session=True)
    except subprocess.TimeoutExpired:
        return {**trial, **NO_PARTS, "correct_affordance": False, "held": None, "right_tool": False,
                "grasp": False, "interaction": False,
                "collateral": {}, "stages": {}, "cause": "timeout", "seconds": round(time.monotonic() - t0, 1)}
    lines = p.stdout.strip().splitlines()
    if p.returncode != 0 or not lines:
        tail = (p.stdout + p.stderr)[-1500:]
        return {**trial, **NO_PARTS, "correct_affordance": False, "held": None, "right_tool": False,
                "grasp": False, "interaction": False,
                "collateral": {}, "stages": {}, "cause": f"trial crashed (exit {p.returncode}): {tail}",
                "seconds": round(time.monotonic() - t0, 1)}
    return json.loads(lines[-1])


# ------------------------------------------------------------------------------------ the report
def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """The 95 % Wilson score interval of k successes in n trials."""
    if n == 0:
        return (0.0, 0.0)
    p = k / n
    d = 1 + z * z / n
    c = (p + z * z / (2 * n)) / d
    h = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / d
    return (max(0.0, c - h), min(1.0, c + h))


COUNTS = [("correct_affordance", "correct affordance"), ("right_tool", "right tool"), ("grasp", "grasp"),
          ("interaction", "interaction")]


def summarise(results: list[dict]) -> dict:
    """The cell's counts, in all and per task, its failure causes and time per trial; and the same
    of each baseline, over the same scenes and seeds."""
    systems = {r.get("system", CELL) for r in results}
    baselines = {b: [r for r in results if r.get("system") == b] for b in BASELINES if b in systems}
    results = [r for r in results if r.get("system", CELL) == CELL]
    summary = summarise_one(results)
    summary["baselines"] = {b: summarise_one(rs) for b, rs in baselines.items()}
    return summary


def summarise_one(results: list[dict]) -> dict:

    def counts(rs):
        n = len(rs)
        row = {"trials": n}
        for key, _ in COUNTS:
            k = sum(bool(r.get(key)) for r in rs)
            row[key] = {"k": k, "pct": 100.0 * k / n if n else 0.0, "ci95": [100 * x for x in wilson(k, n)]}
        k = sum(not r["collateral"] for r in rs)
        row["no_collateral"] = {"k": k, "pct": 100.0 * k / n if n else 0.0, "ci95": [100 * x for x in wilson(k, n)]}
        for key in ("iou_grasp", "iou_functional"):
            v = sorted(r[key] for r in rs if r.get(key) is not None)
            row[key + "_median"] = v[len(v) // 2] if v else None
        return row

    tasks = sorted({r["task"] for r in results})
    causes: dict[str, int] = {}
    for r in results:
        if r["cause"]:
            key = r["cause"] if r["cause"] in ("timeout", "wrong object", "collateral") else r["cause"].split(":")[0]
            causes[key] = causes.get(key, 0) + 1
    secs = sorted(r["seconds"] for r in results)
    return {"all": counts(results), "per_task": {t: counts([r for r in results if r["task"] == t]) for t in tasks},
            "causes": causes, "seconds_p50": secs[len(secs) // 2] if secs else None}


def report_md(name: str, s: dict, meta: dict) -> str:
    def cells(row):
        out = [str(row["trials"])]
        for key in [k for k, _ in COUNTS] + ["no_collateral"]:
            c = row[key]
            out.append(f"{c['k']} ({c['pct']:.0f} %, {c['ci95'][0]:.0f}-{c['ci95'][1]:.0f})")
        for key in ("iou_grasp_median", "iou_functional_median"):
            out.append("-" if row[key] is None else f"{row[key]:.2f}")
        return " | ".join(out)

    lines = [f"# Trials: {name}", "",
             f"{meta['date']}, `{meta['command']}`, {meta['machine']}, {meta['duration_min']:.1f} min"
             + (f" for {meta['trials_run']} trials ({meta['trials_run'] / (meta['duration_min'] / 60):.0f} per hour)"
                if meta.get("trials_run") and meta["duration_min"] > 0 else "")
             + "; counts with their percentage and 95 % Wilson interval.", "",
             "| tasks | trials | correct affordance | right tool | grasp | interaction | no collateral | graspable IoU (median) | functional IoU (median) |",
             "|---|---|---|---|---|---|---|---|---|",
             f"| all | {cells(s['all'])} |"]
    lines += [f"| \"{t}\" | {cells(row)} |" for t, row in s["per_task"].items()]
    lines += ["", "Failures by cause: " + (", ".join(f"{c} {n}" for c, n in sorted(s["causes"].items())) or "none") + ".",
              f"Time per trial: {s['seconds_p50']} s p50.", ""]
    if s["baselines"]:
        lines += ["## Baselines, on the same scenes, seeds and layouts", "",
                  "| system | tasks | trials | correct affordance | right tool | grasp | interaction | no collateral | graspable IoU (median) | functional IoU (median) |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for name, row in [("the cell", s)] + list(s["baselines"].items()):
            lines.append(f"| {name} | all | {cells(row['all'])} |")
            lines += [f"| {name} | \"{t}\" | {cells(r)} |" for t, r in row["per_task"].items()]
        lines.append("")
        for b, row in s["baselines"].items():
            lines.append(f"Failures of {b} by cause: "
                         + (", ".join(f"{c} {n}" for c, n in sorted(row["causes"].items())) or "none") + ".")
        lines.append("")
    return "\n".join(lines)


def report_png(s: dict, path: Path):
    """Bars of the three counts and no-collateral per task, with their 95 % intervals."""
    from PIL import Image, ImageDraw

    rows = list(s["per_task"].items()) + [("all", s["all"])]
    keys = [k for k, _ in COUNTS] + ["no_collateral"]
    colours = [(140, 90, 170), (70, 130, 180), (60, 160, 90), (220, 140, 40), (150, 150, 150)]
    w, h, left, top, bar = 180 * len(rows) + 80, 360, 60, 30, 28
    img = Image.new("RGB", (w, h), "white")
    d = ImageDraw.Draw(img)
    def y(pct):
        return top + (h - top - 60) * (1 - pct / 100)

    for pct in (0, 50, 100):
        d.line([(left, y(pct)), (w - 10, y(pct))], fill=(220, 220, 220))
        d.text((10, y(pct) - 6), f"{pct} %", fill="black")
    for i, (name, row) in enumerate(rows):
        x0 = left + 10 + i * 180
        for j, key in enumerate(keys):
            c = row[key]
            x = x0 + j * (bar + 4)
            d.rectangle([x, y(c["pct"]), x + bar, y(0)], fill=colours[j])
            lo, hi = c["ci95"]
            d.line([(x + bar / 2, y(lo)), (x + bar / 2, y(hi))], fill="black", width=2)
        d.text((x0, h - 50), name[:24], fill="black")
    for j, (key, label) in enumerate(COUNTS + [("no_collateral", "no collateral")]):
        d.rectangle([left + j * 150, 8, left + j * 150 + 10, 18], fill=colours[j])
        d.text((left + j * 150 + 14, 7), label, fill="black")
    img.save(path)


# ------------------------------------------------------------------------------------ main
def progress(done: int, total: int, t0: float):
    el = time.monotonic() - t0
    eta = el / done * (total - done) if done else 0.0
    filled = int(30 * done / total) if total else 30
    print(f"\r[trials] {done}/{total} [{'=' * filled}{' ' * (30 - filled)}] {el / 60:.1f} min, "
          f"ETA {eta / 60:.1f} min", end="" if done < total else "\n", file=sys.stderr, flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("spec", nargs="?", type=Path)
    ap.add_argument("--out", type=Path)
    ap.add_argument("--jobs", type=int, default=max(1, (os.cpu_count() or 2) // 2))
    ap.add_argument("--limit-s", type=float, default=300.0)
    ap.add_argument("--real-time-factor", type=float, default=1.0,
                    help="sim time per wall time of every trial's simulator (0: as fast as it can)")
    ap.add_argument("--launch-arg", action="append", default=[], metavar="NAME:=VALUE",
                    help="a full_cell.yaml argument for every trial (repeatable), e.g. gat_precision:=fp32")
    ap.add_argument("--one", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.one:
        job = json.loads(a.one)
        print(json.dumps(run_one(job["trial"], job["domain"], job["limit_s"], job.get("overlay"),
                                 job.get("real_time_factor", 1.0), tuple(job.get("launch_args", ())))))
        return 0
    if a.spec is None:
        ap.error("a spec file is needed")
    try:
        trials = load_spec(a.spec)
    except SpecError as e:
        log(f"error: {e}")
        return 2
    out = a.out or REPO / "out" / "trials" / a.spec.stem
    out.mkdir(parents=True, exist_ok=True)
    (out / "parts").mkdir(exist_ok=True)
    results_file = out / "trials.jsonl"
    done = {}
    if results_file.exists():
        for line in results_file.read_text().splitlines():
            r = json.loads(line)
            done[r["id"]] = r
    todo = [t for t in trials if t["id"] not in done]
    log(f"{len(trials)} trials in {a.spec}; {len(done)} already in {results_file}; {len(todo)} to run, "
        f"{a.jobs} at a time")
    t0, lock, finished = time.monotonic(), threading.Lock(), [len(trials) - len(todo)]

    def work(k_trial):
        k, trial = k_trial
        name = "".join(c if c.isalnum() else "_" for c in trial["id"]).strip("_")
        r = run_in_netns(trial, 1 + k % 200, a.limit_s, out / "parts" / f"{name}.png", a.real_time_factor,
                         a.launch_arg)
        with lock:
            with results_file.open("a") as f:
                f.write(json.dumps(r) + "\n")
            done[r["id"]] = r
            finished[0] += 1
            if r["cause"]:
                print(file=sys.stderr)
                log(f"{r['id']}: {r['cause'][:200]}")
            progress(finished[0], len(trials), t0)

    progress(finished[0], len(trials), t0)
    with ThreadPoolExecutor(max_workers=a.jobs) as pool:
        list(pool.map(work, enumerate(todo)))
    results = [done[t["id"]] for t in trials]
    s = summarise(results)
    meta = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            "command": f"scripts/bench.sh trials {a.spec} --jobs {a.jobs} --real-time-factor {a.real_time_factor:g}"
                       + "".join(f" --launch-arg {x}" for x in a.launch_arg),
            "machine": f"{os.cpu_count()} cores, {Path('/proc/cpuinfo').read_text().split('model name')[1].split(':')[1].splitlines()[0].strip()}"
            if Path("/proc/cpuinfo").exists() else "unknown",
            "duration_min": (time.monotonic() - t0) / 60, "trials_run": len(todo)}
    (out / "report.json").write_text(json.dumps({"meta": meta, "summary": s, "trials": results}, indent=1))
    md = report_md(a.spec.stem, s, meta)
    (out / "report.md").write_text(md)
    report_png(s, out / "report.png")
    print(md)
    log(f"wrote {out}/report.md, report.json, report.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
