"""Segmentation metrics as the paper's release computes them (shared/notes/reference.md), the same
definitions as the Rust ``gat_segmenter::metrics`` (which gives the reported numbers):

one confusion matrix over all test pixels, rows = ground truth, columns = prediction, class 0 =
background; over the affordance classes that occur in the ground truth (background excluded):
- IoU_k = TP / (TP + FP + FN); mIoU = mean IoU_k
- F1_k = 2 P R / (P + R) with P = TP / (TP + FP) (0 when nothing is predicted), R = TP / (TP + FN);
  F1 = mean F1_k (0 where P + R = 0)
- Acc = mean R_k (per-class accuracy)
"""
from __future__ import annotations

import numpy as np


def confusion(gt: np.ndarray, pred: np.ndarray, n: int) -> np.ndarray:
    gt = gt.astype(np.int64).ravel()
    pred = pred.astype(np.int64).ravel()
    ok = (gt >= 0) & (gt < n)
    return np.bincount(n * gt[ok] + pred[ok], minlength=n * n).reshape(n, n)


def scores(cm: np.ndarray) -> dict:
    cm = cm.astype(np.float64)
    tp = np.diag(cm)
    gt = cm.sum(axis=1)
    pr = cm.sum(axis=0)
    per = []
    for k in range(1, cm.shape[0]):
        iou = tp[k] / (gt[k] + pr[k] - tp[k]) if gt[k] + pr[k] - tp[k] > 0 else float("nan")
        p = tp[k] / pr[k] if pr[k] > 0 else 0.0
        r = tp[k] / gt[k] if gt[k] > 0 else float("nan")
        f1 = (2 * p * r / (p + r) if p + r > 0 else 0.0) if gt[k] > 0 else float("nan")
        per.append({"iou": iou, "f1": f1, "acc": r, "precision": p, "occurs": bool(gt[k] > 0)})
    occ = [c for c in per if c["occurs"]]
    def mean(key):
        return float(np.mean([c[key] for c in occ])) if occ else float("nan")

    return {"miou": mean("iou"), "f1": mean("f1"), "acc": mean("acc"), "per_class": per}
