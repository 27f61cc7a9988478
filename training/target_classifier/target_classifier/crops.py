"""The detector's crop rule (nodes/detector/src/crops.rs), in numpy: a square window around a
pixel box with a margin of 15 % of the longer side on each side, at least ``min_side`` pixels,
shifted to stay inside the image where it fits, bilinearly resampled to 224x224, padded black."""
from __future__ import annotations

from dataclasses import dataclass
import math

import numpy as np


@dataclass(frozen=True)
class CropParams:
    size: int = 224
    margin: float = 0.15
    min_side: int = 48
    pad_rgb: tuple[int, int, int] = (0, 0, 0)


@dataclass(frozen=True)
class Window:
    x0: int
    y0: int
    side: int
    size: int


def _div2_trunc(a: int) -> int:
    """Integer division by 2 rounding toward zero (Rust's `/` on i64)."""
    return a // 2 if a >= 0 else -((-a) // 2)


def window_around(box: tuple[int, int, int, int], width: int, height: int,
                  params: CropParams = CropParams()) -> Window:
    """``box`` = (x, y, w, h) in pixels, as ``PixelBox``."""
    x, y, w, h = (int(v) for v in box)
    if params.size <= 0 or not params.margin >= 0.0:
        raise ValueError("crop size must be positive and margin non-negative")
    if w <= 0 or h <= 0 or x >= width or y >= height or x < 0 or y < 0:
        raise ValueError(f"bounding box {box} is empty or outside the {width}x{height} image")
    side = max(int(math.ceil(max(w, h) * (1.0 + 2.0 * params.margin))), params.min_side)

    def fit(start: int, extent: int) -> int:
        if side <= extent:
            return min(max(start, 0), extent - side)
        return -_div2_trunc(side - extent)

    x0 = fit(_div2_trunc(2 * x + w - side), width)
    y0 = fit(_div2_trunc(2 * y + h - side), height)
    return Window(x0, y0, side, params.size)


def crop_rgb(rgb: np.ndarray, box: tuple[int, int, int, int],
             params: CropParams = CropParams()) -> tuple[np.ndarray, Window]:
    """(size x size x 3 uint8 crop, its window) of an H x W x 3 uint8 image."""
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f"expected an HxWx3 uint8 image, got {rgb.shape} {rgb.dtype}")
    hgt, wid = rgb.shape[:2]
    win = window_around(box, wid, hgt, params)
    n = params.size
    s = win.side / n
    c = (np.arange(n, dtype=np.float64) + 0.5) * s - 0.5
    u = win.x0 + c  # image column of each output column
    v = win.y0 + c
    fu, fv = np.floor(u), np.floor(v)
    au, av = (u - fu)[None, :, None], (v - fv)[:, None, None]
    xi, yi = fu.astype(np.int64), fv.astype(np.int64)
    # padded image: one pixel of pad colour beyond every sample the window can reach
    pad = np.asarray(params.pad_rgb, dtype=np.float64)
    lo_x, hi_x = min(xi.min(), 0), max(xi.max() + 2, wid)
    lo_y, hi_y = min(yi.min(), 0), max(yi.max() + 2, hgt)
    canvas = np.empty((hi_y - lo_y, hi_x - lo_x, 3), dtype=np.float64)
    canvas[:] = pad
    canvas[-lo_y:-lo_y + hgt, -lo_x:-lo_x + wid] = rgb
    xs, ys = xi - lo_x, yi - lo_y
    p00 = canvas[ys[:, None], xs[None, :]]
    p01 = canvas[ys[:, None], xs[None, :] + 1]
    p10 = canvas[ys[:, None] + 1, xs[None, :]]
    p11 = canvas[ys[:, None] + 1, xs[None, :] + 1]
    top = p00 * (1.0 - au) + p01 * au
    bot = p10 * (1.0 - au) + p11 * au
    out = top * (1.0 - av) + bot * av
    # Rust's f64::round (half away from zero) on non-negative values
    return np.clip(np.floor(out + 0.5), 0, 255).astype(np.uint8), win


def mask_box(mask: np.ndarray) -> tuple[int, int, int, int] | None:
    """Bounding (x, y, w, h) of a boolean mask, None when empty."""
    rows, cols = np.any(mask, axis=1), np.any(mask, axis=0)
    if not rows.any():
        return None
    y0, y1 = np.nonzero(rows)[0][[0, -1]]
    x0, x1 = np.nonzero(cols)[0][[0, -1]]
    return int(x0), int(y0), int(x1 - x0 + 1), int(y1 - y0 + 1)
