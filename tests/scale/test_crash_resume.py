"""SIGKILL a real ``egomine run`` at seeded random moments; every re-run resumes, and the store
ends exactly as an uninterrupted run leaves it, with no finished record lost."""

from __future__ import annotations

import os

from egomine.bench.scale import kill_and_resume

KILLS = int(os.environ.get("EGOMINE_CRASH_KILLS", "20"))


def test_sigkill_at_random_moments_then_resume_equals_uninterrupted_run(synth_root, tmp_path):
    res = kill_and_resume(synth_root, tmp_path, kills=KILLS, seed=20261213)
    assert res["kills"] == KILLS and res["episodes"] >= 1
    assert res["unreadable"] == [], "a half-written record reads as done"
    assert res["lost"] == [], "a finished record was lost"
    assert res["differ"] == [], "a resumed store differs from the uninterrupted run"
