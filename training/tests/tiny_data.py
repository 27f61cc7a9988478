"""A few random crops with a two-part object on them: data for short training runs."""
import numpy as np

from gat_training.data import CropSet


def tiny_cropset(n=8, seed=0) -> CropSet:
    rng = np.random.default_rng(seed)
    rgb = rng.integers(0, 255, (n, 224, 224, 3), dtype=np.uint8)
    depth = rng.integers(500, 900, (n, 224, 224)).astype(np.uint16)
    label = np.zeros((n, 224, 224), np.uint8)
    label[:, 60:160, 80:140] = 1
    label[:, 100:130, 90:120] = 2
    rgb[label == 1] = (200, 40, 40)
    return CropSet(rgb, depth, label)
