"""Model cost: parameters and FLOPs per 224x224 crop, with and without the depth injector.

FLOPs are counted by ``torch.utils.flop_counter`` (a multiply-add = 2 FLOPs; convolutions, matrix
products and attention; element-wise ops are not counted), on the export graph (LoRA merged).
Either a checkpoint or a config (the architecture alone: parameters and FLOPs do not depend on the
weights, so the shipped model's cost is measured from configs/gat_mobilenet.yaml without its
checkpoint)."""
from __future__ import annotations

import copy
import json
import logging
from pathlib import Path

import torch
from torch.utils.flop_counter import FlopCounterMode

from .model.lora import merge_lora
from .model.gat import GAT, ModelConfig
from .train import load_checkpoint, load_config

log = logging.getLogger("gat_training.bench")


def _flops(fn) -> int:
    with FlopCounterMode(display=False) as fc:
        with torch.no_grad():
            fn()
    return int(fc.get_total_flops())


def model_cost(checkpoint: str | Path | None = None, out: str | Path | None = None,
               config: str | Path | None = None, overrides=()) -> dict:
    if (checkpoint is None) == (config is None):
        raise ValueError("give a checkpoint or a config, not both")
    if checkpoint is not None:
        model, _ = load_checkpoint(checkpoint)
        source = {"checkpoint": str(checkpoint)}
    else:
        mc = dict(load_config(config, overrides).get("model", {}))
        mc["pretrained"] = False  # the architecture only
        model = GAT(ModelConfig.from_dict(mc)).eval()
        source = {"config": str(config), "overrides": list(overrides)}
    model = copy.deepcopy(model).eval()
    merge_lora(model)
    s = model.cfg.input_size
    rgb, depth = torch.randn(1, 3, s, s), torch.rand(1, 1, s, s) + 0.5
    n_all = sum(p.numel() for p in model.parameters())
    n_dfi = sum(p.numel() for p in model.dfi.parameters()) if model.dfi is not None else 0
    res = {**source, "input": [s, s], "params_with_injector": n_all, "params_without_injector": n_all - n_dfi}
    if model.dfi is not None:
        res["flops_with_injector"] = _flops(lambda: model(rgb, depth, use_dfi=True))
    res["flops_without_injector"] = _flops(lambda: model(rgb, None, use_dfi=False))
    for k, v in res.items():
        if k.startswith("params"):
            log.info("%s: %.3f M", k, v / 1e6)
        elif k.startswith("flops"):
            log.info("%s: %.3f GFLOPs", k, v / 1e9)
    if out:
        Path(out).write_text(json.dumps(res, indent=1) + "\n")
    return res
