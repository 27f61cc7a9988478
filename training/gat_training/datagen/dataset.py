"""The on-disk crop dataset (schema ``affgrasp-gat-crops/1``), its generator and its reader.

Layout of a dataset folder (the Rust evaluator ``gat_eval`` reads the same files):

    index.json          {"schema": "affgrasp-gat-crops/1", "classes": [8 affordances],
                         "background": 0, "image_size": [224, 224],
                         "depth": "uint16 PNG, millimetres along the optical axis, 0 = no return",
                         "label": "uint8 PNG, 0 = background, k = classes[k-1]",
                         "generator": {"domain", "seed", "count", ...},
                         "samples": [{"id": "000000", "tool", "variant", "instance_seed", ...}]}
    rgb/<id>.png        224x224 RGB
    depth/<id>.png      224x224 uint16
    label/<id>.png      224x224 uint8
"""
from __future__ import annotations

import json
import multiprocessing as mp
import os
from pathlib import Path

import numpy as np
from PIL import Image
from tqdm import tqdm

from .. import AFFORDANCES
from .domains import get_domain

SCHEMA = "affgrasp-gat-crops/1"


class DatasetError(RuntimeError):
    pass


def _scene_job(args):
    domain_name, seed, scene_index = args
    os.environ.setdefault("MUJOCO_GL", "osmesa")
    from .render import render_scene  # imported in the worker: MuJoCo's GL context is per process

    return scene_index, render_scene(get_domain(domain_name), seed, scene_index)


def generate(out_dir: str | Path, domain: str, count: int, seed: int, workers: int = 2,
             progress: bool = True) -> Path:
    """Render ``count`` crops of ``domain`` into ``out_dir``. Deterministic in (domain, count, seed):
    scenes are rendered in index order whatever the number of workers."""
    d = get_domain(domain)
    out = Path(out_dir)
    for sub in ("rgb", "depth", "label"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    samples: list[dict] = []
    next_scene = 0
    bar = tqdm(total=count, desc=f"generate {domain}", unit="img", disable=not progress, dynamic_ncols=True)
    ctx = mp.get_context("spawn")
    with ctx.Pool(max(1, workers)) as pool:
        while len(samples) < count:
            need = count - len(samples)
            n_scenes = max(1, -(-need // d.views_per_scene)) + 1
            jobs = [(domain, seed, next_scene + i) for i in range(n_scenes)]
            next_scene += n_scenes
            for scene_index, views in pool.imap(_scene_job, jobs):
                for v, s in enumerate(views):
                    if len(samples) >= count:
                        break
                    sid = f"{len(samples):06d}"
                    Image.fromarray(s.rgb).save(out / "rgb" / f"{sid}.png", compress_level=1)
                    Image.fromarray(s.depth_mm).save(out / "depth" / f"{sid}.png", compress_level=1)
                    Image.fromarray(s.label).save(out / "label" / f"{sid}.png", compress_level=1)
                    samples.append({"id": sid, "scene": scene_index, "view": v, **s.meta})
                    bar.update(1)
    bar.close()
    index = {
        "schema": SCHEMA,
        "classes": list(AFFORDANCES),
        "background": 0,
        "image_size": [224, 224],
        "depth": "uint16 PNG, millimetres along the optical axis, 0 = no return",
        "label": "uint8 PNG, 0 = background, k = classes[k-1]",
        "generator": {"domain": domain, "seed": int(seed), "count": int(count),
                      "views_per_scene": d.views_per_scene, "package": "gat_training.datagen"},
        "samples": samples,
    }
    (out / "index.json").write_text(json.dumps(index, indent=1))
    return out


def read_index(folder: str | Path) -> dict:
    p = Path(folder) / "index.json"
    try:
        index = json.loads(p.read_text())
    except FileNotFoundError:
        raise DatasetError(f"{p}: missing (generate the dataset first: python -m gat_training generate)") from None
    except json.JSONDecodeError as e:
        raise DatasetError(f"{p}: not valid JSON ({e})") from None
    if index.get("schema") != SCHEMA:
        raise DatasetError(f"{p}: schema {index.get('schema')!r}, expected {SCHEMA!r}")
    if list(index.get("classes", [])) != list(AFFORDANCES):
        raise DatasetError(f"{p}: classes {index.get('classes')} differ from {list(AFFORDANCES)}")
    return index


def load_arrays(folder: str | Path, progress: bool = True, cache: bool = True):
    """(rgb N x 224 x 224 x 3 uint8, depth N x 224 x 224 uint16 millimetres, label N x 224 x 224 uint8, index).
    A ``cache.npz`` beside the PNGs speeds up later loads."""
    folder = Path(folder)
    index = read_index(folder)
    ids = [s["id"] for s in index["samples"]]
    cache_file = folder / "cache.npz"
    if cache and cache_file.exists() and cache_file.stat().st_mtime >= (folder / "index.json").stat().st_mtime:
        z = np.load(cache_file)
        if z["rgb"].shape[0] == len(ids):
            return z["rgb"], z["depth_mm"], z["label"], index
    n = len(ids)
    rgb = np.zeros((n, 224, 224, 3), np.uint8)
    depth = np.zeros((n, 224, 224), np.uint16)
    label = np.zeros((n, 224, 224), np.uint8)
    for i, sid in enumerate(tqdm(ids, desc=f"load {folder.name}", unit="img", disable=not progress,
                                 dynamic_ncols=True)):
        rgb[i] = np.asarray(Image.open(folder / "rgb" / f"{sid}.png").convert("RGB"))
        depth[i] = np.asarray(Image.open(folder / "depth" / f"{sid}.png"))
        label[i] = np.asarray(Image.open(folder / "label" / f"{sid}.png"))
    if cache:
        np.savez(cache_file, rgb=rgb, depth_mm=depth, label=label)
    return rgb, depth, label, index
