"""Losses against one-hot labels.

- ``focal_loss``: binary focal loss on probabilities p (the GAT head's clamped cosine scores, or the
  sigmoid of a linear head's logits): -a (1-p)^g y log p - (1-a) p^g (1-y) log(1-p), mean over
  pixels and channels.
- ``dice_loss``: soft dice per channel over the whole batch, 1 - (2 sum p y + s) / (sum p + sum y + s)
  (sums over batch and pixels), mean over channels. Per-image dice would charge every image for
  the 6 of 8 classes it does not contain (the clamped scores never reach 0).
- ``bce_loss``: binary cross-entropy with logits (the ablation baseline).
For the cosine head the one-hot target has no background channel: a background pixel is 0 in
every channel.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F


def one_hot(label: torch.Tensor, num_classes: int, background_channel: bool) -> torch.Tensor:
    """label (B, H, W) with 0 = background, k = class k-1 -> (B, C, H, W) float."""
    oh = F.one_hot(label.long(), num_classes + 1).permute(0, 3, 1, 2).float()
    return oh if background_channel else oh[:, 1:]


def focal_loss(p: torch.Tensor, target: torch.Tensor, alpha: float = 0.25, gamma: float = 2.0,
               eps: float = 1e-6) -> torch.Tensor:
    p = p.clamp(eps, 1 - eps)
    pos = -alpha * (1 - p) ** gamma * target * torch.log(p)
    neg = -(1 - alpha) * p ** gamma * (1 - target) * torch.log(1 - p)
    return (pos + neg).mean()


def dice_loss(p: torch.Tensor, target: torch.Tensor, smooth: float = 1.0, across=None) -> torch.Tensor:
    """Dice over the whole batch, per class. `across`: a differentiable sum of a tensor over the
    training processes (``distributed.Ranks.sum``), so that each process's share of a global batch
    gives the global batch's Dice and gradient."""
    sums = torch.stack([(p * target).sum(dim=(0, 2, 3)), p.sum(dim=(0, 2, 3)) + target.sum(dim=(0, 2, 3))])
    if across is not None:
        sums = across(sums)
    inter, denom = sums
    return (1 - (2 * inter + smooth) / (denom + smooth)).mean()


def bce_loss(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    return F.binary_cross_entropy_with_logits(logits, target)


class SegLoss:
    """kind: "bce" (logits), "focal", "focal_dice" (probabilities)."""

    def __init__(self, kind: str, focal_weight: float = 20.0, dice_weight: float = 1.0,
                 focal_alpha: float = 0.25, focal_gamma: float = 2.0, across=None):
        if kind not in ("bce", "focal", "focal_dice"):
            raise ValueError(f"loss must be bce, focal or focal_dice, got {kind!r}")
        self.kind = kind
        self.focal_weight, self.dice_weight = focal_weight, dice_weight
        self.alpha, self.gamma = focal_alpha, focal_gamma
        self.across = across  # the Dice's sums over the training processes (dice_loss)

    def __call__(self, out: torch.Tensor, label: torch.Tensor, num_classes: int, background_channel: bool,
                 out_is_logits: bool) -> tuple[torch.Tensor, dict]:
        target = one_hot(label, num_classes, background_channel)
        if self.kind == "bce":
            if not out_is_logits:
                p = out.clamp(1e-6, 1 - 1e-6)
                loss = F.binary_cross_entropy(p, target)
            else:
                loss = bce_loss(out, target)
            return loss, {"bce": float(loss.detach())}
        p = torch.sigmoid(out) if out_is_logits else out
        fl = focal_loss(p, target, self.alpha, self.gamma)
        parts = {"focal": float(fl.detach())}
        loss = self.focal_weight * fl
        if self.kind == "focal_dice":
            dl = dice_loss(p, target, across=self.across)
            parts["dice"] = float(dl.detach())
            loss = loss + self.dice_weight * dl
        return loss, parts
