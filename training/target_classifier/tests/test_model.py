import json
from pathlib import Path

import numpy as np
import torch

from target_classifier import CLASSES, REPO
from target_classifier.model import FEATURE_DIM, TargetClassifier, preprocess

MODEL_DIR = REPO / "nodes" / "detector" / "models" / "target_classifier"


def test_preprocess_layout_and_values():
    x = np.zeros((2, 4, 5, 3), np.uint8)
    x[..., 0] = 255
    t = preprocess(x)
    assert t.shape == (2, 3, 4, 5) and t.dtype == np.float32
    assert np.allclose(t[:, 0], (1.0 - 0.485) / 0.229)
    assert np.allclose(t[:, 1], (0.0 - 0.456) / 0.224)


def test_model_shapes():
    torch.set_num_threads(2)
    m = TargetClassifier(len(CLASSES)).eval()
    with torch.no_grad():
        x = torch.zeros(2, 3, 224, 224)
        assert m.embed(x).shape == (2, FEATURE_DIM)
        assert m(x).shape == (2, len(CLASSES))
    assert not any(p.requires_grad for p in m.features.parameters())


def test_export_parity(tmp_path: Path):
    """A fresh backbone + random head exported to ONNX gives PyTorch's logits in onnxruntime."""
    from target_classifier.export import export_onnx, ort_logits

    torch.manual_seed(0)
    m = TargetClassifier(len(CLASSES)).eval()
    p = tmp_path / "m.onnx"
    export_onnx(m, p)
    x = preprocess(np.random.default_rng(0).integers(0, 256, (3, 224, 224, 3), dtype=np.uint8))
    with torch.no_grad():
        ref = m(torch.from_numpy(x)).numpy()
    assert np.abs(ort_logits(p, x) - ref).max() < 1e-4


def test_shipped_model_reproduces_its_golden_pairs():
    # the shipped model is committed: missing, this fails rather than passing unrun
    from PIL import Image

    from target_classifier.export import ort_logits

    meta = json.loads((MODEL_DIR / "metadata.json").read_text())
    assert meta["classes"] == list(CLASSES)
    assert meta["input"]["shape"][1:] == [3, 224, 224]
    crops = np.stack([np.asarray(Image.open(MODEL_DIR / g["crop"]).convert("RGB")) for g in meta["golden"]])
    got = ort_logits(MODEL_DIR / meta["model"], preprocess(crops))
    want = np.array([g["logits"] for g in meta["golden"]], np.float32)
    assert np.abs(got - want).max() < 1e-4
    assert [CLASSES[k] for k in got.argmax(1)] == [g["class"] for g in meta["golden"]]
    assert (MODEL_DIR / meta["model"]).stat().st_size < 10e6
