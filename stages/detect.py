"""detect: per-frame hands and objects over the take and use windows of an item, in frame pixels.

The official hand-object detections (or a JSON-lines import) are read through the dataset, which
converts normalised coordinates once; this stage cuts the windows the later stages search.
"""

from __future__ import annotations

from egomine.engine.outcome import Outcome, ok, skip
from egomine.mining import dets
from egomine.mining.critical import window_frames

NAME = "detect"
VERSION = 3  # 3: windows stored as packed rows (egomine.mining.dets.pack_window)
INPUTS = ()
PARAMS = {
    "before_s": 2.0,  # seconds searched before a narration's start (pre-contact frames lie there)
    "after_s": 2.0,  # seconds after the start searched for the contact frame
    "hand_min_score": 0.5,
    "object_min_score": 0.5,
}


def run(ctx) -> Outcome:
    item = ctx.item.data
    video = item["video_id"]
    source = ctx.dataset.frames(video)
    det_source = ctx.dataset.detections(video)
    rate = ctx.dataset.frame_rate(video)
    before, after = round(ctx.params.before_s * rate), round(ctx.params.after_s * rate)
    out = {"size": list(source.size), "frame_rate": rate}
    counts = {}
    for which in ("take", "use"):
        clip = item.get(which)
        if clip is None:
            continue
        frames = dets.window(clip["start_frame"], before, after, source.num_frames)
        # Annotated critical frames (Ego4D FHO) may lie outside the window: they are searched too.
        frames = window_frames(frames, clip.get("critical_frames"), source.num_frames) if frames else frames
        if not frames:
            return skip("window_outside_video", which=which, start_frame=clip["start_frame"],
                        num_frames=source.num_frames)
        got = dets.stored_window(det_source, frames, ctx.params.hand_min_score, ctx.params.object_min_score)
        out[which] = dets.pack_window(got)
        counts[f"{which}_frames"] = len(frames)
        counts[f"{which}_frames_with_hands"] = sum(1 for v in got.values() if v.hands)
    if counts.get("take_frames_with_hands", 0) == 0:
        return skip("no_hands_detected", **counts)
    return ok(out, **counts)
