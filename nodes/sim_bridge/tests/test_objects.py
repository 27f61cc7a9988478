import json
import subprocess
import sys
from pathlib import Path

import mujoco
import numpy as np
import pytest
import yaml

import affgrasp_objects as ol
from sim_bridge import model_builder as mb
from sim_bridge.scene import parse_scene

# The cell's one vocabulary: the library must be it.
VOCABULARY = yaml.safe_load((Path(__file__).resolve().parents[3] / "msgs" / "vocabulary.yaml").read_text())
EXPECTED_AFFORDANCE = dict(VOCABULARY["tools"])
TOOLS = list(EXPECTED_AFFORDANCE)
GRIPPER_MAX_OPENING = 0.09
FINGER_LENGTH = 0.055


def test_library_lists_all_types():
    lib = {e["type"]: e for e in ol.library()}
    for t in TOOLS:
        assert lib[t]["category"] == "tool"
        assert lib[t]["affordance"] == EXPECTED_AFFORDANCE[t]
        assert lib[t]["parts"] == ["grasp", EXPECTED_AFFORDANCE[t]]
    for t in VOCABULARY["targets"]:
        assert lib[t]["category"] == "target" and lib[t]["parts"] == ["target"]
    for t in VOCABULARY["distractors"]:
        assert lib[t]["category"] == "distractor" and lib[t]["parts"] == ["distractor"]
    assert all(e["n_variants"] >= 3 for e in lib.values())


def test_the_library_is_the_cells_vocabulary():
    assert list(ol.AFFORDANCES) == VOCABULARY["affordances"]
    assert ol.TOOL_AFFORDANCE == EXPECTED_AFFORDANCE
    # in the vocabulary's order, which the target classifier's classes follow
    assert ol.types() == TOOLS + VOCABULARY["targets"] + VOCABULARY["distractors"]


def test_held_out_kinds_are_tools_outside_the_library_and_the_vocabulary():
    held = ol.held_out_types()
    assert len(held) >= 3 and not set(held) & set(ol.types())
    assert not set(held) & (set(TOOLS) | set(VOCABULARY["targets"]) | set(VOCABULARY["distractors"]))
    for t in held:
        info = ol.type_info(t)
        assert info.category == "tool" and info.affordance in ol.AFFORDANCES
    assert {e["type"] for e in ol.library()} == set(ol.types())


@pytest.mark.parametrize("obj_type", ol.types() + ol.held_out_types())
def test_every_variant_builds_and_rests_on_its_footprint(obj_type, urdf_path):
    info = ol.type_info(obj_type)
    for v in range(info.n_variants):
        for seed in (0, 7):
            spec = ol.build_object(obj_type, v, seed)
            lo, hi = spec.aabb()
            np.testing.assert_allclose(lo, -hi, atol=1e-12)  # origin at the bounding-box centre
            assert spec.rest_height == pytest.approx(hi[2])
            assert 0.01 < spec.mass < 1.0
            parts = spec.parts()
            if info.category == "tool":
                assert set(parts) == {"grasp", info.affordance}
            else:
                assert parts == [info.category]
    # all variants side by side in one model: it compiles and the names encode instance and part
    spread = 0.9 / max(1, info.n_variants - 1)  # along y, over the table
    objs = [{"id": f"{obj_type}_{v}", "type": obj_type, "variant": v, "xyz": [0.35, -0.45 + spread * v, 0.0]}
            for v in range(info.n_variants)]
    sc = parse_scene({"objects": objs})
    bm = mb.build_model(urdf_path, sc.objects)
    for v in range(info.n_variants):
        iid = f"{obj_type}_{v}"
        b = bm.object_bodies[iid]
        assert bm.body_name(b) == iid
        # a free body, or for a kinematic object (a person's hand) a mocap body the sim moves
        free = mujoco.mj_name2id(bm.model, mujoco.mjtObj.mjOBJ_JOINT, f"{iid}/free")
        assert (free < 0 and bm.model.body_mocapid[b] >= 0) if info.kinematic else free >= 0
        names = [bm.geom_name(g) for g in range(bm.model.ngeom) if bm.model.geom_bodyid[g] == b]
        assert names and all(n.startswith(iid + "/") for n in names)
        assert {ol.parse_geom_name(n)[1] for n in names} == set(ol.build_object(obj_type, v).parts())
        assert bm.model.body_mass[b] == pytest.approx(ol.build_object(obj_type, v).mass)


@pytest.mark.parametrize("tool", TOOLS)
def test_handles_fit_a_top_down_grasp(tool):
    """The handle is narrower than the gripper opening across its long axis and tall (or raised)
    enough that the fingertips close around it above the table."""
    for v in range(ol.type_info(tool).n_variants):
        d = ol.describe_parts(ol.build_object(tool, v))
        g = d["parts"]["grasp"]
        lo, hi = np.array(g["aabb_min"]), np.array(g["aabb_max"])
        width = hi[1] - lo[1]  # tools lie along x: the fingers close along y
        assert width < GRIPPER_MAX_OPENING - 0.02, f"{tool} v{v} handle {width:.3f} m wide"
        top = hi[2] + d["rest_height"]  # above the table
        assert top >= 0.024, f"{tool} v{v} handle top at {top:.3f} m"
        assert hi[2] - lo[2] >= 0.012


def test_realistic_sizes_and_masses():
    for v in range(3):
        k = ol.build_object("knife", v)
        lo, hi = k.aabb()
        assert 0.20 <= hi[0] - lo[0] <= 0.26
        assert 0.08 <= k.mass <= 0.13
        h = ol.build_object("hammer", v)
        assert 0.28 <= h.mass <= 0.5


def test_unknown_type_and_bad_variant():
    with pytest.raises(ol.UnknownObjectType, match="frobnicator"):
        ol.build_object("frobnicator")
    with pytest.raises(ValueError, match="variant"):
        ol.build_object("knife", 9)


def test_describe_parts_names_geoms():
    d = ol.describe_parts(ol.build_object("knife", 0), "knife_1")
    assert d["parts"]["grasp"]["geoms"][0]["name"] == "knife_1/grasp/0"
    assert d["parts"]["cut"]["geoms"][0]["name"] == "knife_1/cut/0"
    # handle at -x, blade at +x
    assert d["parts"]["grasp"]["centroid"][0] < 0 < d["parts"]["cut"]["centroid"][0]


def test_cli_lists_the_library():
    out = subprocess.run([sys.executable, "-m", "affgrasp_objects", "--list", "--json"], capture_output=True,
                         text=True, check=True, cwd=str(__import__("conftest").PKG_ROOT))
    lib = json.loads(out.stdout)
    assert {e["type"] for e in lib} >= set(TOOLS)
