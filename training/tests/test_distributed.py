"""Training on two processes with torchrun (DDP over gloo on this machine's CPU cores) at the
same global batch follows the one-process run: the same batches and augmentation reach the ranks,
the Dice term is summed over them, and the losses agree within TOLERANCE. A global batch that does
not split over the processes is refused."""
import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np

from gat_training.train import load_checkpoint

TESTS = Path(__file__).resolve().parent
TRAINING = TESTS.parent
# the losses of the two runs agree within this fraction, iteration by iteration (measured: 2e-6;
# the ranks' own BatchNorm statistics in the depth injector are what may differ)
TOLERANCE = 1e-3

RUNNER = """
import json, sys
sys.path[:0] = [{tests!r}, {training!r}]
from tiny_data import tiny_cropset
from gat_training.train import train
data = tiny_cropset(16)
train(json.loads(sys.argv[1]), sys.argv[2], data, data, threads=1, progress=False)
"""


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def torchrun(tmp_path: Path, name: str, processes: int, cfg: dict) -> subprocess.CompletedProcess:
    runner = tmp_path / "runner.py"
    runner.write_text(RUNNER.format(tests=str(TESTS), training=str(TRAINING)))
    # the rendezvous and gloo's sockets on the loopback: nothing leaves the machine
    env = dict(os.environ, GLOO_SOCKET_IFNAME="lo", OMP_NUM_THREADS="1")
    cmd = [sys.executable, "-m", "torch.distributed.run", f"--nproc_per_node={processes}",
           "--rdzv-backend=c10d", f"--rdzv-endpoint=127.0.0.1:{free_port()}",
           str(runner), json.dumps(cfg), str(tmp_path / name)]
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)


def losses(run: Path) -> np.ndarray:
    recs = [json.loads(x) for x in (run / "metrics.jsonl").read_text().splitlines()]
    return np.array([r["loss"] for r in recs if "loss" in r])


CFG = {"model": {"pretrained": False, "lora_dropout": 0.0},
       "train": {"iters": 12, "batch_size": 8, "warmup": 2, "val_every": 12, "val_count": 4, "ckpt_every": 100,
                 "log_every": 1, "sizes": [[96, 1.0]]}}


def test_two_processes_follow_the_one_process_loss_curve(tmp_path):
    one = torchrun(tmp_path, "one", 1, CFG)
    assert one.returncode == 0, one.stdout + one.stderr
    two = torchrun(tmp_path, "two", 2, CFG)
    assert two.returncode == 0, two.stdout + two.stderr
    a, b = losses(tmp_path / "one"), losses(tmp_path / "two")
    assert len(a) == len(b) == 12
    rel = np.abs(b - a) / a
    print(f"\n1 process:  {np.round(a, 4).tolist()}\n2 processes: {np.round(b, 4).tolist()}\n"
          f"largest relative difference {rel.max():.2e} (tolerance {TOLERANCE})")
    assert rel.max() < TOLERANCE, rel
    assert a[-1] < a[0] and b[-1] < b[0], "the loss fell"
    # the main rank alone wrote the run: one log, one checkpoint, trained as far as the other
    _, ck_a = load_checkpoint(tmp_path / "one" / "final.pt")
    _, ck_b = load_checkpoint(tmp_path / "two" / "final.pt")
    assert ck_a["iter"] == ck_b["iter"] == 12 and ck_a["train_images"] == ck_b["train_images"] == 96
    assert "2 process(es), 4 crops a batch each" in (tmp_path / "two" / "train.log").read_text()


def test_a_global_batch_that_does_not_split_over_the_processes_is_refused(tmp_path):
    cfg = {**CFG, "train": {**CFG["train"], "batch_size": 7}}
    p = torchrun(tmp_path, "odd", 2, cfg)
    assert p.returncode != 0
    assert "batch_size 7 does not split over 2 processes" in p.stdout + p.stderr
    assert not (tmp_path / "odd" / "final.pt").exists()
