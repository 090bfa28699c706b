"""segment: graspable mask (grasp points positive, functional negative) and functional mask (reversed),
prompted on the take pre-contact frame, embedded once and prompted twice."""

from __future__ import annotations

import numpy as np

from egomine.engine.outcome import Outcome, ok, skip
from egomine.geometry.masks import mask_to_png, png_to_mask
from egomine.geometry.sampling import snap_into_mask
from egomine.mining.parts import RIM_BAND_PX, finish_parts, finish_settings, segment_parts

NAME = "segment"
VERSION = 11
INPUTS = ("precontact", "correspond")
BACKENDS = ("segment",)
PARAMS = {
    "min_part_area_px": 20,
    # Pixels nearer the table's colours than the tool's are dropped from both parts: the table seen
    # through a ring handle or between tines, and blur halos (bench, hard: graspable IoU 0.70 -> 0.76).
    "drop_see_through": True,
    "colour_clusters": 3,  # k-means centres of the tool's and of the surroundings' colours
    "surround_px": 6,  # width of the ring around the tool that gives the surroundings' colours
    # A graspable band this thin (px at 456 px wide frames) along the functional part's outline is
    # the functional part's rim (egomine.mining.parts.rim_to_part); 0: off.
    "rim_band_px": RIM_BAND_PX,
    # The holes the object's own colours enclose (colours this far, Lab, from the surroundings' main
    # colours: egomine.mining.contact.enclosed_holes; 0: off) are not graspable: a handle's loop, as
    # precontact keeps grasp points out of it. Not taken from the functional part, whose inside may be
    # coloured like the table and is still the object (a cup's contents). Bench, 50 a preset,
    # graspable IoU median: wild 0.570 -> 0.593 (samples with a part < 0.5: 51 -> 49 %; an older
    # draw of wild 0.613 -> 0.632), hard 0.776 -> 0.783, easy 0.865 -> 0.867; functional unchanged.
    "graspable_hole_tau": 10.0,
    # A tool whose handle and head lie along it (the clips item's `parts`: knife, spoon, fork,
    # spatula...) is split anew by a cut across the axis from the grasp points to the functional point
    # (egomine.mining.parts.axis_split), a slice's width counting this many dE per median width; 0:
    # the segmenter's split kept. Measured on the mined masks of the bench, 50 a preset, seeds 1 and
    # 7, part IoU medians graspable / functional: see the README.
    "axis_width_weight": 10.0,
    # A tool whose head has no holes of its own (the item's `head`: knife, spoon, ladle...) gets the
    # holes its functional part encloses filled: a blade's glint, a bowl's highlight, a patch
    # coloured like the table that the see-through step took out. Measured: see the README.
    "fill_solid_heads": True,
    # A round body with a handle off its side (the clips item's `parts`: "round", a cup) has its parts
    # met anew at the outline of an ellipse fitted to the object's outline farther than this from the
    # graspable part (px at 456 px wide frames; egomine.mining.parts.body_split); 0: the split kept.
    # Measured on the bench's cups: see the README.
    "body_exclude_px": 2.0,
}


def run(ctx) -> Outcome:
    pre, cor = ctx.inputs["precontact"].data, ctx.inputs["correspond"].data
    grasp = np.asarray(pre["grasp_points"], np.float64).reshape(-1, 2)
    func = np.asarray([cor["point"]], np.float64)
    box = tuple(pre["object_box"])
    image = ctx.dataset.frames(ctx.item.data["video_id"]).read(pre["precontact_frame"])
    # The object mask precontact found (and snapped the grasp points into) is the prior of both parts.
    prior = png_to_mask(ctx.inputs["precontact"].blob("object_mask"))
    g, f, gm, fm = segment_parts(ctx.backend("segment"), image, grasp, func, box, prior,
                                 rim_band_px=ctx.params.rim_band_px)
    finished: dict = {}  # whether the axis split cut and how many holes were filled, for the record
    gm, fm = finish_parts(image, gm, fm, grasp=grasp, func=func, report=finished,
                          **finish_settings(ctx.params, ctx.item.data))
    areas = {"graspable_area": int(gm.sum()), "functional_area": int(fm.sum())}
    if min(areas.values()) < ctx.params.min_part_area_px:
        return skip("empty_mask", **areas, min_part_area_px=ctx.params.min_part_area_px)
    # The functional point a sample ships lies on the functional part it ships: one that fell between
    # a fork's tines (the table, dropped as see-through) moves to the nearest pixel of the part. Bench,
    # seed 1, functional point in its true part on the tool-use path: easy 91.2 -> 97.1 %, wild
    # 90.0 -> 93.3 %, hard unchanged.
    (point,), (moved,) = snap_into_mask(func, fm, erode_px=0)
    return ok({"graspable_score": g.score, "functional_score": f.score, "box": box, "functional_point": point},
              {"graspable": mask_to_png(gm), "functional": mask_to_png(fm)},
              graspable_score=g.score, functional_score=f.score, functional_point_moved=int(moved), **areas,
              **finished)
