"""A sample's crops (egomine.mining.crop)."""

from __future__ import annotations

import numpy as np

from egomine.mining.crop import crop_box, crop_depth


def test_the_crop_grows_by_a_share_of_the_longer_side_outward_to_whole_pixels():
    assert crop_box((100.0, 50.0, 140.0, 60.0), 0.25, (456, 256)) == (90, 40, 151, 71)
    assert crop_box((100.5, 50.5, 139.2, 59.7), 0.0, (456, 256)) == (100, 50, 141, 61)  # ends included
    img = np.zeros((256, 456), np.uint8)
    x1, y1, x2, y2 = crop_box((0.0, 240.0, 40.0, 255.0), 0.5, (456, 256))
    assert (x1, y1, x2, y2) == (0, 220, 61, 256) and img[y1:y2, x1:x2].shape == (36, 61)  # inside the frame


def test_crop_depth_spans_the_16_bit_range_farthest_brightest():
    class Est:
        def __init__(self, d):
            self.d = d

        def predict(self, image):
            return self.d

    crop = np.zeros((2, 3, 3), np.uint8)
    d = crop_depth(Est(np.array([[1.0, 2.0, 3.0], [3.0, 2.0, 1.0]])), crop)
    assert d.dtype == np.uint16 and d.tolist() == [[0, 32768, 65535], [65535, 32768, 0]]
    assert not crop_depth(Est(np.full((2, 3), 7.0)), crop).any()  # flat: no relative depth
