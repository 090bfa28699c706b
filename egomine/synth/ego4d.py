"""The synthetic dataset re-written in the Ego4D v2 layout, at Ego4D's 30 fps.

``write_ego4d(epic_root, out)`` reads a dataset made by ``egomine.synth.generate`` (EPIC formats,
50 or 60 fps) and writes under ``out``::

    v2/annotations/narration.json   '#C C picks a knife from the table', '#C C cuts the bread with the knife'
    v2/annotations/fho_main.json    one narrated action per narration with truth: critical frames from
                                    the truth, boxes (x, y, width, height pixels) of the right hand and
                                    the tool (a narration without truth, wild's 'put down knife', is in
                                    narration.json only, as unannotated Ego4D narrations are)
    v2/full_scale/<uid>.mp4         30 fps, the synthetic 456x256 frames
    detections/<uid>.jsonl          the synthetic HOA detections as JSON lines (egomine.io.detections)
    ground_truth/                   the truth re-timed to 30 fps, keyed by the new narration ids

Re-timing: 30 fps frame j (1-based, time (j - 1) / 30) shows source frame k(j) = round((j - 1) F / 30) + 1,
the nearest (F = 60: every other frame). A source frame number c becomes the first j with
k(j) >= c (the truth's contact frames are first frames of an event); frame sets map to the j whose
k(j) is in the set. Ego4D numbers frames from 0: file frame numbers are j - 1.

Critical frames: ``contact_frame`` the true contact, ``pre_frame`` the last valid pre-contact frame
whose hand box is at least ``PRE_FRAME_GAP_PX`` from the tool box, as an annotator picks a frame
plainly before the touch (else the first valid one, else 2 frames before contact), ``pre_15/30/45``
0.5 / 1 / 1.5 s before ``pre_frame`` (null before the interaction's first frame), ``pnr_frame`` / ``post_frame`` 0.3 / 0.5 s after contact. For a tool use:
the tool-use contact and pre-contact frames, with ``tool`` (the held tool) and ``object_of_change``
(its target) boxes.
"""

from __future__ import annotations

import json
import math
import shutil
import uuid
from dataclasses import dataclass, field, replace
from pathlib import Path

from egomine.fileio import atomic_write
from egomine.io.detections import write_detections_jsonl
from egomine.io.ego4d import EGO4D_FPS
from egomine.io.epic import frame_rate_for, read_narrations
from egomine.io.frames import RgbFramesFolder, write_video_mp4
from egomine.io.hoa import HOADetections
from egomine.synth.boxes import boxes_apart
from egomine.synth.camera import HEIGHT, WIDTH
from egomine.synth.truth import GT_DIR, InteractionTruth, load_ground_truth
from egomine.types import Box, FrameDetections, Narration

PRE_FRAME_GAP_PX = 5.0
_NAMESPACE = uuid.UUID("6d1a0f4e-8a43-4c35-9f0c-2f5b1f3c9e21")  # fixed: the same ids on every run
STRUCTURED_VERBS = {"take": "take_(pick,_grab,_get)", "cut": "cut_(trim,_slice,_chop)",
                    "scoop": "scoop", "mix": "mix_(mix,_blend,_stir)", "pour": "pour"}


@dataclass
class Ego4dSummary:
    root: Path
    video_uids: dict[str, str] = field(default_factory=dict)  # EPIC video id -> Ego4D uid
    narration_ids: dict[str, str] = field(default_factory=dict)  # EPIC narration id -> Ego4D one


class _Retime:
    """Frame numbers between a source at ``rate`` with ``last`` frames and 30 fps."""

    def __init__(self, rate: float, last: int):
        self.rate, self.last = rate, last
        self.n = math.floor((last - 1) / rate * EGO4D_FPS) + 1

    def source(self, j: int) -> int:
        return min(self.last, math.floor((j - 1) * self.rate / EGO4D_FPS + 0.5) + 1)

    def first_at(self, k: int) -> int:
        """The first 30 fps frame showing source frame ``k`` or later."""
        j = max(1, math.floor((k - 1) * EGO4D_FPS / self.rate))
        while self.source(j) < k:
            j += 1
        while j > 1 and self.source(j - 1) >= k:
            j -= 1
        return j

    def frames_in(self, ks: list[int]) -> list[int]:
        s = set(ks)
        return [j for j in range(1, self.n + 1) if self.source(j) in s]


def _third_person(verb: str) -> str:
    return verb + ("es" if verb.endswith(("s", "x", "z", "sh", "ch")) else "s")


def _text(n: Narration, tool: str, take: bool) -> str:
    if take:
        return f"#C C picks a {tool} from the table"
    target = next((w for w in n.all_nouns if w != tool), n.noun)
    link = "from" if tool == "cup" else "with"
    return f"#C C {_third_person(n.verb)} the {target} {link} the {tool}"


def _plain_text(n: Narration) -> str:
    """A narration without truth in Ego4D's voice: 'put down knife' -> '#C C puts down the knife'."""
    verb, *rest = n.narration.split() or [n.verb]
    if n.noun in rest:
        rest.insert(rest.index(n.noun), "the")
    return " ".join(["#C C", _third_person(verb), *rest])


def _xywh(box: Box) -> dict:
    return {"x": box[0], "y": box[1], "width": box[2] - box[0], "height": box[3] - box[1]}


def _critical(contact: int, pre: list[int], first: int, last: int, hand: dict[int, Box], obj: dict[int, Box]
              ) -> dict[str, int | None]:
    """Critical frames (30 fps, 1-based) of one action, as the module docstring says."""
    clear = [f for f in pre if f not in hand or f not in obj
             or boxes_apart(hand[f], obj[f], PRE_FRAME_GAP_PX)]
    pre_frame = max(clear) if clear else min(pre) if pre else max(first, contact - 2)
    out: dict[str, int | None] = {"pre_frame": pre_frame, "contact_frame": contact,
                                  "pnr_frame": min(last, contact + 9), "post_frame": min(last, contact + 15)}
    for k in (45, 30, 15):
        out[f"pre_{k}"] = pre_frame - k if pre_frame - k >= first else None
    return out


def _action(n30: Narration, text: str, verb: str, crit: dict[str, int | None], boxes: dict[str, dict],
            uid: str) -> dict:
    """One fho_main.json narrated action (Ego4D frames, 0-based)."""
    frames0 = {k: (v - 1 if v is not None else None) for k, v in crit.items()}
    start = min(v for v in frames0.values() if v is not None)
    end = max(v for v in frames0.values() if v is not None)
    frames = []
    for ft, f in sorted(frames0.items()):
        if f is None:
            continue
        frames.append({"frame_type": ft, "frame_number": f, "clip_frame_number": f, "boxes": [
            {"object_type": ot, "structured_noun": noun, "instance_number": 1, "bbox": _xywh(box)}
            for ot, (noun, by_frame) in sorted(boxes.items()) if (box := by_frame.get(f + 1)) is not None]})
    return {
        "uid": str(uuid.uuid5(_NAMESPACE, f"{uid}/{n30.narration_id}")),
        "start_sec": start / EGO4D_FPS, "end_sec": end / EGO4D_FPS, "start_frame": start, "end_frame": end,
        "narration_timestamp_sec": n30.start_sec, "narration_text": text,
        "structured_verb": STRUCTURED_VERBS.get(verb, verb), "freeform_verb": verb, "is_valid_action": True,
        "critical_frames": frames0, "clip_critical_frames": frames0, "frames": frames,
    }


def _retime_truth(gt: InteractionTruth, rt: _Retime, uid: str, take_id: str, use_id: str | None
                  ) -> InteractionTruth:
    def dict_frames(d: dict) -> dict:
        return {j: d[rt.source(j)] for j in range(first, last + 1) if rt.source(j) in d}

    first, last = rt.first_at(gt.first_frame), max(j for j in range(1, rt.n + 1) if rt.source(j) <= gt.last_frame)
    use_c = rt.first_at(gt.use_contact_frame) if gt.use_contact_frame is not None else None
    return replace(
        gt, take_narration_id=take_id, tooluse_narration_id=use_id if use_c is not None else None,
        video_id=uid, participant_id="", contact_frame=rt.first_at(gt.contact_frame),
        precontact_frames=rt.frames_in(gt.precontact_frames), precontact_window=round(0.5 * EGO4D_FPS),
        first_frame=first, last_frame=last, use_contact_frame=use_c,
        use_precontact_frames=rt.frames_in(gt.use_precontact_frames), cameras=dict_frames(gt.cameras),
        tool_boxes=dict_frames(gt.tool_boxes), hand_boxes=dict_frames(gt.hand_boxes),
        target_boxes=dict_frames(gt.target_boxes), root=None)


def _write_truth(epic_root: Path, out: Path, old: InteractionTruth, new: InteractionTruth, rt: _Retime) -> None:
    folder = out / GT_DIR / new.take_narration_id
    folder.mkdir(parents=True, exist_ok=True)
    src = epic_root / GT_DIR / old.take_narration_id
    for kind, frames in (("take", new.precontact_frames), ("use", new.use_precontact_frames)):
        for j in frames:
            shutil.copyfile(src / f"{kind}_{rt.source(j):010d}.png", folder / f"{kind}_{j:010d}.png")
    atomic_write(out / GT_DIR / f"{new.take_narration_id}.json", new.to_json())


def write_ego4d(epic_root: Path, out: Path, *, detections: bool = True) -> Ego4dSummary:
    """Write the synthetic EPIC-format dataset at ``epic_root`` in the Ego4D layout under ``out``.

    Deterministic (uids are uuid5 of the EPIC ids). ``detections`` False leaves out the JSON-lines
    detections, so that only the FHO boxes are left to mine from."""
    epic_root, out = Path(epic_root), Path(out)
    table = read_narrations(epic_root / "EPIC_100_train.csv")
    truth = load_ground_truth(epic_root)
    summary = Ego4dSummary(out)
    narration_json: dict = {}
    fho_videos: list[dict] = []
    for vid, rows in sorted(table.by_video().items()):
        uid = str(uuid.uuid5(_NAMESPACE, vid))
        summary.video_uids[vid] = uid
        pid = rows[0].participant_id
        frames = RgbFramesFolder(epic_root / pid / "rgb_frames" / vid)
        rt = _Retime(frame_rate_for(vid), frames.num_frames)
        write_video_mp4(out / "v2" / "full_scale" / f"{uid}.mp4",
                        (frames.read(rt.source(j)) for j in range(1, rt.n + 1)), EGO4D_FPS)
        if detections:
            hoa = HOADetections(epic_root / "hand-objects" / pid / f"{vid}.pkl", WIDTH, HEIGHT, 0.0, 0.0)
            dets = [hoa.get(rt.source(j)) for j in range(1, rt.n + 1)]
            write_detections_jsonl(out / "detections" / f"{uid}.jsonl",
                                   [FrameDetections(j, d.hands, d.objects) for j, d in enumerate(dets, start=1)])
        entries = [{"timestamp_sec": 0.0, "timestamp_frame": 0, "_unmapped_timestamp_sec": 0.0,
                    "narration_text": "#C C looks at the table", "annotation_uid": uid}]
        # Ids first: a take's truth names its tool use, which comes later in the file.
        ids = summary.narration_ids
        ids.update({n.narration_id: f"{uid}_1_{i}" for i, n in enumerate(rows, start=len(entries))})
        actions = []
        for n in rows:
            j = rt.first_at(n.start_frame)
            n30 = replace(n, narration_id=ids[n.narration_id], start_sec=(j - 1) / EGO4D_FPS)
            gt_take = truth.get(n.narration_id)
            gt = gt_take or next((g for g in truth.values() if g.tooluse_narration_id == n.narration_id), None)
            take = gt_take is not None
            text = _text(n, gt.tool, take) if gt is not None else _plain_text(n)
            # One entry per row, in order: the narration ids above are positions in this list.
            entries.append({"timestamp_sec": n30.start_sec, "timestamp_frame": j - 1,
                            "_unmapped_timestamp_sec": n30.start_sec, "narration_text": text,
                            "annotation_uid": uid})
            if gt is None:
                continue  # no truth ('put down knife', 'open fridge' of wild): a narration, no FHO action
            new = _retime_truth(gt, rt, uid, ids[gt.take_narration_id], ids.get(gt.tooluse_narration_id or ""))
            if take:
                _write_truth(epic_root, out, gt, new, rt)
                crit = _critical(new.contact_frame, new.precontact_frames, new.first_frame, new.last_frame,
                                 new.hand_boxes, new.tool_boxes)
                boxes = {"right_hand": (None, new.hand_boxes), "object_of_change": (gt.tool, new.tool_boxes)}
                verb = "take"
            elif new.use_contact_frame is not None:
                crit = _critical(new.use_contact_frame, new.use_precontact_frames, new.first_frame,
                                 new.last_frame, new.tool_boxes, new.target_boxes)
                target = next((w for w in n.all_nouns if w != gt.tool), n.noun)
                boxes = {"right_hand": (None, new.hand_boxes), "tool": (gt.tool, new.tool_boxes),
                         "object_of_change": (target, new.target_boxes)}
                verb = n.verb
            else:
                continue
            actions.append(_action(n30, text, verb, crit, boxes, uid))
        narration_json[uid] = {
            "narration_pass_1": {"narrations": entries, "summaries": [
                {"summary_text": "#Summary C uses tools in a kitchen", "start_sec": 0.0,
                 "end_sec": (rt.n - 1) / EGO4D_FPS, "annotation_uid": uid}]},
            "narration_pass_2": {"narrations": [], "summaries": []},
            "status": "complete",
        }
        fho_videos.append({
            "video_uid": uid,
            "video_metadata": {"fps": float(EGO4D_FPS), "width": frames.size[0], "height": frames.size[1],
                               "num_frames": rt.n, "duration_sec": rt.n / EGO4D_FPS, "video_start_pts": 0},
            "annotated_intervals": [{
                "clip_id": "0", "clip_uid": str(uuid.uuid5(_NAMESPACE, f"clip/{uid}")), "start_sec": 0.0,
                "end_sec": (rt.n - 1) / EGO4D_FPS, "start_frame": 0, "end_frame": rt.n - 1,
                "narrated_actions": actions, "redacted": False}],
        })
        frames.close()
    ann = out / "v2" / "annotations"
    atomic_write(ann / "narration.json", json.dumps(narration_json, indent=1, sort_keys=True).encode())
    atomic_write(ann / "fho_main.json", json.dumps({"videos": fho_videos}, indent=1, sort_keys=True).encode())
    return summary


__all__ = ["Ego4dSummary", "write_ego4d"]
