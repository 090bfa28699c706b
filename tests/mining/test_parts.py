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
