"""Seeded MuJoCo trials per mode, side by side: correct affordance, successful grasp, interaction.

Trial ``i`` uses tool ``tools[i % len(tools)]`` and scene seed ``seed * 1_000_003 + i`` in every
mode, so the modes are compared on the same scenes (paired). Results hold no timings, so they are
identical for a seed; ``bench`` adds the timings.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

from egomine.grasp import sim
from egomine.grasp.proposals import propose_grasps

RATES = ("correct_affordance", "grasp_success", "interaction_success")


def _trial_plan(n_trials: int, seed: int, tools: Sequence[str] | None) -> list[tuple[str, int]]:
    tools = tuple(tools) if tools else sim.TOOL_KINDS
    unknown = [t for t in tools if t not in sim.TOOL_KINDS]
    if unknown:
        raise ValueError(f"unknown tools {unknown}; known: {', '.join(sim.TOOL_KINDS)}")
    if n_trials < 1:
        raise ValueError(f"n_trials must be at least 1, got {n_trials}")
    return [(tools[i % len(tools)], seed * 1_000_003 + i) for i in range(n_trials)]


def _summary(outcomes: list[sim.TrialOutcome]) -> dict:
    n = len(outcomes)
    out: dict = {r: sum(getattr(o, r) for o in outcomes) / n for r in RATES}
    out["counts"] = {r: sum(getattr(o, r) for o in outcomes) for r in RATES}
    reasons: dict[str, int] = {}
    for o in outcomes:
        if "reason" in o.details:
            reasons[o.details["reason"]] = reasons.get(o.details["reason"], 0) + 1
    out["failures"] = dict(sorted(reasons.items()))
    return out


def evaluate(
    n_trials: int,
    modes: Sequence[str] = ("task", "baseline", "handover"),
    seed: int = 0,
    tools: Sequence[str] | None = None,
) -> dict:
    """Rates per mode (and per tool within each mode) over ``n_trials`` seeded trials each."""
    plan = _trial_plan(n_trials, seed, tools)
    result: dict = {"n_trials": n_trials, "seed": seed, "tools": sorted({t for t, _ in plan}), "modes": {}}
    for mode in modes:
        outcomes = [sim.run_trial(tool, s, mode) for tool, s in plan]
        summary = _summary(outcomes)
        summary["per_tool"] = {
            t: _summary([o for (tt, _), o in zip(plan, outcomes, strict=True) if tt == t])
            for t in result["tools"]
        }
        result["modes"][mode] = summary
    return result


def bench(
    n_trials: int = 100, modes: Sequence[str] = ("task", "baseline", "handover"), seed: int = 0
) -> dict:
    """``evaluate`` plus seconds per trial and proposal throughput on the rendered trial scenes."""
    t0 = time.perf_counter()
    result = evaluate(n_trials, modes, seed)
    result["seconds_per_trial"] = (time.perf_counter() - t0) / (n_trials * len(modes))
    n_calls, n_grasps, spent = 0, 0, 0.0
    for tool, s in _trial_plan(min(n_trials, 30), seed, None):
        _, depth, labels = sim.observe(sim.make_scene(tool, s), seed=s)
        obj = (labels == sim.GRASPABLE) | (labels == sim.FUNCTIONAL)
        t1 = time.perf_counter()
        grasps = propose_grasps(depth, sim.INTRINSICS, obj, labels == sim.GRASPABLE, mode="task", seed=s)
        spent += time.perf_counter() - t1
        n_calls += 1
        n_grasps += len(grasps)
    result["proposal_calls_per_second"] = n_calls / spent
    result["grasps_per_second"] = n_grasps / spent
    return result
