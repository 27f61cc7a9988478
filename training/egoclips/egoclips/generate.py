"""Draws, scripts, renders and writes simulated egocentric videos (see the package docstring for the
layout). Deterministic in (seed, split, video index) whatever the number of workers."""
from __future__ import annotations

import csv
import json
import math
import multiprocessing as mp
import os
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from . import AFFORDANCES, TOOLS

WIDTH, HEIGHT, FOVY = 640, 360, 42.0
FPS = 50  # EPIC-KITCHENS-100 frame rate: timestamps = frame / FPS
SPLITS = {"tune": ((0, 1), 90), "test": ((2,), 91)}  # object variants used, participant number
NARRATION_COLUMNS = ["narration_id", "participant_id", "video_id", "narration_timestamp", "start_timestamp",
                     "stop_timestamp", "start_frame", "stop_frame", "narration", "verb", "verb_class", "noun",
                     "noun_class", "all_nouns", "all_noun_classes"]
VERBS = ["take", "hold", "cut", "stick", "scoop", "hammer", "screw", "lift", "wipe"]
NOUNS = list(TOOLS) + ["cake", "loaf", "bowl", "nail", "plate", "table"]
MIN_BOX_PX = 30  # an object or hand with fewer visible pixels gets no box


@dataclass
class Noise:
    """Detection noise, as a hand-object detector makes it on real video."""
    box_jitter: float = 0.04  # std of each box side, as a fraction of the box size
    p_missed: float = 0.04  # a frame with no detections at all
    p_wrong_state: float = 0.05  # a hand's contact state flipped
    p_false_object: float = 0.05  # a spurious object box
    narration_jitter: int = 2  # narration start frames off by up to this many frames


def timestamp(frame: int) -> str:
    s = frame / FPS
    return f"{int(s // 3600):02d}:{int(s % 3600 // 60):02d}:{s % 60:05.2f}"


def frame_name(frame: int) -> str:
    return f"frame_{frame:010d}"


def draw_spec(rng: np.random.Generator, split: str, index: int):
    import affgrasp_objects as objlib

    from .scene import CLUTTER, TARGETS, SceneSpec

    variants, _ = SPLITS[split]
    tool = TOOLS[(index + int(rng.integers(0, len(TOOLS)))) % len(TOOLS)]
    variant = int(rng.choice(variants))
    inst_seed = int(rng.integers(1, 1 << 30))
    obj = objlib.build_object(tool, variant, inst_seed)
    yaw = float(rng.uniform(-0.6, 0.6))
    pos = np.array([rng.uniform(-0.17, -0.08), rng.uniform(0.31, 0.37), obj.rest_height])
    aff = objlib.TOOL_AFFORDANCE[tool]
    target = target_pos = None
    if aff in TARGETS:
        target = str(rng.choice(TARGETS[aff]))
        tobj = objlib.build_object(target, 0, 0)
        lo, hi = obj.aabb()
        d = hi[0] + tobj.footprint_radius() + rng.uniform(0.02, 0.05)
        a = yaw + rng.uniform(-0.25, 0.25)
        target_pos = np.array([pos[0] + d * math.cos(a), pos[1] + d * math.sin(a), 0.0])
        target_pos[2] = tobj.rest_height
    clutter = []
    for c in range(int(rng.integers(1, 3))):
        ctype = str(rng.choice(CLUTTER))
        cobj = objlib.build_object(ctype, int(rng.integers(0, 3)), 0)
        cpos = np.array([rng.uniform(-0.3, 0.3), rng.uniform(0.50, 0.60), cobj.rest_height])
        clutter.append((ctype, int(cobj.variant), cpos, float(rng.uniform(-3, 3))))
    skin = tuple(np.clip(np.array([0.85, 0.62, 0.48]) * rng.uniform(0.55, 1.1), 0, 1)) + (1.0,)
    sleeve = tuple(rng.uniform(0.05, 0.9, 3)) + (1.0,)
    looks = {}
    for part in obj.parts():  # library colours, or a recoloured part
        if rng.random() < 0.4:
            looks[part] = tuple(rng.uniform(0.05, 0.95, 3)) + (1.0,)
    return SceneSpec(tool, variant, inst_seed, pos, yaw, target, target_pos, clutter, skin, sleeve, looks)


def _box(mask: np.ndarray):
    ys, xs = np.nonzero(mask)
    if len(xs) < MIN_BOX_PX:
        return None
    return np.array([xs.min(), ys.min(), xs.max() + 1, ys.max() + 1], float)


def _noisy_box(rng, box, noise: Noise):
    w, h = box[2] - box[0], box[3] - box[1]
    b = box + rng.normal(0, noise.box_jitter, 4) * np.array([w, h, w, h])
    b = np.clip(b, 0, [WIDTH, HEIGHT, WIDTH, HEIGHT])
    if b[2] - b[0] < 2 or b[3] - b[1] < 2:
        b = box
    return {"left": round(b[0] / WIDTH, 5), "top": round(b[1] / HEIGHT, 5), "right": round(b[2] / WIDTH, 5),
            "bottom": round(b[3] / HEIGHT, 5)}


def detections_for_frame(rng, video_id, number, inst, held, noise: Noise, log: dict):
    """One line of the detections file, from the frame's instance image and the true contact state."""
    rec = {"video_id": video_id, "frame_number": number, "hands": [], "objects": []}
    if rng.random() < noise.p_missed:
        log["missed"].append(number)
        return rec
    hand = _box(inst == 3)
    tool = _box(inst == 1)
    target = _box(inst == 2)
    if tool is not None:
        rec["objects"].append({"bbox": _noisy_box(rng, tool, noise), "score": round(float(rng.uniform(0.5, 0.95)), 3)})
    if target is not None:
        rec["objects"].append({"bbox": _noisy_box(rng, target, noise),
                               "score": round(float(rng.uniform(0.5, 0.95)), 3)})
    if rng.random() < noise.p_false_object:
        x, y = rng.uniform(0, 0.8), rng.uniform(0, 0.8)
        rec["objects"].append({"bbox": {"left": round(x, 5), "top": round(y, 5), "right": round(x + 0.1, 5),
                                        "bottom": round(y + 0.12, 5)}, "score": round(float(rng.uniform(0.1, 0.6)), 3)})
    if hand is not None:
        contact = held
        if rng.random() < noise.p_wrong_state:
            contact = not contact
            log["wrong_state"].append(number)
        hb = _noisy_box(rng, hand, noise)
        h = {"bbox": hb, "score": round(float(rng.uniform(0.8, 0.99)), 3), "side": "right",
             "state": "portable_object" if contact else "no_contact",
             "object_offset": {"x": 0.0, "y": 0.0}}
        if contact and tool is not None:
            hc = np.array([(hb["left"] + hb["right"]) / 2, (hb["top"] + hb["bottom"]) / 2])
            oc = np.array([(tool[0] + tool[2]) / 2 / WIDTH, (tool[1] + tool[3]) / 2 / HEIGHT])
            h["object_offset"] = {"x": round(float(oc[0] - hc[0]), 5), "y": round(float(oc[1] - hc[1]), 5)}
        rec["hands"].append(h)
    return rec


def render_video(args):
    """Render one video into ``out``; returns its narrations and ground-truth record."""
    out, seed, split, index, noise = args
    os.environ.setdefault("MUJOCO_GL", "osmesa")
    from .scene import USE_VERB, Renderer, Scene
    from .script import make_script

    _, pnum = SPLITS[split]
    rng = np.random.default_rng([int(seed) & 0xFFFFFFFF, index, pnum])
    pid = f"P{pnum}"
    video_id = f"{pid}_{index:03d}"
    spec = draw_spec(rng, split, index)
    scene = Scene(spec, rng, WIDTH, HEIGHT, FOVY)
    script = make_script(rng, scene)
    fdir, gdir = Path(out) / "frames" / video_id, Path(out) / "gt" / video_id
    fdir.mkdir(parents=True, exist_ok=True)
    gdir.mkdir(parents=True, exist_ok=True)
    nrng = np.random.default_rng([int(seed) & 0xFFFFFFFF, index, pnum, 7])
    log = {"missed": [], "wrong_state": []}
    dets = []
    with Renderer(scene, WIDTH, HEIGHT) as r:
        for i, f in enumerate(script.frames):
            number = i + 1
            scene.set_pose(f.hand_pos, f.hand_quat, f.tool_pos, f.tool_quat, f.cam_pos, f.cam_R)
            rgb, label, inst = r.render()
            Image.fromarray(rgb).save(fdir / f"{frame_name(number)}.jpg", quality=92)
            Image.fromarray(label).save(gdir / f"{frame_name(number)}.png", compress_level=1)
            dets.append(detections_for_frame(nrng, video_id, number, inst, f.hand_contact, noise, log))
    ddir = Path(out) / "detections"
    ddir.mkdir(parents=True, exist_ok=True)
    with open(ddir / f"{video_id}.jsonl", "w") as fh:
        for d in dets:
            fh.write(json.dumps(d) + "\n")

    n_frames = len(script.frames)
    rows = []

    def narr(start, stop, verb, noun, nouns):
        start = int(np.clip(start, 1, n_frames))
        stop = int(np.clip(stop, start, n_frames))
        rows.append({"participant_id": pid, "video_id": video_id, "narration_timestamp": timestamp(start),
                     "start_timestamp": timestamp(start), "stop_timestamp": timestamp(stop), "start_frame": start,
                     "stop_frame": stop, "narration": f"{verb} {noun}", "verb": verb,
                     "verb_class": VERBS.index(verb), "noun": noun, "noun_class": NOUNS.index(noun),
                     "all_nouns": str(nouns), "all_noun_classes": str([NOUNS.index(x) for x in nouns])})

    j = noise.narration_jitter
    if nrng.random() < 0.3:  # a take/hold narration of something outside the vocabulary
        narr(1, 3, "hold", "plate", ["plate"])
    narr(script.contact + 1 + int(nrng.integers(-1, j + 1)), script.lift_end + 1, "take", spec.tool, [spec.tool])
    if script.use_contact is not None:
        verb = USE_VERB[scene.functional]
        noun = "nail" if spec.target == "board_with_nail" else spec.target
        narr(script.use_contact + 1 + int(nrng.integers(-1, j + 1)), n_frames, verb, noun, [noun, spec.tool])
    for k, row in enumerate(rows):
        row["narration_id"] = f"{video_id}_{k}"
    gt = {"video_id": video_id, "split": split, "tool": spec.tool, "variant": spec.variant,
          "instance_seed": spec.instance_seed, "affordance": scene.functional, "target": spec.target,
          "frames": n_frames, "contact_frame": script.contact + 1,
          "use_contact_frame": None if script.use_contact is None else script.use_contact + 1,
          "width": WIDTH, "height": HEIGHT, "noise": log}
    return index, rows, gt


class _Bar:
    """tqdm when it is installed, else a one-line counter on stderr."""

    def __init__(self, total: int, desc: str, enabled: bool):
        self._t = None
        self.n, self.total, self.desc, self.enabled = 0, total, desc, enabled
        if enabled:
            try:
                from tqdm import tqdm

                self._t = tqdm(total=total, desc=desc, unit="video", dynamic_ncols=True)
            except ImportError:
                pass

    def update(self):
        self.n += 1
        if self._t is not None:
            self._t.update(1)
        elif self.enabled:
            print(f"\r{self.desc}: {self.n}/{self.total} videos", end="", file=sys.stderr, flush=True)

    def close(self):
        if self._t is not None:
            self._t.close()
        elif self.enabled:
            print(file=sys.stderr)


def generate(out: str | Path, videos: int, seed: int, split: str, workers: int = 1, noise: Noise | None = None,
             progress: bool = True) -> Path:
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r} (known: {', '.join(SPLITS)})")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    noise = noise or Noise()
    jobs = [(str(out), seed, split, i, noise) for i in range(videos)]
    results = {}
    bar = _Bar(videos, f"egoclips {split}", progress)
    if workers <= 1:
        for j in jobs:
            i, rows, gt = render_video(j)
            results[i] = (rows, gt)
            bar.update()
    else:
        with mp.get_context("spawn").Pool(workers) as pool:
            for i, rows, gt in pool.imap_unordered(render_video, jobs):
                results[i] = (rows, gt)
                bar.update()
    bar.close()
    with open(out / "narrations.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=NARRATION_COLUMNS)
        w.writeheader()
        for i in sorted(results):
            for row in results[i][0]:
                w.writerow(row)
    index = {"schema": "egoclips-gt/1", "classes": list(AFFORDANCES),
             "label": "uint8 PNG per frame, tool parts only: 0 = anything else, k = classes[k-1]",
             "generator": {"seed": int(seed), "split": split, "videos": int(videos), "width": WIDTH,
                           "height": HEIGHT, "fovy_deg": FOVY, "fps": FPS, "noise": noise.__dict__},
             "videos": [results[i][1] for i in sorted(results)]}
    (out / "gt" / "index.json").write_text(json.dumps(index, indent=1))
    return out
