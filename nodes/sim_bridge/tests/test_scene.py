import numpy as np
import pytest
import yaml

from sim_bridge.scene import SceneError, load_scene, parse_scene

SCENE_FILES = ["pick_block.yaml", "knife_cake.yaml", "hammer_nail.yaml", "clutter.yaml"]


@pytest.mark.parametrize("name", SCENE_FILES)
def test_project_scenes_load_and_are_within_reach(scenes_dir, name):
    sc = load_scene(scenes_dir / name)
    for o in sc.objects:
        assert 0.30 <= o.xyz[0] <= 0.60 and abs(o.xyz[1]) <= 0.25, o.id
    if name == "clutter.yaml":
        assert len(sc.objects) >= 5
    if name == "knife_cake.yaml":
        assert sc.target == "cake_1" and {o.type for o in sc.objects} >= {"knife", "cake"}
    if name == "hammer_nail.yaml":
        assert {o.type for o in sc.objects} == {"hammer", "spoon", "board_with_nail"}


def _write(tmp_path, doc):
    p = tmp_path / "s.yaml"
    p.write_text(yaml.safe_dump(doc))
    return p


def _obj(**kw):
    o = {"id": "knife_1", "type": "knife", "variant": 0, "xyz": [0.45, 0.1, 0.0], "yaw": 0.3}
    o.update(kw)
    return o


@pytest.mark.parametrize("doc, pattern", [
    ({"objects": [_obj(type="spork")]}, r"object 'knife_1': unknown object type 'spork'"),
    ({"objects": [_obj(colour="red")]}, r"object 'knife_1': unknown key\(s\) \['colour'\]"),
    ({"objects": [_obj()], "lights": 3}, r"unknown key\(s\) \['lights'\]"),
    ({"objects": [_obj(), _obj(xyz=[0.45, -0.2, 0.0])]}, r"object 'knife_1': duplicate id 'knife_1'"),
    ({"objects": [_obj(xyz=[1.2, 0.0, 0.0])]}, r"object 'knife_1': off the table"),
    ({"objects": [_obj(xyz=[0.45, 0.59, 0.0])]}, r"object 'knife_1': off the table"),
    ({"objects": [_obj(xyz=[0.45, 0.1])]}, r"xyz must be a list of 3 numbers"),
    ({"objects": [_obj(variant=7)]}, r"variant must be an int"),
    ({"objects": [_obj(), _obj(id="knife_2", xyz=[0.46, 0.1, 0.0])]}, r"object 'knife_2': footprint overlaps"),
    ({"objects": [_obj(xyz=[0.05, 0.0, 0.0], yaw=0.0)]}, r"overlaps the robot base"),
    ({"objects": [_obj()], "target": "cake_9"}, r"target 'cake_9'"),
    ({"objects": []}, r"non-empty list"),
])
def test_scene_errors_name_file_object_and_problem(tmp_path, doc, pattern):
    p = _write(tmp_path, doc)
    with pytest.raises(SceneError, match=pattern) as e:
        load_scene(p)
    assert str(p) in str(e.value)


def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(SceneError, match="file not found"):
        load_scene(tmp_path / "nope.yaml")
    p = tmp_path / "bad.yaml"
    p.write_text("objects: [ {id: a")
    with pytest.raises(SceneError, match="not valid YAML"):
        load_scene(p)


def test_seed_jitters_reproducibly():
    doc = {"objects": [_obj()]}
    a = parse_scene(doc, seed_override=5).objects[0].spec
    b = parse_scene(doc, seed_override=5).objects[0].spec
    c = parse_scene(doc).objects[0].spec
    assert a == b
    assert a != c


@pytest.mark.parametrize("disturb, pattern", [
    ({"object": "knife_9", "by": [0.0, 0.05, 0.0]}, r"disturb: 'knife_9' is not the id"),
    ({"object": "knife_1", "by": [0.0, 0.05]}, r"disturb: by must be a list of 3 numbers"),
    ({"object": "knife_1", "by": [0.0, 0.5, 0.0]}, r"at most 0.3 m long"),
    ({"object": "knife_1", "by": [0.0, 0.0, -0.01]}, r"z >= 0"),
    ({"object": "knife_1"}, r"`disturb` must be a mapping with exactly \['by', 'object'\]"),
    ("knife_1", r"`disturb` must be a mapping"),
])
def test_a_bad_disturbance_is_refused_naming_the_problem(tmp_path, disturb, pattern):
    with pytest.raises(SceneError, match=pattern):
        load_scene(_write(tmp_path, {"objects": [_obj()], "disturb": disturb}))


def test_a_disturbance_moves_its_object_once_at_the_first_arm_trajectory(urdf_path, tmp_path):
    from sim_bridge.sim import Simulator
    sc = load_scene(_write(tmp_path, {"objects": [_obj()], "disturb": {"object": "knife_1", "by": [0.02, -0.08, 0.0]}}))
    sim = Simulator(urdf_path, sc)
    p0 = sim.outcome()["objects"]["knife_1"]["position"]
    assert "moved knife_1" in sim.disturb_once()
    sim.step_for(0.5)
    p1 = sim.outcome()["objects"]["knife_1"]["position"]
    assert np.allclose(np.subtract(p1, p0), [0.02, -0.08, 0.0], atol=2e-3), (p0, p1)
    assert sim.disturb_once() is None
    # a reload (reset_scene) arms it again
    sim.load(sc)
    assert sim.disturb_once() is not None


@pytest.mark.parametrize("slip, pattern", [
    ({"object": "knife_9", "after_held_s": 2.0, "by": [0.0, 0.0, 0.0]}, r"slip: 'knife_9' is not the id"),
    ({"object": "knife_1", "after_held_s": 0.0, "by": [0.0, 0.0, 0.0]}, r"after_held_s must be a number of s in \(0, 60\]"),
    ({"object": "knife_1", "after_held_s": float("nan"), "by": [0.0, 0.0, 0.0]}, r"after_held_s must be"),
    ({"object": "knife_1", "after_held_s": "soon", "by": [0.0, 0.0, 0.0]}, r"after_held_s must be"),
    ({"object": "knife_1", "after_held_s": 2.0, "by": [0.0, 0.4, 0.0]}, r"at most 0.3 m long"),
    ({"object": "knife_1", "by": [0.0, 0.0, 0.0]}, r"`slip` must be a mapping with exactly \['after_held_s', 'by', 'object'\]"),
])
def test_a_bad_slip_is_refused_naming_the_problem(tmp_path, slip, pattern):
    with pytest.raises(SceneError, match=pattern):
        load_scene(_write(tmp_path, {"objects": [_obj()], "slip": slip}))


def test_a_slip_is_read_with_its_object_time_and_offset(tmp_path):
    sc = load_scene(_write(tmp_path, {"objects": [_obj()],
                                      "slip": {"object": "knife_1", "after_held_s": 4, "by": [0.0, 0.05, 0.0]}}))
    assert sc.slip == ("knife_1", 4.0, (0.0, 0.05, 0.0))
