"""The segment stage's part masks on a crafted mug: what the graspable part leaves out."""

from __future__ import annotations

import cv2
import numpy as np

from egomine.backends.segment.classical import ClassicalSegmenter
from egomine.geometry.masks import mask_to_png, png_to_mask
from tests.pipeline.test_skip_reasons import ITEM, Dataset, Frames, result, run

W, H = 456, 256
TABLE = (110, 140, 120)
BODY, LOOP = (200, 120), (242, 120)


def _mug() -> tuple[np.ndarray, np.ndarray]:
    """A light-rimmed mug of dark contents, its handle's loop showing the table, and the object mask
    GrabCut leaves (the loop filled)."""
    rng = np.random.default_rng(3)
    img = np.clip(np.full((H, W, 3), TABLE) + rng.normal(0, 3, (H, W, 3)), 0, 255).astype(np.uint8)
    cv2.circle(img, BODY, 28, (40, 40, 60), -1)  # the contents
    cv2.circle(img, BODY, 30, (200, 220, 230), 5)  # the rim
    cv2.circle(img, LOOP, 11, (200, 220, 230), 4)  # the handle's loop
    obj = np.zeros((H, W), np.uint8)
    cv2.circle(obj, BODY, 34, 1, -1)  # with a little table around, as GrabCut leaves it
    cv2.circle(obj, LOOP, 15, 1, -1)
    return img, obj.astype(bool)


def _segment(img: np.ndarray, obj: np.ndarray, **params):
    pre = result({"grasp_points": [[253.0, 120.0], [249.0, 129.0], [249.0, 111.0]], "precontact_frame": 40,
                  "object_box": (168.0, 88.0, 255.0, 152.0)}, {"object_mask": mask_to_png(obj)})
    cor = result({"point": [200.0, 120.0]})
    out = run("segment", item=ITEM, inputs={"precontact": pre, "correspond": cor},
              dataset=Dataset(Frames(200, img)), segmenter=ClassicalSegmenter(), **params)
    assert out.status == "ok", out.reason
    return png_to_mask(out.blobs["graspable"]), png_to_mask(out.blobs["functional"])


def test_the_graspable_part_leaves_out_the_hole_of_a_handle_and_the_functional_part_is_untouched():
    img, obj = _mug()
    hole, loop = np.zeros((H, W), np.uint8), np.zeros((H, W), np.uint8)
    cv2.circle(hole, LOOP, 6, 1, -1)
    cv2.circle(loop, (LOOP[0] + 11, LOOP[1]), 1, 1, -1)  # the loop's far side, away from the body
    hole, loop = hole.astype(bool), loop.astype(bool)
    g, f = _segment(img, obj)
    g_off, f_off = _segment(img, obj, graspable_hole_tau=0.0)
    # The see-through colours keep much of the table seen through the loop (it is among the mask's colours).
    assert g_off[hole].mean() > 0.25
    assert g[hole].mean() < 0.05  # (a noisy pixel or two of it look like the loop)
    assert g[loop].all() and (g == (g_off & g)).all()  # the loop stays graspable; nothing is added
    assert (f == f_off).all()  # a part's inside may be coloured like the table and is still the object


def _fork() -> tuple[np.ndarray, np.ndarray]:
    """A fork lying flat: a handle, a head and three tines 3 px wide with the table between them,
    and the object mask GrabCut leaves (the gaps filled)."""
    rng = np.random.default_rng(4)
    img = np.clip(np.full((H, W, 3), TABLE) + rng.normal(0, 3, (H, W, 3)), 0, 255).astype(np.uint8)
    steel = (210, 215, 220)
    cv2.rectangle(img, (120, 118), (200, 124), (40, 60, 170), -1)  # the handle
    cv2.rectangle(img, (201, 114), (212, 128), steel, -1)  # the head
    for y in (114, 120, 126):  # the tines, the table between them
        cv2.rectangle(img, (213, y), (240, y + 2), steel, -1)
    obj = np.zeros((H, W), bool)
    obj[117:126, 119:202] = True
    obj[113:130, 200:242] = True
    return img, obj


def test_the_functional_point_lies_on_the_functional_part_the_sample_ships():
    img, obj = _fork()
    pre = result({"grasp_points": [[150.0, 121.0], [170.0, 121.0]], "precontact_frame": 40,
                  "object_box": (119.0, 113.0, 241.0, 129.0)}, {"object_mask": mask_to_png(obj)})

    def segment(point):
        out = run("segment", item=ITEM, inputs={"precontact": pre, "correspond": result({"point": point})},
                  dataset=Dataset(Frames(200, img)), segmenter=ClassicalSegmenter())
        assert out.status == "ok", out.reason
        return out, png_to_mask(out.blobs["functional"])

    out, f = segment([228.0, 124.0])  # between two tines: the table
    assert not f[124, 228]  # the see-through step dropped the gap from the part
    x, y = out.data["functional_point"]
    assert f[int(round(y)), int(round(x))] and np.hypot(x - 228.0, y - 124.0) <= 2.5 and out.numbers["functional_point_moved"] == 1
    out, f = segment([206.5, 121.0])  # on the head: kept as it is
    assert list(out.data["functional_point"]) == [206.5, 121.0] and out.numbers["functional_point_moved"] == 0
