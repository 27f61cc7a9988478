"""INT8 version of the exported classifier, for the detector's latency (the classifier was ~80 % of a
detection: 5 crops through MobileNetV2 at 224).

ONNX Runtime static quantisation (QDQ; weights uint8 per output channel, activations uint8) of every
convolution but the first and the depthwise ones (cheap, and where MobileNetV2 loses most in int8),
calibrated on freshly rendered crops of the training variants. Weights are uint8 (U8U8), not
int8: ONNX Runtime's u8s8 kernels on x86 CPUs with AVX2 but no VNNI saturate 16-bit sums
(vpmaddubsw). Then fp32 and int8 are both scored on fresh renders of variant 2, and the int8 file
is added to the model directory with its own golden logits (the fp32 goldens stay: `model` is
still the fp32 file). The exported head was trained on every variant, so that score compares the
two precisions; it is not a held-out accuracy (that is `held_out_variants`, from a head trained
on variants 0-1 only). Figures: the package README.

    metadata.json  "int8": {"model": "target_classifier_int8.onnx", "golden": [...],
                            "golden_tolerance": ..., "accuracy": {...}, "calibration": {...}}

    python -m target_classifier quantize --out WORK [--dest nodes/detector/models/target_classifier]
"""
from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from . import CLASSES
from .model import ort_session, preprocess

log = logging.getLogger(__name__)
INT8_FILE = "target_classifier_int8.onnx"
QUANTISATION = ("onnxruntime quantize_static, QDQ, uint8 weights per channel (U8U8: no u8s8 saturation on "
                "CPUs without VNNI), uint8 activations; the first and the depthwise convolutions stay fp32")
GOLDEN_NOTE = ("U8U8 integer sums do not saturate on CPUs with or without VNNI; the tolerance allows for "
               "differences between CPU kernels")


def _logits(sess, crops: np.ndarray, batch: int = 16) -> np.ndarray:
    out = [sess.run(["logits"], {"image": preprocess(crops[s:s + batch])})[0] for s in range(0, len(crops), batch)]
    return np.concatenate(out)


def quantize_model(fp32: Path, int8: Path, calib_crops: np.ndarray) -> None:
    from onnxruntime.quantization import CalibrationDataReader, QuantFormat, QuantType, quantize_static
    from onnxruntime.quantization.shape_inference import quant_pre_process

    class Reader(CalibrationDataReader):
        def __init__(self):
            self.i = 0

        def get_next(self):
            if self.i >= len(calib_crops):
                return None
            x = preprocess(calib_crops[self.i:self.i + 8])
            self.i += 8
            return {"image": x}

    import onnx

    pre = int8.with_suffix(".pre.onnx")
    quant_pre_process(str(fp32), str(pre))
    convs = [n for n in onnx.load(str(pre)).graph.node if n.op_type == "Conv"]
    group = {n.name: next((a.i for a in n.attribute if a.name == "group"), 1) for n in convs}
    keep_fp32 = [convs[0].name] + [n.name for n in convs[1:] if group[n.name] > 1]
    try:
        quantize_static(str(pre), str(int8), Reader(), quant_format=QuantFormat.QDQ, per_channel=True,
                        activation_type=QuantType.QUInt8, weight_type=QuantType.QUInt8,
                        nodes_to_exclude=keep_fp32)
    finally:
        pre.unlink(missing_ok=True)


def quantize(work: Path, model_dir: Path, calib_per_class: int = 6, test_per_class: int = 20, seed: int = 11,
             progress: bool = True) -> dict:
    from .datagen import generate_split
    from .dataset import load_split

    calib_dir = generate_split(work, "train", calib_per_class, seed, progress, name="quant_calib")
    test_dir = generate_split(work, "test", test_per_class, seed + 1, progress, name="quant_test")
    calib, _ = load_split(work, calib_dir.name)
    test, y = load_split(work, test_dir.name)
    meta_path = model_dir / "metadata.json"
    meta = json.loads(meta_path.read_text())
    fp32 = model_dir / meta["model"]
    int8 = model_dir / INT8_FILE
    quantize_model(fp32, int8, np.asarray(calib))
    s32, s8 = ort_session(fp32, 1), ort_session(int8, 1)
    l32, l8 = _logits(s32, np.asarray(test)), _logits(s8, np.asarray(test))
    p32, p8 = l32.argmax(1), l8.argmax(1)
    acc = {
        "n": int(len(y)),
        "variants": ("variant 2, fresh renders (seed %d) of a variant the exported head was trained "
                     "on: fp32 against int8, not a held-out accuracy (that is held_out_variants)") % (seed + 1),
        "fp32": float((p32 == y).mean()),
        "int8": float((p8 == y).mean()),
        "argmax_agreement": float((p32 == p8).mean()),
        "max_abs_logit_diff": float(np.abs(l32 - l8).max()),
    }
    golden = []
    from PIL import Image

    for g in meta.get("golden", []):
        crop = np.asarray(Image.open(model_dir / g["crop"]).convert("RGB"))[None]
        golden.append({"crop": g["crop"], "class": g["class"], "logits": [float(v) for v in _logits(s8, crop)[0]]})
    meta["int8"] = {
        "model": INT8_FILE,
        "quantisation": QUANTISATION,
        "calibration": {"crops": int(len(calib)), "variants": "training variants (0, 1)", "seed": seed},
        "accuracy": acc,
        "golden": golden,
        "golden_tolerance": 0.05,
        "golden_tolerance_note": GOLDEN_NOTE,
    }
    meta_path.write_text(json.dumps(meta, indent=1) + "\n")
    log.info("wrote %s (%.1f MB): accuracy fp32 %.4f, int8 %.4f, agreement %.4f on %d crops", int8,
             int8.stat().st_size / 1e6, acc["fp32"], acc["int8"], acc["argmax_agreement"], acc["n"])
    per_class = {c: {"n": int((y == k).sum()), "fp32": float((p32[y == k] == k).mean()) if (y == k).any() else None,
                     "int8": float((p8[y == k] == k).mean()) if (y == k).any() else None}
                 for k, c in enumerate(CLASSES)}
    return {**acc, "per_class": per_class}
