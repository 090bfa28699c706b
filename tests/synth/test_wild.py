"""The ``wild`` preset: the detector errors, hand script, thin handles and EPIC-style narrations it promises."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from egomine.io.epic import read_classes, read_narrations
from egomine.io.hoa import HOADetections
from egomine.synth import generate, load_ground_truth
from egomine.synth.assets import FUNCTIONAL, GRASP
from egomine.types import HandSide, HandState

W, H = 456, 256


@pytest.fixture(scope="module")
def wild(tmp_path_factory) -> Path:
    """Five takes (knife, spoon, spatula, fork with use; cup with use) without JPEGs (truth is what we test)."""
    root = tmp_path_factory.mktemp("wild")
    generate(root, preset="wild", seed=0, n_videos=1, interactions_per_video=5, write_frames=False)
    return root


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def _detections(root: Path, g) -> HOADetections:
    return HOADetections(root / "hand-objects" / g.participant_id / f"{g.video_id}.pkl", W, H, 0.0, 0.0)


def _disjoint(a, b) -> bool:
    return a[2] <= b[0] or b[2] <= a[0] or a[3] <= b[1] or b[3] <= a[1]


def test_wild_is_deterministic(tmp_path):
    generate(tmp_path / "a", preset="wild", seed=4, n_videos=1, interactions_per_video=1)
    generate(tmp_path / "b", preset="wild", seed=4, n_videos=1, interactions_per_video=1)
    a, b = _files(tmp_path / "a"), _files(tmp_path / "b")
    assert a.keys() == b.keys() and [k for k in a if a[k] != b[k]] == []
    generate(tmp_path / "c", preset="wild", seed=5, n_videos=1, interactions_per_video=1)
    c = _files(tmp_path / "c")
    frame = "P01/rgb_frames/P01_101/frame_0000000001.jpg"
    assert a[frame] != c[frame]


def test_take_window_truth_covers_1_5_s_and_has_clean_views(wild):
    for g in load_ground_truth(wild).values():
        F = 50  # P01_101
        frames = g.window_frames()
        assert frames[0] <= g.contact_frame - int(1.5 * F) and frames[-1] >= g.contact_frame
        assert not g.is_clean(g.contact_frame)
        clean = [f for f in frames if g.is_clean(f)]
        # a clean view 0.3-1.1 s before contact exists for every take (the hand waits beside the tool)
        assert any(g.contact_frame - 1.1 * F <= f <= g.contact_frame - 0.3 * F for f in clean), g.take_narration_id
        # the whole tool is labelled where it is hidden: as many tool pixels at contact as in a clean view
        full_c = g.tool_labels(g.contact_frame)
        full_v = g.tool_labels(clean[-1])
        assert set(np.unique(full_c)) == {0, GRASP, FUNCTIONAL}
        assert abs(int((full_c > 0).sum()) - int((full_v > 0).sum())) < 0.15 * (full_v > 0).sum()
        assert g.tool_labels(g.last_frame) is None  # held or put down: no window truth there


def test_forearm_lies_over_the_tool_while_the_true_hand_box_is_clear(wild):
    found = 0
    for g in load_ground_truth(wild).values():
        for f in g.window()["arm_over_tool"]:
            hb, tb = g.hand_boxes.get(f), g.tool_box(f)
            if hb is not None and tb is not None and _disjoint(hb, tb):
                assert not g.is_clean(f)
                found += 1
    assert found >= 3


def test_hand_detections_go_missing_near_contact_and_in_blur(wild):
    takes_with_miss = 0
    missed_blur, seen_blur, missed_sharp, seen_sharp = 0, 0, 0, 0
    gts = list(load_ground_truth(wild).values())
    for g in gts:
        det = _detections(wild, g)
        blur = g.window()["blur_px"]
        misses = 0
        for f in range(g.first_frame, g.last_frame + 1):
            if f not in g.hand_boxes:
                continue
            missed = not any(h.side == HandSide.RIGHT for h in det.get(f).hands)
            misses += missed and abs(f - g.contact_frame) <= 3
            b = blur.get(str(f))
            if b is not None and abs(f - g.contact_frame) > 8:
                if b > 4.0:
                    missed_blur, seen_blur = missed_blur + missed, seen_blur + 1
                elif b < 2.0:
                    missed_sharp, seen_sharp = missed_sharp + missed, seen_sharp + 1
        takes_with_miss += misses > 0
    assert takes_with_miss >= len(gts) // 2
    assert seen_blur > 10 and seen_sharp > 10
    assert missed_blur / seen_blur > missed_sharp / seen_sharp


def test_contact_states_are_wrong_around_take_and_release(wild):
    wrong_take = wrong_release = 0
    for g in load_ground_truth(wild).values():
        det = _detections(wild, g)
        release = g.window()["release_frame"]
        for f in range(g.first_frame, g.last_frame + 1):
            right = [h for h in det.get(f).hands if h.side == HandSide.RIGHT]
            if not right:
                continue
            truth = f >= g.contact_frame and (release is None or f < release)
            wrong = (right[0].state == HandState.PORTABLE_OBJECT) != truth
            wrong_take += wrong and abs(f - g.contact_frame) <= 6
            wrong_release += wrong and release is not None and abs(f - release) <= 6
    assert wrong_take >= 3 and wrong_release >= 1


def _handle_width(mask: np.ndarray, ring: bool) -> float:
    """Width of a bar (area / long side of its rotated box) or a loop (area / half its boundary length)."""
    pts = cv2.findNonZero(mask.astype(np.uint8))
    if not ring:
        (_, _), (a, b), _ = cv2.minAreaRect(pts)
        return float(mask.sum() / max(a, b))
    cs, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    return float(mask.sum() / (0.5 * sum(len(c) for c in cs)))


def test_handles_are_3_to_5_px_wide(wild):
    for g in load_ground_truth(wild).values():
        clean = [f for f in g.window_frames() if g.is_clean(f)]
        width = np.median([_handle_width(g.tool_labels(f) == GRASP, g.tool == "cup") for f in clean[::5]])
        assert 3.0 <= width <= 5.0, (g.tool, width)


def test_cup_is_taken_by_the_handle(wild):
    (cup,) = [g for g in load_ground_truth(wild).values() if g.tool == "cup"]
    on_handle, on_body = cup.window()["fingers_on_grasp"]
    assert on_handle > 30 and on_handle > on_body


def test_narrations_are_in_epic_style(wild):
    rows = read_narrations(wild / "EPIC_100_train.csv").rows
    by_id = {r.narration_id: r for r in rows}
    verbs = read_classes(wild / "EPIC_100_verb_classes.csv")
    nouns = read_classes(wild / "EPIC_100_noun_classes.csv")
    gts = load_ground_truth(wild)
    uses = 0
    for g in gts.values():
        take = by_id[g.take_narration_id]
        noun = g.window()["noun"]
        assert take.narration.endswith(f" {noun}") and take.all_nouns == (noun,)
        assert verbs.id_of(take.verb) == take.verb_class == 0 and nouns.id_of(noun) == take.noun_class
        if g.tooluse_narration_id is None:
            continue
        uses += 1
        use = by_id[g.tooluse_narration_id]
        assert noun not in use.narration and g.tool not in use.narration and len(use.all_nouns) == 1
        assert verbs.id_of(use.verb) == use.verb_class and nouns.id_of(use.noun) == use.noun_class
        later = [r for r in rows if r.video_id == g.video_id and r.start_frame > use.start_frame
                 and r.start_frame <= g.last_frame]
        assert [r.narration for r in later] == [f"put down {noun}"]
        assert later[0].verb_class == verbs.id_of("put-down") == 1
    assert uses == 4
    other = [r for r in rows if r.verb in ("open", "close", "wash")]
    assert other and all(verbs.id_of(r.verb) == r.verb_class for r in other)


def test_old_truth_without_window_files_still_answers(wild, tmp_path):
    g = next(iter(load_ground_truth(wild).values()))
    old = tmp_path / "ground_truth"
    (old / g.take_narration_id).mkdir(parents=True)
    (old / f"{g.take_narration_id}.json").write_bytes((wild / "ground_truth" / f"{g.take_narration_id}.json").read_bytes())
    for p in (wild / "ground_truth" / g.take_narration_id).glob("take_*.png"):
        (old / g.take_narration_id / p.name).write_bytes(p.read_bytes())
    o = load_ground_truth(tmp_path)[g.take_narration_id]
    f = o.precontact_frames[0]
    assert o.is_clean(f) and not o.is_clean(o.contact_frame)
    assert np.array_equal(o.tool_labels(f), g.tool_labels(f))
    assert o.tool_labels(o.contact_frame) is None
    (old / g.take_narration_id / "window.json").write_text("{broken")
    with pytest.raises(Exception, match="window.json"):
        load_ground_truth(tmp_path)[g.take_narration_id].is_clean(f)
    assert json.loads((wild / "ground_truth" / g.take_narration_id / "window.json").read_text())["frames"]


def test_the_tool_box_jitters_as_a_detector_does_correlated_from_frame_to_frame(wild):
    # wild's detector jitter is an AR(1) series (Preset.jitter_correlation), not drawn anew each frame:
    # consecutive frames' corner errors are correlated, frames far apart are not.
    pairs = {1: [], 20: []}
    sq = []
    for g in load_ground_truth(wild).values():
        det = _detections(wild, g)
        err = {}
        for f in range(g.first_frame, g.contact_frame):
            tb, objs = g.tool_boxes.get(f), det.get(f).objects
            if tb is None or not objs:
                continue
            e = min((np.subtract(o.box, tb) for o in objs), key=lambda v: np.abs(v).sum())
            if np.abs(e).sum() < 40:  # the tool's own detection (not another object where it was missed)
                err[f] = e[0]
        sq += [v * v for v in err.values()]
        for lag, out in pairs.items():
            out += [err[f] * err[f + lag] for f in err if f + lag in err]
    var = float(np.mean(sq))
    assert 2.0 < np.sqrt(var) < 8.0  # the preset's 5 px spread
    assert np.mean(pairs[1]) / var > 0.35 and abs(np.mean(pairs[20]) / var) < 0.25


def test_correlated_jitter_has_the_spread_and_the_correlation_asked_for():
    from egomine.synth.detections import correlated_jitter

    series = correlated_jitter(list(range(20000)), np.random.default_rng(0), sigma=4.0, rho=0.6)
    x = np.array([series[f][0] for f in range(20000)])
    assert x.std() == pytest.approx(4.0, rel=0.05)
    assert np.corrcoef(x[:-1], x[1:])[0, 1] == pytest.approx(0.6, abs=0.03)
