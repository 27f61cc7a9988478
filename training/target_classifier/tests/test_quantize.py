"""The int8 recipe on the shipped classifier: the first and the depthwise convolutions stay float,
the others are quantised, and the golden crops keep their classes (no rendering: calibrated and
checked on the golden PNGs)."""
import json
from pathlib import Path

import numpy as np
import onnx
from PIL import Image

from target_classifier.model import ort_session
from target_classifier.quantize import _logits, quantize_model

MODEL_DIR = Path(__file__).resolve().parents[3] / "nodes" / "detector" / "models" / "target_classifier"


def test_quantised_model_keeps_the_golden_classes_and_float_depthwise(tmp_path):
    meta = json.loads((MODEL_DIR / "metadata.json").read_text())
    crops = np.stack([np.asarray(Image.open(MODEL_DIR / g["crop"]).convert("RGB")) for g in meta["golden"]])
    out = tmp_path / "q.onnx"
    quantize_model(MODEL_DIR / meta["model"], out, np.repeat(crops, 4, axis=0))
    g = onnx.load(str(out)).graph
    convs = [n for n in g.node if n.op_type == "Conv"]
    # QDQ: a quantised conv reads a DequantizeLinear output as its weight; float ones read the initializer
    producers = {o: n.op_type for n in g.node for o in n.output}
    quantised = [producers.get(n.input[1]) == "DequantizeLinear" for n in convs]
    groups = [next((a.i for a in n.attribute if a.name == "group"), 1) for n in convs]
    assert not quantised[0]
    assert not any(q for q, gr in zip(quantised, groups) if gr > 1)
    assert sum(quantised) >= 30  # the pointwise and full convolutions are int8
    # their weights are uint8 (U8U8): int8 weights saturate in ONNX Runtime's u8s8 kernels on CPUs
    # without VNNI (89.75 % instead of 96.0 % held-out accuracy on an AMD EPYC without it)
    inits = {t.name: t for t in g.initializer}
    dq = {o: n for n in g.node if n.op_type == "DequantizeLinear" for o in n.output}
    weight_types = {inits[dq[n.input[1]].input[0]].data_type for n, q in zip(convs, quantised) if q}
    assert weight_types == {onnx.TensorProto.UINT8}, weight_types
    l8 = _logits(ort_session(out), crops)
    l32 = _logits(ort_session(MODEL_DIR / meta["model"]), crops)
    assert list(l8.argmax(1)) == list(l32.argmax(1)) == [meta["classes"].index(x["class"]) for x in meta["golden"]]
