import math

import mujoco
import numpy as np
import pytest

from sim_bridge.camera import CameraRenderer, Intrinsics, optical_pose
from sim_bridge.frames import colourise_depth, save_frame
from sim_bridge.model_builder import CAMERA_NAME
from sim_bridge.scene import load_scene
from sim_bridge.sim import Simulator


@pytest.fixture(scope="module")
def knife_scene(urdf_path, scenes_dir):
    sim = Simulator(urdf_path, load_scene(scenes_dir / "knife_cake.yaml"))
    r = CameraRenderer(sim.bm.model, CAMERA_NAME, 640, 480)
    rgb, depth = r.render(sim.data)
    seg = r.render_segmentation(sim.data)
    r.close()
    return sim, rgb, depth, seg


def _ray_depth(sim, intr, u, v):
    m, d = sim.bm.model, sim.data
    o, R = optical_pose(m, d, sim.bm.camera_id)
    ray = intr.ray(u, v)
    vec = R @ (ray / np.linalg.norm(ray))
    geomid = np.zeros(1, dtype=np.int32)
    # start outside the camera housing (the camera sits inside camera_link's box)
    dist = mujoco.mj_ray(m, d, o, vec, None, 1, sim.bm.link_bodies["camera_link"], geomid)
    return dist / np.linalg.norm(ray), int(geomid[0])


def test_images_have_the_right_shape(knife_scene):
    _, rgb, depth, _ = knife_scene
    assert rgb.shape == (480, 640, 3) and rgb.dtype == np.uint8
    assert depth.shape == (480, 640) and depth.dtype == np.float32
    assert 0.3 < float(depth[depth > 0].min()) and float(depth.max()) < 5.0
    assert rgb.std() > 10  # not a blank image


def test_depth_matches_mj_ray_within_1mm(knife_scene):
    sim, _, depth, _ = knife_scene
    intr = Intrinsics.from_fovy(640, 480, 58.0)
    checked = 0
    rng = np.random.default_rng(1)
    pixels = [(319, 239), (100, 400), (600, 50)] + [tuple(rng.integers([5, 5], [635, 475])) for _ in range(40)]
    for u, v in pixels:
        patch = depth[v - 2:v + 3, u - 2:u + 3]
        if patch.max() - patch.min() > 0.01:  # skip depth edges: sub-pixel placement is ambiguous there
            continue
        z_ray, gid = _ray_depth(sim, intr, u, v)
        assert gid >= 0
        assert abs(float(depth[v, u]) - z_ray) < 1e-3, (u, v, depth[v, u], z_ray, sim.bm.geom_name(gid))
        checked += 1
    assert checked >= 20
    # and on the knife handle and the cake, where the objects are
    for name in ("knife_1/grasp/0", "cake_1/target/1"):
        g = mujoco.mj_name2id(sim.bm.model, mujoco.mjtObj.mjOBJ_GEOM, name)
        p = sim.data.geom_xpos[g] + np.array([0, 0, sim.bm.model.geom_size[g][2] if name.startswith("knife") else
                                              sim.bm.model.geom_size[g][1]])
        o, R = optical_pose(sim.bm.model, sim.data, sim.bm.camera_id)
        u, v = intr.project(R.T @ (p - o))
        u, v = int(round(u)), int(round(v))
        z_ray, gid = _ray_depth(sim, intr, u, v)
        assert sim.bm.geom_name(gid).split("/")[0] == name.split("/")[0]
        assert abs(float(depth[v, u]) - z_ray) < 1e-3


def test_intrinsics_project_a_known_point(knife_scene):
    sim, _, depth, seg = knife_scene
    intr = Intrinsics.from_fovy(640, 480, 58.0)
    f = 240 / math.tan(math.radians(29))
    assert intr.K == pytest.approx([f, 0, 319.5, 0, f, 239.5, 0, 0, 1])
    assert intr.P == pytest.approx([f, 0, 319.5, 0, 0, f, 239.5, 0, 0, 0, 1, 0])
    # the top centre of the cake's icing: project it, the rendered depth there is its depth and the
    # segmentation there is the cake
    m, d = sim.bm.model, sim.data
    g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "cake_1/target/2")
    p = d.geom_xpos[g] + np.array([0.0, 0.0, m.geom_size[g][1]])
    o, R = optical_pose(m, d, sim.bm.camera_id)
    pc = R.T @ (p - o)
    u, v = intr.project(pc)
    ui, vi = int(round(u)), int(round(v))
    assert 0 <= ui < 640 and 0 <= vi < 480
    assert abs(float(depth[vi, ui]) - pc[2]) < 2e-3  # flat top: depth changes < 1 mm per pixel here
    assert seg[vi, ui, 0] == g and seg[vi, ui, 1] == int(mujoco.mjtObj.mjOBJ_GEOM)
    # the image centre looks along the optical axis
    z_ray, _ = _ray_depth(sim, intr, 319.5, 239.5)
    assert z_ray == pytest.approx(float(depth[239:241, 319:321].mean()), abs=2e-3)


def test_save_frame_writes_pngs(knife_scene, tmp_path):
    _, rgb, depth, _ = knife_scene
    paths = save_frame(rgb, depth, tmp_path / "frames", 1.234)
    assert [p.rsplit("/", 1)[1] for p in paths] == ["rgb_000001234.png", "depth_000001234.png"]
    from PIL import Image
    assert Image.open(paths[0]).size == (640, 480)
    assert Image.open(paths[1]).mode == "RGB"
    c = colourise_depth(np.array([[0.0, 1.0], [2.0, np.nan]], dtype=np.float32))
    assert (c[0, 0] == 0).all() and (c[1, 1] == 0).all() and c[0, 1].any()


def test_depth_is_zero_where_nothing_is_seen():
    spec = mujoco.MjSpec()
    spec.visual.quality.offsamples = 0
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 0.1, 0.1], pos=[0, 0, -1.0])
    # looking straight down: the box fills the centre, the rest sees nothing
    spec.worldbody.add_camera(name="c", pos=[0, 0, 0], fovy=60.0)
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    with CameraRenderer(m, "c", 64, 48) as r:
        _, depth = r.render(d)
    assert depth[24, 32] == pytest.approx(0.9, abs=1e-3)
    assert depth[0, 0] == 0.0 and depth[47, 63] == 0.0
    assert np.isfinite(depth).all()


def test_part_labels_name_each_seen_part_of_each_object(knife_scene):
    from sim_bridge.outcome import part_labels

    sim, _, depth, seg = knife_scene
    labels, legend = part_labels(sim.bm, seg)
    assert labels.shape == depth.shape and labels.dtype == np.uint16
    assert len(legend) == len(set(legend))
    seen = {legend[k - 1] for k in np.unique(labels) if k}
    # the knife's handle and blade, the cake, the block and the bottle are all in view
    assert {"knife_1/grasp", "knife_1/cut", "cake_1/target", "block_1/distractor", "bottle_1/distractor"} <= seen
    # a label is exactly the pixels where that part's geoms are rendered; the table is none
    geoms = np.where(seg[..., 1] == int(mujoco.mjtObj.mjOBJ_GEOM), seg[..., 0], -1)
    blade = [g for g, (o, p) in sim.bm.geom_part.items() if (o, p) == ("knife_1", "cut")]
    assert np.array_equal(labels == legend.index("knife_1/cut") + 1, np.isin(geoms, blade))
    table = [g for g in range(sim.bm.model.ngeom) if sim.bm.geom_name(g).startswith("table/")]
    assert not labels[np.isin(geoms, table)].any()
