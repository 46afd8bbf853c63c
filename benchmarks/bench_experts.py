"""Scripted experts: success per setting (judge_episode) over the brief's 10 training seeds and the
100 held-out evaluation seeds, the closest side-by-side clearance while passing, and episode speed.

Target (brief): 10 of 10 expert trajectories per setting succeed (no collision, manoeuvre done).
Each episode runs on the embedded backend at the task's fps (10) for its default frames, every
command held for 5 control steps of 20 ms.
"""

from __future__ import annotations

import time

import numpy as np

from torcs_lerobot.envs.backends.embedded import EmbeddedBackend
from torcs_lerobot.evaluation import judge_episode
from torcs_lerobot.evaluation.traffic import TrafficTracker
from torcs_lerobot.experts import make_expert
from torcs_lerobot.experts.rollout import drive_episode
from torcs_lerobot.tasks import EVAL_SEEDS, TASKS, make_scenario, task_spec

TARGETS = {"train_successes_per_setting": 10}
TRAIN = range(10)


def _side_by_side_clearance(views) -> float:
    """Smallest lateral gap between the two cars' sides while they overlap along the track (m)."""
    tracker = TrafficTracker(views[0].track)
    gaps = []
    for view in views:
        traffic = tracker.update(view)
        if abs(traffic.gap(1)) < (traffic.length[0] + traffic.length[1]) / 2:
            gaps.append(abs(traffic.lateral[0] - traffic.lateral[1]) - (traffic.width[0] + traffic.width[1]) / 2)
    return min(gaps) if gaps else float("nan")


def _sweep(task: str, seeds, backend: EmbeddedBackend) -> dict:
    successes, clearances, failures = 0, [], []
    started = time.perf_counter()
    for seed in seeds:
        scenario = make_scenario(task, seed)
        rollout = drive_episode(make_expert("scripted", task), backend, scenario, task_spec(task).frames, seed=seed)
        outcome = judge_episode(task, scenario, rollout.views)
        successes += outcome.success
        if not outcome.success:
            failures.append(f"seed {seed}: {outcome.reason}")
        if scenario.opponents:
            clearances.append(_side_by_side_clearance(rollout.views))
    return {
        "successes": successes,
        "episodes": len(seeds),
        "failures": failures[:5],
        "min_pass_clearance_m": round(float(np.nanmin(clearances)), 2) if clearances else None,
        "s_per_episode": round((time.perf_counter() - started) / len(seeds), 3),
    }


def run() -> dict:
    backend = EmbeddedBackend()
    drive_episode(make_expert("scripted", "pass_left"), backend, make_scenario("pass_left", 0), 5)  # warm-up
    results = {"train_seeds": {}, "eval_seeds": {}}
    for task in TASKS:
        results["train_seeds"][task] = _sweep(task, TRAIN, backend)
        if task != "lap":  # lap episodes are 120 s long; its 10 training seeds are enough
            results["eval_seeds"][task] = _sweep(task, EVAL_SEEDS, backend)
    results["train_successes_per_setting"] = min(r["successes"] for r in results["train_seeds"].values())
    results["targets"] = TARGETS
    results["how"] = "scripted expert, embedded backend, 10 fps (5 control steps per frame), task default frames"
    return results
