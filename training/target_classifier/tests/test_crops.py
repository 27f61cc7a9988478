import numpy as np
import pytest

from target_classifier.crops import CropParams, crop_rgb, mask_box, window_around


def test_window_matches_the_rust_rule():
    # the same cases as nodes/detector/src/crops.rs's unit tests
    w = window_around((100, 50, 40, 20), 640, 480)
    assert (w.side, w.x0, w.y0) == (52, 94, 34)
    w = window_around((0, 0, 100, 100), 640, 480)
    assert (w.x0, w.y0, w.side) == (0, 0, 130)
    w = window_around((0, 0, 640, 480), 640, 480)
    assert w.x0 < 0 and w.y0 < 0
    assert window_around((10, 10, 5, 5), 640, 480).side == 48  # min_side
    with pytest.raises(ValueError):
        window_around((0, 0, 0, 5), 640, 480)


def test_crop_of_a_rectangle_is_centred_and_padded():
    img = np.zeros((480, 640, 3), np.uint8)
    img[200:240, 300:380] = (255, 0, 0)
    crop, win = crop_rgb(img, (300, 200, 80, 40))
    assert crop.shape == (224, 224, 3) and crop.dtype == np.uint8
    red = crop[..., 0] > 127
    assert mask_box(red) is not None
    x, y, w, h = mask_box(red)
    assert abs((x + w / 2) - 112) <= 2 and abs((y + h / 2) - 112) <= 2
    # a window past the border is padded with pad_rgb
    crop, win = crop_rgb(img, (0, 0, 640, 480), CropParams(pad_rgb=(7, 8, 9)))
    assert tuple(crop[0, 0]) == (7, 8, 9)
