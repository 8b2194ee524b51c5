import numpy as np
import pytest

from phyre_bench.fpa import fpa


def test_identical_frames_score_one_and_static_colours_are_ignored():
    gt = np.zeros((2, 8, 8), np.uint8)
    gt[:, 0] = 6  # black static bar
    gt[0, 4, 4] = 2  # green pixel
    pred = gt.copy()
    pred[:, 1] = 4  # a purple smear is not a moving colour: ignored
    np.testing.assert_allclose(fpa(pred, gt), [1.0, 1.0])


def test_a_misplaced_moving_pixel_costs_two_pixels():
    gt = np.zeros((8, 8), np.uint8)
    gt[2, 2] = 5
    pred = np.zeros((8, 8), np.uint8)
    pred[3, 3] = 5
    assert fpa(pred, gt) == pytest.approx(62 / 64)


def test_shape_mismatch_is_an_error():
    with pytest.raises(ValueError):
        fpa(np.zeros((2, 4, 4)), np.zeros((3, 4, 4)))
