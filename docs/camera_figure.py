"""Draws docs/camera_rgbd.png: one scene as the bare renders show it and as the cell's camera
model (camera_model: rgbd, cell_sim.yaml's extrinsic error) delivers it, colour and depth.

    MUJOCO_GL=osmesa "$AFFGRASP_PYTHON" docs/camera_figure.py [SCENE (knife_cake_clutter)] [--out PNG]
"""
from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "osmesa")
REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "nodes" / "sim_bridge"))
sys.path.insert(0, str(REPO / "libs" / "affgrasp_objects"))
sys.path.insert(0, str(REPO / "tests" / "data" / "frames"))

import numpy as np  # noqa: E402
from PIL import Image, ImageDraw  # noqa: E402

from render_fixtures import launch_default  # noqa: E402
from sim_bridge.camera import CameraRenderer, Intrinsics  # noqa: E402
from sim_bridge.frames import colourise_depth  # noqa: E402
from sim_bridge.model_builder import CAMERA_NAME, ModelConfig  # noqa: E402
from sim_bridge.rgbd_sensor import RgbdSensor  # noqa: E402
from sim_bridge.scene import load_scene  # noqa: E402
from sim_bridge.sim import Simulator  # noqa: E402


def frames(scene_name: str):
    scene = load_scene(REPO / "launch_configs" / "scenes" / f"{scene_name}.yaml")
    urdf = str(REPO / "urdf" / "affgrasp_arm.urdf")
    out = []
    for error in (None, tuple(launch_default("camera_extrinsic_error"))):
        sim = Simulator(urdf, scene, ModelConfig(camera_extrinsic_error=error) if error else None)
        with CameraRenderer(sim.bm.model, CAMERA_NAME, 640, 480) as r:
            out.append(r.render(sim.data))
    rgb, depth = out[1]
    sensor = RgbdSensor(Intrinsics.from_fovy(640, 480, 58.0).fx, np.random.default_rng([scene.seed % 2**32, 0x5E75]))
    rgb, mm = sensor.look(rgb, depth)
    return out[0], (rgb, mm.astype(np.float32) / 1000.0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scene", nargs="?", default="knife_cake_clutter")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "camera_rgbd.png")
    a = ap.parse_args()
    (rgb0, d0), (rgb1, d1) = frames(a.scene)
    holes = float((d1 == 0).mean() - (d0 == 0).mean())
    panels = [(rgb0, "bare render (camera_model: ideal)"), (colourise_depth(d0), "depth, 32FC1 m"),
              (rgb1, "camera_model: rgbd: noise, exposure, white balance"),
              (colourise_depth(d1), f"depth, 16UC1 mm: noise, {100 * holes:.1f} % more holes (black)")]
    w, h, title = 640, 480, 24
    fig = Image.new("RGB", (2 * w, 2 * (h + title)), "white")
    draw = ImageDraw.Draw(fig)
    for k, (img, label) in enumerate(panels):
        x, y = (k % 2) * w, (k // 2) * (h + title)
        draw.text((x + 8, y + 6), label, fill="black")
        fig.paste(Image.fromarray(img), (x, y + title))
    fig.save(a.out, optimize=True)
    print(f"wrote {a.out} ({a.scene}; holes added {100 * holes:.1f} % of the image)")


if __name__ == "__main__":
    main()
