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


TAUS = (0.4, 0.5, 0.6, 0.7, 0.8)


class TauSweep:
    """Confusion matrices at several taus from one pass of scores (cosine head: background where
    every score is below tau)."""

    def __init__(self, num_classes: int, taus=TAUS):
        import numpy as np

        self.taus = tuple(taus)
        self.k = num_classes + 1
        self.cms = {t: np.zeros((self.k, self.k), dtype=np.int64) for t in self.taus}

    def add(self, scores: torch.Tensor, label: torch.Tensor) -> None:
        """scores (B, L, H, W), label (B, H, W) with 0 = background."""
        from .metrics import confusion

        best, idx = scores.max(dim=1)
        for t in self.taus:
            pred = torch.where(best >= t, idx + 1, torch.zeros_like(idx))
            self.cms[t] += confusion(label.numpy(), pred.numpy(), self.k)

    def rows(self) -> list[dict]:
        from .metrics import scores

        return [{"tau": t, **{m: scores(self.cms[t])[m] for m in ("miou", "f1", "acc")}} for t in self.taus]


@torch.no_grad()
def select_tau(checkpoint: str | Path, data: str | Path, out_json: str | Path | None = None, taus=TAUS,
               limit: int | None = None, threads: int = 2) -> dict:
    """The background threshold with the best mIoU on ``data`` (the training-domain validation
    split: tau only decodes, so choosing it there keeps AED-sim unseen). Scores once, decodes at
    every tau."""
    torch.set_num_threads(threads)
    model, _ = load_checkpoint(checkpoint)
    if model.classifier is not None:
        raise ValueError("tau applies to the cosine head (no background channel)")
    crops = load_cropset(data, progress=False)
    n = len(crops) if limit is None else min(limit, len(crops))
    sweep = TauSweep(model.cfg.num_classes, taus)
    for s in range(0, n, 16):
        rgb, depth, label = crops.batch(list(range(s, min(n, s + 16))), None)
        sweep.add(model(rgb, depth if model.dfi is not None else None), label)
    rows = sweep.rows()
    out = {"data": str(data), "crops": n, "sweep": rows, "tau": max(rows, key=lambda r: r["miou"])["tau"]}
    for r in rows:
        log.info("tau %.2f: mIoU %.2f F1 %.2f Acc %.2f", r["tau"], 100 * r["miou"], 100 * r["f1"], 100 * r["acc"])
    log.info("selected tau %.2f on %s", out["tau"], data)
    if out_json:
        Path(out_json).write_text(json.dumps(out, indent=1) + "\n")
    return out
