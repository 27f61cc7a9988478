"""The shipped GAT per crop in three runtimes, in one run, on the same crops: ort from Rust as the
cell runs it (``gat_eval``: batch 8, 2 threads), onnxruntime from Python (fp32 and int8) and
PyTorch eager on the CPU (fp32), each with its mIoU on those crops.

The checkpoint of the shipped model is not kept, so PyTorch runs the exported graph's own weights
loaded back into the GAT module (``torch_from_onnx``: LoRA merged, the injector stem's batch norms,
which the export folded into their convolutions, as identities; the linear layers from their
MatMul initialisers); its scores match onnxruntime's to ~1e-5, which the run checks.
"""
from __future__ import annotations

import json
import logging
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from .datagen.dataset import read_index
from .export import _WithDepth, decode_np
from .metrics import confusion, scores
from .quantize import load_inputs

log = logging.getLogger("gat_training.runtimes")

BATCH = 8
THREADS = 2


def torch_from_onnx(model_dir: str | Path):
    """The float graph of ``model_dir`` as a PyTorch module (rgb, depth) -> scores, and the metadata."""
    import onnx
    import torch
    from onnx import numpy_helper
    from torch import nn

    from .model.gat import GAT, ModelConfig
    from .model.lora import merge_lora

    model_dir = Path(model_dir)
    meta = json.loads((model_dir / "metadata.json").read_text())
    cfg = dict(meta["model"])
    cfg.pop("lora_merged_layers", None)
    cfg["pretrained"] = False
    m = GAT(ModelConfig.from_dict(cfg)).eval()
    merge_lora(m)
    graph = onnx.load(str(model_dir / meta["files"]["with_depth"]["file"])).graph
    init = {i.name: torch.from_numpy(numpy_helper.to_array(i).copy()) for i in graph.initializer}
    # a linear layer exports as MatMul(x, W^T) and Add(bias): each W^T is found from its bias's Add
    producer = {o: n for n in graph.node for o in n.output}
    for n in graph.node:
        if n.op_type != "Add":
            continue
        for a, b in ((n.input[0], n.input[1]), (n.input[1], n.input[0])):
            if a.startswith("model.") and a.endswith(".bias") and producer.get(b) is not None \
                    and producer[b].op_type == "MatMul":
                w = [i for i in producer[b].input if i in init]
                if w:
                    init[a[:-len(".bias")] + ".weight"] = init[w[0]].T
    stem = m.dfi.stem
    for i, layer in enumerate(stem):
        if isinstance(layer, nn.BatchNorm2d):
            c = stem[i - 1]
            stem[i - 1] = nn.Conv2d(c.in_channels, c.out_channels, c.kernel_size, c.stride, c.padding,
                                    c.dilation, c.groups, bias=True)
            stem[i] = nn.Identity()
    sd = m.state_dict()
    for k in sd:
        if "model." + k in init:
            sd[k] = init["model." + k].reshape(sd[k].shape)
    sd["embeddings"] = init["unsqueeze_1"][:, :, 0, 0]  # the cosine head's unit embeddings
    # parameters the graph does not name: unused by it, or shared with an equal one under another
    # name (the exporter keeps one copy of equal constants); `compare` checks the scores anyway
    missing = [k for k in sd if "model." + k not in init and k != "embeddings"]
    if missing:
        log.info("%d parameters not named in the graph (kept as built): %s", len(missing), missing[:4])
    m.load_state_dict(sd)
    return _WithDepth(m).eval(), meta


def _labels(crops_dir: Path, count: int) -> np.ndarray:
    samples = read_index(crops_dir)["samples"][:count]
    from PIL import Image

    return np.stack([np.asarray(Image.open(crops_dir / "label" / f"{s['id']}.png")) for s in samples])


def _miou(labels: np.ndarray, pred: np.ndarray, n: int) -> float:
    return float(scores(confusion(labels.reshape(-1), pred.reshape(-1), n))["miou"])


def compare(model_dir: str | Path, crops_dir: str | Path, gat_eval: str | Path, count: int = 96,
            rounds: int = 3, out_json: str | Path | None = None) -> dict:
    """Times every runtime on the first ``count`` crops of ``crops_dir``, in ``rounds`` interleaved
    rounds (each runtime once per round, so that the machine's drift meets them alike)."""
    import onnxruntime as ort
    import torch
    from tqdm import tqdm

    model_dir, crops_dir = Path(model_dir), Path(crops_dir)
    rgb, depth = load_inputs(crops_dir, count)
    count = len(rgb)
    labels = _labels(crops_dir, count)
    module, meta = torch_from_onnx(model_dir)
    tau, bg, n = meta["tau"], meta["background_channel"], len(meta["classes"]) + 1
    torch.set_num_threads(THREADS)

    def batches():
        return [(rgb[i:i + BATCH], depth[i:i + BATCH]) for i in range(0, count, BATCH)]

    def torch_run():
        with torch.no_grad():
            return np.concatenate([module(torch.from_numpy(x), torch.from_numpy(d)).numpy() for x, d in batches()])

    def ort_runner(key):
        so = ort.SessionOptions()
        so.intra_op_num_threads, so.inter_op_num_threads = THREADS, 1
        s = ort.InferenceSession(str(model_dir / meta["files"][key]["file"]), so, providers=["CPUExecutionProvider"])
        return lambda: np.concatenate([s.run(["scores"], {"rgb": x, "depth": d})[0] for x, d in batches()])

    def rust_runner(precision):
        def run():
            with tempfile.TemporaryDirectory() as tmp:
                out = Path(tmp) / "eval.json"
                subprocess.run([str(gat_eval), "--model", str(model_dir), "--data", str(crops_dir), "--limit",
                                str(count), "--precision", precision, "--threads", str(THREADS), "--batch",
                                str(BATCH), "--json", str(out)], check=True, capture_output=True)
                return json.loads(out.read_text())
        return run

    python_rows = {"PyTorch eager, fp32": torch_run, "onnxruntime (Python), fp32": ort_runner("with_depth"),
                   "onnxruntime (Python), int8": ort_runner("with_depth_int8")}
    rust_rows = {"ort (Rust, gat_eval), fp32": rust_runner("fp32"), "ort (Rust, gat_eval), int8": rust_runner("int8")}
    times: dict[str, list[float]] = {k: [] for k in [*python_rows, *rust_rows]}
    miou: dict[str, float] = {}
    outputs = {}
    for name, run in python_rows.items():  # a first call each, untimed (allocations, plans)
        outputs[name] = run()
        miou[name] = _miou(labels, decode_np(outputs[name], tau, bg), n)
    parity = float(np.abs(outputs["PyTorch eager, fp32"] - outputs["onnxruntime (Python), fp32"]).max())
    if parity > 1e-3:
        raise RuntimeError(f"PyTorch and onnxruntime differ by {parity}: the weights did not load right")
    for _ in tqdm(range(rounds), desc="runtimes", unit="round"):
        for name, run in python_rows.items():
            t = time.perf_counter()
            run()
            times[name].append((time.perf_counter() - t) * 1000 / count)
        for name, run in rust_rows.items():
            report = run()  # gat_eval times its inference calls alone, not its start-up
            times[name].append(report["ms_per_crop"])
            miou[name] = report["miou"]
    eager = float(np.median(times["PyTorch eager, fp32"]))
    rows = [{"runtime": k, "ms_per_crop_median": float(np.median(v)), "ms_per_crop_rounds": v,
             "vs_pytorch_eager": float(np.median(v)) / eager, "miou": miou[k]} for k, v in times.items()]
    result = {"model_dir": str(model_dir), "crops": str(crops_dir), "count": count, "batch": BATCH,
              "threads": THREADS, "rounds": rounds, "torch_onnx_max_abs_diff": parity, "rows": rows}
    for r in rows:
        log.info("%-28s %6.2f ms per crop  x%.2f of PyTorch eager  mIoU %.2f", r["runtime"],
                 r["ms_per_crop_median"], r["vs_pytorch_eager"], 100 * r["miou"])
    if out_json:
        Path(out_json).write_text(json.dumps(result, indent=2) + "\n")
    return result
