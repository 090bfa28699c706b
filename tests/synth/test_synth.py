"""The synthetic generator: determinism, EPIC formats, detections and ground truth consistency."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from egomine.errors import InputError
from egomine.io.detections import hand_object
from egomine.io.epic import read_classes, read_narrations, read_video_info, timestamp_to_frame
from egomine.io.frames import open_frame_source
from egomine.io.hoa import HOADetections
from egomine.synth import PRESETS, generate, get_preset, load_ground_truth
from egomine.types import HandSide, HandState, box_centre, box_iou

W, H = 456, 256
MARKED = PRESETS["easy"].with_(table_marker=True)
TINY = dict(n_videos=2, interactions_per_video=1)  # one P01_101 (F=50) and one P02_02 (F=60) video


@pytest.fixture(scope="module")
def easy(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("easy")
    generate(root, preset=MARKED, seed=0, **TINY)
    return root


@pytest.fixture(scope="module")
def hard(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("hard")
    generate(root, preset="hard", seed=0, n_videos=1, interactions_per_video=1, write_video=True,
             video_size=(W, H))
    return root


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_same_seed_gives_identical_bytes_and_other_seed_differs(easy, tmp_path):
    generate(tmp_path / "again", preset=MARKED, seed=0, **TINY)
    a, b = _files(easy), _files(tmp_path / "again")
    assert a.keys() == b.keys()
    assert [k for k in a if a[k] != b[k]] == []
    generate(tmp_path / "other", preset=MARKED, seed=1, n_videos=1, interactions_per_video=1)
    c = _files(tmp_path / "other")
    assert a["P01/rgb_frames/P01_101/frame_0000000001.jpg"] != c["P01/rgb_frames/P01_101/frame_0000000001.jpg"]
    assert a["EPIC_100_train.csv"] != c["EPIC_100_train.csv"]


def test_csv_follows_the_frame_rule_and_pairs_take_with_tool_use(easy):
    rows = read_narrations(easy / "EPIC_100_train.csv").rows
    assert [r.narration_id for r in rows] == sorted(r.narration_id for r in rows)
    assert {r.video_id for r in rows} == {"P01_101", "P02_02"}
    for r in rows:
        assert r.start_frame == timestamp_to_frame(r.start_sec, r.video_id)
        assert r.stop_frame == timestamp_to_frame(r.stop_sec, r.video_id)
        assert r.start_frame < r.stop_frame
    verbs, nouns = read_classes(easy / "EPIC_100_verb_classes.csv"), read_classes(easy / "EPIC_100_noun_classes.csv")
    assert verbs.id_of("pick-up") == 0 and verbs.id_of("cut") == 7 and nouns.id_of("knife") == 4
    by_id = {r.narration_id: r for r in rows}
    for g in load_ground_truth(easy).values():
        take, use = by_id[g.take_narration_id], by_id[g.tooluse_narration_id]
        assert take.verb_class == 0 and take.noun == g.tool
        assert 0 < g.contact_frame - take.start_frame <= 10  # narrations start just before contact
        assert g.tool in use.all_nouns and use.start_frame > take.start_frame
        assert 0 < g.use_contact_frame - use.start_frame <= 8


def test_video_info_and_frames_cover_every_frame(easy):
    infos = read_video_info(easy / "EPIC_100_video_info.csv")
    assert infos["P01_101"].frame_rate == 50 and infos["P01_101"].fps == 50.0
    assert infos["P02_02"].frame_rate == 60 and abs(infos["P02_02"].fps - 59.94) < 0.01
    for vid, pid in (("P01_101", "P01"), ("P02_02", "P02")):
        names = sorted(p.name for p in (easy / pid / "rgb_frames" / vid).iterdir())
        n = len(names)
        assert names == [f"frame_{k:010d}.jpg" for k in range(1, n + 1)]
        assert abs(infos[vid].extra["duration"] * infos[vid].frame_rate - n) < 1e-6
        img = cv2.imread(str(easy / pid / "rgb_frames" / vid / names[-1]))
        assert img.shape == (H, W, 3)
        assert len(HOADetections(easy / "hand-objects" / pid / f"{vid}.pkl", W, H)) == n


def test_hoa_detections_match_ground_truth_hands(easy):
    jitter = get_preset("easy").det_jitter_px
    for g in load_ground_truth(easy).values():
        det = HOADetections(easy / "hand-objects" / g.participant_id / f"{g.video_id}.pkl", W, H, 0.0, 0.0)
        checked = 0
        for f in range(g.first_frame, g.last_frame + 1):
            d = det.get(f)
            right = [h for h in d.hands if h.side == HandSide.RIGHT]
            gt_box = g.hand_boxes.get(f)
            if gt_box is None:
                assert not right
                continue
            (hand,) = right
            assert max(abs(a - b) for a, b in zip(hand.box, gt_box, strict=True)) < 5 * jitter + 0.01
            assert hand.state == (HandState.PORTABLE_OBJECT if f >= g.contact_frame else HandState.NO_CONTACT)
            if hand.state == HandState.PORTABLE_OBJECT and g.tool_box(f) is not None:
                held = hand_object(hand, d.objects)  # the reader's own rule finds the tool
                assert box_iou(held.box, g.tool_box(f)) > 0.7
            checked += 1
        assert checked > 50


def _red_centroid(path: Path) -> np.ndarray:
    img = cv2.imread(str(path)).astype(int)
    m = (img[..., 2] > 170) & (img[..., 1] < 70) & (img[..., 0] < 70)
    n, lab, stats, cents = cv2.connectedComponentsWithStats(m.astype(np.uint8))
    assert n > 1, f"no marker in {path}"
    return cents[1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))]


def test_table_homography_tracks_a_marker_painted_on_the_table(easy):
    for g in load_ground_truth(easy).values():
        frames = easy / g.participant_id / "rgb_frames" / g.video_id
        a, b = g.first_frame, g.precontact_frames[-1]
        pa, pb = (_red_centroid(frames / f"frame_{f:010d}.jpg") for f in (a, b))
        mapped = cv2.perspectiveTransform(pa[None, None], g.homography(a, b))[0, 0]
        assert np.linalg.norm(pb - pa) > 2.0  # the camera really moved
        assert np.linalg.norm(mapped - pb) < 1.0


def test_part_masks_are_disjoint_nonempty_and_follow_the_table_homography(easy):
    for g in load_ground_truth(easy).values():
        assert len(g.precontact_frames) >= 5
        assert all(g.contact_frame - g.precontact_window <= f < g.contact_frame for f in g.precontact_frames)
        last = g.precontact_frames[-1]
        grasp_b, func_b = g.part_masks(last)
        for f in g.precontact_frames:
            grasp, func = g.part_masks(f)
            assert grasp.shape == (H, W) and grasp.any() and func.any() and not (grasp & func).any()
            # The tool lies on the table until contact, so the table homography carries its mask.
            warped = cv2.warpPerspective(func.astype(np.uint8), g.homography(f, last), (W, H),
                                         flags=cv2.INTER_NEAREST) > 0
            assert (warped & func_b).sum() / (warped | func_b).sum() > 0.85
        gx, gy = np.argwhere(grasp_b).mean(0)[::-1]
        fx, fy = np.argwhere(func_b).mean(0)[::-1]
        hx, hy = box_centre(g.hand_boxes[g.contact_frame])
        assert np.hypot(hx - gx, hy - gy) < np.hypot(hx - fx, hy - fy)  # the hand goes to the handle


def test_tool_use_precontact_frames_obey_the_iou_rule(easy):
    for g in load_ground_truth(easy).values():
        assert g.use_contact_frame > g.contact_frame and g.use_precontact_frames
        for f in g.use_precontact_frames:
            assert f < g.use_contact_frame
            assert box_iou(g.tool_box(f), g.target_box(f)) < 0.3
            assert g.use_functional_mask(f).any()
        with pytest.raises(KeyError):
            g.use_functional_mask(g.use_contact_frame)


def test_hard_has_parallax_and_a_second_hand_and_planar_has_none(hard, tmp_path):
    (g,) = load_ground_truth(hard).values()
    a, b = g.first_frame, g.contact_frame
    pts = np.array([[[100.0, 150.0], [300.0, 200.0], [228.0, 128.0]]])
    t = cv2.perspectiveTransform(pts, g.homography(a, b))
    w = cv2.perspectiveTransform(pts, g.homography(a, b, plane="board"))
    assert np.abs(t - w).max() > 1.0
    det = HOADetections(hard / "hand-objects" / g.participant_id / f"{g.video_id}.pkl", W, H, 0.0, 0.0)
    assert any(h.side == HandSide.LEFT for f in range(a, b) for h in det.get(f).hands)

    generate(tmp_path, preset="planar", seed=0, n_videos=1, interactions_per_video=3, write_frames=False)
    gts = load_ground_truth(tmp_path)
    g = gts["P01_101_0"]
    assert "wall" not in g.planes
    assert np.allclose(g.homography(a, b), g.homography(a, b, plane="board"), atol=1e-9)
    # Every third interaction has no tool use (the functional-point fallback path).
    assert [x.tooluse_narration_id is None for x in gts.values()] == [False, False, True]
    assert not (tmp_path / "P01" / "rgb_frames").exists()
    # A rerun into the same folder replaces the previous generation instead of mixing with it.
    generate(tmp_path, preset="planar", seed=0, n_videos=1, interactions_per_video=1, write_frames=False)
    assert list(load_ground_truth(tmp_path)) == ["P01_101_0"]


def test_bad_arguments_give_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="easy"):
        get_preset("medium")
    with pytest.raises(TypeError, match="blurr"):
        PRESETS["easy"].with_(blurr=1)
    with pytest.raises(InputError, match="ground_truth"):
        load_ground_truth(tmp_path)
    (tmp_path / "notes.txt").write_text("someone else's data")
    with pytest.raises(InputError, match="not empty"):
        generate(tmp_path, n_videos=1, interactions_per_video=1)
    assert (tmp_path / "notes.txt").exists()
    (tmp_path / "ground_truth").mkdir()
    (tmp_path / "ground_truth" / "P01_101_0.json").write_text("{not json")
    with pytest.raises(InputError, match="P01_101_0.json"):
        load_ground_truth(tmp_path)


def test_mp4_frames_agree_with_rgb_frames(hard):
    video = open_frame_source(hard, "P01", "P01_101", prefer="videos")
    jpegs = open_frame_source(hard, "P01", "P01_101", prefer="rgb_frames")
    assert video.size == (W, H) and abs(video.num_frames - jpegs.num_frames) <= 1
    for k in (1, 40, jpegs.num_frames - 5):
        same = np.abs(video.read(k).astype(int) - jpegs.read(k).astype(int)).mean()
        other = np.abs(video.read(k).astype(int) - jpegs.read(k + 5).astype(int)).mean()
        assert same < 4.0 and same < other
