"""The RGB-D sensor model: depth noise growing with range squared, the holes a stereo camera
leaves, millimetre quantisation, colour noise and gains, and the extrinsic error."""
import math

import numpy as np
import pytest

from sim_bridge.camera import CameraRenderer, Intrinsics
from sim_bridge.model_builder import CAMERA_NAME, ModelConfig
from sim_bridge.rgbd_sensor import (RgbdSensor, RgbdSensorConfig, extrinsic_offset, occluded_from_second_imager,
                                    on_depth_edge, specular_highlights)
from sim_bridge.scene import load_scene
from sim_bridge.sim import Simulator

FX = Intrinsics.from_fovy(640, 480, 58.0).fx
GREY = np.full((480, 640, 3), 128, np.uint8)


def sensor(seed=1, **cfg) -> RgbdSensor:
    return RgbdSensor(FX, np.random.default_rng(seed), RgbdSensorConfig(**cfg))


def plane(z: float) -> np.ndarray:
    return np.full((480, 640), z, np.float32)


def test_depth_is_millimetres_and_its_noise_grows_with_range_squared():
    s = sensor()
    spread = {}
    for z in (0.6, 1.2):
        mm = s.depth_mm(plane(z), GREY)
        assert mm.dtype == np.uint16
        read = mm[mm > 0].astype(np.float64) / 1000.0
        assert read.size > 0.99 * mm.size  # a flat grey plane: no holes
        assert abs(read.mean() - z) < 0.0005, (z, read.mean())
        spread[z] = read.std()
        # the model's own sigma, within the millimetre and disparity steps it is quantised to
        assert spread[z] == pytest.approx(float(s.depth_sigma(z)), rel=0.25, abs=0.0006)
    assert 2.5 < spread[1.2] / spread[0.6] < 5.0, spread  # 4 for range squared, less the mm rounding at 0.6 m
    assert s.depth_sigma(1.0) == pytest.approx(0.0023, abs=0.0002)  # a D4xx-like camera at 1 m


def test_out_of_range_and_empty_pixels_read_zero():
    d = plane(1.0)
    d[:, :100] = 0.0  # nothing there
    d[:, 100:200] = 0.1  # nearer than the minimum range
    d[:, 200:300] = 9.0  # beyond the maximum
    mm = sensor().depth_mm(d, GREY)
    assert not mm[:, :300].any()
    assert (mm[:, 310:] > 0).mean() > 0.99


def test_a_near_box_casts_an_occlusion_band_on_its_left_only():
    d = plane(1.2)
    d[:, 300:340] = 0.8  # a box 40 cm nearer, columns 300..339
    occluded = occluded_from_second_imager(np.where(d > 0, FX * 0.05 / d, 0.0))
    band = FX * 0.05 * (1 / 0.8 - 1 / 1.2)  # px the second imager sees past the box's left edge
    cols = np.flatnonzero(occluded[240])
    assert cols.size == pytest.approx(band - 0.5, abs=1.0), (cols, band)  # less the half-pixel margin
    assert cols.max() == 299 and cols.min() >= 300 - band - 1  # just left of the box
    assert not occluded[:, 300:].any()  # the box itself and the right side are seen
    mm = sensor(edge_dropout=0.0).depth_mm(d, GREY)
    assert not mm[:, 300 - cols.size:300].any()
    assert (mm[:, 300:340] > 0).all()


def test_depth_edges_lose_some_pixels_and_flat_areas_none():
    d = plane(1.2)
    d[200:280, 300:400] = 1.0
    edge = on_depth_edge(d, 0.02)
    assert edge[200, 350] and edge[199, 350] and edge[240, 300] and edge[240, 299]
    assert not edge[240, 350] and not edge[100, 100]
    assert edge.sum() == 2 * (2 * 100 + 2 * 80) - 4  # both sides of the outline; no diagonal neighbours
    mm = sensor().depth_mm(d, GREY)
    lost = (mm[edge & ~occluded_from_second_imager(np.where(d > 0, FX * 0.05 / d, 0.0))] == 0).mean()
    assert 0.35 < lost < 0.65  # edge_dropout 0.5


def test_black_loses_about_half_its_depth_white_keeps_it_and_a_highlight_loses_it():
    rgb = np.full((480, 640, 3), 240, np.uint8)  # a white matte surface
    rgb[:, :200] = 0  # black
    rgb[:, 400:] = 120  # grey metal ...
    rgb[300:306, 450:456] = 255  # ... with highlight spots
    rgb[100:106, 500:506] = 255
    mm = sensor().depth_mm(plane(1.0), rgb)
    assert 0.4 < (mm[:, :190] == 0).mean() < 0.6  # dark_dropout 0.5
    white = mm[:, 200:400]
    assert (white > 0).mean() > 0.99  # its border with the black too: a bright area is no highlight
    assert not mm[300:306, 450:456].any() and not mm[100:106, 500:506].any()
    assert (mm[:, 400:] > 0).sum() == 480 * 240 - 2 * 36
    assert specular_highlights(rgb.astype(np.float32).mean(axis=2), 235, 30).sum() == 2 * 36


def test_colour_has_gains_and_noise_that_grows_with_brightness():
    s = sensor(seed=3)
    assert np.all(np.abs(s.gain - 1.0) < 0.6) and not np.allclose(s.gain, 1.0)
    dark, bright = np.full((480, 640, 3), 20, np.uint8), np.full((480, 640, 3), 180, np.uint8)
    out_d, out_b = s.colour(dark).astype(np.float64), s.colour(bright).astype(np.float64)
    for c in range(3):  # each channel's mean is its gain (within the per-frame flicker)
        assert out_b[..., c].mean() == pytest.approx(180 * s.gain[c], rel=0.04)
    assert out_b.std(axis=(0, 1)).mean() > 1.5 * out_d.std(axis=(0, 1)).mean()
    assert 2.0 < out_d[..., 0].std() < 4.0 and 3.0 < out_b[..., 0].std() < 6.0


def test_the_same_seed_gives_the_same_frames():
    d = plane(1.0)
    d[100:200, 100:200] = 0.7
    a, b, c = sensor(seed=5), sensor(seed=5), sensor(seed=6)
    for _ in range(3):
        ra, rb, rc = a.look(GREY, d), b.look(GREY, d), c.look(GREY, d)
        assert np.array_equal(ra[0], rb[0]) and np.array_equal(ra[1], rb[1])
        assert not np.array_equal(ra[1], rc[1])
    # and frame to frame the noise changes
    assert not np.array_equal(a.look(GREY, d)[1], a.look(GREY, d)[1])


@pytest.mark.parametrize("bad, needle", [
    ([0.0] * 5, "6 finite numbers"),
    ([0.0, 0.0, float("nan"), 0.0, 0.0, 0.0], "6 finite numbers"),
    ([0.1, 0.0, 0.0, 0.0, 0.0, 0.0], "at most 0.05 m and 5 deg"),
    ([0.0, 0.0, 0.0, 0.0, 0.0, 0.2], "at most 0.05 m and 5 deg"),
])
def test_a_bad_extrinsic_error_is_refused(bad, needle):
    with pytest.raises(ValueError, match=needle):
        extrinsic_offset(bad)
    with pytest.raises(ValueError, match=needle):
        ModelConfig(camera_extrinsic_error=tuple(bad)).validate()


@pytest.mark.parametrize("field, value", [("baseline", 0.0), ("edge_dropout", 1.5), ("min_range", 5.0),
                                          ("read_noise", -1.0), ("subpixel", float("inf"))])
def test_a_bad_sensor_setting_is_refused(field, value):
    with pytest.raises(ValueError, match=field if field != "min_range" else "below max_range"):
        RgbdSensorConfig(**{field: value}).validate()


def test_the_extrinsic_error_moves_the_rendering_camera_not_the_frame_the_cell_knows(urdf_path, scenes_dir):
    scene = load_scene(scenes_dir / "knife_cake.yaml")
    error = (0.003, -0.002, 0.002, 0.004, -0.003, 0.002)
    exact = Simulator(urdf_path, scene)
    off = Simulator(urdf_path, scene, ModelConfig(camera_extrinsic_error=error))
    # the optical frame (URDF, /camera/pose) is where it was ...
    for a, b in zip(exact.camera_pose(), off.camera_pose()):
        assert np.allclose(a, b)
    # ... the camera that renders is not: moved by the error's translation, turned by its angle
    cid = exact.bm.camera_id
    assert np.linalg.norm(off.data.cam_xpos[cid] - exact.data.cam_xpos[cid]) == pytest.approx(
        math.dist((0, 0, 0), error[:3]), abs=1e-6)
    R = exact.data.cam_xmat[cid].reshape(3, 3).T @ off.data.cam_xmat[cid].reshape(3, 3)
    angle = math.acos(min(1.0, (np.trace(R) - 1) / 2))
    assert angle == pytest.approx(math.dist((0, 0, 0), error[3:]), rel=0.02)
    # and the image moves with it: ~0.3 deg at 1 m is a few pixels
    depths = []
    for sim in (exact, off):
        with CameraRenderer(sim.bm.model, CAMERA_NAME, 640, 480) as r:
            depths.append(r.render(sim.data)[1])
    moved = np.abs(depths[0] - depths[1]) > 0.01
    assert 0.001 < moved.mean() < 0.2


def test_a_rendered_scene_through_the_sensor(urdf_path, scenes_dir):
    sim = Simulator(urdf_path, load_scene(scenes_dir / "knife_cake.yaml"))
    with CameraRenderer(sim.bm.model, CAMERA_NAME, 640, 480) as r:
        rgb, depth = r.render(sim.data)
    out_rgb, mm = sensor().look(rgb, depth)
    assert out_rgb.shape == rgb.shape and out_rgb.dtype == np.uint8
    kept = mm > 0
    assert 0.85 < kept.mean() < 0.995  # holes, but most of the scene is read
    err = mm[kept] / 1000.0 - depth[kept]
    table = kept & (np.abs(depth - 1.0) < 0.2)
    assert np.median(np.abs(mm[table] / 1000.0 - depth[table])) < 0.003
    assert abs(np.median(err)) < 0.001
