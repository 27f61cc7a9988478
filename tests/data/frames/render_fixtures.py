"""Render the sim frames the Rust crates' tests share (affgrasp_fixtures) from the sim bridge (no DDS).

Per scene NAME it writes, into --out:
  NAME_depth.png   16-bit grey, depth along the optical axis in units of 0.1 mm (0 = no data)
  NAME_rgb.png     8-bit RGB
  NAME_labels.png  8-bit grey, per-pixel label index (legend in NAME.json; 0 = nothing rendered)
  NAME.json        intrinsics, camera pose in base_link, the joint positions /joint_states gives,
                   the label legend, and every object geom's pose and size in base_link
                   (ground-truth geometry)

Usage (from the repository root, in the sim bridge's venv, which scripts/setup.sh makes):
  MUJOCO_GL=osmesa "$AFFGRASP_PYTHON" tests/data/frames/render_fixtures.py \
      knife_cake clutter hammer_nail empty knife_cake_clutter knife_cake_tall
Each NAME is a scene of launch_configs/scenes; `empty` is the bare table. --out defaults to this
script's folder. With --camera rgbd the frame is what the cell's launch files give the nodes: the
RGB-D sensor model (sim_bridge/rgbd_sensor.py, seeded as the node seeds it) and the camera off by
cell_sim.yaml's extrinsic error (the pose in NAME.json stays the nominal one the cell knows); the
files are then NAME_rgbd_*.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "osmesa")
REPO = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(REPO / "nodes" / "sim_bridge"))
sys.path.insert(0, str(REPO / "libs" / "affgrasp_objects"))

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402

from sim_bridge.camera import CameraRenderer, Intrinsics  # noqa: E402
from sim_bridge.model_builder import CAMERA_NAME, ModelConfig  # noqa: E402
from sim_bridge.rgbd_sensor import RgbdSensor  # noqa: E402
from affgrasp_objects import parse_geom_name  # noqa: E402
from sim_bridge.scene import Scene, load_scene  # noqa: E402
from sim_bridge.sim import Simulator  # noqa: E402

WIDTH, HEIGHT, FOVY = 640, 480, 58.0


def launch_default(arg: str):
    """An argument's default in launch_configs/cell_sim.yaml, read as YAML."""
    import yaml
    text = (REPO / "launch_configs" / "cell_sim.yaml").read_text()
    return yaml.safe_load(yaml.safe_load(text)["arguments"][arg]["default"])


def render(name: str, out: Path, camera: str = "ideal") -> None:
    urdf = str(REPO / "urdf" / "affgrasp_arm.urdf")
    if name == "empty":
        scene = Scene(path="<empty>", objects=())
    else:
        scene = load_scene(REPO / "launch_configs" / "scenes" / f"{name}.yaml")
    config = None
    if camera == "rgbd":
        config = ModelConfig(camera_extrinsic_error=tuple(launch_default("camera_extrinsic_error")))
    sim = Simulator(urdf, scene, config)
    m, d = sim.bm.model, sim.data
    with CameraRenderer(m, CAMERA_NAME, WIDTH, HEIGHT) as r:
        rgb, depth = r.render(d)
        seg = r.render_segmentation(d)
    if camera == "rgbd":
        sensor = RgbdSensor(Intrinsics.from_fovy(WIDTH, HEIGHT, FOVY).fx,
                            np.random.default_rng([scene.seed % 2**32, 0x5E75]))
        rgb, mm = sensor.look(rgb, depth)
        depth = mm.astype(np.float32) / 1000.0
        name = f"{name}_rgbd"
    # per-pixel labels: (instance, part) for object geoms, "table", "robot", "world"
    legend: list[dict] = [{"kind": "none"}]
    index: dict[tuple, int] = {}
    labels = np.zeros((HEIGHT, WIDTH), dtype=np.uint8)
    link_bodies = set(sim.bm.link_bodies.values())
    for gid in np.unique(seg[..., 0]):
        if gid < 0:
            continue
        sel = (seg[..., 0] == gid) & (seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM))
        if not sel.any():
            continue
        gname = sim.bm.geom_name(int(gid))
        parsed = parse_geom_name(gname)
        if parsed is not None and parsed[0] in sim.bm.object_bodies:
            key = ("object", parsed[0], parsed[1])
        elif gname.startswith("table/"):
            key = ("table",)
        elif int(m.geom_bodyid[gid]) in link_bodies:
            key = ("robot",)
        else:
            key = ("world",)
        if key not in index:
            index[key] = len(legend)
            entry = {"kind": key[0]}
            if key[0] == "object":
                entry.update(instance=key[1], part=key[2])
            legend.append(entry)
        labels[sel] = index[key]
    geoms = []
    for gid in range(m.ngeom):
        parsed = parse_geom_name(sim.bm.geom_name(gid))
        if parsed is None or parsed[0] not in sim.bm.object_bodies:
            continue
        geoms.append({
            "instance": parsed[0], "part": parsed[1],
            "type": int(m.geom_type[gid]), "size": [float(x) for x in m.geom_size[gid]],
            "pos": [float(x) for x in d.geom_xpos[gid]],
            "rot": [float(x) for x in d.geom_xmat[gid]],  # row-major 3x3, geom frame in base_link
        })
    pos, quat = sim.camera_pose()
    js = sim.joint_state()
    intr = Intrinsics.from_fovy(WIDTH, HEIGHT, FOVY)
    meta = {
        "scene": name, "camera": camera, "width": WIDTH, "height": HEIGHT,
        "fx": intr.fx, "fy": intr.fy, "cx": intr.cx, "cy": intr.cy,
        "depth_unit_m": 1e-4,
        "camera_position": [float(x) for x in pos], "camera_quat_wxyz": [float(x) for x in quat],
        "joint_positions": dict(zip(js.names, js.position)),  # what /joint_states says at this frame
        "labels": legend, "geoms": geoms,
    }
    q = np.clip(np.round(depth / 1e-4), 0, 65535).astype(np.uint16)
    Image.fromarray(q).save(out / f"{name}_depth.png", optimize=True)
    Image.fromarray(rgb).save(out / f"{name}_rgb.png", optimize=True)
    Image.fromarray(labels).save(out / f"{name}_labels.png", optimize=True)
    (out / f"{name}.json").write_text(json.dumps(meta, indent=1) + "\n")
    print(name, "labels:", legend)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent)
    ap.add_argument("--camera", choices=("ideal", "rgbd"), default="ideal")
    ap.add_argument("scenes", nargs="+")
    a = ap.parse_args()
    a.out.mkdir(parents=True, exist_ok=True)
    for s in a.scenes:
        render(s, a.out, a.camera)


if __name__ == "__main__":
    main()
