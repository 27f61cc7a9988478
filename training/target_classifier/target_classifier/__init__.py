"""Recognition of the task's target (and tools) among the object library's types.

Crops of sim-rendered objects, cut as the detector node cuts them (nodes/detector/src/crops.rs),
classified by a frozen ImageNet MobileNetV2 with a linear head trained on cached features.

    python -m target_classifier generate|train|export|all --out DIR
"""
from __future__ import annotations

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[3]
_SIM_BRIDGE = REPO / "nodes" / "sim_bridge"
if _SIM_BRIDGE.is_dir() and str(_SIM_BRIDGE) not in sys.path:
    sys.path.append(str(_SIM_BRIDGE))

from sim_bridge import objects as _objlib  # noqa: E402

# Every object type of the library, in the library's order: the model's output classes.
CLASSES: tuple[str, ...] = tuple(_objlib.types())
INPUT_SIZE = 224
IMAGENET_MEAN = (0.485, 0.456, 0.406)
IMAGENET_STD = (0.229, 0.224, 0.225)
# Variants held out of training for the test accuracy figure (every type has variants 0..2).
TEST_VARIANTS = (2,)
TRAIN_VARIANTS = (0, 1)
