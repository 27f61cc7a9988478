"""Static int8 quantisation (QDQ) of an exported GAT model folder, for the CPU.

``quantize_model_dir`` adds ``<file>_int8.onnx`` beside each float file of a model folder
(``with_depth_int8``, ``no_depth_int8`` in ``metadata.json``'s files), records how each was made and
how far it is from the float graph on the golden crops, sets ``precision`` (the one the cell loads
unless its ``precision`` parameter says otherwise) and rewrites the golden outputs for every file.

The recipe (training/README.md, "int8"): the convolutions, their clips and the adds in int8; the
depth injector's attention and the embedder's MLP (``FLOAT_MODULES``) stay float, where the
quantise/dequantise pairs around small matmuls and layer norms cost more than int8 saved. Weights
int8 per output channel with 7 bits
(``reduce_range``: an AVX2 CPU without VNNI multiplies uint8 x int8 pairs into int16 and saturates
at 8 bits, which cost the detector's classifier 7 points there), activations uint8 with ranges
from the 99.999th percentile of their values over crops of the training-domain validation split
(MinMax ranges, stretched by rare outliers, cost the mug's handle). Never calibrate on AED-sim.
"""
from __future__ import annotations

import hashlib
import json
import logging
import shutil
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

from .datagen.dataset import read_index
from .export import decode_np, preprocess_rgb, write_golden

log = logging.getLogger("gat_training.quantize")

PRECISIONS = ("fp32", "int8")
QUANTIZED_OPS = ("Conv", "Clip", "Add")
# parameters of these modules (the exported graph's initializer names) mark the nodes kept float
FLOAT_MODULES = ("model.dfi.attn", "model.embedder")


def float_nodes(path: Path) -> list[str]:
    """Nodes of a quantised op type that belong to a FLOAT_MODULES module (they read its parameters)."""
    import onnx

    graph = onnx.load(str(path)).graph
    return [n.name for n in graph.node
            if n.op_type in QUANTIZED_OPS and any(i.startswith(FLOAT_MODULES) for i in n.input)]


def load_inputs(crops_dir: str | Path, count: int) -> tuple[np.ndarray, np.ndarray]:
    """The first ``count`` crops of a crop folder as model inputs: rgb (N,3,H,W) normalised as the
    node does, depth (N,1,H,W) metres."""
    crops_dir = Path(crops_dir)
    samples = read_index(crops_dir)["samples"][:count]
    if not samples:
        raise ValueError(f"{crops_dir}: no crops to calibrate on")
    rgb = np.stack([np.asarray(Image.open(crops_dir / "rgb" / f"{s['id']}.png").convert("RGB")) for s in samples])
    depth_mm = np.stack([np.asarray(Image.open(crops_dir / "depth" / f"{s['id']}.png")).astype(np.float32)
                         for s in samples])
    return preprocess_rgb(rgb), np.ascontiguousarray((depth_mm / np.float32(1000.0))[:, None])


class _Batches:
    """onnxruntime's CalibrationDataReader protocol over fixed batches."""

    def __init__(self, feeds: list[dict]):
        self._it = iter(feeds)

    def get_next(self):
        return next(self._it, None)


def _feeds(inputs: list[str], rgb: np.ndarray, depth: np.ndarray, batch: int) -> list[dict]:
    out = []
    for i in range(0, len(rgb), batch):
        f = {"rgb": rgb[i:i + batch]}
        if "depth" in inputs:
            f["depth"] = depth[i:i + batch]
        out.append(f)
    return out


def quantize_file(src: Path, dst: Path, inputs: list[str], rgb: np.ndarray, depth: np.ndarray,
                  batch: int = 8) -> str:
    """Quantises ``src`` into ``dst``; returns how the activation ranges were calibrated (the
    percentile, or MinMax where onnxruntime's histogram cannot take a tensor: one that is constant
    on every calibration crop)."""
    from onnxruntime.quantization import CalibrationDataReader, CalibrationMethod, QuantFormat, QuantType, quantize_static
    from onnxruntime.quantization.shape_inference import quant_pre_process

    class Reader(_Batches, CalibrationDataReader):
        pass

    with tempfile.TemporaryDirectory() as tmp:
        pre = Path(tmp) / "pre.onnx"
        quant_pre_process(str(src), str(pre), skip_symbolic_shape=True)
        for method, said in ((CalibrationMethod.Percentile, "uint8, ranges from the 99.999th percentile (Percentile)"),
                             (CalibrationMethod.MinMax, "uint8, MinMax (the percentile's histogram failed)")):
            try:
                quantize_static(str(pre), str(dst), Reader(_feeds(inputs, rgb, depth, batch)),
                                quant_format=QuantFormat.QDQ, per_channel=True, reduce_range=True,
                                op_types_to_quantize=list(QUANTIZED_OPS), nodes_to_exclude=float_nodes(src),
                                activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8,
                                calibrate_method=method)
                return said
            except ValueError as e:
                if method != CalibrationMethod.Percentile:
                    raise
                log.warning("%s: percentile calibration failed (%s); MinMax ranges instead", src, e)
    raise AssertionError("unreachable")


def _agreement(model_dir: Path, f32: dict, f8: dict, rgb: np.ndarray, depth: np.ndarray, tau: float,
               bg: bool) -> dict:
    """How far the int8 graph is from the float one on these inputs: scores and decoded labels."""
    import onnxruntime as ort

    feeds = _feeds(f32["inputs"], rgb, depth, len(rgb))[0]
    a = ort.InferenceSession(str(model_dir / f32["file"]), providers=["CPUExecutionProvider"]).run(["scores"], feeds)[0]
    b = ort.InferenceSession(str(model_dir / f8["file"]), providers=["CPUExecutionProvider"]).run(["scores"], feeds)[0]
    same = float((decode_np(a, tau, bg) == decode_np(b, tau, bg)).mean())
    return {"max_abs_diff": float(np.abs(a - b).max()), "mean_abs_diff": float(np.abs(a - b).mean()),
            "labels_agree": same, "crops": int(len(rgb))}


def quantize_model_dir(model_dir: str | Path, calib_dir: str | Path, count: int = 128,
                       precision: str = "int8") -> dict:
    """Quantise every float file of ``model_dir`` on the first ``count`` crops of ``calib_dir``;
    ``precision`` becomes the folder's default. Returns the new metadata."""
    if precision not in PRECISIONS:
        raise ValueError(f"precision {precision!r}: one of {PRECISIONS}")
    model_dir = Path(model_dir)
    meta_path = model_dir / "metadata.json"
    meta = json.loads(meta_path.read_text())
    rgb, depth = load_inputs(calib_dir, count)
    size = meta["input_size"]
    if list(rgb.shape[2:]) != list(size):
        raise ValueError(f"{calib_dir}: crops are {list(rgb.shape[2:])}, the model takes {size}")
    floats = {k: f for k, f in meta["files"].items() if f.get("precision", "fp32") == "fp32"}
    calib = read_index(calib_dir)
    golden_dir = model_dir / "golden"
    with tempfile.TemporaryDirectory() as tmp:
        shutil.copytree(golden_dir, Path(tmp) / "golden")
        g_rgb, g_depth = load_inputs(Path(tmp) / "golden", len(read_index(golden_dir)["samples"]))
        files = {}
        for key, f in floats.items():
            f = {**f, "precision": "fp32"}
            files[key] = f
            stem = Path(f["file"]).stem
            f8 = {"file": f"{stem}_int8.onnx", "inputs": f["inputs"], "precision": "int8"}
            dst = model_dir / f8["file"]
            activations = quantize_file(model_dir / f["file"], dst, f["inputs"], rgb, depth)
            f8["sha256"] = hashlib.sha256(dst.read_bytes()).hexdigest()
            f8["quantization"] = {
                "format": "QDQ (onnxruntime.quantization.quantize_static)",
                "ops": list(QUANTIZED_OPS),
                "float": list(FLOAT_MODULES),
                "weights": "int8, per output channel, 7 bits (reduce_range)",
                "activations": activations,
                "calibration": {"crops": count, "domain": calib.get("generator", {}).get("domain"),
                                "seed": calib.get("generator", {}).get("seed")},
                "vs_fp32_on_golden": _agreement(model_dir, f, f8, g_rgb, g_depth, meta["tau"],
                                                meta["background_channel"]),
            }
            files[f"{key}_int8"] = f8
            log.info("%s: %.1f MB (float %.1f MB); on the golden crops %s", dst, dst.stat().st_size / 1e6,
                     (model_dir / f["file"]).stat().st_size / 1e6, f8["quantization"]["vs_fp32_on_golden"])
        meta["files"] = files
        meta["precision"] = precision
        meta["golden"] = write_golden(model_dir, Path(tmp) / "golden", files, meta["tau"],
                                      meta["background_channel"], len(g_rgb))
    meta_path.write_text(json.dumps(meta, indent=2) + "\n")
    log.info("wrote %s (precision %s)", meta_path, precision)
    return meta
