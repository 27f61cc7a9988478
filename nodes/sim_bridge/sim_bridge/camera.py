"""The cell camera: RGB and depth renders from one MuJoCo camera, and its pinhole intrinsics.

Depth is metric along the optical axis (z of the REP-103 optical frame), float32, aligned with the
colour image (same camera, same pixel grid). Pixels that see no geometry are 0.0.
Intrinsics follow the ROS/OpenCV convention: integer pixel coordinates are pixel centres, so the
principal point of a centred MuJoCo camera is ((w - 1) / 2, (h - 1) / 2) and
fx = fy = (h / 2) / tan(fovy / 2).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np


@dataclass(frozen=True)
class Intrinsics:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def from_fovy(cls, width: int, height: int, fovy_deg: float) -> "Intrinsics":
        f = (height / 2.0) / math.tan(math.radians(fovy_deg) / 2.0)
        return cls(width, height, f, f, (width - 1) / 2.0, (height - 1) / 2.0)

    @property
    def K(self) -> list[float]:
        return [self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0]

    @property
    def P(self) -> list[float]:
        return [self.fx, 0.0, self.cx, 0.0, 0.0, self.fy, self.cy, 0.0, 0.0, 0.0, 1.0, 0.0]

    def project(self, p_optical) -> tuple[float, float]:
        """Pixel (u, v) of a point given in the optical frame (z forward, x right, y down)."""
        x, y, z = p_optical
        return self.fx * x / z + self.cx, self.fy * y / z + self.cy

    def ray(self, u: float, v: float) -> np.ndarray:
        """Direction (optical frame, z = 1) through pixel (u, v)."""
        return np.array([(u - self.cx) / self.fx, (v - self.cy) / self.fy, 1.0])


def optical_pose(model: mujoco.MjModel, data: mujoco.MjData, camera_id: int) -> tuple[np.ndarray, np.ndarray]:
    """World pose (position, 3x3 rotation) of the optical frame of a MuJoCo camera
    (MuJoCo camera: -z forward, +y up; optical: +z forward, +y down)."""
    R_cam = data.cam_xmat[camera_id].reshape(3, 3)
    R_opt = R_cam @ np.diag([1.0, -1.0, -1.0])
    return data.cam_xpos[camera_id].copy(), R_opt


class CameraRenderer:
    """Renders one camera of a model. Create, use and close it in one thread (the GL context)."""

    def __init__(self, model: mujoco.MjModel, camera: str | int, width: int, height: int):
        self.model = model
        self.camera = camera
        self.width, self.height = width, height
        self._r = mujoco.Renderer(model, height=height, width=width)
        flags = self._r.scene.flags
        flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        flags[mujoco.mjtRndFlag.mjRND_SKYBOX] = 0
        self._zfar = float(model.vis.map.zfar * model.stat.extent)
        self._closed = False

    def render(self, data: mujoco.MjData, depth: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
        """(rgb uint8 HxWx3, depth float32 HxW metres or None)."""
        r = self._r
        r.update_scene(data, camera=self.camera)
        # keep shadows off: update_scene copies the renderer's flags into the scene each time
        r.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        r.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        rgb = r.render().copy()
        d = None
        if depth:
            r.enable_depth_rendering()
            try:
                d = r.render().astype(np.float32, copy=True)
            finally:
                r.disable_depth_rendering()
            d[d >= 0.999 * self._zfar] = 0.0
        return rgb, d

    def render_segmentation(self, data: mujoco.MjData) -> np.ndarray:
        """HxWx2 int32: (object id, object type) per pixel; -1 where nothing."""
        r = self._r
        r.update_scene(data, camera=self.camera)
        r.enable_segmentation_rendering()
        try:
            return r.render().copy()
        finally:
            r.disable_segmentation_rendering()

    def close(self) -> None:
        if not self._closed:
            self._r.close()
            self._closed = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
