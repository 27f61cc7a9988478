"""LoRA (low-rank adaptation) for a frozen encoder: W x + (alpha / r) * B(A(dropout(x))), B = 0 at start.

``LoRALinear`` wraps a Linear (DINOv2's attention qkv), ``LoRAConv1x1`` a pointwise Conv2d
(MobileNetV2's expand and project convolutions). The wrapped layer keeps its own parameters, frozen;
``merge_lora`` folds the low-rank update into plain layers for export.
"""
from __future__ import annotations

import math

import torch
from torch import nn


class LoRALinear(nn.Module):
    def __init__(self, base: nn.Linear, rank: int = 8, alpha: float = 4.0, dropout: float = 0.1):
        super().__init__()
        if rank <= 0:
            raise ValueError(f"LoRA rank must be > 0, got {rank}")
        self.base = base
        for p in self.base.parameters():
            p.requires_grad_(False)
        self.lora_a = nn.Linear(base.in_features, rank, bias=False)
        self.lora_b = nn.Linear(rank, base.out_features, bias=False)
        nn.init.kaiming_uniform_(self.lora_a.weight, a=math.sqrt(5))
        nn.init.zeros_(self.lora_b.weight)
        self.scale = alpha / rank
        self.dropout = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.base(x) + self.scale * self.lora_b(self.lora_a(self.dropout(x)))

    def merged(self) -> nn.Linear:
        out = nn.Linear(self.base.in_features, self.base.out_features, bias=self.base.bias is not None)
        with torch.no_grad():
            out.weight.copy_(self.base.weight + self.scale * self.lora_b.weight @ self.lora_a.weight)
            if self.base.bias is not None:
                out.bias.copy_(self.base.bias)
        return out


class LoRAConv1x1(nn.Module):
    def __init__(self, base: nn.Conv2d, rank: int = 8, alpha: float = 4.0, dropout: float = 0.1):
        super().__init__()
        if base.kernel_size != (1, 1) or base.groups != 1:
            raise ValueError("LoRAConv1x1 wraps pointwise (1x1, groups=1) convolutions only")
        if rank <= 0:
            raise ValueError(f"LoRA rank must be > 0, got {rank}")
        self.base = base
        for p in self.base.parameters():
            p.requires_grad_(False)
        self.lora_a = nn.Conv2d(base.in_channels, rank, 1, stride=base.stride, bias=False)
        self.lora_b = nn.Conv2d(rank, base.out_channels, 1, bias=False)
        nn.init.kaiming_uniform_(self.lora_a.weight, a=math.sqrt(5))
        nn.init.zeros_(self.lora_b.weight)
        self.scale = alpha / rank
        self.dropout = nn.Dropout(dropout)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.base(x) + self.scale * self.lora_b(self.lora_a(self.dropout(x)))

    def merged(self) -> nn.Conv2d:
        b = self.base
        out = nn.Conv2d(b.in_channels, b.out_channels, 1, stride=b.stride, bias=b.bias is not None)
        with torch.no_grad():
            delta = (self.lora_b.weight[:, :, 0, 0] @ self.lora_a.weight[:, :, 0, 0])[:, :, None, None]
            out.weight.copy_(b.weight + self.scale * delta)
            if b.bias is not None:
                out.bias.copy_(b.bias)
        return out


def _replace(module: nn.Module, name: str, new: nn.Module) -> None:
    parent = module
    *path, last = name.split(".")
    for p in path:
        parent = getattr(parent, p)
    setattr(parent, last, new)


def apply_lora(module: nn.Module, kind: str, rank: int, alpha: float, dropout: float,
               name_filter=None) -> list[str]:
    """Wrap every matching layer of ``module`` in place; returns the wrapped layer names.
    kind: "linear_qkv" (Linear layers named ``*.qkv``) or "conv1x1" (pointwise Conv2d)."""
    targets = []
    for name, m in module.named_modules():
        if name_filter is not None and not name_filter(name):
            continue
        if kind == "linear_qkv" and isinstance(m, nn.Linear) and name.endswith("qkv"):
            targets.append((name, LoRALinear(m, rank, alpha, dropout)))
        elif kind == "conv1x1" and isinstance(m, nn.Conv2d) and m.kernel_size == (1, 1) and m.groups == 1:
            targets.append((name, LoRAConv1x1(m, rank, alpha, dropout)))
    if kind not in ("linear_qkv", "conv1x1"):
        raise ValueError(f"unknown LoRA target kind {kind!r}")
    for name, new in targets:
        _replace(module, name, new)
    return [n for n, _ in targets]


def merge_lora(module: nn.Module) -> int:
    """Replace every LoRA wrapper in ``module`` by the equivalent plain layer; returns how many."""
    found = [(n, m) for n, m in module.named_modules() if isinstance(m, (LoRALinear, LoRAConv1x1))]
    for name, m in found:
        _replace(module, name, m.merged())
    return len(found)
