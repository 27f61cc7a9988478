"""Procedural textures (RGB uint8 arrays) and colour palettes, all drawn from a numpy Generator."""
from __future__ import annotations

import colorsys

import numpy as np

TEXTURE_KINDS = ("flat", "gradient", "checker", "wood", "noise", "speckle", "edge", "cross", "stripes",
                 "camo", "voronoi", "marble", "grain", "rings", "blotches", "scratches", "diamonds", "plasma",
                 "dots", "hexagons", "waves", "plaid")


def hsv(h: float, s: float, v: float) -> np.ndarray:
    return np.array(colorsys.hsv_to_rgb(h % 1.0, s, v))


def sample_colour(rng: np.random.Generator, palette: str) -> np.ndarray:
    """An RGB colour in [0, 1]."""
    if palette == "train":
        return hsv(rng.random(), rng.uniform(0.0, 0.75), rng.uniform(0.12, 0.95))
    if palette == "shift":
        k = rng.random()
        if k < 0.45:  # saturated
            return hsv(rng.random(), rng.uniform(0.75, 1.0), rng.uniform(0.5, 1.0))
        if k < 0.8:  # pastel
            return hsv(rng.random(), rng.uniform(0.15, 0.4), rng.uniform(0.85, 1.0))
        return hsv(rng.random(), rng.uniform(0.0, 0.3), rng.uniform(0.05, 0.3))  # near black
    if palette == "earth":  # AED-sim-2's: muted earth tones, olives and slate blues
        k = rng.random()
        if k < 0.5:  # browns, ochres, terracotta
            return hsv(rng.uniform(0.02, 0.12), rng.uniform(0.35, 0.7), rng.uniform(0.25, 0.75))
        if k < 0.75:  # olives and moss
            return hsv(rng.uniform(0.15, 0.28), rng.uniform(0.3, 0.6), rng.uniform(0.25, 0.6))
        return hsv(rng.uniform(0.55, 0.65), rng.uniform(0.2, 0.45), rng.uniform(0.3, 0.65))  # slate
    raise ValueError(f"unknown palette {palette!r}")


def sample_metal(rng: np.random.Generator, palette: str) -> np.ndarray:
    if palette == "train":
        v = rng.uniform(0.45, 0.85)
        return np.clip(v + rng.uniform(-0.04, 0.04, 3), 0, 1)
    if palette == "earth":  # brass, copper and bronze
        return np.clip(rng.uniform(0.35, 0.8) * np.array([1.0, rng.uniform(0.6, 0.85), rng.uniform(0.3, 0.55)]), 0, 1)
    v = rng.uniform(0.25, 0.95)  # darker and brighter metals, warmer or colder tints
    return np.clip(v * (1 + rng.uniform(-0.12, 0.12, 3)), 0, 1)


def _smooth_noise(rng: np.random.Generator, n: int, cells: int) -> np.ndarray:
    """Value noise in [0, 1]: a random grid upsampled bilinearly."""
    g = rng.random((cells + 1, cells + 1))
    x = np.linspace(0, cells, n, endpoint=False)
    i = x.astype(int)
    f = x - i
    f = f * f * (3 - 2 * f)
    a = g[i][:, i] * (1 - f)[None, :] + g[i][:, i + 1] * f[None, :]
    b = g[i + 1][:, i] * (1 - f)[None, :] + g[i + 1][:, i + 1] * f[None, :]
    return a * (1 - f)[:, None] + b * f[:, None]


def make_texture(kind: str, rng: np.random.Generator, c1: np.ndarray, c2: np.ndarray, n: int = 64) -> np.ndarray:
    """An n x n RGB texture of the given kind mixing colours c1 and c2 (RGB in [0, 1])."""
    yy, xx = np.mgrid[0:n, 0:n] / n
    if kind == "flat":
        t = np.zeros((n, n)) + rng.uniform(-0.03, 0.03, (n, n))
        t = np.clip(t, 0, 1)
    elif kind == "gradient":
        a = rng.uniform(0, np.pi)
        t = (np.cos(a) * xx + np.sin(a) * yy)
        t = (t - t.min()) / max(np.ptp(t), 1e-6)
    elif kind == "checker":
        k = int(rng.integers(2, 9))
        t = ((np.floor(xx * k) + np.floor(yy * k)) % 2).astype(float)
    elif kind == "wood":
        freq = rng.uniform(6, 20)
        warp = _smooth_noise(rng, n, 4) * rng.uniform(1.0, 3.0)
        t = 0.5 + 0.5 * np.sin(2 * np.pi * (freq * yy + warp))
        t = t ** rng.uniform(0.5, 2.0)
    elif kind == "noise":
        t = _smooth_noise(rng, n, int(rng.integers(3, 12)))
    elif kind == "speckle":
        t = (rng.random((n, n)) < rng.uniform(0.05, 0.3)).astype(float)
    elif kind == "edge":
        k = int(rng.integers(3, 10))
        w = rng.uniform(0.08, 0.25)
        fx, fy = (xx * k) % 1.0, (yy * k) % 1.0
        t = ((fx < w) | (fy < w)).astype(float)
    elif kind == "cross":
        k = int(rng.integers(3, 9))
        fx, fy = (xx * k) % 1.0 - 0.5, (yy * k) % 1.0 - 0.5
        w = rng.uniform(0.05, 0.15)
        t = (((np.abs(fx) < w) & (np.abs(fy) < 0.35)) | ((np.abs(fy) < w) & (np.abs(fx) < 0.35))).astype(float)
    elif kind == "stripes":
        a = rng.uniform(0, np.pi)
        k = rng.uniform(3, 12)
        t = ((np.cos(a) * xx + np.sin(a) * yy) * k % 1.0 < 0.5).astype(float)
    # the train_dr domain's extra kinds (domains.py): sharp-edged and fine structure that is none of
    # AED-sim's kinds (speckle, edge, cross, stripes)
    elif kind == "camo":  # sharp-edged blobs: thresholded value noise
        t = (_smooth_noise(rng, n, int(rng.integers(3, 10))) > rng.uniform(0.35, 0.65)).astype(float)
    elif kind == "voronoi":  # flat cells of random shades around random sites
        sites = rng.random((int(rng.integers(6, 30)), 2))
        d = (xx[..., None] - sites[:, 0]) ** 2 + (yy[..., None] - sites[:, 1]) ** 2
        t = rng.random(len(sites))[d.argmin(axis=-1)]
    elif kind == "marble":  # thin curved veins of c2 on c1
        warp = _smooth_noise(rng, n, int(rng.integers(3, 7))) * rng.uniform(2.0, 5.0)
        t = np.abs(np.sin(np.pi * (rng.uniform(1, 4) * xx + warp))) < rng.uniform(0.06, 0.2)
        t = t.astype(float)
    elif kind == "grain":  # fine multi-octave noise (sand, concrete)
        t = sum(_smooth_noise(rng, n, c) * w for c, w in ((8, 0.25), (16, 0.35), (32, 0.4)))
        t = np.clip((t - 0.5) * rng.uniform(1.5, 3.0) + 0.5, 0, 1)
    elif kind == "rings":  # concentric rings around a random centre
        cx, cy = rng.random(2)
        r = np.hypot(xx - cx, yy - cy)
        t = (r * rng.uniform(4, 14) % 1.0 < rng.uniform(0.3, 0.7)).astype(float)
    # train_dr2's further kinds
    elif kind == "blotches":  # overlapping discs of random sizes and shades
        t = np.zeros((n, n))
        for _ in range(int(rng.integers(4, 14))):
            cx, cy, r = rng.random(), rng.random(), rng.uniform(0.05, 0.3)
            t[np.hypot(xx - cx, yy - cy) < r] = rng.random()
    elif kind == "scratches":  # thin straight segments at random angles
        t = np.zeros((n, n))
        for _ in range(int(rng.integers(5, 25))):
            x0, y0, a = rng.random(), rng.random(), rng.uniform(0, np.pi)
            length, w = rng.uniform(0.1, 0.6), rng.uniform(0.005, 0.02)
            u = (xx - x0) * np.cos(a) + (yy - y0) * np.sin(a)
            v = -(xx - x0) * np.sin(a) + (yy - y0) * np.cos(a)
            t[(np.abs(v) < w) & (u > 0) & (u < length)] = 1.0
    elif kind == "diamonds":  # a checkerboard turned by 45 degrees
        k = rng.uniform(2, 8)
        t = ((np.floor((xx + yy) * k) + np.floor((xx - yy) * k)) % 2).astype(float)
    elif kind == "plasma":  # a sum of random plane waves, thresholded softly
        t = sum(np.sin(2 * np.pi * (rng.uniform(1, 6) * (np.cos(a) * xx + np.sin(a) * yy)) + rng.uniform(0, 6.3))
                for a in rng.uniform(0, np.pi, 3))
        t = 1 / (1 + np.exp(-t * rng.uniform(1, 4)))
    # AED-sim-2's kinds: none of training's or AED-sim's
    elif kind == "dots":  # a regular grid of round dots (polka)
        k, r = rng.uniform(3, 10), rng.uniform(0.15, 0.4)
        fx, fy = (xx * k) % 1.0 - 0.5, (yy * k) % 1.0 - 0.5
        t = (np.hypot(fx, fy) < r).astype(float)
    elif kind == "hexagons":  # hexagonal tiles with dark grout
        k = rng.uniform(3, 9)
        q, r = xx * k * 2 / 3, (-xx * k / 3 + yy * k / np.sqrt(3))
        cube = np.stack([q, r, -q - r])
        rounded = np.round(cube)
        frac = np.abs(cube - rounded)
        t = (frac.max(axis=0) < rng.uniform(0.3, 0.42)).astype(float)
    elif kind == "waves":  # smooth sinusoidal bands, bent along the other axis
        a = rng.uniform(0, np.pi)
        u, v = np.cos(a) * xx + np.sin(a) * yy, -np.sin(a) * xx + np.cos(a) * yy
        t = 0.5 + 0.5 * np.sin(2 * np.pi * (rng.uniform(3, 9) * u + rng.uniform(0.1, 0.4) * np.sin(2 * np.pi * 2 * v)))
    elif kind == "plaid":  # crossing bands of two widths, mixed where they cross
        k1, k2 = rng.uniform(2, 6), rng.uniform(6, 14)
        t = 0.5 * ((xx * k1) % 1.0 < 0.3) + 0.3 * ((yy * k1) % 1.0 < 0.3) + 0.2 * ((xx * k2) % 1.0 < 0.2)
        t = t + 0.2 * ((yy * k2) % 1.0 < 0.2)
        t = np.clip(t, 0, 1).astype(float)
    else:
        raise ValueError(f"unknown texture kind {kind!r}")
    rgb = c1[None, None, :] * (1 - t[..., None]) + c2[None, None, :] * t[..., None]
    return (np.clip(rgb, 0, 1) * 255).astype(np.uint8)
