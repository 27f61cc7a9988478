"""Export a trained GAT to ONNX for the Rust node (ort), with metadata and golden input/output pairs.

A model folder holds:
    model.onnx            inputs rgb (N,3,H,W float32, ImageNet-normalised) and depth (N,1,H,W float32,
                          metres along the optical axis, 0 = no return); output scores (N,L,H,W)
    model_no_depth.onnx   the same weights with the depth feature injector dropped: input rgb only
    metadata.json         schema affgrasp-gat-model/1: classes, input size, normalisation, tau, files
    golden/               a 2-crop dataset (index.json, rgb/, depth/, label/) and expected/: scores
                          (float32 little-endian, every 4th pixel) and labels from onnxruntime with
                          the Rust node's preprocessing
LoRA is merged into the frozen weights before export; the depth normalisation (per-crop inverse
min-max) is part of the graph.
"""
from __future__ import annotations

import copy
import hashlib
import json
import logging
from pathlib import Path

import numpy as np
import torch
from PIL import Image
from torch import nn

from . import AFFORDANCES, IMAGENET_MEAN, IMAGENET_STD
from .datagen.dataset import read_index
from .model.lora import merge_lora
from .card import card_from_checkpoint
from .train import load_checkpoint

log = logging.getLogger("gat_training.export")

SCHEMA = "affgrasp-gat-model/1"
GOLDEN_STRIDE = 4
OPSET = 18


class _WithDepth(nn.Module):
    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, rgb, depth):
        return self.model.probabilities(self.model(rgb, depth, use_dfi=True))


class _NoDepth(nn.Module):
    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, rgb):
        return self.model.probabilities(self.model(rgb, None, use_dfi=False))


def export_onnx(module: nn.Module, inputs: tuple, names: list[str], path: Path) -> None:
    batch = torch.export.Dim("batch", min=1, max=64)
    dyn = {n: {0: batch} for n in names}
    prog = torch.onnx.export(module, inputs, dynamo=True, input_names=names, output_names=["scores"],
                             dynamic_shapes=dyn, opset_version=OPSET, external_data=False, verbose=False)
    prog.save(str(path))


def preprocess_rgb(rgb_u8: np.ndarray) -> np.ndarray:
    """(N, H, W, 3) uint8 -> (N, 3, H, W) float32, as the Rust node does it (same float32 order)."""
    x = rgb_u8.astype(np.float32) / np.float32(255.0)
    x = (x - np.asarray(IMAGENET_MEAN, np.float32)) / np.asarray(IMAGENET_STD, np.float32)
    return np.ascontiguousarray(x.transpose(0, 3, 1, 2))


def decode_np(scores: np.ndarray, tau: float, background_channel: bool) -> np.ndarray:
    if background_channel:
        return scores.argmax(axis=1).astype(np.uint8)
    best = scores.max(axis=1)
    idx = scores.argmax(axis=1)
    return np.where(best >= tau, idx + 1, 0).astype(np.uint8)


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def export_model_dir(checkpoint: str | Path, out_dir: str | Path, golden_dir: str | Path | None = None,
                     name: str | None = None, golden_count: int = 2, extra_metadata: dict | None = None,
                     input_size: int | None = None, tau: float | None = None) -> Path:
    """``input_size``: the exported graph's crop size when not the training config's (the model is
    fully convolutional; the injector's position code follows the grid): smaller is faster.
    ``tau``: the background threshold when not the training config's (it only decodes: choose it
    on the training-domain validation split, never on AED-sim)."""
    import onnxruntime as ort

    logging.getLogger("onnx_ir").setLevel(logging.WARNING)
    logging.getLogger("onnxscript").setLevel(logging.WARNING)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    model, ck = load_checkpoint(checkpoint)
    model = copy.deepcopy(model).eval()
    n_lora = merge_lora(model)
    cfg = model.cfg
    if input_size is not None:
        cfg.input_size = int(input_size)
    if tau is not None:
        cfg.tau = float(tau)
        cfg.validate()
    size = cfg.input_size
    rgb = torch.randn(2, 3, size, size)
    depth = torch.rand(2, 1, size, size) * 0.3 + 0.6
    files = {}
    variants = []
    if model.dfi is not None:
        variants.append(("with_depth", "model.onnx", _WithDepth(model).eval(), (rgb, depth), ["rgb", "depth"]))
        variants.append(("no_depth", "model_no_depth.onnx", _NoDepth(model).eval(), (rgb,), ["rgb"]))
    else:
        variants.append(("no_depth", "model.onnx", _NoDepth(model).eval(), (rgb,), ["rgb"]))
    for key, fname, mod, inputs, names in variants:
        path = out / fname
        with torch.no_grad():
            ref = mod(*inputs).numpy()
            export_onnx(mod, inputs, names, path)
        sess = ort.InferenceSession(str(path), providers=["CPUExecutionProvider"])
        got = sess.run(["scores"], {n: t.numpy() for n, t in zip(names, inputs)})[0]
        diff = float(np.abs(got - ref).max())
        log.info("exported %s (%.1f MB): max |onnxruntime - torch| = %.2e", path, path.stat().st_size / 1e6, diff)
        if diff > 1e-4:
            raise RuntimeError(f"{path}: onnxruntime differs from torch by {diff}")
        files[key] = {"file": fname, "inputs": names, "sha256": _sha(path), "parity_max_abs_diff": diff}
    bg = cfg.head == "linear_bg"
    meta = {
        "schema": SCHEMA,
        "name": name or out.name,
        "classes": list(AFFORDANCES),
        "background_channel": bg,
        "output": "scores",
        "output_channels": len(AFFORDANCES) + (1 if bg else 0),
        "input_size": [size, size],
        "rgb": {"input": "rgb", "layout": "NCHW", "scale": 1.0 / 255.0, "mean": list(IMAGENET_MEAN),
                "std": list(IMAGENET_STD)},
        "depth": {"input": "depth", "layout": "N1HW", "unit": "m", "invalid": 0.0,
                  "normalisation": "in the graph: per-crop inverse min-max over valid pixels, then (x-0.5)/0.5"},
        "tau": cfg.tau,
        "decode": ("argmax over background + classes" if bg else
                   "background where every score < tau, else argmax + 1"),
        "files": files,
        "model": {**cfg.to_dict(), "lora_merged_layers": n_lora},
        # the run's whole config (model, train, aug) as trained: enough to reproduce it
        "train": {**{k: ck.get(k) for k in ("iter", "train_seconds", "train_images")}, "config": ck.get("config")},
        # what it learned from; `gat_training card` adds its numbers on the held-out sets
        "card": card_from_checkpoint(ck),
        **(extra_metadata or {}),
    }
    if golden_dir is not None:
        meta["golden"] = write_golden(out, golden_dir, files, cfg.tau, bg, golden_count, size)
    (out / "metadata.json").write_text(json.dumps(meta, indent=2) + "\n")
    log.info("wrote %s", out / "metadata.json")
    return out


def write_golden(out: Path, crops_dir: str | Path, files: dict, tau: float, bg: bool, count: int,
                 size: int | None = None) -> dict:
    """Golden pairs: the first ``count`` crops of a dataset folder, copied as a small crop dataset
    (``golden/index.json``, ``rgb/``, ``depth/``, ``label/``: ``gat_eval`` runs on it), and each ONNX
    file's output on them in ``golden/expected/`` (scores every GOLDEN_STRIDE-th pixel, float32 LE,
    shape N x L x H/stride x W/stride; decoded label PNGs). Crops of another size than the model's
    input ``size`` are resized first (RGB bilinear, depth and labels nearest), so the goldens are
    model inputs as they are."""
    import shutil

    import onnxruntime as ort

    crops_dir = Path(crops_dir)
    index = read_index(crops_dir)
    gdir = out / "golden"
    if gdir.exists():
        shutil.rmtree(gdir)
    for sub in ("rgb", "depth", "label", "expected"):
        (gdir / sub).mkdir(parents=True)
    samples = index["samples"][:count]
    ids = [s["id"] for s in samples]
    for i in ids:
        for sub in ("rgb", "depth", "label"):
            src = crops_dir / sub / f"{i}.png"
            im = Image.open(src)
            if size is not None and im.size != (size, size):
                im.resize((size, size), Image.BILINEAR if sub == "rgb" else Image.NEAREST).save(gdir / sub / f"{i}.png")
            else:
                shutil.copyfile(src, gdir / sub / f"{i}.png")
    sub_index = dict(index)
    sub_index["samples"] = samples
    if size is not None:
        sub_index["image_size"] = [size, size]
    sub_index["generator"] = {**index["generator"], "subset": f"first {count} samples"}
    (gdir / "index.json").write_text(json.dumps(sub_index, indent=1) + "\n")
    rgb = np.stack([np.asarray(Image.open(gdir / "rgb" / f"{i}.png").convert("RGB")) for i in ids])
    depth_mm = np.stack([np.asarray(Image.open(gdir / "depth" / f"{i}.png")).astype(np.uint16) for i in ids])
    x = preprocess_rgb(rgb)
    d = (depth_mm.astype(np.float32) / np.float32(1000.0))[:, None]
    entry = {"dataset": "golden", "ids": ids, "stride": GOLDEN_STRIDE, "outputs": {}}
    for key, f in files.items():
        sess = ort.InferenceSession(str(out / f["file"]), providers=["CPUExecutionProvider"])
        feeds = {"rgb": x} if f["inputs"] == ["rgb"] else {"rgb": x, "depth": d}
        s = sess.run(["scores"], feeds)[0]
        sub = np.ascontiguousarray(s[:, :, ::GOLDEN_STRIDE, ::GOLDEN_STRIDE]).astype("<f4")
        (gdir / "expected" / f"scores_{key}.bin").write_bytes(sub.tobytes())
        lab = decode_np(s, tau, bg)
        for k, i in enumerate(ids):
            Image.fromarray(lab[k]).save(gdir / "expected" / f"labels_{key}_{i}.png")
        entry["outputs"][key] = {"scores": f"expected/scores_{key}.bin", "shape": list(sub.shape),
                                 "labels": [f"expected/labels_{key}_{i}.png" for i in ids]}
    return entry
