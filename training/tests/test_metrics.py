"""The Python metrics agree with the definitions (and the Rust metrics' test matrix)."""
import numpy as np
import pytest

from gat_training.metrics import confusion, scores


def test_known_confusion_matrix():
    cm = np.array([[50, 5, 0], [5, 30, 5], [0, 10, 20]])
    s = scores(cm)
    pa, ra, pb, rb = 30 / 45, 30 / 40, 20 / 25, 20 / 30
    assert s["miou"] == pytest.approx((30 / 55 + 20 / 35) / 2)
    assert s["f1"] == pytest.approx((2 * pa * ra / (pa + ra) + 2 * pb * rb / (pb + rb)) / 2)
    assert s["acc"] == pytest.approx((ra + rb) / 2)


def test_absent_classes_left_out():
    cm = np.array([[10, 0, 0, 2], [0, 8, 0, 0], [4, 0, 0, 0], [0, 0, 0, 0]])
    s = scores(cm)
    assert s["miou"] == pytest.approx(0.5) and s["f1"] == pytest.approx(0.5) and s["acc"] == pytest.approx(0.5)


def test_confusion_counts():
    gt = np.array([[0, 1], [2, 2]])
    pred = np.array([[0, 2], [2, 0]])
    cm = confusion(gt, pred, 3)
    assert cm.tolist() == [[1, 0, 0], [0, 0, 1], [1, 0, 1]]
