"""The DINOv2 loader reads checkpoints in the official key layout (dinov2_vit{s,b,l}14_pretrain.pth).

The layout is written out here from the official release (not derived from our module), filled with
random values for ViT-S/14 (the smallest official size) and saved like the official file.
"""
import pytest
import torch

from gat_training.model.encoders import EncoderError, load_dinov2
from gat_training.model.gat import GAT, ModelConfig


def official_layout(dim=384, depth=12, grid=37, patch=14):
    """Key -> shape of an official DINOv2 ViT/14 checkpoint (no registers)."""
    keys = {
        "cls_token": (1, 1, dim),
        "pos_embed": (1, 1 + grid * grid, dim),
        "mask_token": (1, dim),
        "patch_embed.proj.weight": (dim, 3, patch, patch),
        "patch_embed.proj.bias": (dim,),
        "norm.weight": (dim,),
        "norm.bias": (dim,),
    }
    for i in range(depth):
        b = f"blocks.{i}."
        keys.update({
            b + "norm1.weight": (dim,), b + "norm1.bias": (dim,),
            b + "attn.qkv.weight": (3 * dim, dim), b + "attn.qkv.bias": (3 * dim,),
            b + "attn.proj.weight": (dim, dim), b + "attn.proj.bias": (dim,),
            b + "ls1.gamma": (dim,),
            b + "norm2.weight": (dim,), b + "norm2.bias": (dim,),
            b + "mlp.fc1.weight": (4 * dim, dim), b + "mlp.fc1.bias": (4 * dim,),
            b + "mlp.fc2.weight": (dim, 4 * dim), b + "mlp.fc2.bias": (dim,),
            b + "ls2.gamma": (dim,),
        })
    return keys


@pytest.fixture(scope="module")
def vits_checkpoint(tmp_path_factory):
    g = torch.Generator().manual_seed(1)
    state = {k: torch.randn(s, generator=g) * 0.02 for k, s in official_layout().items()}
    path = tmp_path_factory.mktemp("dinov2") / "dinov2_vits14_pretrain.pth"
    torch.save(state, path)
    return path, state


def test_loads_every_official_tensor(vits_checkpoint):
    path, state = vits_checkpoint
    enc = load_dinov2(path, "vit_s14")
    got = enc.state_dict()
    assert set(got) == set(state)
    for k, v in state.items():
        assert torch.equal(got[k], v), k


def test_chunked_block_keys_are_accepted(vits_checkpoint, tmp_path):
    _, state = vits_checkpoint
    chunked = {}
    for k, v in state.items():
        if k.startswith("blocks."):
            i = int(k.split(".")[1])
            k = f"blocks.{i // 4}.{i}." + k.split(".", 2)[2]
        chunked[k] = v
    p = tmp_path / "chunked.pth"
    torch.save(chunked, p)
    enc = load_dinov2(p, "vit_s14")
    assert torch.equal(enc.state_dict()["blocks.5.attn.qkv.weight"], state["blocks.5.attn.qkv.weight"])


def test_wrong_size_or_keys_are_clear_errors(vits_checkpoint, tmp_path):
    path, state = vits_checkpoint
    with pytest.raises(EncoderError, match="vit_b14"):
        load_dinov2(path, "vit_b14")
    broken = dict(state)
    del broken["blocks.3.ls1.gamma"]
    p = tmp_path / "broken.pth"
    torch.save(broken, p)
    with pytest.raises(EncoderError, match="missing.*blocks.3.ls1.gamma"):
        load_dinov2(p, "vit_s14")
    with pytest.raises(EncoderError, match="not found"):
        load_dinov2(tmp_path / "nope.pth", "vit_s14")
    (tmp_path / "garbage.pth").write_bytes(b"not a checkpoint")
    with pytest.raises(EncoderError, match="not a readable"):
        load_dinov2(tmp_path / "garbage.pth", "vit_s14")


def test_gat_on_dinov2_uses_lora_on_qkv_and_patch_tokens(vits_checkpoint):
    path, _ = vits_checkpoint
    m = GAT(ModelConfig(encoder="vit_s14", weights=str(path), lora_dropout=0.1)).eval()
    assert len(m.lora_layers) == 12 and all(n.endswith("attn.qkv") for n in m.lora_layers)
    rgb, d = torch.randn(1, 3, 224, 224), torch.rand(1, 1, 224, 224) + 0.5
    with torch.no_grad():
        f = m.features(rgb, d)
        out = m(rgb, d)
    assert f.shape == (1, 384, 16, 16)  # 224 / 14: the 37x37 position grid is interpolated
    assert out.shape == (1, 8, 224, 224)


def test_the_loaded_weights_are_the_ones_used(vits_checkpoint, tmp_path):
    """A different checkpoint gives different features; LoRA wraps the loaded qkv without changing it."""
    path, state = vits_checkpoint
    g = torch.Generator().manual_seed(2)
    other = {k: torch.randn(v.shape, generator=g) * 0.02 for k, v in state.items()}
    p2 = tmp_path / "other.pth"
    torch.save(other, p2)
    rgb = torch.randn(1, 3, 112, 112)
    feats = []
    for p in (path, p2):
        m = GAT(ModelConfig(encoder="vit_s14", weights=str(p), dfi=False)).eval()
        base = m.encoder.blocks[0].attn.qkv.base.weight
        assert torch.equal(base, torch.load(p, weights_only=True)["blocks.0.attn.qkv.weight"])
        assert not base.requires_grad
        with torch.no_grad():
            feats.append(m.features(rgb, None, use_dfi=False))
    assert feats[0].shape == (1, 384, 8, 8)
    assert not torch.allclose(feats[0], feats[1])
