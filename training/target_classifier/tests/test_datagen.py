import numpy as np

from target_classifier import CLASSES


def test_one_scene_gives_labelled_crops():
    from target_classifier.datagen import render_scene, sample_scene

    rng = np.random.default_rng(1)
    types = ["cake", "knife", "board_with_nail"]
    scene = sample_scene(rng, types, (0, 1))
    assert sorted(p.type for p in scene.objects) == sorted(types)
    objs, rgb = render_scene(scene, rng)
    assert rgb.shape == (480, 640, 3)
    assert objs, "no object seen"
    for t, v, box, n, crop in objs:
        assert t in CLASSES and v in (0, 1)
        assert crop.shape == (224, 224, 3) and crop.dtype == np.uint8
        assert n > 0 and box[2] > 0 and box[3] > 0


def test_split_files(tmp_path):
    from target_classifier.dataset import load_split
    from target_classifier.datagen import generate_split

    generate_split(tmp_path, "test", 1, seed=3, progress=False)
    crops, labels = load_split(tmp_path, "test")
    assert crops.shape == (len(CLASSES), 224, 224, 3)
    assert sorted(labels.tolist()) == list(range(len(CLASSES)))


def test_containers_hold_beans_in_some_scenes_and_the_beans_give_no_crop():
    from target_classifier.datagen import render_scene, sample_scene

    rng = np.random.default_rng(3)
    filled = 0
    for _ in range(6):
        scene = sample_scene(rng, ["bowl", "cup", "knife"], (0, 1))
        beans = [p for p in scene.objects if p.type == "bean"]
        filled += bool(beans)
        # a container's beans lie in it: their ids name it
        assert all(p.id.split("_bean_")[0] in ("bowl_0", "cup_1") for p in beans), [p.id for p in beans]
        objs, _ = render_scene(scene, rng)
        assert sorted(t for t, *_ in objs) == ["bowl", "cup", "knife"]
    assert 0 < filled < 6, filled


def test_half_the_scenes_are_seen_through_the_rgbd_sensor_model(monkeypatch):
    from target_classifier import datagen

    scene = datagen.sample_scene(np.random.default_rng(4), ["cake", "knife"], (0, 1))
    renders = {}
    for p in (0.0, 1.0):
        monkeypatch.setattr(datagen, "REAL_CAMERA_P", p)
        renders[p] = datagen.render_scene(scene, np.random.default_rng(5))[1].astype(np.int16)
    # the sensor's noise: neighbouring pixels of the flat table differ, of the bare render hardly
    rough = {p: np.abs(np.diff(r[400:460, 50:150], axis=1)).mean() for p, r in renders.items()}
    assert rough[1.0] > 1.0 > rough[0.0], rough
