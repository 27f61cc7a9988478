"""A scripted top-down grasp driven through the trajectory followers (no DDS)."""
import math

import numpy as np
import pytest

import affgrasp_objects as ol
from sim_bridge import scripted
from sim_bridge.scene import load_scene, parse_scene
from sim_bridge.sim import Simulator


def _grasp_and_lift(sim, obj_id, grasp_z):
    b = sim.bm.object_bodies[obj_id]
    c = np.array(ol.describe_parts(sim.bm.object_specs[obj_id])["parts"].get(
        "grasp", {"centroid": [0, 0, 0]})["centroid"])
    R_obj = sim.data.xmat[b].reshape(3, 3)
    p_handle = sim.data.xpos[b] + R_obj @ c
    yaw = math.atan2(R_obj[1, 0], R_obj[0, 0])
    above = np.array([p_handle[0], p_handle[1], 0.12])
    R = scripted.top_down_grasp_rotation(sim, above, yaw)
    scripted.move_tcp(sim, above, R, 2.0)
    scripted.move_tcp(sim, [p_handle[0], p_handle[1], grasp_z], R, 1.5)
    scripted.gripper(sim, 0.0, 0.6, settle=0.5)
    before = sim.outcome()
    scripted.move_tcp(sim, [p_handle[0], p_handle[1], grasp_z + 0.10], R, 1.5, settle=0.0)
    sim.step_for(2.0)
    return before, sim.outcome()


def test_knife_top_grasp_holds_through_lift_and_hold(urdf_path, scenes_dir):
    sim = Simulator(urdf_path, load_scene(scenes_dir / "knife_cake.yaml"))
    assert not sim.holding()
    before, after = _grasp_and_lift(sim, "knife_1", 0.02)
    assert before["holding"] == "knife_1"
    assert sim.holding()
    k0, k1 = before["objects"]["knife_1"], after["objects"]["knife_1"]
    slip = np.linalg.norm(np.array(k1["pose_in_tcp"][:3]) - np.array(k0["pose_in_tcp"][:3]))
    assert slip < 0.005, f"slip {slip * 1000:.1f} mm"
    # rotation in the grasp stays small too
    q0, q1 = np.array(k0["pose_in_tcp"][3:]), np.array(k1["pose_in_tcp"][3:])
    assert 2 * math.degrees(math.acos(min(1.0, abs(float(q0 @ q1))))) < 5.0
    assert k1["lift_height"] > 0.09
    assert after["lifted"] == ["knife_1"]
    # the fingers touch the handle only
    for finger, geoms in after["finger_contacts"].items():
        assert geoms and all(g.startswith("knife_1/grasp/") for g in geoms), (finger, geoms)
    # the other objects stayed where they were
    for oid in ("cake_1", "block_1", "bottle_1"):
        o = after["objects"][oid]
        assert np.linalg.norm(np.array(o["position"]) - np.array(o["initial_position"])) < 0.002


def test_the_record_of_touches_holds_every_pair_that_touched_since_the_load(urdf_path, scenes_dir):
    """`touched` keeps the finger-on-handle contact after the knife is let go, and never pairs
    the arm with an object it did not reach; `touched_geoms` holds the same by geom."""
    sim = Simulator(urdf_path, load_scene(scenes_dir / "knife_cake.yaml"))
    at_rest = set(sim.outcome()["touched"])
    assert {"cake_1|world", "knife_1|world"} <= at_rest, at_rest
    assert not any("finger" in t for t in at_rest), at_rest
    _grasp_and_lift(sim, "knife_1", 0.02)
    scripted.gripper(sim, 0.04, 0.6, settle=1.0)
    after = sim.outcome()
    assert after["holding"] is None
    touched = set(after["touched"])
    assert {"knife_1|left_finger_link", "knife_1|right_finger_link"} <= touched, touched
    assert not any(t.startswith(("bottle_1|", "block_1|")) and "link" in t for t in touched), touched
    # the same record by geom, as `contacts` names them: the fingers on the handle's geoms only
    geoms = [(k["geom1"], k["geom2"]) for k in after["touched_geoms"]]
    on_knife = {g for pair in geoms if any("finger" in x for x in pair) for g in pair if g.startswith("knife_1/")}
    assert on_knife and all(g.startswith("knife_1/grasp/") for g in on_knife), on_knife
    assert all(a < b for a, b in geoms) and len(set(geoms)) == len(geoms), geoms


def test_block_pick_at_its_reported_position(urdf_path, scenes_dir):
    """The tcp at the block's reported position (its centre) grasps it: fingertips 15 mm below."""
    sim = Simulator(urdf_path, load_scene(scenes_dir / "pick_block.yaml"))
    z = sim.outcome()["objects"]["block_1"]["position"][2]
    assert z == pytest.approx(0.03, abs=1e-3)
    before, after = _grasp_and_lift(sim, "block_1", z)
    assert before["holding"] == "block_1" and after["holding"] == "block_1"
    assert after["lifted"] == ["block_1"]
    assert 0.09 <= after["objects"]["block_1"]["lift_height"] <= 0.11
    assert after["gripper_opening"] == pytest.approx(0.04, abs=0.003)
    slip = np.linalg.norm(np.array(after["objects"]["block_1"]["pose_in_tcp"][:3]) -
                          np.array(before["objects"]["block_1"]["pose_in_tcp"][:3]))
    assert slip < 0.003, f"slip {slip * 1000:.1f} mm"
    for finger, geoms in after["finger_contacts"].items():
        assert geoms and all(g.startswith("block_1/") for g in geoms), (finger, geoms)


TOOLS = ["fork", "hammer", "knife", "scissors", "pan", "cup", "spoon", "ladle", "spatula", "shovel", "trowel",
         "screwdriver"]


@pytest.mark.parametrize("tool", TOOLS)
def test_every_tool_lifts_by_its_handle(urdf_path, tool):
    """Top-down grasp on the handle, at the handle point nearest the centre of mass, fingertips
    clear of the table: held through a 10 cm lift and a 2 s hold, touching the handle only."""
    sc = parse_scene({"objects": [{"id": "t_1", "type": tool, "xyz": [0.45, 0.0, 0.0], "yaw": 0.4}]})
    sim = Simulator(urdf_path, sc)
    spec = sim.bm.object_specs["t_1"]
    g = ol.describe_parts(spec)["parts"]["grasp"]
    lo, hi = np.array(g["aabb_min"]), np.array(g["aabb_max"])
    com = sum(np.array(x.pos) * x.mass for x in spec.geoms) / spec.mass
    c = np.array([np.clip(com[0], lo[0] + 0.015, hi[0] - 0.015), g["centroid"][1], g["centroid"][2]])
    b = sim.bm.object_bodies["t_1"]
    R_obj = sim.data.xmat[b].reshape(3, 3)
    p = sim.data.xpos[b] + R_obj @ c
    top = sim.data.xpos[b][2] + hi[2]
    # tcp 15 mm above the fingertips: tips >= 5 mm above the table, fingers reaching <= 5.5 cm down
    gz = min(max(0.02, top - 0.055 + 0.02), top - 0.005)
    R = scripted.top_down_grasp_rotation(sim, [p[0], p[1], top + 0.1], math.atan2(R_obj[1, 0], R_obj[0, 0]))
    scripted.move_tcp(sim, [p[0], p[1], top + 0.1], R, 1.5)
    scripted.move_tcp(sim, [p[0], p[1], gz], R, 1.0)
    scripted.gripper(sim, 0.0, 0.6, settle=0.5)
    before = sim.outcome()
    scripted.move_tcp(sim, [p[0], p[1], gz + 0.10], R, 1.5, settle=0.0)
    sim.step_for(2.0)
    after = sim.outcome()
    assert after["holding"] == "t_1"
    assert after["objects"]["t_1"]["lift_height"] > 0.09
    slip = np.linalg.norm(np.array(after["objects"]["t_1"]["pose_in_tcp"][:3]) -
                          np.array(before["objects"]["t_1"]["pose_in_tcp"][:3]))
    assert slip < 0.005, f"{tool}: slip {slip * 1000:.1f} mm"
    for finger, geoms in after["finger_contacts"].items():
        assert geoms and all(x.startswith("t_1/grasp/") for x in geoms), (finger, geoms)


def test_a_scene_slip_takes_the_held_tool_out_once_it_was_held_long_enough(urdf_path, scenes_dir, tmp_path):
    """`slip` waits until its object has been held (ground truth) for its time, then lays it at
    rest where it lay at the start, moved by its offset; the fingers then close on nothing."""
    import yaml
    doc = yaml.safe_load((scenes_dir / "knife_cake.yaml").read_text())
    doc["slip"] = {"object": "knife_1", "after_held_s": 5.0, "by": [0.0, 0.05, 0.0]}
    path = tmp_path / "slip.yaml"
    path.write_text(yaml.safe_dump(doc))
    sim = Simulator(urdf_path, load_scene(path))
    start = np.array(sim.outcome()["objects"]["knife_1"]["position"])
    before, after = _grasp_and_lift(sim, "knife_1", 0.02)  # held for about 4 s by its end
    assert before["holding"] == "knife_1" and after["holding"] == "knife_1"
    assert sim.take_events() == []
    sim.step_for(2.0)
    events = sim.take_events()
    assert len(events) == 1 and "took knife_1 out of the gripper" in events[0], events
    sim.step_for(1.0)
    out = sim.outcome()
    assert out["holding"] is None
    assert sim.joint_state().position[-2] < 0.002, "the fingers did not close on nothing"
    p = np.array(out["objects"]["knife_1"]["position"])
    assert np.allclose(p - start, [0.0, 0.05, 0.0], atol=3e-3), (start, p)
    # once only
    sim.step_for(0.5)
    assert sim.take_events() == []
