"""``python -m egoclips generate``: render simulated egocentric clips (see the package docstring)."""
from __future__ import annotations

import argparse
import logging
import os
import sys

log = logging.getLogger("egoclips")


def main(argv=None) -> int:
    logging.basicConfig(level=logging.INFO, stream=sys.stderr, format="%(asctime)s %(levelname)s %(message)s")
    os.environ.setdefault("MUJOCO_GL", "osmesa")
    ap = argparse.ArgumentParser(prog="python -m egoclips", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    g = sub.add_parser("generate", help="render videos, narrations, detections and ground truth")
    g.add_argument("--out", required=True)
    g.add_argument("--videos", type=int, required=True)
    g.add_argument("--seed", type=int, required=True)
    g.add_argument("--split", choices=["tune", "test"], required=True,
                   help="tune: object variants 0-1; test: variant 2 (objects and scenes not used to tune)")
    g.add_argument("--workers", type=int, default=1)
    g.add_argument("--box-jitter", type=float, default=None)
    g.add_argument("--p-missed", type=float, default=None)
    g.add_argument("--p-wrong-state", type=float, default=None)
    g.add_argument("--no-progress", action="store_true")
    a = ap.parse_args(argv)
    from .generate import Noise, generate

    noise = Noise()
    for k in ("box_jitter", "p_missed", "p_wrong_state"):
        if getattr(a, k) is not None:
            setattr(noise, k, getattr(a, k))
    out = generate(a.out, a.videos, a.seed, a.split, workers=a.workers, noise=noise, progress=not a.no_progress)
    log.info("wrote %d %s videos to %s", a.videos, a.split, out)
    return 0
