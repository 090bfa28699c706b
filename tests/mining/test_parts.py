"""The part prompting (egomine.mining.parts): one embedding, two prompts, disjoint masks."""

from __future__ import annotations

import numpy as np

from egomine.backends.base import SegmentResult
from egomine.mining.parts import disjoint, prompt_points, segment_parts


class _Recorder:
    """Answers each prompt with the pixels nearer its positive points than its negative ones, inside
    the box (so both answers claim the pixels between the two point sets), and records the calls."""

    def __init__(self):
        self.calls: list[tuple] = []
        self.shape = (0, 0)

    def set_image(self, image):
        self.calls.append(("set_image", image.shape))
        self.shape = image.shape[:2]

    def predict(self, points=None, labels=None, box=None, multimask=True, mask_prior=None):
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
    gm2, fm2 = disjoint(g2.mask, f2.mask, grasp, func)
    assert np.array_equal(gm, gm2) and np.array_equal(fm, fm2)


def test_segment_parts_without_a_prior_passes_none():
    seg = _Recorder()
    segment_parts(seg, np.zeros((20, 20, 3), np.uint8), np.array([[3.0, 3.0]]), np.array([[15.0, 15.0]]),
                  (0.0, 0.0, 19.0, 19.0))
    assert seg.calls[1][-1] is None and seg.calls[2][-1] is None
