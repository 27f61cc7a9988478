"""Writing camera frames as PNG: the RGB image and a colourised depth image."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image

# A perceptual-ish ramp (near = warm, far = cool): anchor colours at 0, 0.25, 0.5, 0.75, 1.
_RAMP = np.array([[180, 4, 38], [244, 109, 67], [254, 224, 144], [116, 173, 209], [49, 54, 149]], dtype=float)


def colourise_depth(depth: np.ndarray, near: float | None = None, far: float | None = None) -> np.ndarray:
    """HxW metres -> HxWx3 uint8; pixels without depth (0 or NaN) are black. The range defaults
    to the valid pixels' 1st..99th percentile."""
    d = np.asarray(depth, dtype=np.float32)
    valid = np.isfinite(d) & (d > 0)
    out = np.zeros(d.shape + (3,), dtype=np.uint8)
    if not valid.any():
        return out
    vals = d[valid]
    lo = float(np.percentile(vals, 1)) if near is None else near
    hi = float(np.percentile(vals, 99)) if far is None else far
    if hi <= lo:
        hi = lo + 1e-3
    s = np.clip((vals - lo) / (hi - lo), 0.0, 1.0) * (len(_RAMP) - 1)
    i = np.minimum(s.astype(int), len(_RAMP) - 2)
    f = (s - i)[:, None]
    out[valid] = ((1 - f) * _RAMP[i] + f * _RAMP[i + 1]).astype(np.uint8)
    return out


def write_png(image: np.ndarray, path: str | Path) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(np.ascontiguousarray(image)).save(p, format="PNG", compress_level=1)
    return p


# The cell camera sees the table between ~0.65 and ~1.3 m: colour that range, the floor saturates.
DEPTH_PNG_RANGE = (0.6, 1.4)


def save_frame(rgb: np.ndarray, depth: np.ndarray | None, frame_dir: str | Path, sim_time: float,
               depth_range: tuple[float, float] | None = DEPTH_PNG_RANGE) -> list[str]:
    """Writes rgb_<ms>.png (and depth_<ms>.png, colourised over depth_range metres, None = auto)
    into frame_dir; returns the paths."""
    stem = f"{int(round(sim_time * 1000)):09d}"
    paths = [str(write_png(rgb, Path(frame_dir) / f"rgb_{stem}.png"))]
    if depth is not None:
        near, far = depth_range if depth_range else (None, None)
        paths.append(str(write_png(colourise_depth(depth, near, far), Path(frame_dir) / f"depth_{stem}.png")))
    return paths
