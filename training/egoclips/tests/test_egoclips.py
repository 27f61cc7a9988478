"""egoclips: one rendered video has the promised files, formats and ground truth, and the same seed
renders the same video."""
import csv
import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # egoclips itself; the object library and sim bridge come by name
os.environ.setdefault("MUJOCO_GL", "osmesa")

import egoclips  # noqa: E402
import yaml  # noqa: E402
from egoclips.generate import NARRATION_COLUMNS, Noise, generate  # noqa: E402


def test_the_vocabulary_is_the_cells():
    v = yaml.safe_load((ROOT.parents[1] / "msgs" / "vocabulary.yaml").read_text())
    assert list(egoclips.AFFORDANCES) == v["affordances"]
    assert sorted(egoclips.TOOLS) == sorted(t for t, _ in v["tools"])


@pytest.fixture(scope="module")
def clip(tmp_path_factory):
    out = tmp_path_factory.mktemp("ego")
    generate(out, videos=1, seed=3, split="test", progress=False)
    return out


def test_files_and_formats(clip):
    index = json.loads((clip / "gt" / "index.json").read_text())
    v = index["videos"][0]
    vid, n = v["video_id"], v["frames"]
    frames = sorted((clip / "frames" / vid).glob("frame_*.jpg"))
    assert len(frames) == n and frames[0].name == "frame_0000000001.jpg"
    with open(clip / "narrations.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert list(rows[0].keys()) == NARRATION_COLUMNS
    take = [r for r in rows if r["verb"] == "take"]
    assert len(take) == 1 and take[0]["noun"] == v["tool"]
    assert abs(int(take[0]["start_frame"]) - v["contact_frame"]) <= Noise().narration_jitter
    lines = [json.loads(x) for x in (clip / "detections" / f"{vid}.jsonl").read_text().splitlines()]
    assert [d["frame_number"] for d in lines] == list(range(1, n + 1))
    states = {h["state"] for d in lines for h in d["hands"]}
    assert states <= {"no_contact", "portable_object"} and "portable_object" in states
    for d in lines:
        for b in [h["bbox"] for h in d["hands"]] + [o["bbox"] for o in d["objects"]]:
            assert 0 <= b["left"] < b["right"] <= 1 and 0 <= b["top"] < b["bottom"] <= 1


def test_ground_truth_has_both_parts_before_contact(clip):
    index = json.loads((clip / "gt" / "index.json").read_text())
    v = index["videos"][0]
    lab = np.asarray(Image.open(clip / "gt" / v["video_id"] / f"frame_{v['contact_frame'] - 4:010d}.png"))
    classes = set(np.unique(lab).tolist())
    functional = index["classes"].index(v["affordance"]) + 1
    assert {0, 1, functional} <= classes, classes


def test_same_seed_same_video(clip, tmp_path):
    generate(tmp_path, videos=1, seed=3, split="test", progress=False)
    vid = json.loads((clip / "gt" / "index.json").read_text())["videos"][0]["video_id"]
    assert (tmp_path / "detections" / f"{vid}.jsonl").read_text() == (clip / "detections" / f"{vid}.jsonl").read_text()
    assert (tmp_path / "narrations.csv").read_text() == (clip / "narrations.csv").read_text()
    a = np.asarray(Image.open(tmp_path / "gt" / vid / "frame_0000000010.png"))
    b = np.asarray(Image.open(clip / "gt" / vid / "frame_0000000010.png"))
    assert np.array_equal(a, b)
