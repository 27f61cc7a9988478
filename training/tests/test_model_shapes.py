"""Output shapes and ranges of the GAT variants, and the zero start of the depth injector."""
import pytest
import torch

from gat_training.model.gat import GAT, ModelConfig


def _inputs(b=2, s=112):
    return torch.randn(b, 3, s, s), torch.rand(b, 1, s, s) * 0.4 + 0.5


@pytest.mark.parametrize("head,channels", [("cosine", 8), ("linear_bg", 9)])
def test_mobilenet_output_shape(head, channels):
    m = GAT(ModelConfig(pretrained=False, head=head)).eval()
    rgb, d = _inputs()
    with torch.no_grad():
        out = m(rgb, d)
    assert out.shape == (2, channels, 112, 112)
    if head == "cosine":
        lo, hi = torch.tensor(1e-4), torch.tensor(1 - 1e-4)
        assert out.min() >= lo and out.max() <= hi
    assert m.decode(out).shape == (2, 112, 112)


def test_vit_output_shape_and_stages():
    m = GAT(ModelConfig(encoder="vit_scratch", pretrained=False, freeze_encoder=False, lora=False)).eval()
    rgb, d = _inputs(s=112)
    with torch.no_grad():
        f = m.features(rgb, d)
        out = m(rgb, d)
    assert f.shape == (2, 192, 8, 8)  # 112 / 14
    assert out.shape == (2, 8, 112, 112)


def test_mobilenet_feature_stride_is_16():
    m = GAT(ModelConfig(pretrained=False)).eval()
    rgb, d = _inputs(s=224)
    with torch.no_grad():
        f = m.features(rgb, d)
    assert f.shape == (2, 320, 14, 14)


@pytest.mark.parametrize("encoder", ["mobilenet_v2", "vit_scratch"])
def test_injector_starts_at_zero(encoder):
    cfg = ModelConfig(encoder=encoder, pretrained=False, freeze_encoder=encoder == "mobilenet_v2",
                      lora=encoder == "mobilenet_v2")
    m = GAT(cfg).eval()
    for a in m.dfi.attn:
        assert torch.count_nonzero(a.beta) == 0
    rgb, d = _inputs()
    with torch.no_grad():
        with_dfi = m(rgb, d, use_dfi=True)
        without = m(rgb, None, use_dfi=False)
    assert torch.equal(with_dfi, without)


def test_injector_changes_features_once_beta_moves():
    m = GAT(ModelConfig(pretrained=False)).eval()
    with torch.no_grad():
        for a in m.dfi.attn:
            a.beta.fill_(0.5)
    rgb, d = _inputs()
    with torch.no_grad():
        assert not torch.allclose(m(rgb, d), m(rgb, None, use_dfi=False))


def test_missing_depth_is_an_error():
    m = GAT(ModelConfig(pretrained=False)).eval()
    with pytest.raises(ValueError, match="depth"):
        m(torch.randn(1, 3, 112, 112))


def test_unknown_config_key_is_named():
    with pytest.raises(ValueError, match="encodr"):
        ModelConfig.from_dict({"encodr": "mobilenet_v2"})


def test_pretrained_mobilenet_weights_load():
    from gat_training.model.encoders import MobileNetV2Encoder, mobilenet_weights_path

    path = mobilenet_weights_path()
    assert path.stat().st_size > 10_000_000
    state = torch.load(path, map_location="cpu", weights_only=True)
    enc = MobileNetV2Encoder(pretrained=True)
    # the file's tensors, where the encoder keeps them (stem = features[0:4], stages = features[4:18])
    assert torch.equal(enc.stem[0][0].weight, state["features.0.0.weight"])
    assert torch.equal(enc.stem[1].conv[0][0].weight, state["features.1.conv.0.0.weight"])
    assert torch.equal(enc.stages[3][3].conv[2].weight, state["features.17.conv.2.weight"])
    assert torch.equal(enc.stem[0][1].running_var, state["features.0.1.running_var"])
    scratch = MobileNetV2Encoder(pretrained=False)
    assert not torch.equal(scratch.stem[0][0].weight, state["features.0.0.weight"])


def test_frozen_encoder_folds_batchnorm_without_changing_the_function():
    from gat_training.model.encoders import MobileNetV2Encoder, fold_batchnorm

    enc = MobileNetV2Encoder(pretrained=True).eval()
    x = torch.randn(1, 3, 96, 96)
    with torch.no_grad():
        ref = enc.run_stage(0, enc.stem(x))
        assert fold_batchnorm(enc) > 0
        got = enc.run_stage(0, enc.stem(x))
    assert torch.allclose(ref, got, atol=1e-4)


def test_locality_prior_distances():
    m = GAT(ModelConfig(pretrained=False, dfi_locality=True)).eval()
    d2 = m.dfi._dist2(4, 4, 4, 4, torch.zeros(1), 0)
    assert d2.shape == (16, 16)
    assert torch.count_nonzero(torch.diagonal(d2)) == 0 and torch.equal(d2, d2.T)
    assert d2[0, 1] == 1.0 and d2[0, 5] == 2.0 and d2[0, 15] == 18.0  # (3, 3) cells away
    # a query grid twice as fine as the key grid: distances in key cells, pixel centres aligned
    d2 = m.dfi._dist2(8, 8, 4, 4, torch.zeros(1), 0)
    assert d2.shape == (64, 16) and torch.isclose(d2[0, 0], torch.tensor(0.125))  # (0.25, 0.25) cells
    assert torch.count_nonzero(m.dfi._dist2(4, 4, 4, 4, torch.zeros(1), 1)[0]) == 0  # cls: no prior


def test_checkpoint_from_before_the_locality_prior_loads(tmp_path):
    from gat_training.train import load_checkpoint, save_checkpoint

    m = GAT(ModelConfig(pretrained=False, dfi_locality=False))
    path = tmp_path / "old.pt"
    save_checkpoint(path, m, {}, {"iter": 1})
    ck = torch.load(path, weights_only=False)
    del ck["model_config"]["dfi_locality"]  # as written before the option existed
    torch.save(ck, path)
    loaded, _ = load_checkpoint(path)
    assert loaded.cfg.dfi_locality is False and loaded.dfi.locality_w is None
    assert all(torch.equal(v, m.state_dict()[k]) for k, v in loaded.state_dict().items())


def test_stem_skip_starts_as_the_model_without_it_and_then_adds_detail():
    torch.manual_seed(0)
    with_skip = GAT(ModelConfig(pretrained=False, skip=True)).eval()
    without = GAT(ModelConfig(pretrained=False, skip=False)).eval()
    missing, unexpected = without.load_state_dict(with_skip.state_dict(), strict=False)
    assert not missing and unexpected and all(k.startswith("skip.") for k in unexpected)
    rgb, d = _inputs(s=224)
    with torch.no_grad():
        assert torch.equal(with_skip(rgb, d), without(rgb, d))
    # one step on the skip's zero output conv: the stem features now change the scores
    with_skip.train()
    out = with_skip(rgb, d)
    out.mean().backward()
    assert with_skip.skip.out.weight.grad.abs().sum() > 0
    with torch.no_grad():
        with_skip.skip.out.weight.add_(torch.randn_like(with_skip.skip.out.weight) * 0.05)
    with_skip.eval()
    with torch.no_grad():
        assert not torch.allclose(with_skip(rgb, d), without(rgb, d))


def test_stem_skip_needs_the_mobilenet_stem_and_upsampling():
    with pytest.raises(ValueError, match="model.skip"):
        ModelConfig(encoder="vit_scratch", pretrained=False, freeze_encoder=False, lora=False, skip=True).validate()
    with pytest.raises(ValueError, match="model.skip"):
        ModelConfig(pretrained=False, skip=True, upsample=1).validate()


def test_cosine_head_is_the_cosine_of_features_and_embeddings():
    """The head (a 1x1 convolution with the unit embeddings over the features' norm) computes the
    cosine similarity of each pixel's embedding with each affordance embedding."""
    import torch.nn.functional as F

    torch.manual_seed(0)
    m = GAT(ModelConfig(pretrained=False, upsample=1)).eval()
    rgb, d = _inputs(s=112)
    with torch.no_grad():
        f = m.embedder(m.features(rgb, d))
        ref = torch.einsum("bchw,lc->blhw", F.normalize(f, dim=1), F.normalize(m.embeddings, dim=1))
        ref = F.interpolate(ref, size=(112, 112), mode="bilinear", align_corners=False).clamp(1e-4, 1 - 1e-4)
        out = m(rgb, d)
    assert torch.allclose(out, ref, atol=1e-5)
    assert not torch.allclose(out, torch.full_like(out, 1e-4))  # not all clamped away
