"""PyTorch evaluation of a checkpoint on a crop dataset (the same metric definitions as the Rust
``gat_eval``, which gives the reported numbers of the shipped model)."""
from __future__ import annotations

import json
import logging
from pathlib import Path

import torch

from .train import evaluate_model, load_checkpoint, load_cropset

log = logging.getLogger("gat_training.evaluate")


def evaluate_checkpoint(checkpoint: str | Path, data: str | Path, out_json: str | Path | None = None,
                        use_depth: bool = True, threads: int = 2) -> dict:
    torch.set_num_threads(threads)
    model, _ = load_checkpoint(checkpoint)
    crops = load_cropset(data)
    r = evaluate_model(model, crops, use_dfi=use_depth and model.dfi is not None, progress=True)
    log.info("%s on %s: mIoU %.2f F1 %.2f Acc %.2f", checkpoint, data, 100 * r["miou"], 100 * r["f1"], 100 * r["acc"])
    if out_json:
        Path(out_json).write_text(json.dumps(r, indent=1) + "\n")
    return r
