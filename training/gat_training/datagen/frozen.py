"""Frozen evaluation sets: a crop folder's fingerprint (the SHA-256 of each crop's decoded pixels,
RGB, depth and label, so PNG encoders do not matter) kept in the repository, and the check that
a folder rendered again is that set, crop for crop."""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
from PIL import Image

from .dataset import DatasetError, read_index

FINGERPRINT_SCHEMA = "affgrasp-gat-frozen/1"


def crop_hash(folder: Path, sid: str) -> str:
    h = hashlib.sha256()
    for sub, mode in (("rgb", "RGB"), ("depth", None), ("label", None)):
        im = Image.open(folder / sub / f"{sid}.png")
        a = np.asarray(im.convert(mode) if mode else im)
        h.update(f"{sub}:{a.dtype.str}:{a.shape}".encode())
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def fingerprint(folder: str | Path) -> dict:
    """The set in `folder`: its generator and every crop's hash, in order, and their hash."""
    folder = Path(folder)
    index = read_index(folder)
    crops = [crop_hash(folder, s["id"]) for s in index["samples"]]
    return {"schema": FINGERPRINT_SCHEMA, "generator": index["generator"], "count": len(crops),
            "sha256": hashlib.sha256("".join(crops).encode()).hexdigest(), "crops": crops}


def check(folder: str | Path, frozen: str | Path, first: int | None = None) -> None:
    """Raises DatasetError unless `folder` holds the frozen set (or its `first` crops) crop for crop."""
    want = json.loads(Path(frozen).read_text())
    if want.get("schema") != FINGERPRINT_SCHEMA:
        raise DatasetError(f"{frozen}: schema {want.get('schema')!r}, expected {FINGERPRINT_SCHEMA!r}")
    have = fingerprint(folder)
    g, w = have["generator"], want["generator"]
    if (g["domain"], g["seed"]) != (w["domain"], w["seed"]):
        raise DatasetError(f"{folder}: domain {g['domain']} seed {g['seed']}, the frozen set is "
                           f"{w['domain']} seed {w['seed']}")
    n = want["count"] if first is None else first
    if have["count"] != n:
        raise DatasetError(f"{folder}: {have['count']} crops, expected {n}")
    differ = [i for i, (a, b) in enumerate(zip(have["crops"], want["crops"][:n])) if a != b]
    if differ:
        raise DatasetError(f"{folder}: {len(differ)} of {n} crops differ from the frozen set {frozen} "
                           f"(first: {differ[0]:06d}): rendered otherwise here (another MuJoCo or Mesa) or changed since")
