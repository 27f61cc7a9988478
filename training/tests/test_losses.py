"""Losses on inputs with known values."""
import math

import pytest
import torch

from gat_training.losses import SegLoss, bce_loss, dice_loss, focal_loss, one_hot


def test_one_hot_drops_background_for_the_cosine_head():
    label = torch.tensor([[[0, 1], [2, 0]]])
    oh = one_hot(label, 2, background_channel=False)
    assert oh.shape == (1, 2, 2, 2)
    assert oh[0, 0].tolist() == [[0, 1], [0, 0]] and oh[0, 1].tolist() == [[0, 0], [1, 0]]
    assert one_hot(label, 2, background_channel=True).shape == (1, 3, 2, 2)


def test_focal_loss_known_values():
    p = torch.tensor([0.9, 0.2]).view(1, 2, 1, 1)
    y = torch.tensor([1.0, 0.0]).view(1, 2, 1, 1)
    a, g = 0.25, 2.0
    want = (-a * (0.1 ** g) * math.log(0.9) - (1 - a) * (0.2 ** g) * math.log(0.8)) / 2
    assert focal_loss(p, y, a, g).item() == pytest.approx(want, rel=1e-5)


def test_focal_loss_is_zero_for_perfect_scores_and_positive_otherwise():
    y = torch.tensor([1.0, 0.0]).view(1, 2, 1, 1)
    assert focal_loss(y.clamp(1e-7, 1 - 1e-7), y).item() < 1e-9
    assert focal_loss(torch.full_like(y, 0.5), y).item() > 0


def test_dice_loss_known_values():
    p = torch.tensor([[0.5, 0.5], [0.0, 1.0]]).view(1, 1, 2, 2)
    y = torch.tensor([[1.0, 0.0], [0.0, 1.0]]).view(1, 1, 2, 2)
    # 2 * (0.5 + 1) + 1 = 4; sum p + sum y + 1 = 2 + 2 + 1 = 5
    assert dice_loss(p, y, smooth=1.0).item() == pytest.approx(1 - 4 / 5)
    assert dice_loss(y, y, smooth=0.0).item() == pytest.approx(0.0)


def test_dice_sums_over_the_batch():
    p = torch.tensor([1.0, 0.0]).view(2, 1, 1, 1)
    y = torch.tensor([1.0, 0.0]).view(2, 1, 1, 1)
    assert dice_loss(p, y, smooth=0.0).item() == pytest.approx(0.0)


def test_bce_matches_the_formula():
    logits = torch.tensor([0.0, 2.0]).view(1, 2, 1, 1)
    y = torch.tensor([1.0, 0.0]).view(1, 2, 1, 1)
    want = (math.log(2) + math.log(1 + math.exp(2))) / 2
    assert bce_loss(logits, y).item() == pytest.approx(want, rel=1e-6)


def test_seg_loss_combines_focal_and_dice():
    out = torch.rand(2, 8, 4, 4).clamp(1e-4, 1 - 1e-4)
    label = torch.randint(0, 9, (2, 4, 4))
    fn = SegLoss("focal_dice", focal_weight=20.0, dice_weight=1.0, focal_alpha=0.5)
    loss, parts = fn(out, label, 8, background_channel=False, out_is_logits=False)
    assert loss.item() == pytest.approx(20 * parts["focal"] + parts["dice"], rel=1e-5)
    with pytest.raises(ValueError):
        SegLoss("ce")


def test_augmentation_keeps_labels_aligned_with_pixels():
    """A crop whose colour encodes its label: after crop, flips and resampling the label still
    matches the colour underneath (away from region borders)."""
    from gat_training.data import AugConfig, augment

    label = torch.zeros(4, 1, 64, 64)
    label[:, :, 8:40, 10:30] = 1.0
    label[:, :, 30:60, 35:60] = 2.0
    rgb = (label / 2.0).repeat(1, 3, 1, 1)
    depth = torch.full((4, 1, 64, 64), 0.7)
    a = AugConfig(brightness=0, contrast=0, saturation=0, hue=0, noise=0, p_lowres=0, p_depth_holes=0)
    g = torch.Generator().manual_seed(3)
    r, d, lab = augment(rgb, depth, label, a, g, size=48)
    assert r.shape == (4, 3, 48, 48) and lab.shape == (4, 1, 48, 48) and d.shape == (4, 1, 48, 48)
    assert set(lab.unique().tolist()) <= {0.0, 1.0, 2.0}
    agree = ((r[:, 0:1] * 2.0).round() == lab).float().mean()
    assert agree > 0.95
