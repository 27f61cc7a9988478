"""Loose items in containers: a scene fills them in, the judge says where each one is, and a
scripted pour with the real arm and fingers moves them from a mug into a bowl (no DDS)."""
import math

import numpy as np
import pytest

from sim_bridge import scripted
from sim_bridge.scene import SceneError, load_scene, parse_scene
from sim_bridge.sim import Simulator


def _cup_scene(**contents):
    return {"objects": [{"id": "cup_1", "type": "cup", "xyz": [0.40, 0.16, 0.0],
                         "contents": {"type": "bean", "count": 24, **contents}},
                        {"id": "bowl_1", "type": "bowl", "xyz": [0.56, -0.10, 0.0]}]}


def test_contents_are_placed_in_the_cavity_and_judged_in_it(urdf_path):
    sc = parse_scene(_cup_scene())
    beans = [o.id for o in sc.objects if o.type == "bean"]
    assert beans == [f"cup_1_bean_{k}" for k in range(24)]
    sim = Simulator(urdf_path, sc)
    out = sim.outcome()
    assert sorted(out["contents"]["cup_1"]) == sorted(beans)
    assert out["contents"]["bowl_1"] == [] and out["loose_items"] == []
    # a bean put on the table beside the cup is loose; one dropped into the bowl is in it
    for bean, xy in (("cup_1_bean_0", (0.30, 0.30)), ("cup_1_bean_1", (0.56, -0.10))):
        adr = sim.bm.object_qadr[bean]
        sim.data.qpos[adr:adr + 3] = [xy[0], xy[1], 0.02]
    sim.step_for(0.5)
    out = sim.outcome()
    assert out["loose_items"] == ["cup_1_bean_0"]
    assert out["contents"]["bowl_1"] == ["cup_1_bean_1"]


@pytest.mark.parametrize("change,message", [
    ({"objects": [{"id": "k_1", "type": "knife", "xyz": [0.4, 0.0, 0.0], "contents": {"type": "bean", "count": 3}}]},
     "a knife has no cavity"),
    (_cup_scene(type="pebble"), "unknown item type 'pebble'"),
    (_cup_scene(count=0), "count must be an integer in 1..120"),
    (_cup_scene(count=2.5), "count must be an integer"),
    (_cup_scene(count=120), "do not fit in its cavity"),
    (_cup_scene(colour="red"), "unknown key(s) ['colour']"),
])
def test_bad_contents_are_refused_naming_the_object(change, message):
    with pytest.raises(SceneError) as e:
        parse_scene(change, "s.yaml")
    assert message in str(e.value) and "s.yaml" in str(e.value)


def test_a_scripted_pour_empties_the_mug_into_the_bowl_without_spilling_on_the_way(urdf_path, scenes_dir):
    """Grasp the mug's handle from above, lift, carry it level over the bowl, tip it 110 degrees
    about the line from the handle to its axis, hold, level it: the beans end in the bowl."""
    sim = Simulator(urdf_path, load_scene(scenes_dir / "cup_beans_bowl.yaml"))
    n = len(sim.outcome()["contents"]["cup_1"])
    assert n == 16
    b = sim.bm.object_bodies["cup_1"]
    spec = sim.bm.object_specs["cup_1"]
    top_bar = np.array([g.pos for g in spec.geoms if g.part == "grasp"][1])
    R_obj = sim.data.xmat[b].reshape(3, 3)
    p = sim.data.xpos[b] + R_obj @ top_bar
    R = scripted.top_down_grasp_rotation(sim, [p[0], p[1], p[2] + 0.1], math.atan2(R_obj[1, 0], R_obj[0, 0]))
    scripted.move_tcp(sim, [p[0], p[1], p[2] + 0.1], R, 1.5)
    scripted.move_tcp(sim, [p[0], p[1], p[2] - 0.006], R, 1.0)
    scripted.gripper(sim, 0.0, 0.6, settle=0.5)
    scripted.move_tcp(sim, [p[0], p[1], p[2] + 0.094], R, 1.5)
    assert sim.outcome()["holding"] == "cup_1"
    # over the bowl: the mug's axis over its centre, the mug's underside 3 cm above its rim
    tcp, R_tcp = sim.tcp_pose()
    cup_p, cup_R = sim.data.xpos[b].copy(), sim.data.xmat[b].reshape(3, 3).copy()
    axis = cup_p + cup_R @ np.array([*spec.cavity.centre, 0.0]) - tcp
    axis[2] = 0.0
    bowl = sim.data.xpos[sim.bm.object_bodies["bowl_1"]]
    underside_below_tcp = tcp[2] - (cup_p[2] - spec.rest_height)
    over = np.array([bowl[0], bowl[1], 0.06 + 0.03 + underside_below_tcp]) - axis
    scripted.move_tcp(sim, over, R_tcp, 3.0)
    out = sim.outcome()
    assert len(out["contents"]["cup_1"]) == n and out["loose_items"] == [], "spilled on the way"
    a = axis / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    ang = math.radians(110)
    R_tip = (np.eye(3) + math.sin(ang) * K + (1 - math.cos(ang)) * K @ K) @ R_tcp
    scripted.move_tcp(sim, over, R_tip, 3.0, n=40)
    sim.step_for(2.0)
    scripted.move_tcp(sim, over, R_tcp, 2.0, n=40)
    sim.step_for(1.0)
    out = sim.outcome()
    assert out["holding"] == "cup_1"
    in_bowl = len(out["contents"]["bowl_1"])
    assert in_bowl >= 0.8 * n, (in_bowl, out["loose_items"], out["contents"]["cup_1"])
