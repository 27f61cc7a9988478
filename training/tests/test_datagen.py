"""The generator: deterministic by seed, labels from the tool's part geometry, AED-sim held out."""
import numpy as np
import pytest

from gat_training import AFFORDANCES, TOOLS
from gat_training.datagen.domains import AED_SIM, TRAIN
from gat_training.datagen.render import render_scene


def test_vocabulary_matches_the_object_library():
    import affgrasp_objects as objects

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


def test_train_dr_widens_the_textures_and_keeps_aed_sims_held_out():
    from gat_training.datagen.domains import TRAIN_DR
    from gat_training.datagen.textures import make_texture

    new = set(TRAIN_DR.object_textures) - set(TRAIN.object_textures)
    assert new == {"camo", "voronoi", "marble", "grain", "rings"}
    assert set(TRAIN_DR.table_textures) - set(TRAIN.table_textures) == new
    for kinds in (TRAIN_DR.object_textures, TRAIN_DR.table_textures):
        assert set(kinds).isdisjoint(set(AED_SIM.object_textures + AED_SIM.table_textures) - {"flat"})
    # everything else is the training domain's: objects, colours, lights, cameras
    assert (TRAIN_DR.variants, TRAIN_DR.palette, TRAIN_DR.p_shadows, TRAIN_DR.distance) == (
        TRAIN.variants, TRAIN.palette, TRAIN.p_shadows, TRAIN.distance)
    c1, c2 = np.array([0.9, 0.1, 0.1]), np.array([0.1, 0.1, 0.9])
    for kind in sorted(new):
        a = make_texture(kind, np.random.default_rng(4), c1, c2, n=64)
        b = make_texture(kind, np.random.default_rng(4), c1, c2, n=64)
        assert a.shape == (64, 64, 3) and a.dtype == np.uint8 and np.array_equal(a, b), kind
        # both colours show: a pattern, not a flat fill
        red = (a[..., 0] > a[..., 2]).mean()
        assert 0.02 < red < 0.98, (kind, red)
    views = render_scene(TRAIN_DR, seed=5, scene_index=0)
    assert views and all(v.meta["variant"] in TRAIN.variants for v in views)
