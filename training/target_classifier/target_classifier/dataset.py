"""Reading the generated crops (kept free of MuJoCo/OpenGL imports: importing those before
torch's optional triton import crashes the process here)."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def load_split(out: Path, split: str) -> tuple[np.ndarray, np.ndarray]:
    d = out / split
    return np.load(d / "crops.npy", mmap_mode="r"), np.load(d / "labels.npy")


def contact_sheet(out: Path, split: str, n: int = 40, cols: int = 10) -> Path:
    """A PNG of the first ``n`` crops (for a look)."""
    from PIL import Image

    crops, _ = load_split(out, split)
    n = min(n, len(crops))
    rows = (n + cols - 1) // cols
    sheet = np.zeros((rows * 112, cols * 112, 3), dtype=np.uint8)
    for k in range(n):
        im = np.asarray(Image.fromarray(np.asarray(crops[k])).resize((112, 112)))
        r, c = divmod(k, cols)
        sheet[r * 112:(r + 1) * 112, c * 112:(c + 1) * 112] = im
    p = out / f"{split}_sheet.png"
    Image.fromarray(sheet).save(p)
    return p
