"""gat_training's affordances and tools are the cell's one vocabulary (msgs/vocabulary.yaml)."""
from pathlib import Path

import yaml

import gat_training

VOCABULARY = Path(__file__).resolve().parents[2] / "msgs" / "vocabulary.yaml"


def test_the_vocabulary_is_the_cells():
    v = yaml.safe_load(VOCABULARY.read_text())
    assert list(gat_training.AFFORDANCES) == v["affordances"]
    assert sorted(gat_training.TOOLS) == sorted(t for t, _ in v["tools"])
