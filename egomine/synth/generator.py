"""Write synthetic videos, annotations, detections and ground truth in the EPIC-KITCHENS-100 layout."""

from __future__ import annotations

import json
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from egomine.errors import InputError
from egomine.io.epic import (
    frame_rate_for,
    timestamp_to_frame,
    write_classes_csv,
    write_frame_counts_csv,
    write_narrations_csv,
    write_video_info_csv,
)
from egomine.io.frames import write_video_mp4
from egomine.io.hoa import encode_frame, write_hoa_pickle
from egomine.synth.assets import TOOL_AFFORDANCE
from egomine.synth.boxes import box_iou
from egomine.synth.camera import HEIGHT, WIDTH
from egomine.synth.detections import detection_script, frame_detections
from egomine.synth.presets import Preset, get_preset
from egomine.synth.scene import TOOL_USE, FrameTruth, Segment, sample_segment
from egomine.synth.truth import GT_DIR, InteractionTruth
from egomine.types import Narration, VideoInfo

TOOLS = ("knife", "spoon", "spatula", "fork", "cup")
TAKE_VERBS = ("take", "pick-up", "grab")
PRECONTACT_WINDOW_S = 0.5
MARKER = ".egomine-synth"  # lists what a previous generation wrote, so a rerun can replace it

# Class tables written with the data. Ids marked (*) are the real EPIC-100 ids given in FORMATS.md;
# the others are believed to match EPIC-100 but were not checked against the release.
VERB_CLASSES = [
    (0, "take", ["take", "grab", "pick-up", "get", "fetch", "pick", "take-up", "retrieve"], "retrieve"),  # *
    (1, "put", ["put", "place", "put-down", "put-on", "lay", "leave", "set-down", "return"], "leave"),  # *
    (3, "open", ["open", "open-up", "uncork", "unzip"], "access"),  # *
    (7, "cut", ["cut", "slice", "chop", "cut-into", "cut-off", "dice"], "divide"),  # *
    (9, "pour", ["pour", "pour-into", "pour-out", "pour-onto", "drizzle"], "transfer"),  # *
    (10, "mix", ["mix", "stir", "stir-in", "whisk", "toss", "mix-in"], "transform"),  # *
    (16, "scoop", ["scoop", "scoop-from", "scoop-out", "spoon", "ladle"], "transfer"),  # *
]
NOUN_IDS = {"spoon": 1, "plate": 2, "knife": 4, "pan": 5, "bowl": 7, "cup": 13, "fork": 14, "onion": 16,
            "spatula": 20, "container": 21, "water": 27, "meat": 28, "bread": 33, "food": 34}
NOUN_CLASSES = [
    (1, "spoon", ["spoon", "teaspoon", "spoon:wooden", "tablespoon", "spoon:slotted"], "cutlery"),  # *
    (2, "plate", ["plate", "saucer", "dish"], "crockery"),
    (4, "knife", ["knife", "blade", "knife:bread", "knife:chef", "knife:small"], "cutlery"),  # *
    (5, "pan", ["pan", "frying:pan", "pan:frying", "wok"], "cookware"),  # *
    (7, "bowl", ["bowl", "bowl:washing:up", "bowl:mixing"], "crockery"),
    (13, "cup", ["cup", "mug", "cup:coffee", "cup:measuring"], "crockery"),  # *
    (14, "fork", ["fork", "fork:wooden", "fork:plastic"], "cutlery"),  # *
    (16, "onion", ["onion", "onion:red", "onion:spring"], "vegetables"),
    (20, "spatula", ["spatula", "turner", "spatula:wooden", "slice:fish"], "utensils"),  # *
    (21, "container", ["container", "tub", "box:plastic"], "storage"),
    (27, "water", ["water", "water:hot", "water:cold"], "drinks"),
    (28, "meat", ["meat", "beef", "mince", "pork"], "meat and substitute"),
    (33, "bread", ["bread", "loaf", "baguette", "bread:slice"], "baked goods and grains"),
    (34, "food", ["food", "leftover", "food:left"], "prepared food"),
]
# ``epic_narrations`` adds the classes of its unrelated actions (EPIC-100 ids as far as known).
EXTRA_VERB_CLASSES = [
    (2, "wash", ["wash", "rinse", "clean"], "clean"),
    (4, "close", ["close", "close-off", "shut"], "block"),
]
EXTRA_NOUN_CLASSES = [
    (0, "tap", ["tap", "tap:water", "faucet"], "fixtures"),
    (3, "cupboard", ["cupboard", "cabinet"], "furniture"),
    (8, "drawer", ["drawer"], "furniture"),
    (11, "hand", ["hand", "hand:left", "hand:right"], "human"),
    (12, "fridge", ["fridge", "refrigerator"], "appliances"),
]
NOUN_IDS.update({"tap": 0, "cupboard": 3, "drawer": 8, "hand": 11, "fridge": 12, "mug": 13})
# Narrations between a take and its use, as real annotators write them (verb, verb class, noun).
OTHER_ACTIONS = [("open", 3, "fridge"), ("close", 4, "fridge"), ("open", 3, "drawer"), ("close", 4, "drawer"),
                 ("open", 3, "cupboard"), ("wash", 2, "hand"), ("close", 4, "tap")]


@dataclass
class SynthSummary:
    root: Path
    preset: str
    seed: int
    videos: list[str] = field(default_factory=list)
    interactions: list[str] = field(default_factory=list)  # take narration ids
    num_frames: dict[str, int] = field(default_factory=dict)


def video_ids(n: int) -> list[tuple[str, str]]:
    """(participant, video) ids: even k -> EPIC-55 style ``PKK_KK`` (F=60), odd -> extension ``PKK_1KK`` (F=50)."""
    out = []
    for k in range(1, n + 1):
        pid = f"P{k:02d}"
        out.append((pid, f"{pid}_{k:02d}" if k % 2 == 0 else f"{pid}_1{k:02d}"))
    return out


def _narration(nid: str, vid: str, pid: str, start_sec: float, stop_sec: float, text: str, verb: str,
               verb_class: int, nouns: list[str]) -> Narration:
    start_sec, stop_sec = round(start_sec, 2), round(stop_sec, 2)
    return Narration(
        narration_id=nid, video_id=vid, participant_id=pid,
        start_frame=timestamp_to_frame(start_sec, vid), stop_frame=timestamp_to_frame(stop_sec, vid),
        start_sec=start_sec, stop_sec=stop_sec, narration=text, verb=verb, verb_class=verb_class,
        noun=nouns[0], noun_class=NOUN_IDS[nouns[0]], all_nouns=tuple(nouns),
        all_noun_classes=tuple(NOUN_IDS[n] for n in nouns))


def _png(label: np.ndarray) -> bytes:
    return cv2.imencode(".png", label, [cv2.IMWRITE_PNG_COMPRESSION, 9])[1].tobytes()


def _segment_truth(seg: Segment, frames: list[int], truths: list[FrameTruth], F: int, taus: list[float]
                   ) -> tuple[int, list[int], int | None, list[int]]:
    """Contact frames and valid pre-contact frames (definitions in InteractionTruth)."""
    window = round(PRECONTACT_WINDOW_S * F)
    by_frame = dict(zip(frames, truths, strict=True))
    c = next((f for f, t in zip(frames, truths, strict=True) if t.touching), None)
    if c is None:
        raise RuntimeError("synthetic hand never touched its tool (generator bug)")
    pre = [f for f in range(c - window, c) if f in by_frame
           and by_frame[f].tool_fully_visible and by_frame[f].hand_clear and by_frame[f].settled]
    if not seg.with_tool_use:
        return c, pre, None, []
    lifted = {f for f, tau in zip(frames, taus, strict=True) if tau > seg.t_lift}
    c2 = next((f for f in frames if f in lifted and by_frame[f].func_on_target), None)
    if c2 is None:  # e.g. the target hidden under the second hand: honestly, no tool use to narrate
        return c, pre, None, []

    def ok(f: int) -> bool:
        t = by_frame.get(f)
        return (f in lifted and t.func_visible and t.tool_box is not None and t.target_box is not None
                and box_iou(t.tool_box, t.target_box) < 0.3)
    return c, pre, c2, [f for f in range(c2 - window, c2) if ok(f)]


def generate(out_root: Path, *, preset: str | Preset = "easy", seed: int = 0, n_videos: int = 2,
             interactions_per_video: int = 3, write_frames: bool = True, write_video: bool = False,
             video_size: tuple[int, int] = (1920, 1080)) -> SynthSummary:
    """Render ``n_videos`` videos of ``interactions_per_video`` take (+ tool-use) interactions each.

    Byte-for-byte deterministic for a given seed and arguments. Every third interaction (counting
    over the whole dataset) has no tool-use narration. A previous generation in ``out_root`` is
    replaced; any other non-empty folder is refused.
    """
    p = get_preset(preset)
    if n_videos < 1 or interactions_per_video < 1:
        raise ValueError("n_videos and interactions_per_video must be at least 1")
    root = Path(out_root)
    _clear_previous(root)
    summary = SynthSummary(root, p.name, seed)
    narrations: list[Narration] = []
    infos: list[VideoInfo] = []
    for k, (pid, vid) in enumerate(video_ids(n_videos)):
        F = frame_rate_for(vid)
        records: list[bytes] = []
        jpegs: list[bytes] = []  # kept only for the mp4
        for j in range(interactions_per_video):
            gidx = k * interactions_per_video + j
            rngs = np.random.default_rng([seed, k, j, 0]), np.random.default_rng([seed, k, j, 1])
            rows, recs, frames_jpeg = _interaction(
                root, p, *rngs, TOOLS[gidx % len(TOOLS)], gidx % 3 != 2, pid, vid, len(records) + 1,
                sum(n.video_id == vid for n in narrations), write_frames, write_video)
            narrations += rows
            records += recs
            if write_video:
                jpegs += frames_jpeg
            summary.interactions.append(rows[0].narration_id)
        last = len(records)
        write_hoa_pickle(root / "hand-objects" / pid / f"{vid}.pkl", records)
        fps = 60000 / 1001 if F == 60 else 50.0
        infos.append(VideoInfo(vid, video_size[0], video_size[1], fps=fps, frame_rate=F, num_frames=last,
                               extra={"duration": last / F}))
        if write_video:
            _write_mp4(root / pid / "videos" / f"{vid}.MP4", jpegs, F, fps, video_size)
        summary.videos.append(vid)
        summary.num_frames[vid] = last
    narrations.sort(key=lambda r: r.narration_id)  # EPIC files sort rows by the id string
    write_narrations_csv(root / "EPIC_100_train.csv", narrations)
    extra = p.epic_narrations
    write_classes_csv(root / "EPIC_100_verb_classes.csv",
                      sorted(VERB_CLASSES + EXTRA_VERB_CLASSES) if extra else VERB_CLASSES)
    write_classes_csv(root / "EPIC_100_noun_classes.csv",
                      sorted(NOUN_CLASSES + EXTRA_NOUN_CLASSES) if extra else NOUN_CLASSES)
    write_video_info_csv(root / "EPIC_100_video_info.csv", infos)
    write_frame_counts_csv(root / "EPIC_100_frame_counts.csv", summary.num_frames)
    return summary


def _interaction(root: Path, p: Preset, scene_rng: np.random.Generator, det_rng: np.random.Generator, tool: str,
                 use: bool, pid: str, vid: str, first: int, nidx: int, write_frames: bool, keep_jpegs: bool
                 ) -> tuple[list[Narration], list[bytes], list[bytes]]:
    """Render one segment from frame ``first``; write its frames and truth; return its narrations,
    HOA records and (if ``keep_jpegs`` or ``write_frames``) its JPEGs."""
    F = frame_rate_for(vid)
    seg = sample_segment(scene_rng, p, tool, use)
    n = int(np.ceil(seg.t_end * F)) + 1
    frames = list(range(first, first + n))
    taus = [(f - first) / F for f in frames]
    frame_dir = root / pid / "rgb_frames" / vid
    if write_frames:
        frame_dir.mkdir(parents=True, exist_ok=True)
    truths, jpegs = [], []
    for f, tau in zip(frames, taus, strict=True):
        img, t = seg.render(tau, 1.0 / F)
        truths.append(t)
        if write_frames or keep_jpegs:
            jpegs.append(cv2.imencode(".jpg", img, [cv2.IMWRITE_JPEG_QUALITY, p.jpeg_quality])[1].tobytes())
        if write_frames:
            (frame_dir / f"frame_{f:010d}.jpg").write_bytes(jpegs[-1])
    c, pre, c2, pre2 = _segment_truth(seg, frames, truths, F, taus)
    w = seg.wild
    release = None
    if w is not None and w.t_release is not None and c2 is not None:
        release = next(f for f, tau in zip(frames, taus, strict=True) if tau > w.t_release)
    script = (detection_script(p, det_rng, c, release, frames) if p.dropout_run > 0 or p.state_runs > 0
              or release is not None or p.jitter_correlation > 0 else None)
    records = [encode_frame(vid, f, frame_detections(t, c, p, det_rng, f, script), WIDTH, HEIGHT)
               for f, t in zip(frames, truths, strict=True)]

    take_id = f"{vid}_{nidx}"
    verb = TAKE_VERBS[int(det_rng.integers(len(TAKE_VERBS)))]
    noun = "mug" if seg.mug else tool
    if p.epic_narrations:
        rows, use_id = _epic_rows(seg, det_rng, vid, pid, nidx, F, first, frames, c, c2, release, verb, noun)
    else:
        # Narrations start a few frames before contact, as EPIC start times do.
        lead = int(det_rng.integers(3, 9))
        rows = [_narration(take_id, vid, pid, (c - lead) / F, (first - 1) / F + seg.t_lift + 0.4,
                           f"{verb.replace('-', ' ')} {tool}", verb, 0, [tool])]
        use_id = None
        if c2 is not None:
            use_verb, vclass, tnoun, _, _ = TOOL_USE[tool]
            use_id = f"{vid}_{nidx + 1}"
            link = "from" if tool == "cup" else "with"
            rows.append(_narration(use_id, vid, pid, (c2 - int(det_rng.integers(2, 7))) / F, frames[-1] / F,
                                   f"{use_verb} {tnoun} {link} {tool}", use_verb, vclass, [tnoun, tool]))
    _write_truth(root, seg, frames, truths, InteractionTruth(
        take_narration_id=take_id, tooluse_narration_id=use_id, video_id=vid, participant_id=pid,
        tool=tool, functional_affordance=TOOL_AFFORDANCE[tool], contact_frame=c,
        precontact_frames=pre, precontact_window=round(PRECONTACT_WINDOW_S * F),
        first_frame=frames[0], last_frame=frames[-1], use_contact_frame=c2,
        use_precontact_frames=pre2), taus)
    _write_window(root, take_id, seg, frames, truths, taus, c, release)
    return rows, records, jpegs


def _epic_rows(seg: Segment, rng: np.random.Generator, vid: str, pid: str, nidx: int, F: int, first: int,
               frames: list[int], c: int, c2: int | None, release: int | None, verb: str, noun: str
               ) -> tuple[list[Narration], str | None]:
    """EPIC-style narrations: ``take mug``; ``cut onion`` (the tool unnamed); maybe an unrelated
    action between them; ``put down knife`` after the use. Start times are rough (-0.1..0.6 s
    before the event), as annotators' are."""
    t0 = (first - 1) / F
    rows = [_narration(f"{vid}_{nidx}", vid, pid, (c - 1) / F - rng.uniform(-0.1, 0.6), t0 + seg.t_lift + 0.4,
                       f"{verb.replace('-', ' ')} {noun}", verb, 0, [noun])]
    if c2 is None:
        return rows, None
    use_start = (c2 - 1) / F - rng.uniform(0.0, 0.25)
    lo, hi = t0 + seg.t_lift, use_start - 0.3  # an unrelated action fits between the lift and the use
    if rng.random() < 0.5 and hi > lo:
        v, vc, n = OTHER_ACTIONS[int(rng.integers(len(OTHER_ACTIONS)))]
        a = rng.uniform(lo, hi)
        rows.append(_narration(f"{vid}_{nidx + len(rows)}", vid, pid, a, a + rng.uniform(0.3, 0.8),
                               f"{v} {n}", v, vc, [n]))
    use_id = f"{vid}_{nidx + len(rows)}"
    stop = (release - 1) / F if release is not None else frames[-1] / F
    rows.append(_narration(use_id, vid, pid, use_start, stop, f"{seg.use_verb} {seg.target_noun}", seg.use_verb,
                           TOOL_USE_CLASS[seg.use_verb], [seg.target_noun]))
    if release is not None:
        r = (release - 1) / F
        rows.append(_narration(f"{vid}_{nidx + len(rows)}", vid, pid, r - rng.uniform(0.1, 0.4), r + 0.3,
                               f"put down {noun}", "put-down", 1, [noun]))
    return rows, use_id


TOOL_USE_CLASS = {"cut": 7, "slice": 7, "scoop": 16, "stir": 10, "mix": 10, "pour": 9}


def _write_window(root: Path, take_id: str, seg: Segment, frames: list[int], truths: list[FrameTruth],
                  taus: list[float], contact: int, release: int | None) -> None:
    """The take window's truth: the whole tool's label map at every frame from the segment start
    (``wild``: at least 1.5 s before contact) to the lift, which of those frames are clean views, and
    the fingers' pixels over each part once the hand holds the tool."""
    out = root / GT_DIR / take_id
    out.mkdir(parents=True, exist_ok=True)
    kept, clean, arm, blur = [], [], [], {}
    for f, t, tau in zip(frames, truths, taus, strict=True):
        if tau > seg.t_lift:
            break
        kept.append(f)
        (out / f"full_{f:010d}.png").write_bytes(_png(t.tool_full))
        if t.tool_fully_visible and t.hand_clear and t.settled:
            clean.append(f)
        if t.arm_over_tool:
            arm.append(f)
        blur[str(f)] = round(t.blur_px, 3)
    by_frame = dict(zip(frames, truths, strict=True))
    held = next((f for f, tau in zip(frames, taus, strict=True) if tau >= seg.t_grasp), contact)
    w = seg.wild
    doc = {"frames": kept, "clean": clean, "arm_over_tool": arm, "blur_px": blur,
           "fingers_on_grasp": list(by_frame[held].fingers_on), "release_frame": release,
           "reach_over": bool(w is not None and w.reach_over), "bumped": bool(w is not None and w.bump is not None),
           "noun": "mug" if seg.mug else seg.tool}
    (out / "window.json").write_text(json.dumps(doc, sort_keys=True) + "\n")


def _clear_previous(root: Path) -> None:
    """Remove a previous synthetic generation at ``root``; refuse to write into any other non-empty folder."""
    marker = root / MARKER
    if root.is_dir() and any(root.iterdir()):
        if not marker.is_file():
            raise InputError(root, "folder is not empty and holds no synthetic dataset written by "
                             "egomine.synth; choose an empty or new folder")
        for name in sorted(p.name for p in root.iterdir() if p.name != MARKER):
            path = root / name
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path)
            else:
                path.unlink()
    root.mkdir(parents=True, exist_ok=True)
    marker.write_text("written by egomine.synth.generate; the whole folder is replaced on the next run\n")


def _write_truth(root: Path, seg: Segment, frames: list[int], truths: list[FrameTruth], gt: InteractionTruth,
                 taus: list[float]) -> None:
    out = root / GT_DIR / gt.take_narration_id
    out.mkdir(parents=True, exist_ok=True)
    by_frame = dict(zip(frames, truths, strict=True))
    for f in gt.precontact_frames:
        (out / f"take_{f:010d}.png").write_bytes(_png(by_frame[f].tool_label))
    for f in gt.use_precontact_frames:
        (out / f"use_{f:010d}.png").write_bytes(_png(by_frame[f].tool_label))
    for f, tau in zip(frames, taus, strict=True):
        pose = seg.traj.pose(tau)
        gt.cameras[f] = [*pose.R.ravel().tolist(), *pose.C.tolist()]
        t = by_frame[f]
        for store, box in ((gt.tool_boxes, t.tool_box), (gt.hand_boxes, t.hand_box),
                           (gt.target_boxes, t.target_box)):
            if box is not None:
                store[f] = box
    gt.planes = {pl.name: {"origin": pl.origin.tolist(), "e1": pl.e1.tolist(), "e2": pl.e2.tolist(),
                           "m_per_px": pl.m_per_px} for pl, _, _ in seg.planes}
    (root / GT_DIR / f"{gt.take_narration_id}.json").write_bytes(gt.to_json())


def _write_mp4(path: Path, jpegs: list[bytes], F: int, fps: float, size: tuple[int, int]) -> None:
    """Native-rate mp4: native frame j shows the rendered frame nearest to its time (frame k at (k-1)/F), upscaled."""
    last = len(jpegs)
    n = int(np.floor((last - 1) / F * fps)) + 1

    def frames():
        for j in range(n):
            k = min(last, int(round(j / fps * F)) + 1)
            img = cv2.imdecode(np.frombuffer(jpegs[k - 1], np.uint8), cv2.IMREAD_COLOR)
            yield cv2.resize(img, size, interpolation=cv2.INTER_LINEAR)
    write_video_mp4(path, frames(), fps)
