"""The trial runner's "correct affordance" judge (tests/bench/part_iou.py) on label images and
masks made here, where the right IoU is known."""
from __future__ import annotations

import base64
import sys
import zlib
from types import SimpleNamespace

import numpy as np
import pytest

from conftest import REPO

sys.path.insert(0, str(REPO / "tests" / "bench"))
from part_iou import judge_parts, labels_from_json, mask_in_image, overlay  # noqa: E402

LEGEND = ["knife_1/grasp", "knife_1/cut", "cake_1/target", "spoon_1/grasp", "spoon_1/scoop"]


def labels_doc(labels: np.ndarray) -> dict:
    return {"width": labels.shape[1], "height": labels.shape[0], "legend": LEGEND,
            "labels": base64.b64encode(zlib.compress(labels.astype("<u2").tobytes())).decode()}


def mono8(mask: np.ndarray, pad: int = 3):
    """A mono8 image message of `mask` with rows padded to a longer step, as a driver may."""
    h, w = mask.shape
    rows = np.zeros((h, w + pad), dtype=np.uint8)
    rows[:, :w] = mask * 255
    return SimpleNamespace(height=h, width=w, step=w + pad, encoding="mono8", data=rows.tobytes())


def segmentation(graspable: np.ndarray, functional: np.ndarray, x: int, y: int, affordance="cut"):
    h, w = graspable.shape
    box = SimpleNamespace(x_offset=x, y_offset=y, width=w, height=h)
    return SimpleNamespace(box=box, affordance=affordance, graspable_mask=mono8(graspable),
                           functional_mask=mono8(functional))


@pytest.fixture
def scene():
    labels = np.zeros((40, 60), dtype=np.uint16)
    labels[10:20, 5:25] = 1  # the knife's handle: 200 px
    labels[10:20, 25:50] = 2  # its blade: 250 px
    labels[25:35, 5:20] = 4  # a spoon's handle elsewhere
    return labels


def test_labels_round_trip_through_the_services_encoding(scene):
    labels, legend = labels_from_json(labels_doc(scene))
    assert np.array_equal(labels, scene) and legend == LEGEND


def test_a_mask_lands_at_its_box_and_rows_are_read_at_their_step():
    m = np.zeros((3, 4), dtype=bool)
    m[1, 2] = True
    got = mask_in_image(mono8(m), SimpleNamespace(x_offset=10, y_offset=5, width=4, height=3), 20, 10)
    assert got.sum() == 1 and got[6, 12]
    with pytest.raises(ValueError, match="mask for a 5x3 box"):
        mask_in_image(mono8(m), SimpleNamespace(x_offset=0, y_offset=0, width=5, height=3), 20, 10)


def test_the_iou_of_each_area_with_the_chosen_objects_true_part(scene):
    # the box covers the knife: graspable area = the handle exactly; functional area = the blade
    # and 50 px of table beyond it
    g = np.zeros((10, 55), dtype=bool)
    f = np.zeros((10, 55), dtype=bool)
    g[:, 0:20] = True
    f[:, 20:50] = True
    r = judge_parts(segmentation(g, f, 5, 10), *labels_from_json(labels_doc(scene)))
    assert r == {"chosen": "knife_1", "iou_grasp": 1.0, "iou_functional": round(250 / 300, 3)}


def test_areas_on_a_tool_without_the_tasks_part_score_zero(scene):
    # a spoon chosen for "cut": it has no cut part, so the functional area overlaps nothing
    g = np.ones((10, 15), dtype=bool)
    r = judge_parts(segmentation(g, g.copy(), 5, 25), *labels_from_json(labels_doc(scene)))
    assert r["chosen"] == "spoon_1" and r["iou_grasp"] == 1.0 and r["iou_functional"] == 0.0


def test_areas_on_no_object_choose_none(scene):
    g = np.ones((4, 4), dtype=bool)
    r = judge_parts(segmentation(g, g.copy(), 55, 0), *labels_from_json(labels_doc(scene)))
    assert r == {"chosen": None, "iou_grasp": 0.0, "iou_functional": 0.0}


def test_the_overlay_is_a_png_of_the_box(scene, tmp_path):
    g = np.zeros((10, 45), dtype=bool)
    g[:, :20] = True
    labels, legend = labels_from_json(labels_doc(scene))
    overlay(segmentation(g, ~g, 5, 10), labels, legend, "knife_1", tmp_path / "o.png")
    from PIL import Image

    with Image.open(tmp_path / "o.png") as im:
        # the box and 20 px around it, clipped to the 60 x 40 image, three times enlarged
        assert im.size == (3 * 60, 3 * 40)
