"""``python -m gat_training <subcommand>``: one CLI for data generation, training, export,
evaluation, the ablation study and the benchmark. Every path comes from the command line."""
from __future__ import annotations

import argparse
import logging
import os
import sys

from .datagen.domains import DOMAINS

log = logging.getLogger("gat_training")


def _generate(a) -> int:
    from .datagen.dataset import generate

    out = generate(a.out, a.domain, a.count, a.seed, workers=a.workers, progress=not a.no_progress)
    log.info("wrote %d %s crops to %s", a.count, a.domain, out)
    return 0


def _freeze(a) -> int:
    import json
    from pathlib import Path

    from .datagen.frozen import fingerprint

    fp = fingerprint(a.data)
    Path(a.out).write_text(json.dumps(fp, indent=0) + "\n")
    log.info("%s: %d crops, sha256 %s -> %s", a.data, fp["count"], fp["sha256"], a.out)
    return 0


def _check_frozen(a) -> int:
    from .datagen.dataset import DatasetError
    from .datagen.frozen import check

    try:
        check(a.data, a.frozen)
    except DatasetError as e:
        log.error("%s", e)
        return 1
    log.info("%s: the frozen set of %s, crop for crop", a.data, a.frozen)
    return 0


def _train(a) -> int:
    from .train import train_from_config

    train_from_config(a.config, a.out, train_dir=a.train, val_dir=a.val, overrides=a.set, threads=a.threads,
                      progress=not a.no_progress)
    return 0


def _export(a) -> int:
    from .export import export_model_dir

    import json
    from pathlib import Path

    tau, extra = a.tau, None
    if a.tau_from:  # the output of `gat_training tau`: its choice, and the sweep in the metadata
        sel = json.loads(Path(a.tau_from).read_text())
        tau, extra = sel["tau"], {"tau_selection": sel}
    export_model_dir(a.checkpoint, a.out, golden_dir=a.golden, name=a.name, input_size=a.input_size, tau=tau,
                     extra_metadata=extra)
    return 0


def _card(a) -> int:
    from .card import CardError, add_evaluation

    try:
        for item in a.eval:
            test_set, sep, report = item.partition("=")
            if not sep:
                raise CardError(f"--eval {item!r}: give TEST_SET=REPORT.json")
            card = add_evaluation(a.model, test_set, report)
    except CardError as e:
        log.error("%s", e)
        return 1
    log.info("%s: the card now holds %s", a.model,
             {k: {g: round(v["miou"], 4) for g, v in e.items()} for k, e in card["evaluations"].items()})
    return 0


def _quantize(a) -> int:
    from .quantize import quantize_model_dir

    quantize_model_dir(a.model, a.calibration, count=a.count, precision=a.precision)
    return 0


def _runtimes(a) -> int:
    from .runtimes import compare

    compare(a.model, a.data, a.gat_eval, count=a.count, rounds=a.rounds, out_json=a.json)
    return 0


def _evaluate(a) -> int:
    from .evaluate import evaluate_checkpoint

    evaluate_checkpoint(a.checkpoint, a.data, out_json=a.json, use_depth=not a.no_depth, threads=a.threads)
    return 0


def _tau(a) -> int:
    from .evaluate import select_tau

    select_tau(a.checkpoint, a.data, out_json=a.json, limit=a.limit, threads=a.threads)
    return 0


def _ablate(a) -> int:
    from .ablation import run_ablation

    run_ablation(a.plan, a.out, train_dir=a.train, val_dir=a.val, eval_dir=a.eval, only=a.only,
                 threads=a.threads, progress=not a.no_progress)
    return 0


def _plot(a) -> int:
    from .ablation import plot_ablation

    plot_ablation(a.results, a.out)
    return 0


def _bench(a) -> int:
    from .bench import model_cost

    model_cost(a.checkpoint, a.out, config=a.config, overrides=a.set)
    return 0


def main(argv=None) -> int:
    logging.basicConfig(level=logging.INFO, stream=sys.stdout, format="%(asctime)s %(levelname)s %(message)s")
    os.environ.setdefault("MUJOCO_GL", "osmesa")
    ap = argparse.ArgumentParser(prog="python -m gat_training", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)

    g = sub.add_parser("generate", help="render simulated crops (datagen.domains: train, train_dr, train_dr2, aed_sim, aed_sim_2)")
    g.add_argument("--domain", choices=sorted(DOMAINS), required=True)
    g.add_argument("--count", type=int, required=True)
    g.add_argument("--seed", type=int, required=True)
    g.add_argument("--out", required=True)
    g.add_argument("--workers", type=int, default=2)
    g.add_argument("--no-progress", action="store_true")
    g.set_defaults(fn=_generate)

    z = sub.add_parser("freeze", help="write a crop folder's fingerprint (a frozen evaluation set's hashes)")
    z.add_argument("--data", required=True)
    z.add_argument("--out", required=True, help="the fingerprint JSON (training/results/<set>.json)")
    z.set_defaults(fn=_freeze)

    k = sub.add_parser("check-frozen", help="check that a crop folder is the frozen set its fingerprint names")
    k.add_argument("--data", required=True)
    k.add_argument("--frozen", required=True, help="the fingerprint JSON")
    k.set_defaults(fn=_check_frozen)

    t = sub.add_parser("train", help="train a GAT variant from a YAML config")
    t.add_argument("--config", required=True)
    t.add_argument("--train", required=True, help="training crops folder")
    t.add_argument("--val", required=True, help="validation crops folder (training domain)")
    t.add_argument("--out", required=True, help="run folder: log, checkpoints, final.pt")
    t.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override a config key")
    t.add_argument("--threads", type=int, default=2)
    t.add_argument("--no-progress", action="store_true")
    t.set_defaults(fn=_train)

    e = sub.add_parser("export", help="export a checkpoint to ONNX (+ no-depth variant, metadata, golden)")
    e.add_argument("--checkpoint", required=True)
    e.add_argument("--out", required=True, help="model folder")
    e.add_argument("--golden", help="crops folder to take the golden inputs from")
    e.add_argument("--name", default=None)
    e.add_argument("--input-size", type=int, default=None,
                   help="crop size of the exported graph (default: the training config's, 224)")
    e.add_argument("--tau", type=float, default=None,
                   help="background threshold (default: the training config's; choose it on the validation split)")
    e.add_argument("--tau-from", help="a `tau` command's JSON: its selected threshold (overrides --tau)")
    e.set_defaults(fn=_export)

    d = sub.add_parser("card", help="write gat_eval reports on the held-out sets into a model folder's card")
    d.add_argument("--model", required=True, help="the exported model folder (its metadata.json)")
    d.add_argument("--eval", action="append", required=True, metavar="TEST_SET=REPORT.json",
                   help="aed_sim or aed_sim_2, and gat_eval's --json report on it (repeatable)")
    d.set_defaults(fn=_card)

    q = sub.add_parser("quantize", help="add int8 (QDQ) files to an exported model folder")
    q.add_argument("--model", required=True, help="model folder (an export's)")
    q.add_argument("--calibration", required=True, help="the training-domain validation crops (never AED-sim)")
    q.add_argument("--count", type=int, default=128, help="calibration crops")
    q.add_argument("--precision", default="int8", choices=["fp32", "int8"],
                   help="the folder's default precision, the one the segmenter loads")
    q.set_defaults(fn=_quantize)

    u = sub.add_parser("tau", help="choose the background threshold on the validation split (best mIoU)")
    u.add_argument("--checkpoint", required=True)
    u.add_argument("--data", required=True, help="the training-domain validation crops (never AED-sim)")
    u.add_argument("--json")
    u.add_argument("--limit", type=int, default=None)
    u.add_argument("--threads", type=int, default=2)
    u.set_defaults(fn=_tau)

    v = sub.add_parser("evaluate", help="evaluate a checkpoint in PyTorch (the Rust gat_eval is the reference)")
    v.add_argument("--checkpoint", required=True)
    v.add_argument("--data", required=True)
    v.add_argument("--json")
    v.add_argument("--no-depth", action="store_true")
    v.add_argument("--threads", type=int, default=2)
    v.set_defaults(fn=_evaluate)

    b = sub.add_parser("ablate", help="train and evaluate the ablation plan")
    b.add_argument("--plan", required=True)
    b.add_argument("--train", required=True)
    b.add_argument("--val", required=True)
    b.add_argument("--eval", required=True)
    b.add_argument("--out", required=True)
    b.add_argument("--only", action="append", help="run only these step names")
    b.add_argument("--threads", type=int, default=2)
    b.add_argument("--no-progress", action="store_true")
    b.set_defaults(fn=_ablate)

    p = sub.add_parser("plot", help="plot an ablation results JSON")
    p.add_argument("--results", required=True)
    p.add_argument("--out", required=True)
    p.set_defaults(fn=_plot)

    c = sub.add_parser("cost", help="params and FLOPs of a checkpoint, with and without the injector")
    cg = c.add_mutually_exclusive_group(required=True)
    cg.add_argument("--checkpoint")
    cg.add_argument("--config", help="a training config: the architecture alone (no weights needed)")
    c.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a config key (with --config), e.g. model.encoder=vit_b14")
    c.add_argument("--out")
    c.set_defaults(fn=_bench)

    r = sub.add_parser("runtimes", help="ms per crop and mIoU: ort from Rust, onnxruntime from Python, PyTorch eager")
    r.add_argument("--model", required=True, help="model folder (with its int8 files)")
    r.add_argument("--data", required=True, help="crops to time and score (AED-sim)")
    r.add_argument("--gat-eval", required=True, help="the gat_eval binary (cargo build -p gat_segmenter)")
    r.add_argument("--count", type=int, default=96)
    r.add_argument("--rounds", type=int, default=3)
    r.add_argument("--json")
    r.set_defaults(fn=_runtimes)

    a = ap.parse_args(argv)
    return a.fn(a)
