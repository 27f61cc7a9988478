"""ONNX export: parity with PyTorch through onnxruntime, metadata, golden files, the no-depth graph."""
import json

import numpy as np
import onnxruntime as ort
import torch
from PIL import Image

from gat_training.datagen.dataset import SCHEMA
from gat_training.export import decode_np, export_model_dir, preprocess_rgb
from gat_training.model.gat import GAT, ModelConfig
from gat_training.train import save_checkpoint


def _fake_crops(folder, n=2):
    rng = np.random.default_rng(0)
    for sub in ("rgb", "depth", "label"):
        (folder / sub).mkdir(parents=True)
    samples = []
    for i in range(n):
        sid = f"{i:06d}"
        Image.fromarray(rng.integers(0, 255, (224, 224, 3), dtype=np.uint8)).save(folder / "rgb" / f"{sid}.png")
        Image.fromarray(rng.integers(500, 900, (224, 224)).astype(np.uint16)).save(folder / "depth" / f"{sid}.png")
        Image.fromarray(rng.integers(0, 9, (224, 224)).astype(np.uint8)).save(folder / "label" / f"{sid}.png")
        samples.append({"id": sid, "tool": "knife"})
    from gat_training import AFFORDANCES
    (folder / "index.json").write_text(json.dumps({"schema": SCHEMA, "classes": list(AFFORDANCES),
                                                   "generator": {"domain": "test"}, "samples": samples}))


def test_export_parity_metadata_and_golden(tmp_path):
    m = GAT(ModelConfig(pretrained=False))
    with torch.no_grad():  # move the zero-initialised parts so the test sees them
        for n, p in m.named_parameters():
            if n.endswith("lora_b.weight") or n.endswith("beta"):
                p.normal_(std=0.05)
    ck = tmp_path / "model.pt"
    save_checkpoint(ck, m, {}, {"iter": 0})
    crops = tmp_path / "crops"
    _fake_crops(crops)
    out = export_model_dir(ck, tmp_path / "model", golden_dir=crops)
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["schema"] == "affgrasp-gat-model/1"
    assert meta["classes"][0] == "grasp" and len(meta["classes"]) == 8
    assert meta["input_size"] == [224, 224] and meta["tau"] == 0.7
    assert meta["files"]["with_depth"]["inputs"] == ["rgb", "depth"]
    assert meta["files"]["no_depth"]["inputs"] == ["rgb"]
    for f in meta["files"].values():
        assert f["parity_max_abs_diff"] < 1e-4

    # independent parity check on the golden crops, batch of 2 (dynamic batch axis)
    m.eval()
    rgb = np.stack([np.asarray(Image.open(crops / "rgb" / f"{i:06d}.png")) for i in range(2)])
    depth = np.stack([np.asarray(Image.open(crops / "depth" / f"{i:06d}.png")).astype(np.float32) / 1000.0
                      for i in range(2)])[:, None]
    x = preprocess_rgb(rgb)
    with torch.no_grad():
        ref = m(torch.from_numpy(x), torch.from_numpy(depth)).numpy()
        ref_nd = m(torch.from_numpy(x), None, use_dfi=False).numpy()
    got = ort.InferenceSession(str(out / "model.onnx")).run(["scores"], {"rgb": x, "depth": depth})[0]
    got_nd = ort.InferenceSession(str(out / "model_no_depth.onnx")).run(["scores"], {"rgb": x})[0]
    assert np.abs(got - ref).max() < 1e-4
    assert np.abs(got_nd - ref_nd).max() < 1e-4
    assert np.abs(got - got_nd).max() > 1e-3  # the injector matters once beta != 0

    g = meta["golden"]["outputs"]["with_depth"]
    stored = np.frombuffer((out / "golden" / g["scores"]).read_bytes(), dtype="<f4").reshape(g["shape"])
    assert np.abs(stored - got[:, :, ::4, ::4]).max() < 1e-6
    lab = np.asarray(Image.open(out / "golden" / g["labels"][0]))
    assert np.array_equal(lab, decode_np(got, 0.7, False)[0])
    assert (out / "golden" / "index.json").exists() and (out / "golden" / "label" / "000000.png").exists()


def test_export_at_another_input_size_with_a_chosen_tau_and_skip(tmp_path):
    """The stem skip exports; --input-size resizes the goldens to the graph's size; --tau decodes."""
    m = GAT(ModelConfig(pretrained=False, skip=True))
    with torch.no_grad():
        m.skip.out.weight.normal_(std=0.05)
    ck = tmp_path / "model.pt"
    save_checkpoint(ck, m, {}, {"iter": 0})
    crops = tmp_path / "crops"
    _fake_crops(crops)
    out = export_model_dir(ck, tmp_path / "model", golden_dir=crops, input_size=160, tau=0.55,
                           extra_metadata={"tau_selection": {"tau": 0.55, "data": "val"}})
    meta = json.loads((out / "metadata.json").read_text())
    assert meta["input_size"] == [160, 160] and meta["tau"] == 0.55 and meta["model"]["skip"] is True
    assert meta["tau_selection"]["tau"] == 0.55
    assert json.loads((out / "golden" / "index.json").read_text())["image_size"] == [160, 160]
    rgb = np.asarray(Image.open(out / "golden" / "rgb" / "000000.png"))
    assert rgb.shape == (160, 160, 3)
    s = ort.InferenceSession(str(out / "model.onnx"))
    assert s.get_inputs()[0].shape[2:] == [160, 160]
    d = np.asarray(Image.open(out / "golden" / "depth" / "000000.png")).astype(np.float32)[None, None] / 1000.0
    got = s.run(["scores"], {"rgb": preprocess_rgb(rgb[None]), "depth": d})[0]
    lab = np.asarray(Image.open(out / "golden" / meta["golden"]["outputs"]["with_depth"]["labels"][0]))
    assert np.array_equal(lab, decode_np(got, 0.55, False)[0])


def test_quantize_adds_int8_files_metadata_and_goldens(tmp_path):
    """`quantize` adds a QDQ int8 graph beside each float one, near it, and makes int8 the default."""
    import hashlib

    import onnx
    import pytest

    from gat_training.quantize import quantize_model_dir

    m = GAT(ModelConfig(pretrained=False))
    with torch.no_grad():  # no branch left constant: a constant tensor has no range to calibrate
        for p in m.parameters():
            p.add_(torch.randn_like(p) * 0.02)
    ck = tmp_path / "model.pt"
    save_checkpoint(ck, m, {}, {"iter": 0})
    crops = tmp_path / "crops"
    _fake_crops(crops, n=4)
    out = export_model_dir(ck, tmp_path / "model", golden_dir=crops)
    float_sha = {k: f["sha256"] for k, f in json.loads((out / "metadata.json").read_text())["files"].items()}
    meta = quantize_model_dir(out, crops, count=4)
    assert meta == json.loads((out / "metadata.json").read_text())
    assert meta["precision"] == "int8"
    assert set(meta["files"]) == {"with_depth", "no_depth", "with_depth_int8", "no_depth_int8"}
    for key in ("with_depth", "no_depth"):
        f32, f8 = meta["files"][key], meta["files"][f"{key}_int8"]
        assert f32["precision"] == "fp32" and f32["sha256"] == float_sha[key]
        assert f8["precision"] == "int8" and f8["inputs"] == f32["inputs"]
        path = out / f8["file"]
        assert f8["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
        ops = {n.op_type for n in onnx.load(str(path)).graph.node}
        assert {"QuantizeLinear", "DequantizeLinear"} <= ops
        assert path.stat().st_size < 0.8 * (out / f32["file"]).stat().st_size
        q = f8["quantization"]
        assert q["calibration"]["crops"] == 4 and q["calibration"]["domain"] == "test"
        assert q["vs_fp32_on_golden"]["mean_abs_diff"] < 0.05
        g = meta["golden"]["outputs"][f"{key}_int8"]
        assert (out / "golden" / g["scores"]).exists()
    # rerunning is idempotent: the float files stay the source
    again = quantize_model_dir(out, crops, count=4)
    assert set(again["files"]) == set(meta["files"])
    with pytest.raises(ValueError, match="precision"):
        quantize_model_dir(out, crops, precision="int4")


def test_the_exported_graph_loads_back_into_pytorch(tmp_path):
    """`runtimes` runs PyTorch eager on the exported graph's own weights: they must give the scores."""
    from gat_training.runtimes import torch_from_onnx

    m = GAT(ModelConfig(pretrained=False, dfi_locality=False))
    with torch.no_grad():  # every parameter its own value, as in a trained model
        for p in m.parameters():
            p.add_(torch.randn_like(p) * 0.02)
    ck = tmp_path / "model.pt"
    save_checkpoint(ck, m, {}, {"iter": 0})
    crops = tmp_path / "crops"
    _fake_crops(crops)
    out = export_model_dir(ck, tmp_path / "model", golden_dir=crops)
    back, meta = torch_from_onnx(out)
    rgb = torch.randn(2, 3, 224, 224)
    depth = torch.rand(2, 1, 224, 224) * 0.3 + 0.6
    m.eval()
    with torch.no_grad():
        want = m.probabilities(m(rgb, depth, use_dfi=True))
        got = back(rgb, depth)
    assert meta["name"] == "model"
    assert (got - want).abs().max() < 1e-4


def test_quantize_falls_back_to_minmax_where_a_tensor_is_constant(tmp_path):
    """A fresh GAT's zero-initialised branches give constant tensors, which onnxruntime's percentile
    histogram refuses: the quantiser then takes MinMax ranges and says so."""
    from gat_training.quantize import quantize_model_dir

    ck = tmp_path / "model.pt"
    save_checkpoint(ck, GAT(ModelConfig(pretrained=False)), {}, {"iter": 0})
    crops = tmp_path / "crops"
    _fake_crops(crops, n=2)
    out = export_model_dir(ck, tmp_path / "model", golden_dir=crops)
    meta = quantize_model_dir(out, crops, count=2)
    assert "MinMax" in meta["files"]["with_depth_int8"]["quantization"]["activations"]
    assert (out / meta["files"]["with_depth_int8"]["file"]).exists()
