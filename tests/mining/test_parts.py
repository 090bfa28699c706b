"""The part prompting (egomine.mining.parts): one embedding, two prompts, disjoint masks."""

from __future__ import annotations

import numpy as np

from egomine.backends.base import SegmentResult
from egomine.mining.parts import disjoint, prompt_points, rim_to_part, segment_parts


class _Recorder:
    """Answers each prompt with the pixels nearer its positive points than its negative ones, inside
    the box (so both answers claim the pixels between the two point sets), and records the calls."""

    def __init__(self):
        self.calls: list[tuple] = []
        self.shape = (0, 0)

    def set_image(self, image):
        self.calls.append(("set_image", image.shape))
        self.shape = image.shape[:2]

    def predict(self, points=None, labels=None, box=None, multimask=True, mask_prior=None, coarse=False):
        self.calls.append(("predict", points.tolist(), labels.tolist(), tuple(box), multimask, mask_prior))
        ys, xs = np.mgrid[: self.shape[0], : self.shape[1]]
        p = np.stack([xs, ys], -1).astype(np.float64)
        d = np.linalg.norm(p[:, :, None] - points[None, None], axis=-1)
        near_pos = d[:, :, labels == 1].min(-1) <= d[:, :, labels == 0].min(-1) + 4.0
        x1, y1, x2, y2 = box
        inside = (xs >= x1) & (xs <= x2) & (ys >= y1) & (ys <= y2)
        return SegmentResult(near_pos & inside, score=0.5 + 0.1 * len(self.calls))


def test_segment_parts_embeds_once_prompts_each_part_against_the_other_and_makes_them_disjoint():
    image = np.zeros((40, 60, 3), np.uint8)
    grasp = np.array([[10.0, 20.0], [14.0, 20.0]])
    func = np.array([[45.0, 20.0]])
    box = (5.0, 10.0, 55.0, 30.0)
    prior = np.ones((40, 60), bool)
    seg = _Recorder()
    g, f, gm, fm = segment_parts(seg, image, grasp, func, box, prior)
    assert [c[0] for c in seg.calls] == ["set_image", "predict", "predict"]
    _, pts_g, lab_g, box_g, multi_g, prior_g = seg.calls[1]
    _, pts_f, lab_f, box_f, multi_f, prior_f = seg.calls[2]
    assert pts_g == [[10.0, 20.0], [14.0, 20.0], [45.0, 20.0]] and lab_g == [1, 1, 0]
    assert pts_f == [[45.0, 20.0], [10.0, 20.0], [14.0, 20.0]] and lab_f == [1, 0, 0]
    assert box_g == box_f == box and multi_g and multi_f and prior_g is prior and prior_f is prior
    # The raw answers overlap; the parts do not, and keep the segmenter's own scores.
    assert (g.mask & f.mask).any() and not (gm & fm).any()
    assert gm[20, 10] and fm[20, 45]
    assert (g.score, f.score) == (0.7, 0.8)
    # The same as the sequence it replaces, mask for mask.
    seg2 = _Recorder()
    seg2.set_image(image)
    g2 = seg2.predict(*prompt_points(grasp, func), box=box, multimask=True, mask_prior=prior)
    f2 = seg2.predict(*prompt_points(func, grasp), box=box, multimask=True, mask_prior=prior)
    gm2, fm2 = rim_to_part(*disjoint(g2.mask, f2.mask, grasp, func), 8.0 * 60 / 456, seeds_a=grasp)
    assert np.array_equal(gm, gm2) and np.array_equal(fm, fm2)


def test_segment_parts_without_a_prior_passes_none():
    seg = _Recorder()
    segment_parts(seg, np.zeros((20, 20, 3), np.uint8), np.array([[3.0, 3.0]]), np.array([[15.0, 15.0]]),
                  (0.0, 0.0, 19.0, 19.0))
    assert seg.calls[1][-1] is None and seg.calls[2][-1] is None


def _cup(shape=(80, 100)):
    """A cup seen from above: a body of radius 20 (interior of radius 17, a rim 3 px wide round it)
    and a ring handle (radii 5..8) on its right, joined to the rim."""
    ys, xs = np.mgrid[: shape[0], : shape[1]]
    r_body = np.hypot(xs - 40, ys - 40)
    r_handle = np.hypot(xs - 66, ys - 40)
    interior = r_body <= 17
    rim = (r_body > 17) & (r_body <= 20)
    handle = (r_handle >= 5) & (r_handle <= 8) & (r_body > 20)
    return interior, rim, handle


def test_rim_to_part_gives_a_cups_rim_to_its_body_and_keeps_the_handle():
    interior, rim, handle = _cup()
    # The split took the rim with the handle: it is the handle's colour and joins it with no edge.
    g, f = rim | handle, interior
    g2, f2 = rim_to_part(g, f, 6.0, seeds_a=np.array([[66.0, 33.0], [73.0, 40.0], [66.0, 47.0]]))
    assert not (g2 & f2).any() and np.array_equal(g2 | f2, g | f)
    assert (f2 & rim).sum() >= 0.9 * rim.sum()  # the rim goes to the body (but where the handle meets it)
    assert (g2 & handle).sum() >= 0.9 * handle.sum()  # the handle stays graspable
    assert f2[interior].all()


def test_rim_to_part_leaves_thin_parts_and_end_to_end_parts_alone():
    # A 4 px bar split lengthwise (functional point on the handle): the functional half is thin.
    bar = np.zeros((30, 80), bool)
    bar[13:17, 5:75] = True
    top, bottom = bar.copy(), bar.copy()
    top[15:] = False
    bottom[:15] = False
    g, f = rim_to_part(top, bottom, 6.0)
    assert np.array_equal(g, top) and np.array_equal(f, bottom)
    # A knife: a 4 px handle butting a 16 px blade end to end leaves the blade sideways.
    handle = np.zeros((40, 100), bool)
    handle[18:22, 5:50] = True
    blade = np.zeros_like(handle)
    blade[12:28, 50:95] = True
    g, f = rim_to_part(handle, blade, 6.0)
    assert g.sum() >= handle.sum() - 12 and np.array_equal(g | f, handle | blade)
    # Nothing to give, or nothing would be left of the graspable part: unchanged.
    g, f = rim_to_part(np.zeros_like(blade), blade, 6.0)
    assert not g.any() and np.array_equal(f, blade)
    # A cup taken by the rim: the grasp points lie on the band, which is the grasp.
    interior, rim, handle = _cup()
    g, f = rim_to_part(rim | handle, interior, 6.0, seeds_a=np.array([[40.0, 21.0], [35.0, 21.5], [45.0, 21.5]]))
    assert np.array_equal(g, rim | handle) and np.array_equal(f, interior)


def _tool_image(head_colour, handle_colour, head_width: int, rivets: bool = False, angle_deg: float = 30.0):
    """A 5 px handle (x 20..60) then a head (x 60..100) along a line at ``angle_deg``, on a grey table,
    drawn at 4x and shrunk (blurred edges); returns image, object mask, true handle mask, the axis map."""
    import cv2

    S = 4
    big = np.full((160 * S, 200 * S, 3), 128, np.uint8)
    handle, head = np.zeros(big.shape[:2], np.uint8), np.zeros(big.shape[:2], np.uint8)
    c, s = np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))

    def pt(x, y):  # tool coordinates (along, across) -> image pixels at 4x
        return (int((40 + x * c - y * s) * S), int((80 + x * s + y * c) * S))

    def bar(mask, x1, x2, half):
        cv2.fillConvexPoly(mask, np.array([pt(x1, -half), pt(x2, -half), pt(x2, half), pt(x1, half)]), 1)

    bar(handle, 0, 40, 2.5)
    bar(head, 40, 80, head_width / 2)
    big[handle > 0], big[head > 0] = handle_colour, head_colour
    if rivets:  # bright dots on the handle: a geodesic split stops at them
        for x in (10, 20, 30):
            cv2.circle(big, pt(x, 0), S, (235, 235, 235), -1)
    img = cv2.resize(big, (200, 160), interpolation=cv2.INTER_AREA)
    obj = cv2.resize(((handle | head) > 0).astype(np.uint8), (200, 160), interpolation=cv2.INTER_AREA) > 0
    true_handle = cv2.resize(handle, (200, 160), interpolation=cv2.INTER_AREA) > 0
    return img, obj, true_handle, lambda x, y: np.array(pt(x, y), np.float64) / S


def test_axis_split_cuts_where_handle_meets_head_across_the_axis():
    from egomine.geometry.masks import mask_iou
    from egomine.mining.parts import axis_split

    # A knife: a brown riveted handle, a grey blade of the same width; grasp points on the handle
    # (one near its end), the functional point on the blade.
    img, obj, handle, at = _tool_image((200, 200, 205), (40, 70, 120), 5, rivets=True)
    grasp = np.array([at(5, 0), at(12, 0), at(25, 0)])
    g, f = axis_split(img, obj, grasp, at(65, 0), width_weight=10.0)
    assert mask_iou(g, handle & obj) > 0.85 and mask_iou(f, obj & ~handle) > 0.85
    assert not (g & f).any() and np.array_equal(g | f, obj)
    # A spoon: handle and bowl coloured alike, the bowl wider: the width profile finds the joint.
    img, obj, handle, at = _tool_image((90, 160, 90), (90, 160, 90), 14, angle_deg=-50)
    g, f = axis_split(img, obj, np.array([at(8, 0), at(18, 0)]), at(62, 0), width_weight=10.0)
    assert mask_iou(g, handle & obj) > 0.85 and mask_iou(f, obj & ~handle) > 0.85
    # Points that coincide give no axis: the split is left to the segmenter.
    assert axis_split(img, obj, np.array([at(30, 0)]), at(30.5, 0), width_weight=10.0) is None


def test_finish_parts_splits_along_the_axis_only_for_tools_whose_parts_lie_along_it():
    from egomine.mining.parts import finish_parts, finish_settings

    img, obj, handle, at = _tool_image((200, 200, 205), (40, 70, 120), 5, rivets=True)
    grasp, func = np.array([at(5, 0), at(25, 0)]), at(65, 0)
    # A wrong split: the graspable part reaches far into the blade.
    wrong_g = obj & np.isin(np.arange(200)[None, :].repeat(160, 0), np.arange(0, 80))
    params = {"axis_width_weight": 10.0, "graspable_hole_tau": 0.0}
    report: dict = {}
    g, f = finish_parts(img, wrong_g, obj & ~wrong_g, grasp=grasp, func=func, report=report,
                        **finish_settings(params, {"parts": "along"}))
    assert (g & ~handle).sum() < 0.2 * (wrong_g & ~handle).sum() and report["axis_split"] == 1
    g2, _ = finish_parts(img, wrong_g, obj & ~wrong_g, grasp=grasp, func=func, **finish_settings(params, {"parts": ""}))
    assert np.array_equal(g2, wrong_g)  # a cup's parts are the segmenter's
    assert finish_settings({}, {"parts": "along"})["axis_width_weight"] == 0.0  # a record from before: as it was made


def test_the_tool_table_says_which_tools_have_their_parts_along_them():
    import pytest

    from egomine import vocab

    tools = vocab.default().tools
    assert all(tools[t].parts == "along" for t in ("knife", "spoon", "fork", "spatula", "ladle"))
    assert not any(tools[t].parts == "along" for t in ("cup", "pan", "scissors", "rolling_pin"))
    assert tools["cup"].parts == "round" and tools["pan"].parts == ""  # body_split: measured on cups only
    with pytest.raises(ValueError, match="parts"):
        vocab.tool_from({"tool": "whisk", "affordance": "scoop", "parts": "sideways"})
    with pytest.raises(ValueError, match="head"):
        vocab.tool_from({"tool": "whisk", "affordance": "scoop", "head": "hollow"})


def test_a_solid_head_gets_the_holes_its_functional_part_encloses_filled():
    from egomine import vocab
    from egomine.mining.parts import finish_parts, finish_settings

    # A blade with a glint the see-through step took out: a hole inside the functional part.
    img = np.full((60, 100, 3), 128, np.uint8)
    g = np.zeros((60, 100), bool)
    g[28:33, 10:40] = True
    f = np.zeros((60, 100), bool)
    f[26:35, 40:90] = True
    f[29:32, 60:66] = False  # the glint
    base = {"graspable_hole_tau": 0.0, "fill_solid_heads": True}
    knife = finish_settings(base, {"parts": "along", "head": "solid"})
    fork = finish_settings(base, {"parts": "along", "head": ""})
    assert knife["fill_functional_holes"] and not fork["fill_functional_holes"]
    report: dict = {}
    g1, f1 = finish_parts(img, g, f, report=report, **{**knife, "axis_width_weight": 0.0})
    assert f1[29:32, 60:66].all() and np.array_equal(g1, g)
    assert report == {"axis_split": 0, "body_split": 0, "functional_holes_filled_px": 18}  # what the segment record keeps
    _, f2 = finish_parts(img, g, f, **{**fork, "axis_width_weight": 0.0})  # a fork's tine gaps stay
    assert np.array_equal(f2, f)
    assert not finish_settings({}, {"parts": "along", "head": "solid"})["fill_functional_holes"]  # a record from before
    tools = vocab.default().tools
    assert tools["knife"].solid_head and tools["spoon"].solid_head
    assert not any(tools[t].solid_head for t in ("fork", "spatula", "whisk", "cup", "grater"))


def _cup_from_above(shape=(80, 120)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A cup seen from above: (image, its body, its handle ring), the ring 2 px wide off the body's side."""
    import cv2

    body = np.zeros(shape, np.uint8)
    cv2.ellipse(body, ((50, 40), (56, 40), 0), 1, -1)
    ring = np.zeros(shape, np.uint8)
    cv2.ellipse(ring, ((84, 40), (16, 12), 0), 1, 2)
    body, ring = body.astype(bool), ring.astype(bool) & ~body.astype(bool)
    img = np.full(shape + (3,), (60, 140, 60), np.uint8)
    img[body | ring] = (30, 40, 200)
    return img, body, ring


def test_a_cups_handle_and_body_meet_at_the_bodys_outline():
    from egomine.geometry.masks import dilate, mask_iou
    from egomine.mining.parts import body_split, finish_parts, finish_settings

    img, body, ring = _cup_from_above()
    # The geodesic split's way of failing: the rim next to the handle taken with it.
    near_handle = body & dilate(ring, 6)
    g, f = ring | near_handle, body & ~near_handle
    got = body_split(g, f, 2.0)
    assert got is not None
    gm, fm = got
    assert mask_iou(gm, ring) > 0.9 > mask_iou(g, ring) and mask_iou(fm, body) > 0.95
    assert not (gm & fm).any() and np.array_equal(gm | fm, g | f)
    # The segment stage's finishing does it for a cup (parts "round"), and for no other tool.
    params = {"body_exclude_px": 2.0, "min_part_area_px": 20}
    report: dict = {}
    g2, _ = finish_parts(img, g, f, report=report, **finish_settings(params, {"parts": "round"}))
    assert report["body_split"] == 1 and mask_iou(g2, ring) > 0.9
    assert finish_settings(params, {"parts": "along"})["body_exclude_px"] == 0.0
    assert finish_settings({}, {"parts": "round"})["body_exclude_px"] == 0.0  # a record from before


def test_a_grasp_on_the_body_keeps_the_split_it_had():
    from egomine.mining.parts import body_split

    _, body, ring = _cup_from_above()
    # Grasp points on the body: the graspable part is a patch of it, and there is no handle to keep.
    patch = np.zeros_like(body)
    patch[30:50, 30:50] = True
    patch &= body
    assert body_split(patch, (body | ring) & ~patch, 2.0) is None
    # A handle smaller than the stage's smallest part is no handle either.
    tiny = ring & (np.arange(ring.shape[1])[None, :] > 88)
    assert body_split(tiny, (body | ring) & ~tiny, 2.0, min_part_px=int(tiny.sum()) + 1) is None
