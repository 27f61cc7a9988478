"""What a real RGB-D camera makes of the ideal renders: noisy, holed, quantised depth and noisy,
exposed, white-balanced colour.

Depth is modelled on an active stereo camera (an Intel RealSense D4xx-like sensor) with its
second imager `baseline` metres along +x of the optical frame:
- The matcher finds disparity d = f b / z to within `disparity_noise_px` (Gaussian) and quantises
  it to 1/`subpixel` px, so the depth noise grows with distance squared: sigma_z = z^2 sigma_d / (f b)
  (2.3 mm at 1 m with the defaults and the cell's 433 px focal length).
- No depth where the second imager cannot see the point (the occlusion band beside a near edge),
  on some pixels at depth edges (mixed pixels the matcher rejects), on some pixels of dark
  surfaces (little IR comes back), on specular highlights (shiny surfaces), and outside
  [min_range, max_range].
- Out as a driver publishes it: 16UC1, millimetres, 0 = no reading.

Colour gets per-scene exposure and white-balance gains, a small per-frame exposure flicker, and
shot plus read noise on each pixel.

Everything random comes from a numpy Generator the caller seeds: the same seed and frame sequence
give the same images. Per-pixel noise is read at random offsets from banks drawn once (two frames'
worth), which costs a third of drawing it afresh each frame.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MODELS = ("ideal", "rgbd")


@dataclass(frozen=True)
class RgbdSensorConfig:
    baseline: float = 0.05  # m, between the two imagers
    disparity_noise_px: float = 0.05  # px, standard deviation of the matched disparity
    subpixel: int = 32  # disparity steps per pixel
    min_range: float = 0.2  # m
    max_range: float = 4.0  # m
    edge_jump: float = 0.02  # m: neighbours further apart in depth than this make an edge
    edge_dropout: float = 0.5  # chance that a pixel on a depth edge has no reading
    dark_level: float = 25.0  # 8-bit luminance below which readings start to go missing
    dark_dropout: float = 0.5  # chance of no reading on a black pixel, falling to 0 at dark_level
    highlight_level: float = 235.0  # luminance of a specular highlight, at least ...
    highlight_contrast: float = 30.0  # ... this much above the mean of its 15 x 15 px surroundings, a spot
    exposure_sigma: float = 0.12  # log-normal spread of the scene's exposure gain
    white_balance_sigma: float = 0.04  # spread of each channel's gain
    flicker_sigma: float = 0.01  # per-frame exposure change
    read_noise: float = 1.5  # 8-bit levels, standard deviation
    shot_noise: float = 0.08  # variance per level of signal

    def validate(self) -> None:
        positive = ("baseline", "subpixel", "min_range", "max_range", "edge_jump")
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"camera {name} must be a finite number > 0, got {v!r}")
        for name in ("disparity_noise_px", "exposure_sigma", "white_balance_sigma", "flicker_sigma",
                     "read_noise", "shot_noise", "dark_level", "highlight_level", "highlight_contrast"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0):
                raise ValueError(f"camera {name} must be a finite number >= 0, got {v!r}")
        for name in ("edge_dropout", "dark_dropout"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"camera {name} must be in [0, 1], got {getattr(self, name)}")
        if self.min_range >= self.max_range:
            raise ValueError(f"camera min_range {self.min_range} must be below max_range {self.max_range}")


class RgbdSensor:
    """One camera's sensor model over a scene. `look` turns an ideal render into a sensor frame."""

    def __init__(self, fx: float, rng: np.random.Generator, config: RgbdSensorConfig | None = None):
        self.cfg = config or RgbdSensorConfig()
        self.cfg.validate()
        if not (math.isfinite(fx) and fx > 0):
            raise ValueError(f"focal length must be > 0 px, got {fx}")
        self.fx = float(fx)
        self.rng = rng
        c = self.cfg
        # the scene's exposure and white balance: fixed for the camera's life, as auto-exposure settles
        self.gain = np.exp(rng.normal(0.0, c.exposure_sigma)) * rng.normal(1.0, c.white_balance_sigma, 3)
        self.gain = self.gain.astype(np.float32)
        self._normal: np.ndarray | None = None
        self._uniform: np.ndarray | None = None

    def _draw(self, bank: str, shape: tuple[int, ...]) -> np.ndarray:
        """`shape` values from the named bank (standard normal or uniform [0, 1)), from a random offset."""
        n = math.prod(shape)
        have = getattr(self, "_" + bank)
        if have is None or have.size < 2 * n:
            make = self.rng.standard_normal if bank == "normal" else self.rng.random
            have = make(2 * n, dtype=np.float32)
            setattr(self, "_" + bank, have)
        start = int(self.rng.integers(0, have.size - n + 1))
        return have[start:start + n].reshape(shape)

    def depth_sigma(self, z: np.ndarray | float) -> np.ndarray | float:
        """Standard deviation of the depth reading at range z, m (before quantisation)."""
        return np.square(z) * self.cfg.disparity_noise_px / (self.fx * self.cfg.baseline)

    def look(self, rgb: np.ndarray, depth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rgb uint8 HxWx3, depth uint16 HxW millimetres, 0 = none) from an ideal render
        (rgb uint8, depth float32 metres, 0 where nothing)."""
        return self.colour(rgb), self.depth_mm(depth, rgb)

    def colour(self, rgb: np.ndarray) -> np.ndarray:
        c, rng = self.cfg, self.rng
        x = rgb.astype(np.float32)
        x *= self.gain * np.float32(1.0 + rng.normal(0.0, c.flicker_sigma))
        sigma = np.sqrt(np.float32(c.read_noise ** 2) + np.float32(c.shot_noise) * np.maximum(x, 0.0))
        x += sigma * self._draw("normal", x.shape)
        return np.clip(np.rint(x), 0, 255).astype(np.uint8)

    def depth_mm(self, depth: np.ndarray, rgb: np.ndarray) -> np.ndarray:
        c = self.cfg
        z = depth.astype(np.float32)
        valid = (z >= c.min_range) & (z <= c.max_range)
        fb = np.float32(self.fx * c.baseline)
        disp = np.where(valid, fb / np.where(valid, z, 1.0), 0.0)
        valid &= ~occluded_from_second_imager(disp)
        dice = self._draw("uniform", z.shape)
        valid &= ~(on_depth_edge(z, c.edge_jump) & (dice < c.edge_dropout))
        lum = rgb.astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)
        p_dark = c.dark_dropout * np.clip(1.0 - lum / max(c.dark_level, 1e-6), 0.0, 1.0)
        valid &= ~(np.roll(dice, 1) < p_dark)  # independent of the edge dice on the same pixel
        valid &= ~specular_highlights(lum, c.highlight_level, c.highlight_contrast)
        noisy = disp + c.disparity_noise_px * self._draw("normal", z.shape)
        noisy = np.rint(noisy * c.subpixel) / c.subpixel
        valid &= noisy > 0
        z_read = np.where(valid, fb / np.where(valid, noisy, 1.0), 0.0)
        valid &= (z_read >= c.min_range) & (z_read <= c.max_range)
        return np.where(valid, np.rint(z_read * 1000.0), 0).astype(np.uint16)


def occluded_from_second_imager(disparity: np.ndarray) -> np.ndarray:
    """Pixels the second imager (at +x) cannot see: a nearer point to their right lands at or left
    of where they land in its image. `disparity` is px, 0 where there is no surface."""
    w = disparity.shape[1]
    u = np.arange(w, dtype=np.float32)
    seen_at = np.where(disparity > 0, u - disparity, np.inf)
    # the least landing column of every pixel right of each pixel (suffix minimum, exclusive)
    right_min = np.minimum.accumulate(seen_at[:, ::-1], axis=1)[:, ::-1]
    right_min = np.concatenate([right_min[:, 1:], np.full((disparity.shape[0], 1), np.inf)], axis=1)
    return (disparity > 0) & (right_min < seen_at - 0.5)


def specular_highlights(lum: np.ndarray, level: float, contrast: float, box: int = 15) -> np.ndarray:
    """Bright spots: luminance at least `level`, `contrast` above the mean of the surrounding box,
    and less than a third of that box as bright (a white matte surface is bright all over, its
    border too; a highlight on metal is a spot)."""
    def box_mean(x: np.ndarray) -> np.ndarray:
        h, w = x.shape
        s = np.pad(x.astype(np.float64), box // 2 + 1, mode="edge").cumsum(0).cumsum(1)  # float64: exact sums
        return (s[box:box + h, box:box + w] - s[:h, box:box + w] - s[box:box + h, :w] + s[:h, :w]) / (box * box)

    bright = lum >= level
    if not bright.any():
        return bright
    return bright & (lum - box_mean(lum) > contrast) & (box_mean(bright) < 1 / 3)


def on_depth_edge(z: np.ndarray, jump: float) -> np.ndarray:
    """Pixels with a 4-neighbour more than `jump` metres nearer or further (no reading counts as far)."""
    far = np.where(z > 0, z, np.inf)
    edge = np.zeros(z.shape, dtype=bool)
    with np.errstate(invalid="ignore"):  # inf - inf where both have no reading: nan, not an edge
        dx = np.abs(np.diff(far, axis=1)) > jump
        dy = np.abs(np.diff(far, axis=0)) > jump
    edge[:, 1:] |= dx
    edge[:, :-1] |= dx
    edge[1:, :] |= dy
    edge[:-1, :] |= dy
    return edge


def extrinsic_offset(error: list[float] | tuple[float, ...]) -> tuple[list[float], list[float]]:
    """(position, quaternion w x y z) of the rendering camera in the optical frame the cell knows,
    from [x, y, z (m), roll, pitch, yaw (rad)] of error in that frame: the MuJoCo camera looks
    along its -z, so the optical frame's half turn about x is composed in."""
    if len(error) != 6 or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in error):
        raise ValueError(f"camera_extrinsic_error must be 6 finite numbers [x y z roll pitch yaw], got {list(error)}")
    x, y, z, roll, pitch, yaw = (float(v) for v in error)
    if max(abs(x), abs(y), abs(z)) > 0.05 or max(abs(roll), abs(pitch), abs(yaw)) > math.radians(5):
        raise ValueError("camera_extrinsic_error is a calibration error: at most 0.05 m and 5 deg on each axis, "
                         f"got {list(error)}")
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    q_err = (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy,
             cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)
    return [x, y, z], _qmul(q_err, (0.0, 1.0, 0.0, 0.0))


def _qmul(a, b) -> list[float]:
    aw, ax, ay, az = a
    bw, bx, by, bz = b
    return [aw * bw - ax * bx - ay * by - az * bz, aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx, aw * bz + ax * by - ay * bx + az * bw]
