"""LoRA trains only its low-rank factors; the frozen weights stay bit-identical; merging is exact."""
import copy

import torch
from torch import nn

from gat_training.losses import SegLoss
from gat_training.model.gat import GAT, ModelConfig
from gat_training.model.lora import LoRAConv1x1, LoRALinear, apply_lora, merge_lora


def test_lora_starts_as_identity_and_merges_exactly():
    base = nn.Conv2d(16, 24, 1)
    lo = LoRAConv1x1(copy.deepcopy(base), rank=4, alpha=4, dropout=0.0)
    x = torch.randn(2, 16, 5, 5)
    assert torch.allclose(lo(x), base(x))
    with torch.no_grad():
        lo.lora_b.weight.normal_()
    merged = lo.merged()
    assert torch.allclose(merged(x), lo(x), atol=1e-5)
    lin = LoRALinear(nn.Linear(8, 24), rank=2, alpha=4, dropout=0.0)
    with torch.no_grad():
        lin.lora_b.weight.normal_()
    y = torch.randn(3, 8)
    assert torch.allclose(lin.merged()(y), lin(y), atol=1e-5)


def test_apply_lora_targets_qkv_and_pointwise_only():
    m = nn.Sequential(nn.Conv2d(4, 8, 1), nn.Conv2d(8, 8, 3, padding=1), nn.Conv2d(8, 8, 1, groups=2))
    names = apply_lora(m, "conv1x1", 2, 2.0, 0.0)
    assert names == ["0"]


def test_training_leaves_frozen_weights_untouched():
    m = GAT(ModelConfig(pretrained=False, lora_dropout=0.0))
    frozen = {n: p.detach().clone() for n, p in m.named_parameters() if not p.requires_grad}
    assert len(m.lora_layers) == 28
    trainable = {n for n, p in m.named_parameters() if p.requires_grad}
    enc_trainable = {n for n in trainable if n.startswith("encoder.")}
    assert enc_trainable and all(".lora_" in n for n in enc_trainable)
    lora_b_before = {n: p.detach().clone() for n, p in m.named_parameters() if n.endswith("lora_b.weight")}
    opt = torch.optim.AdamW([p for p in m.parameters() if p.requires_grad], lr=1e-2)
    loss_fn = SegLoss("focal_dice")
    m.train()
    for _ in range(2):
        rgb, d = torch.randn(2, 3, 96, 96), torch.rand(2, 1, 96, 96) + 0.5
        label = torch.randint(0, 9, (2, 96, 96))
        out = m(rgb, d)
        loss, _ = loss_fn(out, label, 8, background_channel=False, out_is_logits=False)
        opt.zero_grad()
        loss.backward()
        opt.step()
    for n, p in m.named_parameters():
        if n in frozen:
            assert torch.equal(p, frozen[n]), f"{n} changed"
    assert any(not torch.equal(p, lora_b_before[n]) for n, p in m.named_parameters() if n in lora_b_before)
    # BatchNorm statistics of the frozen encoder are folded away (nothing left to drift)
    assert not any(isinstance(x, nn.BatchNorm2d) for x in m.encoder.modules())


def test_merge_lora_preserves_the_model_output():
    m = GAT(ModelConfig(pretrained=False)).eval()
    with torch.no_grad():
        for n, p in m.named_parameters():
            if n.endswith("lora_b.weight"):
                p.normal_(std=0.05)
    rgb, d = torch.randn(1, 3, 112, 112), torch.rand(1, 1, 112, 112) + 0.5
    with torch.no_grad():
        before = m(rgb, d)
        assert merge_lora(m) == 28
        after = m(rgb, d)
    assert torch.allclose(before, after, atol=1e-5)
