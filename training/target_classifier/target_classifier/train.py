"""Features of the frozen backbone (cached), then the linear head.

The backbone runs through onnxruntime (an ONNX export of backbone + pooling, cached in DIR): on
these CPUs it is several times faster than eager PyTorch and gives the same features (< 1e-5).
Training crops are also used mirrored (left-right), a second set of features.

Two heads are trained: one on the training variants only, scored on the held-out variants (the
test accuracy figure), and the final one on both splits, which is exported.
"""
from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np
import torch
from torch import nn

from . import CLASSES, TEST_VARIANTS, TRAIN_VARIANTS
from .dataset import load_split
from .model import FEATURE_DIM, TargetClassifier, ort_session, preprocess

log = logging.getLogger(__name__)


class _Embed(nn.Module):
    def __init__(self, m: TargetClassifier):
        super().__init__()
        self.m = m

    def forward(self, x):
        return self.m.embed(x)


def export_embedder(model: TargetClassifier, path: Path) -> Path:
    model.eval()
    x = torch.zeros(2, 3, 224, 224)
    torch.onnx.export(_Embed(model), (x,), str(path), dynamo=True, input_names=["image"],
                      output_names=["features"], dynamic_shapes=({0: torch.export.Dim("batch")},),
                      opset_version=18, external_data=False, verbose=False)
    return path


def ort_features(onnx_path: Path, crops: np.ndarray, flip: bool = False, batch: int = 32,
                 threads: int = 2, progress: bool = True) -> np.ndarray:
    from tqdm import tqdm

    sess = ort_session(onnx_path, threads)
    out = np.zeros((len(crops), FEATURE_DIM), dtype=np.float32)
    for s in tqdm(range(0, len(crops), batch), desc="features" + (" (mirrored)" if flip else ""),
                  unit="batch", disable=not progress):
        c = np.asarray(crops[s:s + batch])
        if flip:
            c = c[:, :, ::-1]
        out[s:s + len(c)] = sess.run(None, {"image": preprocess(c)})[0]
    return out


def cached_features(out: Path, model: TargetClassifier, progress: bool = True) -> dict[str, np.ndarray]:
    """{train, train_flip, test, test_flip, y_train, y_test}, computed once into DIR/features.npz."""
    cache = out / "features.npz"
    if cache.is_file():
        return dict(np.load(cache))
    emb = out / "embed.onnx"
    if not emb.is_file():
        export_embedder(model, emb)
    feats = {}
    for split in ("train", "test"):
        crops, y = load_split(out, split)
        feats[split] = ort_features(emb, crops, progress=progress)
        feats[split + "_flip"] = ort_features(emb, crops, flip=True, progress=progress)
        feats["y_" + split] = y
    np.savez(cache, **feats)
    return feats


def fit_head(x: np.ndarray, y: np.ndarray, n_classes: int, epochs: int = 400, lr: float = 3e-3,
             weight_decay: float = 1e-3, seed: int = 0) -> nn.Linear:
    """Full-batch AdamW on cross-entropy (label smoothing 0.05)."""
    g = torch.Generator().manual_seed(seed)
    head = nn.Linear(x.shape[1], n_classes)
    with torch.no_grad():
        head.weight.normal_(0.0, 0.01, generator=g)
        head.bias.zero_()
    xt, yt = torch.from_numpy(x), torch.from_numpy(y)
    opt = torch.optim.AdamW(head.parameters(), lr=lr, weight_decay=weight_decay)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, epochs)
    loss_fn = nn.CrossEntropyLoss(label_smoothing=0.05)
    for _ in range(epochs):
        opt.zero_grad()
        loss = loss_fn(head(xt), yt)
        loss.backward()
        opt.step()
        sched.step()
    return head


@torch.no_grad()
def evaluate(head: nn.Linear, x: np.ndarray, y: np.ndarray) -> dict:
    p = head(torch.from_numpy(x)).argmax(1).numpy()
    per_class = {}
    confusions: dict[str, dict[str, int]] = {}
    for c, name in enumerate(CLASSES):
        sel = y == c
        if sel.any():
            per_class[name] = float((p[sel] == c).mean())
            wrong = p[sel][p[sel] != c]
            if len(wrong):
                confusions[name] = {CLASSES[k]: int((wrong == k).sum()) for k in np.unique(wrong)}
    return {"accuracy": float((p == y).mean()), "n": int(len(y)), "per_class": per_class,
            "confusions": confusions}


def train(out: Path, progress: bool = True, epochs: int = 400) -> dict:
    torch.manual_seed(0)
    model = TargetClassifier(len(CLASSES))
    f = cached_features(out, model, progress=progress)
    xtr = np.concatenate([f["train"], f["train_flip"]])
    ytr = np.concatenate([f["y_train"], f["y_train"]])
    head = fit_head(xtr, ytr, len(CLASSES), epochs=epochs)
    report = {
        "train_variants": list(TRAIN_VARIANTS), "test_variants": list(TEST_VARIANTS),
        "train": evaluate(head, f["train"], f["y_train"]),
        "held_out_variants": evaluate(head, f["test"], f["y_test"]),
    }
    # final head: every variant
    xall = np.concatenate([xtr, f["test"], f["test_flip"]])
    yall = np.concatenate([ytr, f["y_test"], f["y_test"]])
    final = fit_head(xall, yall, len(CLASSES), epochs=epochs)
    report["final_head_on_all"] = evaluate(final, np.concatenate([f["train"], f["test"]]),
                                           np.concatenate([f["y_train"], f["y_test"]]))["accuracy"]
    torch.save({"classes": list(CLASSES), "head": final.state_dict(),
                "held_out_head": head.state_dict()}, out / "head.pt")
    (out / "train_report.json").write_text(json.dumps(report, indent=1) + "\n")
    log.info("held-out variants %s: accuracy %.3f (n=%d)", TEST_VARIANTS,
             report["held_out_variants"]["accuracy"], report["held_out_variants"]["n"])
    return report


def load_trained(out: Path, which: str = "head") -> TargetClassifier:
    ck = torch.load(out / "head.pt", map_location="cpu", weights_only=True)
    if list(ck["classes"]) != list(CLASSES):
        raise ValueError(f"{out / 'head.pt'}: classes {ck['classes']} differ from the library's {list(CLASSES)}")
    model = TargetClassifier(len(CLASSES))
    model.head.load_state_dict(ck[which])
    return model.eval()
