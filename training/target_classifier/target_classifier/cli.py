"""python -m target_classifier generate|train|export|all|quantize --out DIR"""
from __future__ import annotations

import argparse
import json
import logging
import sys
from pathlib import Path

from . import REPO

DEFAULT_DEST = REPO / "nodes" / "detector" / "models" / "target_classifier"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m target_classifier", description=__doc__)
    ap.add_argument("command", choices=["generate", "train", "export", "all", "quantize"])
    ap.add_argument("--out", type=Path, required=True, help="work directory (crops, features, model)")
    ap.add_argument("--train-per-class", type=int, default=150)
    ap.add_argument("--test-per-class", type=int, default=40)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--epochs", type=int, default=400)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--dest", type=Path, default=None,
                    help=f"also copy the exported model here (e.g. {DEFAULT_DEST.relative_to(REPO)})")
    ap.add_argument("--no-progress", action="store_true")
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(levelname)s %(name)s: %(message)s")
    import torch
    import torchvision  # noqa: F401  (before MuJoCo's OpenGL: the other order crashes in triton's import)

    torch.set_num_threads(a.threads)
    a.out.mkdir(parents=True, exist_ok=True)
    progress = not a.no_progress
    if a.command in ("generate", "all"):
        from .datagen import contact_sheet, generate_split

        generate_split(a.out, "test", a.test_per_class, a.seed, progress)
        generate_split(a.out, "train", a.train_per_class, a.seed, progress)
        contact_sheet(a.out, "train")
        (a.out / "features.npz").unlink(missing_ok=True)  # new crops: features are stale
    if a.command in ("train", "all"):
        from .train import train

        r = train(a.out, progress, a.epochs)
        print(json.dumps({"held_out_accuracy": r["held_out_variants"]["accuracy"],
                          "per_class": r["held_out_variants"]["per_class"]}, indent=1))
    if a.command in ("export", "all"):
        from .export import export

        print(export(a.out, a.dest))
    if a.command == "quantize":  # the int8 file beside the exported model (--dest, else the shipped one)
        from .quantize import quantize

        print(json.dumps(quantize(a.out, a.dest or DEFAULT_DEST, progress=progress), indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
