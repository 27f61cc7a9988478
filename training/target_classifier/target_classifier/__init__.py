"""Recognition of the task's target (and tools) among the object library's types.

Crops of sim-rendered objects, cut as the detector node cuts them (libs/affgrasp_core/src/rgbd_crop.rs),
classified by a frozen ImageNet MobileNetV2 with a linear head trained on cached features.

    python -m target_classifier generate|train|export|all --out DIR
"""
from __future__ import annotations

from pathlib import Path

# The object library, imported by name: the training venv installs it (scripts/train.sh:
# `pip install -e libs/affgrasp_objects`), and train.sh puts this checkout's first.
import affgrasp_objects as _objlib

REPO = Path(__file__).resolve().parents[3]

# Every object type of the library, in the library's order: the model's output classes.
CLASSES: tuple[str, ...] = tuple(_objlib.types())
INPUT_SIZE = 224
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
# Variants held out of training for the test accuracy figure (every type has variants 0..2).
TEST_VARIANTS = (2,)
TRAIN_VARIANTS = (0, 1)
