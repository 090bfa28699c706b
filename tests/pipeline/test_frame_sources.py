"""The same clip mined from extracted JPEG frames and from the MP4 gives the same decisions."""

from __future__ import annotations

import numpy as np
import pytest

from egomine.engine import runner
from egomine.engine.context import RunContext
from egomine.engine.results import item_results, manifest_items
from egomine.geometry.homography import homography_error_px
from tests.conftest import make_manifest


@pytest.fixture(scope="module")
def video_root(tmp_path_factory):
    from egomine.synth import generate

    root = tmp_path_factory.mktemp("synth_video")
    # 2x the extracted frames' size: detections normalised for 456x256 must scale to it.
    generate(root, preset="easy", seed=5, n_videos=1, interactions_per_video=2, write_video=True,
             video_size=(912, 512))
    return root


def _mine(root, store, frames):
    m = make_manifest(root, store)
    m.dataset.frames = frames
    runner.run_pipeline(m, "precontact", progress=False)
    run, items = manifest_items(m)
    return {it.id: item_results(run, it) for it in items}, RunContext(m, run.specs)


def test_jpeg_frames_and_mp4_agree(video_root, tmp_path):
    jpeg, ctx_j = _mine(video_root, tmp_path / "a", "rgb_frames")
    mp4, ctx_v = _mine(video_root, tmp_path / "b", "videos")
    video = next(iter(jpeg)).rsplit("_", 1)[0]
    assert ctx_v.dataset.frames(video).size == (912, 512) and ctx_j.dataset.frames(video).size == (456, 256)
    compared = 0
    for item, res_j in jpeg.items():
        res_v = mp4[item]
        cj, cv = res_j["contact"].data, res_v["contact"].data
        assert cj["contact_frame"] == cv["contact_frame"]
        np.testing.assert_allclose(np.asarray(cv["hand_box"]) / 2, cj["hand_box"], atol=0.5)
        if res_j["precontact"].ok and res_v["precontact"].ok:
            pj, pv = res_j["precontact"].data, res_v["precontact"].data
            assert pj["precontact_frame"] == pv["precontact_frame"]
            box = pj["object_box"]
            np.testing.assert_allclose(np.asarray(pv["object_box"]) / 2, box, atol=0.5)
            # The stated tolerance: the homographies agree within 1 px over the object (at 456x256)...
            S = np.diag([2.0, 2.0, 1.0])
            H_v = np.linalg.inv(S) @ np.asarray(pv["H_contact_to_pre"]) @ S
            assert homography_error_px(H_v, np.asarray(pj["H_contact_to_pre"]), box) < 1.0
            # ...and the projected grasp points (which depend on the hand mask segmented at each
            # source's resolution) within 20% of the object's diagonal. Masks, and so snapped points,
            # depend on the resolution the classical segmenter sees: not compared.
            gj, gv = np.asarray(pj["grasp_points_projected"]), np.asarray(pv["grasp_points_projected"]) / 2
            diag = np.hypot(box[2] - box[0], box[3] - box[1])
            assert np.linalg.norm(gj.mean(0) - gv.mean(0)) < 0.2 * diag
            compared += 1
    assert compared >= 1
