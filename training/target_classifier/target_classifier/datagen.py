"""Object crops as the cell camera sees them, rendered by MuJoCo through the sim bridge.

A scene = the cell (robot at home, table, the cell camera: sim_bridge.model_builder) with 3-6
objects of the library at random positions and yaws on the table, random variants of the split,
random instance seeds (lengths +-8 %, colours) and an extra colour/brightness jitter; some
containers hold beans. Half the scenes are seen through the sim bridge's RGB-D sensor model
(colour noise, exposure and white balance: sim_bridge/rgbd_sensor.py), as the cell sees them with
camera_model rgbd. One 640x480 RGB + segmentation render per scene; every object seen with
enough pixels gives one crop around its visible pixels' box (jittered a little, as the depth
proposals' boxes differ from the true silhouette), cut with the detector's crop rule (crops.py).

Output per split (DIR/<split>/): crops.npy (N x 224 x 224 x 3 uint8), labels.npy (N int64, index
into CLASSES), meta.jsonl (type, variant, box, visible pixels per crop).
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import replace
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "osmesa")

import affgrasp_objects as objlib  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from . import CLASSES, REPO, TEST_VARIANTS, TRAIN_VARIANTS  # noqa: E402
from .crops import CropParams, crop_rgb, mask_box  # noqa: E402
from .dataset import contact_sheet, load_split  # noqa: E402,F401
from sim_bridge.camera import CameraRenderer, Intrinsics  # noqa: E402
from sim_bridge.model_builder import CAMERA_NAME, ModelConfig, build_model, set_joint_state  # noqa: E402
from sim_bridge.rgbd_sensor import RgbdSensor  # noqa: E402
from sim_bridge.scene import MAX_CONTENTS, Scene, SceneError, parse_scene  # noqa: E402
from sim_bridge.sim import HOME_POSITIONS  # noqa: E402

URDF = REPO / "urdf" / "affgrasp_arm.urdf"
# Where objects go: the part of the table the cell camera sees well (fixtures: x 0.33-0.55).
X_RANGE = (0.22, 0.75)
Y_RANGE = (-0.42, 0.42)
MIN_PIXELS = 250  # an object seen with fewer pixels gives no crop
SPLITS = {"train": TRAIN_VARIANTS, "test": TEST_VARIANTS}
# How often a container (bowl, cup, pan, ladle) holds beans, as the pour's cup does.
CONTENTS_P = 0.4
# How often a scene is seen through the RGB-D sensor model rather than as the bare render.
REAL_CAMERA_P = 0.5


def _jitter_colours(spec, rng: np.random.Generator):
    """Brightness and per-channel jitter of every geom of an object (on top of the seed's)."""
    if rng.random() < 0.3:
        return spec
    gain = rng.uniform(0.8, 1.2)
    shift = rng.uniform(-0.06, 0.06, 3)
    geoms = []
    for g in spec.geoms:
        rgb = np.clip(np.asarray(g.rgba[:3]) * gain + shift + rng.uniform(-0.03, 0.03, 3), 0.0, 1.0)
        geoms.append(replace(g, rgba=(float(rgb[0]), float(rgb[1]), float(rgb[2]), float(g.rgba[3]))))
    return replace(spec, geoms=tuple(geoms))


def sample_scene(rng: np.random.Generator, types: list[str], variants, tries: int = 200) -> Scene:
    """Place ``types`` on the table without overlaps (the sim bridge's scene checks)."""
    objs: list[dict] = []
    seed = int(rng.integers(1, 1 << 30))
    for i, t in enumerate(types):
        for _ in range(tries):
            cand = objs + [{"id": f"{t}_{i}", "type": t, "variant": int(rng.choice(variants)),
                            "xyz": [float(rng.uniform(*X_RANGE)), float(rng.uniform(*Y_RANGE)), 0.0],
                            "yaw": float(rng.uniform(-math.pi, math.pi))}]
            try:
                parse_scene({"objects": cand, "seed": seed})
            except SceneError:
                continue
            objs = cand
            break
        else:
            continue
        _fill_some(objs, seed, rng)
    scene = parse_scene({"objects": objs, "seed": seed})
    placed = tuple(replace(p, spec=_jitter_colours(p.spec, rng)) for p in scene.objects)
    return Scene(scene.path, placed, None, scene.seed, "", {p.id: p for p in placed})


def _fill_some(objs: list[dict], seed: int, rng: np.random.Generator) -> None:
    """Gives the last object, a container, loose items in CONTENTS_P of the scenes: a bowl of
    beans is still a bowl. As many as fit at most, fewer when the draw does not fit."""
    o = objs[-1]
    if rng.random() >= CONTENTS_P or objlib.build_object(o["type"], o["variant"]).cavity is None:
        return
    count = int(rng.integers(1, MAX_CONTENTS + 1))
    while count >= 1:
        o["contents"] = {"type": "bean", "count": count, "variant": int(rng.integers(0, objlib.ITEM_VARIANTS))}
        try:
            parse_scene({"objects": objs, "seed": seed})
            return
        except SceneError:
            count //= 2
    del o["contents"]


def jitter_box(box, width: int, height: int, rng: np.random.Generator, sigma: float = 0.04):
    """Move each edge of (x, y, w, h) by N(0, sigma * longer side), kept inside the image."""
    x, y, w, h = box
    s = sigma * max(w, h)
    x0, y0 = x + rng.normal(0, s), y + rng.normal(0, s)
    x1, y1 = x + w + rng.normal(0, s), y + h + rng.normal(0, s)
    x0, y0 = int(np.clip(round(x0), 0, width - 1)), int(np.clip(round(y0), 0, height - 1))
    x1, y1 = int(np.clip(round(x1), x0 + 1, width)), int(np.clip(round(y1), y0 + 1, height))
    return x0, y0, x1 - x0, y1 - y0


def render_scene(scene: Scene, rng: np.random.Generator, config: ModelConfig | None = None):
    """Yields (type, variant, box, visible pixels, crop) per object seen with enough pixels."""
    cfg = config or ModelConfig()
    bm = build_model(URDF, scene.objects, cfg)
    m = bm.model
    m.vis.headlight.diffuse[:] = np.asarray(m.vis.headlight.diffuse) * rng.uniform(0.85, 1.15)
    d = mujoco.MjData(m)
    set_joint_state(bm, d, HOME_POSITIONS, 0.04)
    mujoco.mj_forward(m, d)
    with CameraRenderer(m, CAMERA_NAME, cfg.camera_width, cfg.camera_height) as r:
        rgb, _ = r.render(d, depth=False)
        seg = r.render_segmentation(d)
    if rng.random() < REAL_CAMERA_P:
        fx = Intrinsics.from_fovy(cfg.camera_width, cfg.camera_height, cfg.camera_fovy_deg).fx
        rgb = RgbdSensor(fx, rng).colour(rgb)
    geom_ids = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
    inst_of_geom = np.full(m.ngeom + 1, -1, dtype=np.int64)
    ids = [p.id for p in scene.objects]
    for g, (inst, _part) in bm.geom_part.items():
        inst_of_geom[g] = ids.index(inst)
    inst_map = inst_of_geom[geom_ids]  # -1 maps to the last entry: -1
    out = []
    for k, p in enumerate(scene.objects):
        if p.type not in CLASSES:  # a loose item: not a class of the detector
            continue
        mask = inst_map == k
        n = int(mask.sum())
        box = mask_box(mask)
        if box is None or n < MIN_PIXELS:
            continue
        jb = jitter_box(box, rgb.shape[1], rgb.shape[0], rng)
        crop, _ = crop_rgb(rgb, jb, CropParams())
        out.append((p.type, p.variant, jb, n, crop))
    return out, rgb


def generate_split(out: Path, split: str, per_class: int, seed: int, progress: bool = True,
                   name: str | None = None) -> Path:
    """Renders ``per_class`` crops of every type in the variants of ``split`` (train | test) to
    ``out/<name or split>``."""
    variants = SPLITS[split]
    d = out / (name or split)
    d.mkdir(parents=True, exist_ok=True)
    total = per_class * len(CLASSES)
    crops = np.lib.format.open_memmap(d / "crops.npy", mode="w+", dtype=np.uint8, shape=(total, 224, 224, 3))
    labels = np.zeros(total, dtype=np.int64)
    counts = np.zeros(len(CLASSES), dtype=np.int64)
    rng = np.random.default_rng([seed, 0 if split == "train" else 1])
    meta = []
    i = 0
    with tqdm(total=total, desc=f"render {split}", unit="crop", disable=not progress) as bar:
        while i < total:
            need = np.maximum(per_class - counts, 0).astype(float)
            k = int(rng.integers(3, 7))
            w = need + 0.05 * per_class
            types = list(rng.choice(len(CLASSES), size=k, replace=False, p=w / w.sum()))
            scene = sample_scene(rng, [CLASSES[t] for t in types], variants)
            objs, _ = render_scene(scene, rng)
            for t, v, box, n, crop in objs:
                c = CLASSES.index(t)
                if counts[c] >= per_class or i >= total:
                    continue
                crops[i] = crop
                labels[i] = c
                counts[c] += 1
                meta.append({"type": t, "variant": v, "box": list(box), "pixels": n})
                i += 1
                bar.update(1)
    crops.flush()
    np.save(d / "labels.npy", labels)
    (d / "meta.jsonl").write_text("".join(json.dumps(x) + "\n" for x in meta))
    (d / "info.json").write_text(json.dumps({"split": split, "variants": list(variants), "per_class": per_class,
                                             "seed": seed, "classes": list(CLASSES)}, indent=1) + "\n")
    return d
