"""Depth Feature Injector (DFI).

A depth map is average-pooled x2 and goes through a stem (three 3x3 convolutions; stride 8 overall) and is pooled to the
encoder's output token grid; at the start of each of the 4 encoder stages, a 1x1 convolution maps
it to that stage's width and a cross-attention layer takes the image features as queries and the
depth tokens as keys and values. Its output is scaled by a learnable per-channel vector beta,
initialised to 0, and added residually: at initialisation the encoder's features are unchanged.
Both query and key tokens get a fixed 2D sine position code on normalised coordinates, so that
stage grids of different sizes (56x56 ... 14x14 for MobileNetV2) address the same image locations,
and the attention logits get a locality prior, -s * d^2 with d the distance between a query's and a
key's image location in depth-token cells and s = softplus(w) >= 0 learnable per stage (s = 0.5 at
the start: each image location first looks at the depth around it, and may learn to look wider).
Depth is the one input the texture, colour and lighting of a scene do not change; the prior lets
the injector pass it on where it belongs from the first iterations.
"""
from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn


def depth_to_unit(depth_m: torch.Tensor) -> torch.Tensor:
    """Metric depth (B, 1, H, W; 0 = no return) -> per-crop inverse min-max in [0, 1] (near = 1,
    invalid = 0), then (x - 0.5) / 0.5 as the paper normalises its grey depth image."""
    valid = depth_m > 0
    dmax = torch.where(valid, depth_m, torch.zeros_like(depth_m)).amax(dim=(2, 3), keepdim=True)
    dmin = torch.where(valid, depth_m, torch.full_like(depth_m, 1e4)).amin(dim=(2, 3), keepdim=True)
    x = (dmax - depth_m) / (dmax - dmin).clamp_min(1e-3)
    x = torch.where(valid, x.clamp(0.0, 1.0), torch.zeros_like(x))
    return (x - 0.5) / 0.5


def sine_position_code(gh: int, gw: int, dim: int, device=None, dtype=torch.float32) -> torch.Tensor:
    """(gh*gw, dim) 2D sine code of pixel-centre coordinates normalised to [0, 1]."""
    nf = max(1, dim // 4)
    ys = (torch.arange(gh, device=device, dtype=dtype) + 0.5) / gh
    xs = (torch.arange(gw, device=device, dtype=dtype) + 0.5) / gw
    freq = torch.exp(torch.arange(nf, device=device, dtype=dtype) * (math.log(64.0) / max(1, nf - 1))) * math.pi
    yy = ys[:, None, None] * freq  # gh, 1, nf
    xx = xs[None, :, None] * freq  # 1, gw, nf
    yy = yy.expand(gh, gw, nf)
    xx = xx.expand(gh, gw, nf)
    code = torch.cat([torch.sin(yy), torch.cos(yy), torch.sin(xx), torch.cos(xx)], dim=-1)
    code = code.reshape(gh * gw, 4 * nf)
    if code.shape[1] < dim:
        code = F.pad(code, (0, dim - code.shape[1]))
    return code


class CrossAttention(nn.Module):
    """x <- x + beta * proj(attention(q = LN(x), k = v = LN(depth tokens))), beta = 0 at start."""

    def __init__(self, dim: int, kv_dim: int, heads: int):
        super().__init__()
        if dim % heads:
            raise ValueError(f"width {dim} not divisible by {heads} heads")
        self.heads = heads
        self.norm_q = nn.LayerNorm(dim)
        self.norm_kv = nn.LayerNorm(kv_dim)
        self.q = nn.Linear(dim, dim)
        self.k = nn.Linear(kv_dim, dim)
        self.v = nn.Linear(kv_dim, dim)
        self.proj = nn.Linear(dim, dim)
        self.beta = nn.Parameter(torch.zeros(dim))

    def forward(self, x: torch.Tensor, kv: torch.Tensor, pos_q: torch.Tensor | None,
                pos_k: torch.Tensor | None, bias: torch.Tensor | None = None) -> torch.Tensor:
        b, n, c = x.shape
        m = kv.shape[1]
        h = self.heads
        qx = self.norm_q(x)
        kx = self.norm_kv(kv)
        q = self.q(qx if pos_q is None else qx + pos_q)
        k = self.k(kx if pos_k is None else kx + pos_k)
        v = self.v(kx)
        q = q.reshape(b, n, h, c // h).transpose(1, 2)
        k = k.reshape(b, m, h, c // h).transpose(1, 2)
        v = v.reshape(b, m, h, c // h).transpose(1, 2)
        logits = (q @ k.transpose(-2, -1)) * (c // h) ** -0.5
        if bias is not None:
            logits = logits + bias
        a = torch.softmax(logits, dim=-1)
        o = (a @ v).transpose(1, 2).reshape(b, n, c)
        return x + self.beta * self.proj(o)


class DepthFeatureInjector(nn.Module):
    def __init__(self, widths: list[int], token_stride: int, stem_dim: int = 64, kv_dim: int = 64,
                 positional: bool = True, cls_tokens: int = 0, locality: bool = True):
        super().__init__()
        self.token_stride = token_stride
        self.cls_tokens = cls_tokens  # leading tokens without a grid position (the ViT's cls)
        self.positional = positional
        self.stem = nn.Sequential(
            nn.Conv2d(1, stem_dim // 4, 3, stride=2, padding=1), nn.BatchNorm2d(stem_dim // 4), nn.GELU(),
            nn.Conv2d(stem_dim // 4, stem_dim // 2, 3, stride=2, padding=1), nn.BatchNorm2d(stem_dim // 2), nn.GELU(),
            nn.Conv2d(stem_dim // 2, stem_dim, 3, stride=1, padding=1), nn.BatchNorm2d(stem_dim), nn.GELU(),
        )
        self.to_width = nn.ModuleList([nn.Conv2d(stem_dim, kv_dim, 1) for _ in widths])
        self.attn = nn.ModuleList([CrossAttention(w, kv_dim, heads=max(1, w // 32) if w % 32 == 0 else 1)
                                   for w in widths])
        self.kv_dim = kv_dim
        self.locality = locality
        # softplus(w) = 0.5 at the start
        self.locality_w = nn.Parameter(torch.full((len(widths),), math.log(math.exp(0.5) - 1.0))) if locality else None
        self._codes: dict = {}

    def _dist2(self, qh: int, qw: int, kh: int, kw: int, like: torch.Tensor, cls: int) -> torch.Tensor:
        """(cls + qh*qw, kh*kw) squared distances in key cells between pixel-centre locations."""
        key = ("d2", qh, qw, kh, kw, cls, like.dtype, like.device)
        d2 = self._codes.get(key)
        if d2 is None:
            qy = ((torch.arange(qh, dtype=like.dtype) + 0.5) / qh)[:, None].expand(qh, qw).reshape(-1)
            qx = ((torch.arange(qw, dtype=like.dtype) + 0.5) / qw)[None, :].expand(qh, qw).reshape(-1)
            ky = ((torch.arange(kh, dtype=like.dtype) + 0.5) / kh)[:, None].expand(kh, kw).reshape(-1)
            kx = ((torch.arange(kw, dtype=like.dtype) + 0.5) / kw)[None, :].expand(kh, kw).reshape(-1)
            d2 = ((qy[:, None] - ky[None, :]) * kh) ** 2 + ((qx[:, None] - kx[None, :]) * kw) ** 2
            if cls:  # the cls token has no location: no prior
                d2 = torch.cat([torch.zeros(cls, kh * kw, dtype=like.dtype), d2])
            d2 = d2.to(like.device)
            self._codes[key] = d2
        return d2

    def _code(self, gh: int, gw: int, dim: int, like: torch.Tensor, cls: int = 0) -> torch.Tensor:
        key = (gh, gw, dim, cls, like.dtype, like.device)
        c = self._codes.get(key)
        if c is None:
            c = sine_position_code(gh, gw, dim, dtype=like.dtype)
            if cls:
                c = torch.cat([torch.zeros(cls, dim, dtype=like.dtype), c])
            c = c[None].to(like.device)
            self._codes[key] = c
        return c

    def depth_tokens(self, depth_unit: torch.Tensor) -> torch.Tensor:
        """(B, 1, H, W) normalised depth -> stem map at the token grid (B, stem_dim, gh, gw)."""
        s = self.stem(F.avg_pool2d(depth_unit, 2))  # stride 8
        if self.token_stride % 8 == 0:
            k = self.token_stride // 8
            return s if k == 1 else F.avg_pool2d(s, k)
        gh, gw = depth_unit.shape[-2] // self.token_stride, depth_unit.shape[-1] // self.token_stride
        return F.interpolate(s, size=(gh, gw), mode="bilinear", align_corners=False)

    def inject(self, k: int, tokens: torch.Tensor, grid: tuple[int, int], dmap: torch.Tensor) -> torch.Tensor:
        """Stage k: tokens (B, N, C) whose last gh*gw entries lie on ``grid``."""
        kv = self.to_width[k](dmap)
        gh, gw = kv.shape[-2:]
        kv = kv.flatten(2).transpose(1, 2)
        pos_q = pos_k = None
        if self.positional:
            pos_q = self._code(grid[0], grid[1], tokens.shape[-1], tokens, self.cls_tokens)
            pos_k = self._code(int(gh), int(gw), self.kv_dim, tokens)
        bias = None
        if self.locality_w is not None:
            d2 = self._dist2(grid[0], grid[1], int(gh), int(gw), tokens, self.cls_tokens)
            bias = -F.softplus(self.locality_w[k]) * d2
        return self.attn[k](tokens, kv, pos_q, pos_k, bias)
