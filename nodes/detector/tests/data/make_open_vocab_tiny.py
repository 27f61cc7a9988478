"""Write a tiny OWL-ViT-style ONNX model (and its open_vocab.json) for the open-vocabulary loader's
test (tests/recognition.rs). Needs only `onnx` and `numpy`.

The graph has the inputs and outputs of an OWL-ViT export, at toy size:
  pixel_values float32 [1, 3, 32, 32], input_ids int64 [Q, L], attention_mask int64 [Q, L]
  -> logits float32 [1, 4, Q], pred_boxes float32 [1, 4, 4] (cx, cy, w, h, normalised)
Its 4 "predicted boxes" are the image quadrants. A query's text embedding is the masked mean of a
3-vector per token (a colour direction for the words red, green, blue); a box's image embedding is
its quadrant's mean colour; logits = 10 * <image, text> - 2. So "red" scores high on a red quadrant.

    python nodes/detector/tests/data/make_open_vocab_tiny.py   (from the repository root)
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

OUT = Path(__file__).resolve().parent / "open_vocab_tiny"
# token ids: 0 pad, 1 begin, 2 end, 3 red, 4 green, 5 blue
EMBED = np.array([[0, 0, 0], [0, 0, 0], [0, 0, 0],
                  [1.0, -0.5, -0.5], [-0.5, 1.0, -0.5], [-0.5, -0.5, 1.0]], dtype=np.float32)
QUADRANT_BOXES = np.array([[[0.25, 0.25, 0.5, 0.5], [0.75, 0.25, 0.5, 0.5],
                            [0.25, 0.75, 0.5, 0.5], [0.75, 0.75, 0.5, 0.5]]], dtype=np.float32)


def build() -> onnx.ModelProto:
    c = lambda name, arr: numpy_helper.from_array(np.asarray(arr), name)  # noqa: E731
    inits = [c("embed", EMBED), c("boxes", QUADRANT_BOXES), c("shape_img", np.array([1, 3, 4], dtype=np.int64)),
             c("axis1", np.array([1], dtype=np.int64)), c("axis2", np.array([2], dtype=np.int64)),
             c("scale", np.array(10.0, dtype=np.float32)), c("bias", np.array(2.0, dtype=np.float32)),
             c("eps", np.array(1e-6, dtype=np.float32))]
    nodes = [
        helper.make_node("AveragePool", ["pixel_values"], ["pooled"], kernel_shape=[16, 16], strides=[16, 16]),
        helper.make_node("Reshape", ["pooled", "shape_img"], ["img_c"]),  # [1, 3, 4]
        helper.make_node("Transpose", ["img_c"], ["img"], perm=[0, 2, 1]),  # [1, 4, 3]
        helper.make_node("Gather", ["embed", "input_ids"], ["tok"], axis=0),  # [Q, L, 3]
        helper.make_node("Cast", ["attention_mask"], ["maskf"], to=TensorProto.FLOAT),
        helper.make_node("Unsqueeze", ["maskf", "axis2"], ["mask3"]),  # [Q, L, 1]
        helper.make_node("Mul", ["tok", "mask3"], ["tokm"]),
        helper.make_node("ReduceSum", ["tokm", "axis1"], ["tsum"], keepdims=0),  # [Q, 3]
        helper.make_node("ReduceSum", ["mask3", "axis1"], ["msum"], keepdims=0),  # [Q, 1]
        helper.make_node("Add", ["msum", "eps"], ["msum_e"]),
        helper.make_node("Div", ["tsum", "msum_e"], ["text"]),
        helper.make_node("Transpose", ["text"], ["text_t"], perm=[1, 0]),  # [3, Q]
        helper.make_node("MatMul", ["img", "text_t"], ["sim"]),  # [1, 4, Q]
        helper.make_node("Mul", ["sim", "scale"], ["sim_s"]),
        helper.make_node("Sub", ["sim_s", "bias"], ["logits"]),
        helper.make_node("Identity", ["boxes"], ["pred_boxes"]),
    ]
    graph = helper.make_graph(
        nodes, "open_vocab_tiny",
        [helper.make_tensor_value_info("pixel_values", TensorProto.FLOAT, [1, 3, 32, 32]),
         helper.make_tensor_value_info("input_ids", TensorProto.INT64, ["queries", "tokens"]),
         helper.make_tensor_value_info("attention_mask", TensorProto.INT64, ["queries", "tokens"])],
        [helper.make_tensor_value_info("logits", TensorProto.FLOAT, [1, 4, "queries"]),
         helper.make_tensor_value_info("pred_boxes", TensorProto.FLOAT, [1, 4, 4])],
        inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], producer_name="affgrasp-test")
    model.ir_version = 8
    onnx.checker.check_model(model)
    return model


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    onnx.save(build(), OUT / "model.onnx")
    cfg = {
        "schema": "affgrasp-open-vocab/1",
        "description": "toy OWL-ViT-style detector: 4 quadrant boxes scored by colour words",
        "model": "model.onnx",
        "image_size": [32, 32],
        "mean": [0.0, 0.0, 0.0],
        "std": [1.0, 1.0, 1.0],
        "max_text_len": 4,
        "pad_id": 0,
        "threshold": 0.5,
        "box_format": "cxcywh",
        "queries": {"red": [1, 3, 2], "green": [1, 4, 2], "blue": [1, 5, 2], "cake": [1, 3, 2]},
    }
    (OUT / "open_vocab.json").write_text(json.dumps(cfg, indent=1) + "\n")
    print("wrote", OUT)


if __name__ == "__main__":
    main()
