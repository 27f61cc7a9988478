"""Training loop: AdamW, linear warm-up then cosine decay, a wall-clock budget, logs to stdout and
``<run>/train.log`` (+ ``metrics.jsonl``), a tqdm bar, checkpoints every ``ckpt_every`` iterations
and ``final.pt`` at the end. Validation uses a training-domain split (never AED-sim). Under torchrun
it trains on every rank (``distributed``): ``batch_size`` is the global batch, and the main rank
alone logs, validates and writes."""
from __future__ import annotations

import json
import logging
import math
import time
from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np
import torch
import yaml
from tqdm import tqdm

from .data import AugConfig, CropSet
from .datagen.dataset import load_arrays
from .distributed import Ranks, join, leave, wrap
from .losses import SegLoss
from .metrics import confusion, scores
from .model.gat import GAT, ModelConfig

log = logging.getLogger("gat_training.train")


@dataclass
class TrainConfig:
    iters: int = 3000
    batch_size: int = 16
    lr: float = 1e-3
    lr_min_ratio: float = 0.02
    weight_decay: float = 0.01
    warmup: int = 100
    loss: str = "focal_dice"
    focal_weight: float = 20.0
    dice_weight: float = 1.0
    focal_alpha: float = 0.25
    focal_gamma: float = 2.0
    time_budget_min: float | None = None
    val_every: int = 500
    val_count: int = 300
    ckpt_every: int = 500
    log_every: int = 25
    seed: int = 0
    grad_clip: float = 1.0
    train_count: int | None = None  # use only the first N training crops
    # crop size per phase: [size, fraction of the iterations]; the model is evaluated at 224. Smaller
    # crops early make a CPU iteration ~2x cheaper; random resized crops cover the scale change.
    sizes: list | None = None

    @classmethod
    def from_dict(cls, d: dict) -> "TrainConfig":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown train config keys: {unknown} (known: {sorted(known)})")
        return cls(**d)


def load_config(path: str | Path, overrides: list[str] = ()) -> dict:
    cfg = yaml.safe_load(Path(path).read_text()) or {}
    for ov in overrides:
        if "=" not in ov:
            raise ValueError(f"override {ov!r} is not KEY=VALUE")
        key, val = ov.split("=", 1)
        node = cfg
        *path_, last = key.split(".")
        for p in path_:
            node = node.setdefault(p, {})
        node[last] = yaml.safe_load(val)
    unknown = sorted(set(cfg) - {"model", "train", "aug", "eval", "data"})
    if unknown:
        raise ValueError(f"{path}: unknown top-level keys {unknown} (model, train, aug, eval, data)")
    data = cfg.get("data") or {}
    if set(data) - {"train_domain"}:
        raise ValueError(f"{path}: unknown data keys {sorted(set(data) - {'train_domain'})} (train_domain)")
    if "train_domain" in data:
        from .datagen.domains import get_domain
        get_domain(data["train_domain"])  # a clear error for an unknown domain
    return cfg


def save_checkpoint(path: Path, model: GAT, cfg: dict, extra: dict) -> None:
    torch.save({"model_config": model.cfg.to_dict(), "config": cfg, "state_dict": model.state_dict(), **extra},
               path)


def load_checkpoint(path: str | Path) -> tuple[GAT, dict]:
    ck = torch.load(path, map_location="cpu", weights_only=False)
    mc = dict(ck["model_config"])
    mc.setdefault("dfi_locality", False)  # checkpoints from before the locality prior
    mc["pretrained"] = False  # the weights come from the checkpoint
    mc["weights"] = None
    model = GAT(ModelConfig.from_dict(mc))
    model.load_state_dict(ck["state_dict"])
    model.cfg.pretrained = ck["model_config"].get("pretrained", True)
    model.eval()
    return model, ck


@torch.no_grad()
def evaluate_model(model: GAT, data: CropSet, use_dfi: bool, batch_size: int = 32, limit: int | None = None,
                   progress: bool = False, desc: str = "eval") -> dict:
    model.eval()
    device = next(model.parameters()).device
    n = len(data) if limit is None else min(limit, len(data))
    cm = np.zeros((model.cfg.num_classes + 1,) * 2, dtype=np.int64)
    for s in tqdm(range(0, n, batch_size), desc=desc, disable=not progress, dynamic_ncols=True, leave=False):
        idx = list(range(s, min(n, s + batch_size)))
        rgb, depth, label = data.batch(idx, None)
        pred = model.decode(model(rgb.to(device), depth.to(device) if model.dfi is not None else None,
                                  use_dfi=use_dfi and model.dfi is not None))
        cm += confusion(label.numpy(), pred.cpu().numpy(), model.cfg.num_classes + 1)
    out = scores(cm)
    out["confusion"] = cm.tolist()
    return out


def _size_at(progress: float, tc: TrainConfig) -> int | None:
    """Crop size for the phase that ``progress`` (0..1) is in."""
    if not tc.sizes:
        return None
    acc = 0.0
    for size, frac in tc.sizes:
        acc += float(frac)
        if progress < acc:
            return int(size)
    return int(tc.sizes[-1][0])


def _lr_at(it: int, progress: float, tc: TrainConfig) -> float:
    """Linear warm-up over ``warmup`` iterations, then cosine decay over the progress 0..1."""
    if it < tc.warmup:
        return tc.lr * (it + 1) / tc.warmup
    t = min(1.0, max(0.0, progress))
    return tc.lr * (tc.lr_min_ratio + (1 - tc.lr_min_ratio) * 0.5 * (1 + math.cos(math.pi * t)))


def train(cfg: dict, out_dir: str | Path, train_data: CropSet, val_data: CropSet, threads: int = 2,
          progress: bool = True, train_source: dict | None = None) -> Path:
    """Trains; ``train_source``, what the training crops are (``card.train_record``), goes into the
    final checkpoint for the model card."""
    ranks = join()
    try:
        if not ranks.main:  # the main rank alone writes the run folder and logs
            return _train(cfg, Path(out_dir), train_data, val_data, threads, False, ranks, train_source)
        return _train_logged(cfg, Path(out_dir), train_data, val_data, threads, progress, ranks, train_source)
    finally:
        leave(ranks)


def _train_logged(cfg, out: Path, train_data, val_data, threads, progress, ranks: Ranks, train_source) -> Path:
    out.mkdir(parents=True, exist_ok=True)
    fh = logging.FileHandler(out / "train.log")
    fh.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    lg = logging.getLogger("gat_training")
    level = lg.level
    if lg.getEffectiveLevel() > logging.INFO:  # train.log gets the INFO lines even without the CLI's setup
        lg.setLevel(logging.INFO)
    lg.addHandler(fh)
    try:
        return _train(cfg, out, train_data, val_data, threads, progress, ranks, train_source)
    finally:
        lg.removeHandler(fh)
        lg.setLevel(level)
        fh.close()


def _train(cfg, out, train_data, val_data, threads, progress, ranks: Ranks, train_source) -> Path:
    torch.set_num_threads(threads)
    mc = ModelConfig.from_dict(cfg.get("model", {}))
    tc = TrainConfig.from_dict(cfg.get("train", {}))
    ac = AugConfig.from_dict(cfg.get("aug"))
    ranks.share(tc.batch_size)  # a global batch that does not split is refused before anything runs
    if ranks.main:
        (out / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))
    # the same seeds on every rank: the same weights, batches and augmentation
    torch.manual_seed(tc.seed)
    gen = torch.Generator().manual_seed(tc.seed)
    gat = GAT(mc).to(memory_format=torch.channels_last)
    model = wrap(gat, ranks)
    model.train()
    params = gat.trainable_parameters()
    n_all = sum(p.numel() for p in gat.parameters())
    n_tr = sum(p.numel() for p in params)
    if ranks.main:
        log.info("model: %s; %.2f M parameters, %.2f M trainable; LoRA layers %d; DFI %s; head %s; loss %s; "
                 "%d process(es), %d crops a batch each", mc.encoder, n_all / 1e6, n_tr / 1e6,
                 len(gat.lora_layers), mc.dfi, mc.head, tc.loss, ranks.world, ranks.share(tc.batch_size))
    decay = [p for p in params if p.ndim > 1]
    no_decay = [p for p in params if p.ndim <= 1]
    opt = torch.optim.AdamW([{"params": decay, "weight_decay": tc.weight_decay},
                             {"params": no_decay, "weight_decay": 0.0}], lr=tc.lr)
    loss_fn = SegLoss(tc.loss, tc.focal_weight, tc.dice_weight, tc.focal_alpha, tc.focal_gamma,
                      across=ranks.sum)
    bg_channel = mc.head == "linear_bg"
    n_train = len(train_data) if tc.train_count is None else min(tc.train_count, len(train_data))
    total = tc.iters
    budget_s = tc.time_budget_min * 60.0 if tc.time_budget_min else None
    metrics_f = (out / "metrics.jsonl").open("a") if ranks.main else None
    t0 = time.time()
    order = torch.randperm(n_train, generator=gen)
    pos = 0
    bar = tqdm(total=100, desc=f"train {out.name}", unit="%", disable=not progress, dynamic_ncols=True,
               bar_format="{l_bar}{bar}| {n:.1f}/{total}% [{elapsed}<{remaining}{postfix}]")
    it = 0
    run_loss = None
    progress_p = 0.0
    done = False
    while not done:
        if pos + tc.batch_size > n_train:
            order, pos = torch.randperm(n_train, generator=gen), 0
        idx = order[pos:pos + tc.batch_size]
        pos += tc.batch_size
        rgb, depth, label = (ranks.rows(t) for t in train_data.batch(idx, ac, gen, size=_size_at(progress_p, tc)))
        lr = _lr_at(it, progress_p, tc)
        for g in opt.param_groups:
            g["lr"] = lr
        outp = model(rgb, depth if gat.dfi is not None else None)
        loss, parts = loss_fn(outp, label, mc.num_classes, bg_channel, out_is_logits=bg_channel)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        if tc.grad_clip:
            torch.nn.utils.clip_grad_norm_(params, tc.grad_clip)
        opt.step()
        it += 1
        elapsed = time.time() - t0
        # progress: iterations, or wall-clock time when a budget is set (whichever is further);
        # the learning-rate schedule and the crop-size phases follow it
        progress_p = it / total
        if budget_s:
            progress_p = ranks.from_main(max(progress_p, elapsed / budget_s))
        done = progress_p >= 1.0
        bar.n = min(100.0, 100.0 * progress_p)
        lv = ranks.mean(float(loss.detach()))  # the global batch's: the mean of the ranks' shares
        if not ranks.main:
            continue
        run_loss = lv if run_loss is None else 0.95 * run_loss + 0.05 * lv
        bar.set_postfix(it=it, loss=f"{run_loss:.4f}", lr=f"{lr:.2e}")
        if it % tc.log_every == 0 or done:
            rec = {"iter": it, "loss": lv, "loss_avg": run_loss, "lr": lr, "elapsed_s": round(elapsed, 1), **parts}
            metrics_f.write(json.dumps(rec) + "\n")
            metrics_f.flush()
            if it % (tc.log_every * 4) == 0:
                log.info("iter %d (%.0f%%) loss %.4f (avg %.4f) lr %.2e %.1f img/s", it, 100 * progress_p, lv,
                         run_loss, lr, it * tc.batch_size / elapsed)
        if it % tc.val_every == 0 or done:
            v = evaluate_model(gat, val_data, use_dfi=True, limit=tc.val_count)
            rec = {"iter": it, "val_miou": v["miou"], "val_f1": v["f1"], "val_acc": v["acc"]}
            if gat.dfi is not None and done:
                v2 = evaluate_model(gat, val_data, use_dfi=False, limit=tc.val_count)
                rec["val_miou_no_dfi"] = v2["miou"]
            log.info("validation at %d: %s", it, {k: round(x, 4) for k, x in rec.items()})
            metrics_f.write(json.dumps(rec) + "\n")
            metrics_f.flush()
            model.train()
        if it % tc.ckpt_every == 0 and not done:
            save_checkpoint(out / "last.pt", gat, cfg, {"iter": it})
    bar.close()
    final = out / "final.pt"
    if not ranks.main:
        return final
    metrics_f.close()
    save_checkpoint(final, gat, cfg, {"iter": it, "train_seconds": round(time.time() - t0, 1),
                                        "train_images": it * tc.batch_size, "train_data": train_source or {}})
    log.info("done: %d iterations in %.1f min -> %s", it, (time.time() - t0) / 60, final)
    return final


def load_cropset(folder: str | Path, progress: bool = True) -> CropSet:
    rgb, depth, label, _ = load_arrays(folder, progress=progress)
    return CropSet(rgb, depth, label)


def train_from_config(config: str | Path, out: str | Path, train_dir: str, val_dir: str, overrides=(),
                      threads: int = 2, progress: bool = True) -> Path:
    from .card import train_record

    cfg = load_config(config, overrides)
    rgb, depth, label, index = load_arrays(train_dir, progress=progress)
    return train(cfg, out, CropSet(rgb, depth, label), load_cropset(val_dir, progress), threads, progress,
                 train_source=train_record(index))
