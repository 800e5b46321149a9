"""Depth preprocessing: crop, masked resize, normalisation, mask channel."""

from __future__ import annotations

import numpy as np
import pytest

from model.preprocess import DepthError, PreprocessConfig, preprocess_depth


def _scene(h=40, w=60):
    d = np.full((h, w), 500, np.uint16)  # table 0.5 m at scale 0.001
    d[10:20, 25:35] = 450  # a 5 cm tall box in the middle
    return d


def test_shape_height_and_mask():
    x = preprocess_depth(_scene(), 0.001, PreprocessConfig(size=20))
    assert x.shape == (1, 2, 20, 20) and x.dtype.__str__() == "torch.float32"
    h, m = x[0, 0].numpy(), x[0, 1].numpy()
    assert np.all(m == 1)
    assert np.isclose(h.max(), 0.5, atol=1e-5)  # 5 cm / 10 cm range
    assert np.isclose(np.median(h), 0.0, atol=1e-6)  # table → 0


def test_center_square_crop_and_fraction_crop():
    d = _scene()
    d[:, :10] = 300  # a tall ridge at the left edge, outside the central 40×40 square
    x = preprocess_depth(d, 0.001, PreprocessConfig(size=20))
    assert x[0, 0].max() < 0.6
    y = preprocess_depth(d, 0.001, PreprocessConfig(size=20, crop=(0.0, 1.0, 0.0, 0.5)))
    assert y[0, 0].max() > 1.9


def test_invalid_pixels_are_masked_and_ignored_by_the_resize():
    d = _scene()
    d[0:4, 10:14] = 0  # one output pixel (2×2 block at size 20 of a 40×40 crop) fully invalid
    d[4:6, 14:16] = 0
    d[4:6, 16:17] = 0  # half-invalid block next to it: mean of the valid pixels only
    x = preprocess_depth(d, 0.001, PreprocessConfig(size=20))
    m = x[0, 1].numpy()
    assert m[0:2, 0:2].sum() == 0 and m.sum() == 400 - 4 - 1
    assert x[0, 0, 0, 0] == 0  # invalid → 0
    assert abs(float(x[0, 0, 2, 3])) < 1e-5  # valid part averages the table only


@pytest.mark.parametrize(
    "depth,scale,match",
    [
        (np.zeros((20, 20), np.float32), 0.001, "uint16"),
        (np.zeros((20,), np.uint16), 0.001, "shape"),
        (np.zeros((20, 20), np.uint16), -1.0, "depth_scale"),
        (np.zeros((20, 20), np.uint16), float("nan"), "depth_scale"),
        (np.zeros((4, 4), np.uint16), 0.001, "too small"),
    ],
)
def test_bad_depth_is_rejected(depth, scale, match):
    with pytest.raises(DepthError, match=match):
        preprocess_depth(depth, scale)


def test_all_invalid_image_is_fully_masked():
    x = preprocess_depth(np.zeros((16, 16), np.uint16), 0.001, PreprocessConfig(size=8))
    assert float(x[0, 1].sum()) == 0 and float(x[0, 0].abs().sum()) == 0
