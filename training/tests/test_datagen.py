"""The generator: deterministic by seed, labels from the tool's part geometry, AED-sim held out."""
import numpy as np
import pytest

from gat_training import AFFORDANCES, TOOLS
from gat_training.datagen.domains import AED_SIM, TRAIN
from gat_training.datagen.render import render_scene


def test_vocabulary_matches_the_object_library():
    from sim_bridge import objects

    assert tuple(objects.AFFORDANCES) == AFFORDANCES
    assert set(objects.TOOL_AFFORDANCE) == set(TOOLS)


@pytest.fixture(scope="module")
def knife_views():
    return render_scene(TRAIN, seed=5, scene_index=0)  # scene 0 -> TOOLS[0] = knife


def test_deterministic_by_seed(knife_views):
    again = render_scene(TRAIN, seed=5, scene_index=0)
    assert len(again) == len(knife_views) > 0
    for a, b in zip(knife_views, again):
        assert np.array_equal(a.rgb, b.rgb) and np.array_equal(a.label, b.label)
        assert np.array_equal(a.depth_mm, b.depth_mm)
    other = render_scene(TRAIN, seed=6, scene_index=0)
    assert not np.array_equal(other[0].rgb, knife_views[0].rgb)


def test_labels_are_the_tools_parts(knife_views):
    grasp, cut = AFFORDANCES.index("grasp") + 1, AFFORDANCES.index("cut") + 1
    for s in knife_views:
        assert s.rgb.shape == (224, 224, 3) and s.label.shape == (224, 224) and s.depth_mm.dtype == np.uint16
        assert set(np.unique(s.label)) <= {0, grasp, cut}
        assert (s.label > 0).mean() >= 0.03
        assert s.meta["tool"] == "knife" and s.meta["variant"] in TRAIN.variants
        # the tool is nearer than the table behind it
        fg, bg = s.depth_mm[s.label > 0], s.depth_mm[(s.label == 0) & (s.depth_mm > 0)]
        assert np.median(fg) < np.median(bg)
    assert any((s.label == cut).any() for s in knife_views)


def test_aed_sim_uses_unseen_variants_and_distances():
    views = render_scene(AED_SIM, seed=3, scene_index=7)  # TOOLS[7] = shovel
    assert views and all(v.meta["variant"] == 2 for v in views)
    assert all(v.meta["tool"] == "shovel" for v in views)
    assert all(AED_SIM.distance[0] <= v.meta["camera_distance_m"] <= AED_SIM.distance[1] for v in views)
    assert set(TRAIN.variants).isdisjoint(AED_SIM.variants)
    assert set(TRAIN.object_textures).isdisjoint(set(AED_SIM.object_textures) - {"flat"})
