"""A spatula's blade under a pancake, with the real arm and fingers (no DDS): grasp the handle
from above (at its middle or at its front end), lift, pitch the blade front-down, lower it beside
the pancake with its front pressed on the table, slide it under and lift it level again, as the
executor's support primitive does. The judge (`touching`) says the pancake rests on the blade alone. With the blade
at the cell's default friction the same motion pushes the pancake along the table instead."""
import math

import numpy as np
import pytest
import yaml

from sim_bridge import kinematics, scripted
from sim_bridge.scene import parse_scene
from sim_bridge.sim import Simulator

PITCH = math.radians(22)
PRESS = 0.004  # m the blade's front is driven below the table top


def _scene(scenes_dir, spatula_variant, pancake_variant, tool="spatula"):
    """The support scene with the tool's and the pancake's variants, the tool (id `spatula_1`)
    of type `tool`."""
    doc = yaml.safe_load((scenes_dir / "spatula_pancake.yaml").read_text())
    for o in doc["objects"]:
        o["variant"] = {"spatula_1": spatula_variant, "pancake_1": pancake_variant}.get(o["id"], o["variant"])
        if o["id"] == "spatula_1":
            o["type"] = tool
    return parse_scene(doc)


def _slide_under(sim: Simulator, grip: float = 0.0, flip: bool = False) -> dict:
    """The scripted support, the handle grasped `grip` m ahead of its middle; returns the
    outcome after the lift and 2 s held still. With `flip`, then the flip as the executor plans
    it: the blade set down level, its underside 8.5 mm up, turned 85 degrees about the line
    along its axis through the pancake's edge at that height, pushed 3 cm on across the axis,
    raised 6 cm; returns the outcome 1 s after."""
    bm = sim.bm
    b = bm.object_bodies["spatula_1"]
    spec = bm.object_specs["spatula_1"]
    R_obj = sim.data.xmat[b].reshape(3, 3).copy()
    handle = next(g for g in spec.geoms if g.part == "grasp")
    p = sim.data.xpos[b] + R_obj @ (np.array(handle.pos) + [grip, 0.0, 0.0])
    tcp_z = 0.02
    R = scripted.top_down_grasp_rotation(sim, [p[0], p[1], tcp_z + 0.1], math.atan2(R_obj[1, 0], R_obj[0, 0]))
    scripted.move_tcp(sim, [p[0], p[1], tcp_z + 0.1], R, 1.5)
    scripted.move_tcp(sim, [p[0], p[1], tcp_z], R, 1.0)
    scripted.gripper(sim, 0.0, 0.6, settle=0.5)
    scripted.move_tcp(sim, [p[0], p[1], tcp_z + 0.1], R, 1.5)
    assert sim.outcome()["holding"] == "spatula_1"
    # the blade's front edge (its centre), carried rigidly with the tcp from here on
    blade = max((g for g in spec.geoms if g.part == "support"), key=lambda g: g.pos[0] + g.size[0])
    front_body = np.array([blade.pos[0] + blade.size[0], blade.pos[1], blade.pos[2]])
    tcp, R_level = sim.tcp_pose()
    front = sim.data.xpos[b] + sim.data.xmat[b].reshape(3, 3) @ front_body - tcp
    axis = R_obj[:, 0].copy()
    axis[2] = 0.0
    axis /= np.linalg.norm(axis)
    pitch = kinematics.rotation_about(np.cross([0.0, 0.0, 1.0], axis), PITCH)  # the front goes down
    front, R_pitched = pitch @ front, pitch @ R_level
    pancake = sim.data.xpos[bm.object_bodies["pancake_1"]].copy()
    r = bm.object_specs["pancake_1"].geoms[0].size[0]
    # the front edge 1.5 cm short of the pancake, pressed on the table
    start = pancake - axis * (r + 0.015)
    start[2] = -PRESS + blade.size[2]
    start -= front
    scripted.move_tcp(sim, start + [0, 0, 0.06], R_pitched, 2.0)
    scripted.move_tcp(sim, start, R_pitched, 1.5)
    end = start + axis * (2 * r + 0.02)
    scripted.move_tcp(sim, end, R_pitched, 2.5, n=20)
    scripted.move_tcp(sim, end + [0, 0, 0.06], R_level, 2.0, n=20)
    sim.step_for(2.0)
    if not flip:
        return sim.outcome()
    tcp, R = sim.tcp_pose()
    underside = min(sim.data.geom_xpos[g][2] - spec_half_height
                    for g, spec_half_height in _support_geoms(sim))
    low = 0.0085
    scripted.move_tcp(sim, tcp - [0, 0, underside - low], R, 1.0)
    tcp, R = sim.tcp_pose()
    across = np.cross([0.0, 0.0, 1.0], axis)
    # the pancake's edge across the axis, where it lay at the start (as perception saw it)
    pivot = pancake + across * r
    pivot[2] = low
    scripted.turn_tcp(sim, pivot, -axis, math.radians(85), 2.0)
    tcp, R = sim.tcp_pose()
    scripted.move_tcp(sim, tcp + across * 0.03, R, 1.0)
    scripted.move_tcp(sim, tcp + across * 0.03 + [0, 0, 0.06], R, 1.0)
    sim.step_for(1.0)
    return sim.outcome()


def _support_geoms(sim: Simulator):
    """The tool's support geoms (ids) and their half heights."""
    spec = sim.bm.object_specs["spatula_1"]
    out = []
    for k, g in enumerate(x for x in spec.geoms if x.part == "support"):
        out.append((sim.bm.model.geom(f"spatula_1/support/{k}").id, g.size[2]))
    return out


@pytest.mark.parametrize("tool,variant,pancake_variant,grip", [
    ("spatula", 0, 0, 0.0), ("spatula", 2, 1, 0.0), ("spatula", 1, 2, 0.035), ("spatula", 0, 1, 0.035),
    ("trowel", 0, 0, 0.0), ("trowel", 2, 1, 0.0)])
def test_a_pitched_blade_slides_under_the_pancake_and_lifts_it_off_the_table(
        urdf_path, scenes_dir, tool, variant, pancake_variant, grip):
    sim = Simulator(urdf_path, _scene(scenes_dir, variant, pancake_variant, tool))
    blade = sim.bm.model.geom("spatula_1/support/1")
    assert blade.friction[0] == pytest.approx(0.6) and blade.priority[0] >= 1
    out = _slide_under(sim, grip)
    assert out["touching"]["pancake_1"] == ["spatula_1"], out["touching"]["pancake_1"]
    assert out["objects"]["pancake_1"]["lift_height"] >= 0.03
    assert out["objects"]["pancake_1"]["turned_deg"] < 30
    assert out["holding"] == "spatula_1"


@pytest.mark.parametrize("tool,variant,pancake_variant,grip", [
    ("spatula", 0, 0, 0.0), ("spatula", 2, 1, 0.0), ("spatula", 1, 2, 0.035), ("trowel", 0, 0, 0.0)])
def test_the_lifted_pancake_set_down_turned_on_its_edge_and_pushed_over_lands_upside_down(
        urdf_path, scenes_dir, tool, variant, pancake_variant, grip):
    sim = Simulator(urdf_path, _scene(scenes_dir, variant, pancake_variant, tool))
    out = _slide_under(sim, grip, flip=True)
    pancake = out["objects"]["pancake_1"]
    assert pancake["turned_deg"] > 120, pancake
    assert out["touching"]["pancake_1"] == ["world"], out["touching"]["pancake_1"]
    assert out["holding"] == "spatula_1"


def test_a_blade_at_the_default_friction_pushes_the_pancake_along_instead(urdf_path, scenes_dir):
    sim = Simulator(urdf_path, _scene(scenes_dir, 0, 0))
    for k in range(2):
        g = sim.bm.model.geom(f"spatula_1/support/{k}")
        g.friction[0], g.priority[0] = 1.0, 0
    out = _slide_under(sim)
    assert "world" in out["touching"]["pancake_1"], out["touching"]["pancake_1"]
    assert out["objects"]["pancake_1"]["lift_height"] < 0.03
