import cv2
import numpy as np
import pytest

from egomine.geometry.masks import box_mask, dilate, mask_box, mask_iou
from egomine.geometry.segmentation import (
    mask_score,
    object_coloured,
    refine_boundary,
    segment_in_box,
    split_parts,
)
from tests.geometry.synthetic import draw_tool, texture


def _centre(mask):
    ys, xs = np.nonzero(mask)
    return np.array([[xs.mean(), ys.mean()]])


@pytest.mark.parametrize("seed,angle", [(0, 15.0), (3, 0.0), (4, 100.0)])
def test_segment_in_box_finds_the_tool(seed, angle):
    img, handle, blade = draw_tool(seed=seed, angle_deg=angle)
    tool = handle | blade
    box = mask_box(tool)
    mask, score = segment_in_box(img, box)
    assert mask_iou(mask, tool) >= 0.85
    seeded, _ = segment_in_box(img, box, positives=np.r_[_centre(handle), _centre(blade)])
    assert mask_iou(seeded, tool) >= 0.85
    assert 0.0 <= score <= 1.0
    # Deterministic: GrabCut's RNG is seeded.
    assert np.array_equal(mask, segment_in_box(img, box)[0])


def test_segment_in_box_degenerate_boxes():
    img = texture(64, 64)
    for box in [(10, 10, 10, 30), (100, 100, 120, 120), (-50, -50, -40, -40)]:
        mask, score = segment_in_box(img, box)
        assert mask.shape == (64, 64) and not mask.any() and score == 0.0
    mask, _ = segment_in_box(img, (0, 0, 63, 63))  # the box fills the frame: still runs
    assert mask.shape == (64, 64)
    with pytest.raises(ValueError, match="uint8"):
        segment_in_box(img[..., 0], (0, 0, 10, 10))


@pytest.mark.parametrize("seed,angle", [(0, 15.0), (1, -30.0), (2, 60.0), (5, -75.0)])
def test_split_parts_two_part_tool(seed, angle):
    img, handle, blade = draw_tool(seed=seed, angle_deg=angle)
    tool = handle | blade
    grasp, func = _centre(handle), _centre(blade)
    a, b = split_parts(img, tool, grasp, func)
    assert not (a & b).any() and np.array_equal(a | b, tool)
    assert mask_iou(a, handle) >= 0.85 and mask_iou(b, blade) >= 0.85
    # Reversing the seeds swaps the parts.
    b2, a2 = split_parts(img, tool, func, grasp)
    assert np.array_equal(a, a2) and np.array_equal(b, b2)
    # With a cache (one per image) both splits give the same masks, from one object's costs and one
    # distance map per seed set.
    cache: dict = {}
    a3, b3 = split_parts(img, tool, grasp, func, cache=cache)
    b4, a4 = split_parts(img, tool, func, grasp, cache=cache)
    assert all(np.array_equal(x, y) for x, y in ((a, a3), (b, b3), (a, a4), (b, b4)))
    [(_, dists)] = cache.values()
    assert len(dists) == 2


@pytest.mark.parametrize("seed,angle", [(0, 15.0), (1, -30.0), (3, 0.0)])
def test_split_parts_low_contrast_noisy_tool(seed, angle):
    # Handle and blade 25 grey levels apart under 10 levels of per-channel noise.
    img, handle, blade = draw_tool(seed=seed, angle_deg=angle, handle_bgr=(160, 160, 155), noise=10.0)
    a, b = split_parts(img, handle | blade, _centre(handle), _centre(blade))
    assert mask_iou(a, handle) >= 0.85 and mask_iou(b, blade) >= 0.85


def test_split_parts_edge_cases():
    img, handle, blade = draw_tool()
    tool = handle | blade
    a, b = split_parts(img, tool, _centre(handle), np.zeros((0, 2)))
    assert np.array_equal(a, tool) and not b.any()
    a, b = split_parts(img, np.zeros_like(tool), _centre(handle), _centre(blade))
    assert not a.any() and not b.any()
    with pytest.raises(ValueError, match="shape"):
        split_parts(img, tool[:10], _centre(handle), _centre(blade))


def _draw_hand(seed=0):
    img = texture(seed=seed)
    img = (0.5 * img + 0.5 * np.array([150, 170, 190])).astype(np.uint8)
    hand = np.zeros(img.shape[:2], np.uint8)
    cv2.ellipse(hand, (220, 150), (45, 35), 20, 0, 360, 1, -1)
    for k in range(4):
        cv2.line(hand, (195 + 18 * k, 130), (185 + 22 * k, 80), 1, 11)
    hand = hand.astype(bool)
    rng = np.random.default_rng(seed)
    skin = np.array([120, 150, 205]) + rng.normal(0, 5, (hand.sum(), 3))  # BGR
    img[hand] = np.clip(skin, 0, 255).astype(np.uint8)
    return img, hand


def test_hand_in_its_box_as_the_contact_stage_segments_it():
    from egomine.backends.segment.classical import ClassicalSegmenter

    img, hand = _draw_hand()
    x1, y1, x2, y2 = mask_box(hand)
    seg = ClassicalSegmenter()
    seg.set_image(img)
    r = seg.predict(box=(x1 - 3, y1 - 3, x2 + 3, y2 + 3), multimask=True)
    assert mask_iou(r.mask, hand) >= 0.8 and 0 < r.score <= 1


def test_mask_score_prefers_the_true_mask():
    img, handle, blade = draw_tool()
    tool = handle | blade
    shifted = box_mask(tool.shape, mask_box(tool))
    assert mask_score(img, tool) > mask_score(img, shifted)
    assert mask_score(img, np.zeros_like(tool)) == 0.0


def _blurred_bar(width: int, blur: int) -> tuple[np.ndarray, np.ndarray]:
    """A horizontal bar of ``width`` px on a flat table, box-blurred vertically by ``blur`` px."""
    truth = np.zeros((60, 80), bool)
    truth[30 - width // 2 : 30 - width // 2 + width, 10:70] = True
    img = np.full((60, 80, 3), (150, 90, 60), np.float32)
    img[truth] = (40, 160, 60)
    img = cv2.blur(img, (1, blur))
    return np.clip(img, 0, 255).astype(np.uint8), truth


def test_refine_boundary_trims_a_blur_halo():
    for width, blur in ((6, 5), (4, 5), (10, 3)):
        img, truth = _blurred_bar(width, blur)
        halo = dilate(truth, 1)  # what GrabCut keeps of a blurred edge
        refined = refine_boundary(img, halo, band_px=1)
        assert mask_iou(refined, truth) > 0.95 > 0.85 > mask_iou(halo, truth)
        assert mask_iou(refine_boundary(img, truth, band_px=1), truth) > 0.95  # a right mask stays


def test_refine_boundary_keeps_a_mask_without_contrast():
    img = np.full((40, 40, 3), 100, np.uint8)
    m = np.zeros((40, 40), bool)
    m[10:30, 10:30] = True
    assert np.array_equal(refine_boundary(img, m), m)
    assert not refine_boundary(img, np.zeros_like(m)).any()


def test_segment_in_box_keeps_a_tool_part_seen_apart():
    # A blade and a ring handle, separated by a 2 px strip of table (a joint of table colour).
    img = np.full((80, 120, 3), (120, 120, 120), np.uint8)
    cv2.ellipse(img, (45, 40), (20, 12), 0, 0, 360, (200, 80, 40), -1)
    cv2.ellipse(img, (82, 40), (14, 9), 0, 0, 360, (60, 20, 140), -1)
    box = (24.0, 27.0, 97.0, 50.0)
    only_largest, _ = segment_in_box(img, box, iters=2, margin_px=1)
    both, _ = segment_in_box(img, box, iters=2, margin_px=1, part_gap_px=4)
    assert only_largest[40, 82] == False and only_largest[40, 45]  # noqa: E712
    assert both[40, 82] and both[40, 45]


def test_object_coloured_drops_table_seen_between_tines():
    img = np.full((40, 60, 3), (60, 140, 60), np.uint8)  # green table
    mask = np.zeros((40, 60), bool)
    mask[10:30, 10:50] = True  # a filled fork head as GrabCut returns it
    tines = np.zeros_like(mask)
    for y in range(10, 30, 4):
        tines[y : y + 2, 10:50] = True
    img[tines] = (200, 200, 200)
    solid = object_coloured(img, mask)
    assert solid[tines].all() and not solid[mask & ~tines].any()
    flat = np.full_like(img, 100)
    assert object_coloured(flat, np.zeros_like(mask)).sum() == 0


def _cup_on_table():
    """A dark cup body with a light rim and a light handle loop on a noisy table; the body and the
    loop as masks, and the loop's hole (table seen through it)."""
    rng = np.random.default_rng(0)
    img = np.clip(np.full((120, 160, 3), (110, 140, 120)) + rng.normal(0, 4, (120, 160, 3)), 0, 255).astype(np.uint8)
    body, light, hole = (np.zeros((120, 160), np.uint8) for _ in range(3))
    cv2.circle(img, (70, 60), 28, (40, 40, 60), -1)
    cv2.circle(body, (70, 60), 28, 1, -1)
    for centre, r in (((70, 60), 28), ((106, 60), 9)):  # the rim and the handle loop
        cv2.circle(img, centre, r, (200, 220, 230), 3)
        cv2.circle(light, centre, r, 1, 3)
    cv2.circle(hole, (106, 60), 6, 1, -1)
    return img, body.astype(bool) & ~light.astype(bool), light.astype(bool), hole.astype(bool)


def test_object_colours_from_pixels_unlike_the_surroundings_drop_a_handle_hole():
    img, body, light, hole = _cup_on_table()
    for radius, handle in ((31, 12), (29, 11)):  # the whole cup; a mask whose edge cuts the rim
        mask = np.zeros((120, 160), np.uint8)
        cv2.circle(mask, (70, 60), radius, 1, -1)
        cv2.circle(mask, (106, 60), handle, 1, -1)  # GrabCut fills the loop's hole
        mask = mask.astype(bool)
        plain, clear = object_coloured(img, mask), object_coloured(img, mask, clear_tau=10.0)
        assert plain[hole].mean() > 0.25  # the hole's table colour is among the mask's own colours
        assert clear[hole].mean() < 0.05
        assert clear[body].all() and clear[light].mean() >= plain[light].mean()  # nothing of the cup lost


def test_ring_colours_keep_the_board_under_a_tool_out_of_a_loose_box():
    """A thin tool on a board that continues beyond a loose detector box: with the surroundings'
    colours as background at the start (ring_colour_tau), GrabCut keeps the tool, not the board."""
    from egomine.backends.segment.classical import ClassicalSegmenter

    rng = np.random.default_rng(0)
    img = np.full((256, 456, 3), (150, 170, 190), np.uint8)  # worktop
    cv2.rectangle(img, (160, 75), (320, 215), (60, 140, 60), -1)  # board, a little beyond the box
    tool = np.zeros(img.shape[:2], np.uint8)
    cv2.line(tool, (170, 190), (260, 100), 1, 4)
    cv2.circle(tool, (262, 98), 9, 1, -1)
    img[tool > 0] = (200, 60, 160)
    img = cv2.GaussianBlur(img, (5, 5), 1.2)
    img = np.clip(img + rng.normal(0, 4, img.shape), 0, 255).astype(np.uint8)
    tool = tool > 0
    box = (150.0, 80.0, 300.0, 210.0)  # loose: most of it is board
    ious = {}
    for tau in (0.0, 8.0):
        seg = ClassicalSegmenter(ring_colour_tau=tau)
        seg.set_image(img)
        ious[tau] = mask_iou(seg.predict(box=box).mask, tool)
    assert ious[0.0] < 0.3 and ious[8.0] >= 0.9, ious  # off: the board is taken
