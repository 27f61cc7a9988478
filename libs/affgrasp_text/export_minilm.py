"""all-MiniLM-L6-v2 (a BERT encoder, mean pooled and L2-normalised) as an ONNX graph, built
from the model's safetensors with numpy and the onnx package only: no PyTorch, no model hub.

    python export_minilm.py export MODEL_DIR OUT_DIR   the real model: OUT_DIR/model.onnx + vocab.txt
    python export_minilm.py tiny OUT_DIR               a small random BERT of the same graph, with
                                                       numpy's embeddings of a few id sequences
                                                       (OUT_DIR/reference.json), for the loader's tests

The graph takes `input_ids` and `attention_mask` (int64, [batch, tokens]) and gives
`sentence_embedding` (float32, [batch, hidden]): the mean of the last hidden states over the
tokens the mask keeps, divided by its norm, as sentence-transformers' Pooling and Normalize
modules of this model do. scripts/text_model.sh runs `export` at set-up.
"""

import json
import shutil
import struct
import sys
from pathlib import Path

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper

OPSET = 17
DTYPES = {"F32": np.float32, "I64": np.int64}


def read_safetensors(path):
    """The tensors of a .safetensors file by name (8-byte header length, JSON header, data)."""
    raw = Path(path).read_bytes()
    (n,) = struct.unpack("<Q", raw[:8])
    header = json.loads(raw[8 : 8 + n])
    data = raw[8 + n :]
    out = {}
    for name, meta in header.items():
        if name == "__metadata__":
            continue
        start, end = meta["data_offsets"]
        out[name] = np.frombuffer(data[start:end], dtype=DTYPES[meta["dtype"]]).reshape(meta["shape"])
    return out


class Graph:
    def __init__(self):
        self.nodes, self.inits, self.names, self.n = [], [], set(), 0

    def const(self, name, array):
        if name not in self.names:
            self.names.add(name)
            self.inits.append(numpy_helper.from_array(np.asarray(array), name))
        return name

    def op(self, kind, *inputs, **attrs):
        self.n += 1
        out = f"{kind.lower()}_{self.n}"
        self.nodes.append(helper.make_node(kind, list(inputs), [out], **attrs))
        return out

    def linear(self, x, w, b):
        # torch's Linear keeps weight as [out, in]
        return self.op("Add", self.op("MatMul", x, self.const(f"{w}_t", self.w[w].T.copy())), b)


def build_onnx(w, cfg):
    hidden, heads = cfg["hidden_size"], cfg["num_attention_heads"]
    head = hidden // heads
    eps = float(cfg.get("layer_norm_eps", 1e-12))
    g = Graph()
    g.w = w

    def p(name):
        return g.const(name, w[name])

    def layer_norm(x, prefix):
        return g.op("LayerNormalization", x, p(f"{prefix}.weight"), p(f"{prefix}.bias"), axis=-1, epsilon=eps)

    ids, mask = "input_ids", "attention_mask"
    seq = g.op("Gather", g.op("Shape", ids), g.const("one_i", np.array(1, np.int64)), axis=0)
    positions = g.op("Range", g.const("zero_i", np.array(0, np.int64)), seq, "one_i")
    x = g.op("Gather", p("embeddings.word_embeddings.weight"), ids, axis=0)
    x = g.op("Add", x, g.op("Gather", p("embeddings.position_embeddings.weight"), positions, axis=0))
    # one segment: token type 0 everywhere
    x = g.op("Add", x, g.const("token_type_0", w["embeddings.token_type_embeddings.weight"][0]))
    x = layer_norm(x, "embeddings.LayerNorm")

    maskf = g.op("Cast", mask, to=TensorProto.FLOAT)
    # [batch, 1, 1, tokens]: 0 where kept, a large negative number where masked
    bias = g.op(
        "Mul",
        g.op("Sub", g.const("one_f", np.array(1.0, np.float32)), g.op("Unsqueeze", maskf, g.const("axes_12", np.array([1, 2], np.int64)))),
        g.const("neg_big", np.array(-1e9, np.float32)),
    )
    split = g.const("split_heads", np.array([0, 0, heads, head], np.int64))
    merge = g.const("merge_heads", np.array([0, 0, hidden], np.int64))
    scale = g.const("scale", np.array(1.0 / np.sqrt(head), np.float32))
    for i in range(cfg["num_hidden_layers"]):
        L = f"encoder.layer.{i}"

        def heads_of(name):
            y = g.linear(x, f"{L}.attention.self.{name}.weight", p(f"{L}.attention.self.{name}.bias"))
            return g.op("Transpose", g.op("Reshape", y, split), perm=[0, 2, 1, 3])

        q, k, v = heads_of("query"), heads_of("key"), heads_of("value")
        scores = g.op("Add", g.op("Mul", g.op("MatMul", q, g.op("Transpose", k, perm=[0, 1, 3, 2])), scale), bias)
        ctx = g.op("MatMul", g.op("Softmax", scores, axis=-1), v)
        ctx = g.op("Reshape", g.op("Transpose", ctx, perm=[0, 2, 1, 3]), merge)
        att = g.linear(ctx, f"{L}.attention.output.dense.weight", p(f"{L}.attention.output.dense.bias"))
        x = layer_norm(g.op("Add", att, x), f"{L}.attention.output.LayerNorm")
        h = g.linear(x, f"{L}.intermediate.dense.weight", p(f"{L}.intermediate.dense.bias"))
        # GELU, erf form (BERT's "gelu")
        h = g.op(
            "Mul",
            g.op("Mul", h, g.const("half", np.array(0.5, np.float32))),
            g.op("Add", "one_f", g.op("Erf", g.op("Div", h, g.const("sqrt2", np.array(np.sqrt(2.0), np.float32))))),
        )
        out = g.linear(h, f"{L}.output.dense.weight", p(f"{L}.output.dense.bias"))
        x = layer_norm(g.op("Add", out, x), f"{L}.output.LayerNorm")

    keep = g.op("Unsqueeze", maskf, g.const("axis_2", np.array([2], np.int64)))
    summed = g.op("ReduceSum", g.op("Mul", x, keep), g.const("axis_1", np.array([1], np.int64)), keepdims=0)
    count = g.op("Max", g.op("ReduceSum", maskf, "axis_1", keepdims=1), g.const("tiny", np.array(1e-9, np.float32)))
    mean = g.op("Div", summed, count)
    norm = g.op("Max", g.op("ReduceL2", mean, axes=[1], keepdims=1), g.const("tiny_norm", np.array(1e-12, np.float32)))
    g.nodes.append(helper.make_node("Div", [mean, norm], ["sentence_embedding"]))

    graph = helper.make_graph(
        g.nodes,
        "minilm_sentence_embedding",
        [
            helper.make_tensor_value_info("input_ids", TensorProto.INT64, ["batch", "tokens"]),
            helper.make_tensor_value_info("attention_mask", TensorProto.INT64, ["batch", "tokens"]),
        ],
        [helper.make_tensor_value_info("sentence_embedding", TensorProto.FLOAT, ["batch", hidden])],
        g.inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", OPSET)], producer_name="affgrasp_text")
    model.ir_version = 8
    onnx.checker.check_model(model)
    return model


def forward_numpy(w, cfg, ids):
    """The same encoder in numpy, for one id sequence: the reference the graph is tested against."""
    from math import erf

    hidden, heads = cfg["hidden_size"], cfg["num_attention_heads"]
    head = hidden // heads
    eps = float(cfg.get("layer_norm_eps", 1e-12))
    ids = np.asarray(ids)

    def ln(x, prefix):
        mu = x.mean(-1, keepdims=True)
        var = ((x - mu) ** 2).mean(-1, keepdims=True)
        return (x - mu) / np.sqrt(var + eps) * w[f"{prefix}.weight"] + w[f"{prefix}.bias"]

    def lin(x, prefix):
        return x @ w[f"{prefix}.weight"].T + w[f"{prefix}.bias"]

    x = w["embeddings.word_embeddings.weight"][ids].astype(np.float64)
    x = x + w["embeddings.position_embeddings.weight"][: len(ids)] + w["embeddings.token_type_embeddings.weight"][0]
    x = ln(x, "embeddings.LayerNorm")
    gelu = np.vectorize(lambda v: 0.5 * v * (1.0 + erf(v / np.sqrt(2.0))))
    for i in range(cfg["num_hidden_layers"]):
        L = f"encoder.layer.{i}"
        q, k, v = (lin(x, f"{L}.attention.self.{n}").reshape(len(ids), heads, head).transpose(1, 0, 2) for n in ("query", "key", "value"))
        s = q @ k.transpose(0, 2, 1) / np.sqrt(head)
        s = np.exp(s - s.max(-1, keepdims=True))
        s /= s.sum(-1, keepdims=True)
        ctx = (s @ v).transpose(1, 0, 2).reshape(len(ids), hidden)
        x = ln(lin(ctx, f"{L}.attention.output.dense") + x, f"{L}.attention.output.LayerNorm")
        x = ln(lin(gelu(lin(x, f"{L}.intermediate.dense")), f"{L}.output.dense") + x, f"{L}.output.LayerNorm")
    e = x.mean(0)
    return e / np.linalg.norm(e)


def tiny_weights(seed=7, vocab=40, hidden=16, heads=4, layers=2, inter=32, positions=32):
    rng = np.random.default_rng(seed)
    cfg = {"hidden_size": hidden, "num_attention_heads": heads, "num_hidden_layers": layers, "layer_norm_eps": 1e-12}

    def r(*shape, s=0.3):
        return (rng.standard_normal(shape) * s).astype(np.float32)

    w = {
        "embeddings.word_embeddings.weight": r(vocab, hidden, s=1.0),
        "embeddings.position_embeddings.weight": r(positions, hidden),
        "embeddings.token_type_embeddings.weight": r(2, hidden),
        "embeddings.LayerNorm.weight": 1 + r(hidden, s=0.1),
        "embeddings.LayerNorm.bias": r(hidden, s=0.1),
    }
    for i in range(layers):
        L = f"encoder.layer.{i}"
        for n in ("query", "key", "value"):
            w[f"{L}.attention.self.{n}.weight"], w[f"{L}.attention.self.{n}.bias"] = r(hidden, hidden), r(hidden, s=0.1)
        w[f"{L}.attention.output.dense.weight"], w[f"{L}.attention.output.dense.bias"] = r(hidden, hidden), r(hidden, s=0.1)
        w[f"{L}.intermediate.dense.weight"], w[f"{L}.intermediate.dense.bias"] = r(inter, hidden), r(inter, s=0.1)
        w[f"{L}.output.dense.weight"], w[f"{L}.output.dense.bias"] = r(hidden, inter), r(hidden, s=0.1)
        for ln in ("attention.output.LayerNorm", "output.LayerNorm"):
            w[f"{L}.{ln}.weight"], w[f"{L}.{ln}.bias"] = 1 + r(hidden, s=0.1), r(hidden, s=0.1)
    return w, cfg


TINY_VOCAB = ["[PAD]", "[UNK]", "[CLS]", "[SEP]", "[MASK]", "cut", "the", "cake", "pour", "bean", "##s", "into",
              "bowl", "hand", "me", "knife", "un", "##screw", "!", ","]


def main(argv):
    if len(argv) == 3 and argv[0] == "export":
        src, out = Path(argv[1]), Path(argv[2])
        cfg = json.loads((src / "config.json").read_text())
        model = build_onnx(read_safetensors(src / "model.safetensors"), cfg)
        out.mkdir(parents=True, exist_ok=True)
        onnx.save(model, out / "model.onnx")
        shutil.copy(src / "vocab.txt", out / "vocab.txt")
        (out / "config.json").write_text(json.dumps(cfg, indent=1))
        print(f"wrote {out / 'model.onnx'} ({(out / 'model.onnx').stat().st_size / 2**20:.1f} MiB)")
        return 0
    if len(argv) == 2 and argv[0] == "tiny":
        out = Path(argv[1])
        out.mkdir(parents=True, exist_ok=True)
        w, cfg = tiny_weights()
        onnx.save(build_onnx(w, cfg), out / "model.onnx")
        (out / "vocab.txt").write_text("\n".join(TINY_VOCAB + [f"[unused{i}]" for i in range(40 - len(TINY_VOCAB))]) + "\n")
        (out / "config.json").write_text(json.dumps(cfg))
        seqs = [[2, 5, 6, 7, 3], [2, 8, 6, 9, 10, 11, 6, 12, 3], [2, 13, 14, 6, 15, 3], [2, 3]]
        ref = [{"ids": s, "embedding": [float(v) for v in forward_numpy(w, cfg, s)]} for s in seqs]
        (out / "reference.json").write_text(json.dumps(ref))
        print(f"wrote the tiny model and {len(ref)} reference embeddings to {out}")
        return 0
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
