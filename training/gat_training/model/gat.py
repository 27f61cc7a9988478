"""GAT: encoder (+ LoRA) with the depth feature injector, the embedder MLP, x4 upsampling and cosine
similarity against learnable affordance embeddings; no background class (a pixel is background
when every score is below tau). The ablation's earlier steps (linear head with a background class,
no embedder, no upsampling) are options of the same module.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import torch
import torch.nn.functional as F
from torch import nn

from .. import AFFORDANCES
from .dfi import DepthFeatureInjector, depth_to_unit
from .encoders import build_encoder, fold_batchnorm
from .lora import apply_lora

SCORE_MIN, SCORE_MAX = 1e-4, 1 - 1e-4


@dataclass
class ModelConfig:
    encoder: str = "mobilenet_v2"  # mobilenet_v2 | vit_s14 | vit_b14 | vit_l14 (DINOv2) | vit_scratch
    pretrained: bool = True
    weights: str | None = None  # DINOv2 checkpoint file (users bring it)
    freeze_encoder: bool = True
    output_stride: int = 16  # MobileNetV2 only
    lora: bool = True
    lora_rank: int = 8
    lora_alpha: float = 4.0
    lora_dropout: float = 0.0  # the paper's 0.1 (on ViT qkv) costs ~20% of a MobileNetV2 step on CPU
    dfi: bool = True
    dfi_positional: bool = True
    dfi_locality: bool = True  # a learnable locality prior on the injector's attention (see dfi.py)
    embedder: bool = True
    embedder_ratio: int = 4
    upsample: int = 4
    # fine detail for thin parts: the stride-4 stem features fused into the upsampled embedding (StemSkip)
    skip: bool = False
    head: str = "cosine"  # cosine (no background) | linear_bg (background channel first)
    tau: float = 0.7
    input_size: int = 224
    num_classes: int = len(AFFORDANCES)

    @classmethod
    def from_dict(cls, d: dict) -> "ModelConfig":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(d) - known)
        if unknown:
            raise ValueError(f"unknown model config keys: {unknown} (known: {sorted(known)})")
        cfg = cls(**d)
        cfg.validate()
        return cfg

    def validate(self) -> None:
        if self.head not in ("cosine", "linear_bg"):
            raise ValueError(f"model.head must be cosine or linear_bg, got {self.head!r}")
        if self.upsample not in (1, 2, 4):
            raise ValueError(f"model.upsample must be 1, 2 or 4, got {self.upsample}")
        if not 0.0 < self.tau < 1.0:
            raise ValueError(f"model.tau must be in (0, 1), got {self.tau}")
        if self.skip and (self.encoder != "mobilenet_v2" or self.upsample == 1):
            raise ValueError("model.skip needs the mobilenet_v2 encoder (its stride-4 stem) and model.upsample > 1")
        if self.lora and not self.freeze_encoder:
            raise ValueError("model.lora needs model.freeze_encoder (LoRA adapts a frozen encoder)")

    def to_dict(self) -> dict:
        return asdict(self)


class Embedder(nn.Module):
    """LayerNorm, Linear C -> rC, GELU, Linear rC -> C, per pixel."""

    def __init__(self, dim: int, ratio: int = 4):
        super().__init__()
        self.norm = nn.LayerNorm(dim)
        self.fc1 = nn.Linear(dim, dim * ratio)
        self.fc2 = nn.Linear(dim * ratio, dim)

    def forward(self, f: torch.Tensor) -> torch.Tensor:
        x = f.permute(0, 2, 3, 1)
        x = self.fc2(F.gelu(self.fc1(self.norm(x))))
        return x.permute(0, 3, 1, 2)


class StemSkip(nn.Module):
    """Edges of thin parts: the encoder's stride-4 stem features (before any injection, RGB only)
    fused into the x4-upsampled embedding, in the way of DeepLabV3+'s decoder but depthwise-separable
    to stay cheap (~0.3 GFLOPs at 224). The stride-16 features are 1-2 cells wide on a handle or a
    blade; the stem sees its edges. A residual whose last conv starts at zero, so a new model starts
    as the one without it (like the injector's zero scale and LoRA's zero B)."""

    def __init__(self, low_dim: int, dim: int, low_out: int = 32, ctx: int = 64, hidden: int = 64):
        super().__init__()
        self.low = nn.Conv2d(low_dim, low_out, 3, padding=1)
        self.ctx = nn.Conv2d(dim, ctx, 1)
        self.dw = nn.Conv2d(low_out + ctx, low_out + ctx, 3, padding=1, groups=low_out + ctx)
        self.pw = nn.Conv2d(low_out + ctx, hidden, 1)
        self.out = nn.Conv2d(hidden, dim, 1)
        nn.init.zeros_(self.out.weight)
        nn.init.zeros_(self.out.bias)

    def forward(self, f: torch.Tensor, low: torch.Tensor) -> torch.Tensor:
        if low.shape[-2:] != f.shape[-2:]:
            low = F.interpolate(low, size=f.shape[-2:], mode="bilinear", align_corners=False)
        x = torch.cat([F.gelu(self.low(low)), self.ctx(f)], dim=1)
        return f + self.out(F.gelu(self.pw(self.dw(x))))


class GAT(nn.Module):
    def __init__(self, cfg: ModelConfig):
        super().__init__()
        cfg.validate()
        self.cfg = cfg
        self.encoder = build_encoder(cfg.encoder, cfg.pretrained, cfg.weights, cfg.output_stride)
        if cfg.freeze_encoder:
            if self.encoder.kind == "cnn":  # frozen BatchNorm is an affine map: fold it into the convs
                fold_batchnorm(self.encoder)
            for p in self.encoder.parameters():
                p.requires_grad_(False)
        self.lora_layers: list[str] = []
        if cfg.lora:
            # MobileNetV2: every pointwise conv of the 4 stages (not the stride-4 stem)
            filt = (lambda n: n.startswith("stages.")) if self.encoder.kind == "cnn" else None
            self.lora_layers = apply_lora(self.encoder, self.encoder.lora_kind(), cfg.lora_rank, cfg.lora_alpha,
                                          cfg.lora_dropout, name_filter=filt)
        dim = self.encoder.out_dim
        self.dfi = None
        if cfg.dfi:
            self.dfi = DepthFeatureInjector(self.encoder.widths, self.encoder.stride,
                                            positional=cfg.dfi_positional, locality=cfg.dfi_locality,
                                            cls_tokens=1 if self.encoder.kind == "vit" else 0)
        self.embedder = Embedder(dim, cfg.embedder_ratio) if cfg.embedder else None
        self.skip = StemSkip(self.encoder.STAGE_IN[0], dim) if cfg.skip else None
        if cfg.head == "cosine":
            self.embeddings = nn.Parameter(torch.randn(cfg.num_classes, dim) * 0.02)
            self.classifier = None
        else:
            self.embeddings = None
            self.classifier = nn.Conv2d(dim, cfg.num_classes + 1, 1)

    # frozen encoders keep BatchNorm statistics fixed
    def train(self, mode: bool = True):
        super().train(mode)
        if self.cfg.freeze_encoder:
            self.encoder.eval()
            if mode:  # LoRA dropout still trains
                for m in self.encoder.modules():
                    if isinstance(m, nn.Dropout):
                        m.train()
        return self

    def features(self, rgb: torch.Tensor, depth_m: torch.Tensor | None = None, use_dfi: bool = True) -> torch.Tensor:
        return self._features(rgb, depth_m, use_dfi)[0]

    def _features(self, rgb, depth_m, use_dfi) -> tuple[torch.Tensor, torch.Tensor]:
        """(features at the output stride, the stem's stride-4 features)."""
        enc = self.encoder
        frozen_stem = self.cfg.freeze_encoder and enc.kind == "cnn"
        if frozen_stem:
            with torch.no_grad():
                h = enc.stem(rgb)
        else:
            h = enc.stem(rgb)
        stem = h
        dmap = None
        if self.dfi is not None and use_dfi:
            if depth_m is None:
                raise ValueError("this GAT has a depth feature injector: pass depth (or use_dfi=False)")
            dmap = self.dfi.depth_tokens(depth_to_unit(depth_m))
        for k in range(4):
            if dmap is not None:
                grid = enc.grid_of(h) if enc.kind == "cnn" else (rgb.shape[-2] // enc.patch, rgb.shape[-1] // enc.patch)
                t = self.dfi.inject(k, enc.to_tokens(h), grid, dmap)
                h = enc.from_tokens(t, h)
            h = enc.run_stage(k, h)
        return enc.post(h, (rgb.shape[-2], rgb.shape[-1])), stem

    def forward(self, rgb: torch.Tensor, depth_m: torch.Tensor | None = None, use_dfi: bool = True) -> torch.Tensor:
        """rgb: (B, 3, H, W) ImageNet-normalised; depth_m: (B, 1, H, W) metres (0 = none).
        Returns, at the input size, cosine head: scores in [1e-4, 1 - 1e-4] (B, L, H, W);
        linear_bg head: logits (B, L + 1, H, W), background first."""
        f, stem = self._features(rgb, depth_m, use_dfi)
        if self.embedder is not None:
            f = self.embedder(f)
        if self.cfg.upsample > 1:
            f = F.interpolate(f, scale_factor=self.cfg.upsample, mode="bilinear", align_corners=False)
        if self.skip is not None:
            f = self.skip(f, stem)
        size = (rgb.shape[-2], rgb.shape[-1])
        if self.classifier is not None:
            return F.interpolate(self.classifier(f), size=size, mode="bilinear", align_corners=False)
        # cosine similarity as a 1x1 convolution with the unit embeddings, divided by the features'
        # norm: the numbers of normalising f first (F.normalize's eps), at less cost in the exported
        # graph (ONNX Runtime runs Conv fast and Einsum slowly, and the division is over L score
        # channels, not C feature channels)
        e = F.normalize(self.embeddings, dim=1)
        s = F.conv2d(f, e[:, :, None, None]) / f.norm(dim=1, keepdim=True).clamp_min(1e-12)
        s = F.interpolate(s, size=size, mode="bilinear", align_corners=False)
        return s.clamp(SCORE_MIN, SCORE_MAX)

    def probabilities(self, out: torch.Tensor) -> torch.Tensor:
        """Scores in [0, 1] per channel (the exported output): cosine scores as they are, sigmoid of
        the linear head's logits."""
        return out if self.classifier is None else torch.sigmoid(out)

    def decode(self, out: torch.Tensor) -> torch.Tensor:
        """Label map (B, H, W): 0 = background, k = AFFORDANCES[k - 1]."""
        return decode_scores(self.probabilities(out), self.cfg.tau, background_channel=self.classifier is not None)

    def trainable_parameters(self):
        return [p for p in self.parameters() if p.requires_grad]


def decode_scores(scores: torch.Tensor, tau: float, background_channel: bool) -> torch.Tensor:
    if background_channel:
        return scores.argmax(dim=1)
    best, idx = scores.max(dim=1)
    return torch.where(best >= tau, idx + 1, torch.zeros_like(idx))
