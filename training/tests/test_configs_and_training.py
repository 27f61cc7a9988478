"""The configs describe what they say (the shipped one: the shipped model), a short training run
writes what it promises, the opt-in augmentations do what they say, the cost counter is sane."""
import json
from pathlib import Path

import numpy as np
import pytest
import torch
import yaml

from gat_training.data import AugConfig, augment
from gat_training.model.gat import GAT, ModelConfig
from gat_training.train import TrainConfig, load_checkpoint, load_config, save_checkpoint, train
from tiny_data import tiny_cropset

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = ROOT / "training" / "configs"
SHIPPED = ROOT / "nodes" / "gat_segmenter" / "models" / "gat_mobilenetv2_sim_v5"


def test_shipped_config_is_the_shipped_models_config():
    cfg = load_config(CONFIGS / "gat_mobilenet_v5.yaml")
    meta = json.loads((SHIPPED / "metadata.json").read_text())
    want = dict(meta["model"])
    want.pop("lora_merged_layers")
    got = ModelConfig.from_dict(cfg["model"]).to_dict()
    # tau only decodes: it was chosen after training on the validation split (`gat_training tau`)
    assert meta["tau_selection"]["tau"] == want["tau"] == meta["tau"]
    assert "aed_sim" not in meta["tau_selection"]["data"]
    got["tau"] = want["tau"]
    assert got == want
    assert meta["train"]["config"] == cfg


@pytest.mark.parametrize("name", ["gat_mobilenet.yaml", "gat_mobilenet_v2.yaml", "gat_mobilenet_v3.yaml",
                                  "gat_mobilenet_v4.yaml", "gat_mobilenet_v5.yaml"])
def test_configs_parse(name):
    cfg = load_config(CONFIGS / name)
    ModelConfig.from_dict(cfg["model"])
    TrainConfig.from_dict(cfg["train"])
    AugConfig.from_dict(cfg.get("aug"))


def test_config_data_names_the_training_domain(tmp_path):
    assert load_config(CONFIGS / "gat_mobilenet_v4.yaml")["data"] == {"train_domain": "train_dr"}
    assert "data" not in load_config(CONFIGS / "gat_mobilenet_v2.yaml")  # scripts/train.sh: train
    bad = tmp_path / "bad.yaml"
    bad.write_text("data: {train_domain: aed_simm}\n")
    with pytest.raises(ValueError, match="unknown domain 'aed_simm'"):
        load_config(bad)
    bad.write_text("data: {train: train}\n")
    with pytest.raises(ValueError, match="unknown data keys"):
        load_config(bad)


def test_ablation_plan_steps_are_valid_and_runs_consistent():
    from gat_training.ablation import _apply

    plan = yaml.safe_load((CONFIGS / "ablation.yaml").read_text())
    base = load_config(CONFIGS / plan["base"])
    by_run = {}
    for step in plan["steps"]:
        cfg = _apply(base, step.get("set", {}))
        mc, tc = ModelConfig.from_dict(cfg["model"]), TrainConfig.from_dict(cfg["train"])
        if mc.encoder.startswith("vit"):  # the ViT's input must be a multiple of its patch
            assert all(size % 14 == 0 for size, _ in tc.sizes), step["name"]
        by_run.setdefault(step["run"], []).append(cfg)
    for run, cfgs in by_run.items():  # steps that share a training share its config
        assert all(c == cfgs[0] for c in cfgs), run
    names = [s["name"] for s in plan["steps"]]
    assert set(plan["paper"]) <= set(names)


def _stripes(b=2, s=32):
    """Three distinct channel levels: red 0.8, green 0.5, blue 0.2 everywhere."""
    rgb = torch.stack([torch.full((s, s), v) for v in (0.8, 0.5, 0.2)])[None].repeat(b, 1, 1, 1)
    return rgb, torch.full((b, 1, s, s), 0.7), torch.zeros(b, 1, s, s)


def _plain(**kw):
    """Every random augmentation off except the ones in ``kw``."""
    base = dict(brightness=0, contrast=0, saturation=0, hue=0, noise=0, p_lowres=0, p_depth_holes=0,
                flip=False, scale=(1.0, 1.0), aspect=(1.0, 1.0))
    return AugConfig(**{**base, **kw})


def test_grey_and_channel_shuffle_are_opt_in_and_do_what_they_say():
    rgb, d, lab = _stripes()
    g = torch.Generator().manual_seed(0)
    out, _, _ = augment(rgb, d, lab, _plain(), g)
    assert torch.allclose(out, rgb, atol=1e-5)  # defaults: no grey, no permutation
    out, _, _ = augment(rgb, d, lab, _plain(p_grey=1.0), torch.Generator().manual_seed(0))
    assert torch.allclose(out[:, 0], out[:, 1]) and torch.allclose(out[:, 1], out[:, 2])
    assert torch.allclose(out[:, 0], torch.full_like(out[:, 0], 0.5), atol=1e-5)
    seen = set()
    for seed in range(6):
        out, _, _ = augment(rgb, d, lab, _plain(p_channel_shuffle=1.0), torch.Generator().manual_seed(seed))
        for k in range(out.shape[0]):
            levels = tuple(round(float(out[k, c].mean()), 3) for c in range(3))
            assert sorted(levels) == [0.2, 0.5, 0.8]  # a permutation of the channels, nothing else
            seen.add(levels)
    assert len(seen) > 1


def test_hue_probability_gates_the_rotation():
    rgb, d, lab = _stripes()
    out, _, _ = augment(rgb, d, lab, _plain(hue=0.5, p_hue=0.0), torch.Generator().manual_seed(0))
    assert torch.allclose(out, rgb, atol=1e-5)
    out, _, _ = augment(rgb, d, lab, _plain(hue=0.5, p_hue=1.0), torch.Generator().manual_seed(0))
    assert (out - rgb).abs().amax(dim=(1, 2, 3)).min() > 1e-3  # every image rotated
    # the grey level is kept by a rotation about the grey axis
    assert torch.allclose(out.mean(dim=1), rgb.mean(dim=1), atol=1e-4)


def test_a_short_training_run_writes_logs_metrics_and_a_loadable_checkpoint(tmp_path):
    cfg = {"model": {"pretrained": False, "lora_dropout": 0.0},
           "train": {"iters": 4, "batch_size": 4, "warmup": 2, "val_every": 4, "val_count": 4, "ckpt_every": 2,
                     "log_every": 1, "sizes": [[64, 1.0]]}}
    data = tiny_cropset()
    source = {"learned_from": "video pseudo-labels (a test)", "generator": {"package": "egovideo_labels"}, "crops": 8}
    final = train(cfg, tmp_path / "run", data, data, threads=1, progress=False, train_source=source)
    assert final == tmp_path / "run" / "final.pt" and final.exists()
    assert (tmp_path / "run" / "last.pt").exists() and (tmp_path / "run" / "train.log").stat().st_size > 0
    recs = [json.loads(x) for x in (tmp_path / "run" / "metrics.jsonl").read_text().splitlines()]
    losses = [r["loss"] for r in recs if "loss" in r]
    assert len(losses) == 4 and all(np.isfinite(losses))
    val = [r for r in recs if "val_miou" in r]
    assert val and 0.0 <= val[-1]["val_miou"] <= 1.0 and "val_miou_no_dfi" in val[-1]
    model, ck = load_checkpoint(final)
    assert ck["iter"] == 4 and ck["train_images"] == 16 and ck["config"] == cfg
    assert ck["train_data"] == source  # for the model card
    # the trained injector moved off zero (beta is trained), and the checkpoint restores the weights
    assert any(torch.count_nonzero(a.beta) > 0 for a in model.dfi.attn)
    state = torch.load(final, weights_only=False)["state_dict"]
    assert all(torch.equal(v, model.state_dict()[k]) for k, v in state.items())


def test_cost_from_config_counts_the_injector():
    from gat_training.bench import model_cost

    c = model_cost(config=CONFIGS / "gat_mobilenet.yaml")
    assert c["input"] == [224, 224]
    assert 2e6 < c["params_without_injector"] < c["params_with_injector"] < 10e6
    assert 0 < c["flops_without_injector"] < c["flops_with_injector"]
    with pytest.raises(ValueError):
        model_cost()


def test_tint_shadow_and_pattern_are_opt_in_and_keep_labels():
    rgb, d, lab = _stripes(b=4, s=64)
    lab[:, :, 10:20, 10:20] = 3
    out, _, lab0 = augment(rgb, d, lab, _plain(), torch.Generator().manual_seed(0))
    assert torch.allclose(out, rgb, atol=1e-5)
    # tint: per-channel gains within +-tint, the same over the image
    out, _, _ = augment(rgb, d, lab, _plain(p_tint=1.0, tint=0.25), torch.Generator().manual_seed(1))
    gains = out / rgb
    assert torch.allclose(gains, gains[:, :, :1, :1].expand_as(gains), atol=1e-4)
    assert (gains - 1).abs().max() <= 0.25 + 1e-4 and (gains - 1).abs().max() > 1e-3
    # shadow: only darker, 30-60 % at most, and somewhere darker than elsewhere
    out, _, lab2 = augment(rgb, d, lab, _plain(p_shadow=1.0), torch.Generator().manual_seed(2))
    ratio = out / rgb
    assert ratio.max() <= 1 + 1e-5 and ratio.min() >= 0.4 - 1e-4
    assert (ratio.amax(dim=(1, 2, 3)) - ratio.amin(dim=(1, 2, 3))).min() > 0.1
    # pattern: a multiplicative pattern 5-25 % deep that varies over the image
    out, _, lab3 = augment(rgb, d, lab, _plain(p_pattern=1.0), torch.Generator().manual_seed(3))
    ratio = out / rgb
    assert ratio.max() <= 1 + 1e-5 and ratio.min() >= 0.75 - 1e-4
    assert ratio.std(dim=(2, 3)).min() > 1e-3
    for lb in (lab0, lab2, lab3):  # photometric only: labels stay where they were
        assert torch.equal(lb, lab)


def test_tau_sweep_matches_decoding_at_each_tau():
    """One pass of scores gives, at every tau, the metrics of decoding at that tau."""
    from gat_training.evaluate import TauSweep
    from gat_training.metrics import confusion, scores
    from gat_training.model.gat import decode_scores

    g = torch.Generator().manual_seed(0)
    label = torch.zeros(2, 32, 32, dtype=torch.long)
    label[:, 8:24, 8:24] = 2
    label[1, 0:6, :] = 5
    s = torch.rand(2, 8, 32, 32, generator=g) * 0.5
    s[:, 1] += 0.45 * (label == 2).float() + 0.1 * torch.rand(2, 32, 32, generator=g)  # 0.45-1.05 inside
    s[:, 4] += 0.3 * (label == 5).float()
    s = s.clamp(1e-4, 1 - 1e-4)
    sweep = TauSweep(8)
    sweep.add(s[:1], label[:1])
    sweep.add(s[1:], label[1:])
    rows = sweep.rows()
    assert [r["tau"] for r in rows] == [0.4, 0.5, 0.6, 0.7, 0.8]
    for r in rows:
        ref = scores(confusion(label.numpy(), decode_scores(s, r["tau"], False).numpy(), 9))
        assert all(abs(ref[m] - r[m]) < 1e-12 for m in ("miou", "f1", "acc")), r
    assert len({round(r["miou"], 6) for r in rows}) == 5  # the taus give different answers here


def test_tau_selection_writes_the_best_validation_tau(tmp_path):
    from gat_training.datagen.dataset import SCHEMA
    from gat_training.evaluate import select_tau
    from gat_training import AFFORDANCES
    from PIL import Image

    folder = tmp_path / "val"
    for sub in ("rgb", "depth", "label"):
        (folder / sub).mkdir(parents=True)
    rng = np.random.default_rng(0)
    samples = []
    for i in range(3):
        sid = f"{i:06d}"
        Image.fromarray(rng.integers(0, 255, (224, 224, 3), dtype=np.uint8)).save(folder / "rgb" / f"{sid}.png")
        Image.fromarray(np.full((224, 224), 700, np.uint16)).save(folder / "depth" / f"{sid}.png")
        lab = np.zeros((224, 224), np.uint8)
        lab[50:150, 50:150] = 1 + i
        Image.fromarray(lab).save(folder / "label" / f"{sid}.png")
        samples.append({"id": sid, "tool": "knife"})
    (folder / "index.json").write_text(json.dumps({"schema": SCHEMA, "classes": list(AFFORDANCES),
                                                   "image_size": [224, 224], "generator": {"domain": "test"},
                                                   "samples": samples}))
    m = GAT(ModelConfig(pretrained=False))
    ck = tmp_path / "m.pt"
    save_checkpoint(ck, m, {}, {"iter": 0})
    r = select_tau(ck, folder, out_json=tmp_path / "tau.json", threads=1)
    assert [x["tau"] for x in r["sweep"]] == [0.4, 0.5, 0.6, 0.7, 0.8] and r["crops"] == 3
    best = max(r["sweep"], key=lambda x: x["miou"])["tau"]
    assert r["tau"] == best == json.loads((tmp_path / "tau.json").read_text())["tau"]
