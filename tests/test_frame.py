import numpy as np

from scenes.frame import bbox_of


def test_bbox_of_is_the_pixels_extent_and_minus_ones_for_an_empty_mask():
    mask = np.zeros((48, 64), bool)
    assert bbox_of(mask) == (-1, -1, -1, -1)
    mask[5, 7] = True
    assert bbox_of(mask) == (7, 5, 1, 1)
    mask[20:31, 40] = mask[12, 3] = True
    ys, xs = np.nonzero(mask)
    assert bbox_of(mask) == (3, 5, 40 - 3 + 1, 30 - 5 + 1)
    assert bbox_of(mask) == (xs.min(), ys.min(), np.ptp(xs) + 1, np.ptp(ys) + 1)
