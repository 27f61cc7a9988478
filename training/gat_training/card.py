"""The model card in a GAT model's metadata (``metadata.json``, key ``card``): what the model
learned from (the labels of its training crops: video pseudo-labels or the sim's ground truth),
its training seeds, and its numbers on the held-out sets, written by ``gat_training card`` from
``gat_eval``'s reports.

    "card": {"learned_from": "...", "train_data": {"generator": {...}, "crops": N},
             "seeds": [0], "evaluations": {"aed_sim": {"fp32": {"miou": ..., ...}, "int8": ...}}}
"""
from __future__ import annotations

import json
from pathlib import Path

# What a crop set's generator package says its labels are.
LEARNED_FROM = {
    "egovideo_labels": "video pseudo-labels (training/egovideo_labels: egocentric clips, no human labels)",
    "gat_training.datagen": "ground-truth part masks of sim renders (gat_training.datagen)",
}
# The held-out sets a card reports, in order.
TEST_SETS = ("aed_sim", "aed_sim_2")
# Kept from a gat_eval report (a JSON object) as a card's evaluation.
EVAL_KEYS = ("miou", "f1", "acc", "count", "depth_injector", "dataset_generator")


class CardError(ValueError):
    """A report or model folder the card cannot be written from."""


def learned_from(generator: dict) -> str:
    package = (generator or {}).get("package")
    return LEARNED_FROM.get(package, f"unknown: crops made by {package!r}")


def train_record(index: dict) -> dict:
    """What a training run learned from: its crop folder's generator and size, from the folder's
    index (``datagen.dataset.read_index``)."""
    generator = index.get("generator") or {}
    return {"learned_from": learned_from(generator), "generator": generator,
            "crops": len(index.get("samples") or [])}


def card_from_checkpoint(ck: dict) -> dict:
    """The card an export starts: the checkpoint's training record and seed, no evaluations yet."""
    record = ck.get("train_data") or {}
    seed = ((ck.get("config") or {}).get("train") or {}).get("seed")
    return {
        "learned_from": record.get("learned_from", "unknown: the checkpoint has no training record"),
        "train_data": {k: record[k] for k in ("generator", "crops") if k in record},
        "seeds": [seed] if seed is not None else [],
        "evaluations": {},
    }


def add_evaluation(model_dir: str | Path, test_set: str, report: str | Path) -> dict:
    """Writes `gat_eval`'s report on `test_set` into the model's card; returns the card."""
    if test_set not in TEST_SETS:
        raise CardError(f"unknown test set {test_set!r}: one of {', '.join(TEST_SETS)}")
    meta_path = Path(model_dir) / "metadata.json"
    try:
        meta = json.loads(meta_path.read_text())
        rep = json.loads(Path(report).read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise CardError(str(e)) from e
    if not isinstance(rep, dict) or not isinstance(rep.get("miou"), (int, float)):
        raise CardError(f"{report}: not a gat_eval report (no miou)")
    domain = (rep.get("dataset_generator") or {}).get("domain")
    if domain != test_set:
        raise CardError(f"{report}: evaluated on {domain!r}, not {test_set!r}")
    card = meta.setdefault("card", card_from_checkpoint({}))
    graph = "int8" if str(rep.get("model_file", "")).endswith("_int8.onnx") else "fp32"
    if rep.get("depth_injector") is False:
        graph += "_no_depth"
    entry = {k: rep[k] for k in EVAL_KEYS if k in rep}
    card.setdefault("evaluations", {}).setdefault(test_set, {})[graph] = entry
    meta_path.write_text(json.dumps(meta, indent=2) + "\n")
    return card
