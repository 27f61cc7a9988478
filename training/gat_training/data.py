"""Training batches: crops held in memory, augmented per batch in torch.

Augmentation (training only, batched): random resized crop (scale 0.6-1, aspect 0.8-1.25) and
horizontal and vertical flips (as the paper) in one affine resampling, a random loss of resolution
(crops from farther away have fewer native pixels), colour jitter (brightness, contrast,
saturation, hue rotation; optionally grey images and RGB channel permutations), pixel noise; depth
gets millimetre noise and holes. Evaluation uses the crops as they are (224x224).
"""
from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np
import torch
import torch.nn.functional as F

from . import IMAGENET_MEAN, IMAGENET_STD


@dataclass
class AugConfig:
    scale: tuple[float, float] = (0.6, 1.0)
    aspect: tuple[float, float] = (0.8, 1.25)
    flip: bool = True
    brightness: float = 0.3
    contrast: float = 0.3
    saturation: float = 0.4
    hue: float = 0.05
    p_lowres: float = 0.5
    lowres: tuple[float, float] = (0.35, 1.0)
    noise: float = 0.02
    # opt-in (configs/gat_mobilenet_tuned.yaml); the defaults reproduce the shipped model's
    # augmentation exactly, random stream included
    p_hue: float = 1.0  # probability of a hue rotation of up to +-hue turns
    p_grey: float = 0.0  # probability of a grey image
    p_channel_shuffle: float = 0.0  # probability of permuting the RGB channels
    # opt-in (configs/gat_mobilenet_v3.yaml): the kinds of shift AED-sim has, none of its own
    # textures or palettes: a per-channel light tint, a soft cast shadow, a periodic pattern
    p_tint: float = 0.0  # probability of per-channel gains in [1 - tint, 1 + tint]
    tint: float = 0.25
    p_shadow: float = 0.0  # probability of a soft-edged half-plane darkened by 30-60 %
    p_pattern: float = 0.0  # probability of multiplying by a stripe or cross pattern (5-25 % deep)
    depth_noise_m: float = 0.002
    p_depth_holes: float = 0.3

    @classmethod
    def from_dict(cls, d: dict | None) -> "AugConfig":
        d = dict(d or {})
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown aug config keys: {unknown}")
        for k in ("scale", "aspect", "lowres"):
            if k in d:
                d[k] = tuple(d[k])
        return cls(**d)


def normalise_rgb(rgb_u8: torch.Tensor) -> torch.Tensor:
    """(B, H, W, 3) uint8 -> (B, 3, H, W) float32, ImageNet mean/std (the same arithmetic as the
    Rust preprocessing: x / 255, minus mean, divided by std, in float32)."""
    x = rgb_u8.permute(0, 3, 1, 2).float() / 255.0
    mean = torch.tensor(IMAGENET_MEAN, dtype=torch.float32).view(1, 3, 1, 1)
    std = torch.tensor(IMAGENET_STD, dtype=torch.float32).view(1, 3, 1, 1)
    return (x - mean) / std


class CropSet:
    def __init__(self, rgb: np.ndarray, depth_mm: np.ndarray, label: np.ndarray):
        self.rgb = torch.from_numpy(rgb)  # N, H, W, 3 uint8
        self.depth_mm = torch.from_numpy(np.ascontiguousarray(depth_mm, dtype=np.uint16))  # N, H, W millimetres (0 = none)
        self.label = torch.from_numpy(label)  # N, H, W uint8

    def __len__(self) -> int:
        return self.rgb.shape[0]

    def batch(self, idx, aug: AugConfig | None, gen: torch.Generator | None = None, size: int | None = None):
        """(rgb (B,3,S,S) normalised, depth (B,1,S,S) metres, label (B,S,S) int64); S = ``size``
        (training may use smaller crops than the 224 the model is evaluated at)."""
        idx = torch.as_tensor(idx, dtype=torch.long)
        rgb = self.rgb[idx].permute(0, 3, 1, 2).float() / 255.0
        depth = self.depth_mm[idx][:, None].float() / 1000.0
        label = self.label[idx][:, None].float()
        if aug is not None:
            rgb, depth, label = augment(rgb, depth, label, aug, gen, size)
        mean = torch.tensor(IMAGENET_MEAN).view(1, 3, 1, 1)
        std = torch.tensor(IMAGENET_STD).view(1, 3, 1, 1)
        rgb = ((rgb - mean) / std).contiguous(memory_format=torch.channels_last)
        return rgb, depth, label[:, 0].long()


def _u(gen, lo, hi, n=None):
    shape = (n,) if n is not None else (1,)
    r = torch.rand(shape, generator=gen) * (hi - lo) + lo
    return r if n is not None else float(r)


def augment(rgb, depth, label, a: AugConfig, gen=None, size: int | None = None):
    """Batched augmentation: one affine resampling per tensor (random resized crop + flips),
    a loss of resolution for a random half of the batch, colour jitter, noise, depth holes."""
    b, _, h, w = rgb.shape
    oh, ow = (size, size) if size else (h, w)
    # random resized crop as an affine map from output to input coordinates (normalised [-1, 1])
    s = _u(gen, a.scale[0], a.scale[1], b)
    ar = torch.exp(_u(gen, float(np.log(a.aspect[0])), float(np.log(a.aspect[1])), b))
    ch = torch.sqrt(s / ar).clamp(max=1.0)  # crop height / image height
    cw = torch.sqrt(s * ar).clamp(max=1.0)
    cy = (torch.rand(b, generator=gen) * 2 - 1) * (1 - ch)  # crop centre, normalised
    cx = (torch.rand(b, generator=gen) * 2 - 1) * (1 - cw)
    fx = torch.where(torch.rand(b, generator=gen) < 0.5, -1.0, 1.0) if a.flip else torch.ones(b)
    fy = torch.where(torch.rand(b, generator=gen) < 0.5, -1.0, 1.0) if a.flip else torch.ones(b)
    theta = torch.zeros(b, 2, 3)
    theta[:, 0, 0] = cw * fx
    theta[:, 0, 2] = cx
    theta[:, 1, 1] = ch * fy
    theta[:, 1, 2] = cy
    grid = F.affine_grid(theta, (b, 1, oh, ow), align_corners=False)
    if a.p_lowres > 0 and float(torch.rand(1, generator=gen)) < a.p_lowres:
        # fewer native pixels (a farther camera): down-sample the source with antialiasing, then
        # the crop's bilinear resampling brings it back up
        f = _u(gen, *a.lowres)
        lh, lw = max(16, int(h * f)), max(16, int(w * f))
        rgb = F.interpolate(rgb, size=(lh, lw), mode="bilinear", align_corners=False, antialias=True)
    rgb = F.grid_sample(rgb, grid, mode="bilinear", padding_mode="border", align_corners=False)
    depth = F.grid_sample(depth, grid, mode="nearest", padding_mode="border", align_corners=False)
    label = F.grid_sample(label, grid, mode="nearest", padding_mode="border", align_corners=False)
    h, w = oh, ow
    # colour jitter, per sample
    br = _u(gen, 1 - a.brightness, 1 + a.brightness, b).view(b, 1, 1, 1)
    ct = _u(gen, 1 - a.contrast, 1 + a.contrast, b).view(b, 1, 1, 1)
    sat = _u(gen, 1 - a.saturation, 1 + a.saturation, b).view(b, 1, 1, 1)
    rgb = rgb * br
    m = rgb.mean(dim=(1, 2, 3), keepdim=True)
    rgb = (rgb - m) * ct + m
    grey = rgb.mean(dim=1, keepdim=True)
    rgb = (rgb - grey) * sat + grey
    if a.hue > 0:  # a rotation of the chroma plane
        ang = _u(gen, -a.hue, a.hue, b) * 2 * np.pi
        if a.p_hue < 1.0:  # (no extra draw at the default: the shipped model's random stream)
            ang = torch.where(torch.rand(b, generator=gen) < a.p_hue, ang, torch.zeros_like(ang))
        rgb = _hue_rotate(rgb, ang)
    if a.p_channel_shuffle > 0:
        perms = torch.stack([torch.randperm(3, generator=gen) for _ in range(b)])
        keep = torch.rand(b, generator=gen) >= a.p_channel_shuffle
        perms[keep] = torch.arange(3)
        rgb = torch.gather(rgb, 1, perms[:, :, None, None].expand(-1, -1, h, w))
    if a.p_grey > 0:
        grey = rgb.mean(dim=1, keepdim=True).expand(-1, 3, -1, -1)
        rgb = torch.where((torch.rand(b, generator=gen) < a.p_grey).view(b, 1, 1, 1), grey, rgb)
    if a.p_tint > 0:
        gains = _u(gen, 1 - a.tint, 1 + a.tint, b * 3).view(b, 3, 1, 1)
        on = (torch.rand(b, generator=gen) < a.p_tint).view(b, 1, 1, 1)
        rgb = torch.where(on, rgb * gains, rgb)
    if a.p_shadow > 0 or a.p_pattern > 0:
        ys = torch.linspace(-1, 1, h).view(1, h, 1)
        xs = torch.linspace(-1, 1, w).view(1, 1, w)
    if a.p_shadow > 0:  # a half-plane n . p > c with a soft edge
        th = _u(gen, 0, 2 * np.pi, b).view(b, 1, 1)
        c = _u(gen, -0.6, 0.6, b).view(b, 1, 1)
        soft = _u(gen, 0.02, 0.25, b).view(b, 1, 1)
        m = torch.sigmoid((xs * torch.cos(th) + ys * torch.sin(th) - c) / soft)
        dark = _u(gen, 0.3, 0.6, b).view(b, 1, 1)
        on = (torch.rand(b, generator=gen) < a.p_shadow).view(b, 1, 1)
        rgb = rgb * torch.where(on, 1 - dark * m, torch.ones_like(m))[:, None]
    if a.p_pattern > 0:  # stripes, or crossed stripes, at a random angle and period
        th = _u(gen, 0, np.pi, b).view(b, 1, 1)
        freq = _u(gen, 4, 24, b).view(b, 1, 1)
        u = xs * torch.cos(th) + ys * torch.sin(th)
        v = -xs * torch.sin(th) + ys * torch.cos(th)
        pat = 0.5 + 0.5 * torch.sin(np.pi * freq * u)
        cross = (torch.rand(b, generator=gen) < 0.5).view(b, 1, 1)
        pat = torch.where(cross, torch.maximum(pat, 0.5 + 0.5 * torch.sin(np.pi * freq * v)), pat)
        depth_of = _u(gen, 0.05, 0.25, b).view(b, 1, 1)
        on = (torch.rand(b, generator=gen) < a.p_pattern).view(b, 1, 1)
        rgb = rgb * torch.where(on, 1 - depth_of * pat, torch.ones_like(pat))[:, None]
    rgb = rgb + torch.randn(rgb.shape, generator=gen) * a.noise
    rgb = rgb.clamp(0, 1)
    valid = depth > 0
    depth = torch.where(valid, depth + torch.randn(depth.shape, generator=gen) * a.depth_noise_m, depth)
    if a.p_depth_holes > 0:
        holes = (torch.rand((b, 1, max(1, h // 8), max(1, w // 8)), generator=gen) < 0.03).float()
        holes = F.interpolate(holes, size=(h, w), mode="nearest") > 0
        keep = torch.rand((b, 1, 1, 1), generator=gen) >= a.p_depth_holes
        depth = torch.where(holes & ~keep, torch.zeros_like(depth), depth)
    return rgb, depth.clamp_min(0), label


def _hue_rotate(rgb: torch.Tensor, ang: torch.Tensor) -> torch.Tensor:
    # rotation about the grey axis (1, 1, 1)/sqrt(3), per sample
    c, s = torch.cos(ang), torch.sin(ang)
    k = 1.0 / 3.0
    sq = np.sqrt(k)
    rows = []
    for i in range(3):
        row = []
        for j in range(3):
            cross = 0.0
            if (i, j) in ((0, 1), (1, 2), (2, 0)):
                cross = -sq
            elif (i, j) in ((1, 0), (2, 1), (0, 2)):
                cross = sq
            row.append(c * (1.0 if i == j else 0.0) + k * (1 - c) + s * cross)
        rows.append(torch.stack(row, dim=-1))
    mat = torch.stack(rows, dim=-2)  # b, 3, 3
    return torch.einsum("bij,bjhw->bihw", mat, rgb)
