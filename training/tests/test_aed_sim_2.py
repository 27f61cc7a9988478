"""AED-sim-2, the second held-out set: everything it renders is new to every training domain and to
AED-sim, and rendering it again gives the frozen set whose hashes are in the repository."""
import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from gat_training.datagen.dataset import DatasetError, generate
from gat_training.datagen.domains import AED_SIM, AED_SIM_2, DOMAINS
from gat_training.datagen.frozen import check, fingerprint

FROZEN = Path(__file__).resolve().parents[1] / "results" / "aed_sim_2.json"
OTHERS = [d for d in DOMAINS.values() if d.name != AED_SIM_2.name]


def test_aed_sim_2_renders_nothing_another_domain_renders():
    for d in OTHERS:
        assert not set(AED_SIM_2.variants) & set(d.variants), d.name
        assert not set(AED_SIM_2.object_textures) - {"flat"} & set(d.object_textures), d.name
        assert not set(AED_SIM_2.table_textures) & set(d.table_textures), d.name
        lo, hi = AED_SIM_2.instance_seed_range
        assert hi <= d.instance_seed_range[0] or lo >= d.instance_seed_range[1], d.name
        assert AED_SIM_2.palette != d.palette and AED_SIM_2.light_scheme != d.light_scheme, d.name
    # its camera distances lie between training's and AED-sim's, overlapping both a little
    assert AED_SIM_2.distance[1] < AED_SIM.distance[1]


def test_the_frozen_set_renders_again_crop_for_crop(tmp_path):
    frozen = json.loads(FROZEN.read_text())
    g = frozen["generator"]
    assert (g["domain"], frozen["count"]) == ("aed_sim_2", 720) and len(frozen["crops"]) == 720
    # its first 12 crops (3 scenes), with one worker: the same pixels as the whole set's
    out = generate(tmp_path / "first", "aed_sim_2", 12, g["seed"], workers=1, progress=False)
    check(out, FROZEN, first=12)
    index = json.loads((out / "index.json").read_text())
    assert {s["variant"] for s in index["samples"]} == {3}


def test_a_set_that_is_not_the_frozen_one_is_refused(tmp_path):
    out = generate(tmp_path / "other", "aed_sim_2", 4, 7, workers=1, progress=False)
    with pytest.raises(DatasetError, match="seed 7, the frozen set is aed_sim_2 seed 2026"):
        check(out, FROZEN, first=4)
    # a crop changed after rendering
    out = generate(tmp_path / "first", "aed_sim_2", 4, 2026, workers=1, progress=False)
    check(out, FROZEN, first=4)
    label = out / "label" / "000002.png"
    a = np.asarray(Image.open(label)).copy()
    a[0, 0] = 1 - min(a[0, 0], 1)
    Image.fromarray(a).save(label)
    with pytest.raises(DatasetError, match=r"1 of 4 crops differ .*\(first: 000002\)"):
        check(out, FROZEN, first=4)
    assert fingerprint(out)["crops"][2] != json.loads(FROZEN.read_text())["crops"][2]
