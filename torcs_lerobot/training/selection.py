"""Checkpoint selection on held-back training seeds: which of a run's checkpoints drives best.

Deterministic success moves a lot from one checkpoint of the online loop to the next (mixed, on
training seeds: 0.85 after the BC start, 0.45-0.60 a few iterations later; docs/training.md). Every
`--loop.select.every` iterations the loop drives the policy's mean, as torcs-eval does, on a fixed
block of training seeds that no rollout uses (`reserved_seeds`), and points `checkpoints/best` at the
checkpoint that scored highest. This is early stopping on a validation set: EVAL_SEEDS stay unseen.

The score is the share of episodes that do the whole task on the sides they chose (for a coded policy,
its worst code's share: the targets are per code), times, for a coded policy on pass or turn, how well its
codes pick the behaviours (best one-to-one map); ties go to the longer mean distance. With
`--loop.select.versus_experts`, the score is also multiplied by the mean distance as a fraction of the
scripted experts' on the same seeds, capped at 1: on turn the loop slows the car as it trains (seed 3:
67 m per rollout early, 60 m late), which success alone does not see.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from torcs_lerobot.experts import drive_episode, frame_env, make_expert
from torcs_lerobot.tasks import EVAL_SEEDS, TRAIN_SEEDS, family_tasks, make_scenario
from torcs_lerobot.training.assignment import best_assignment_accuracy
from torcs_lerobot.training.rollout import EpisodeSpec


@dataclass
class SelectionConfig:
    every: int = 0  # iterations between selection drives (also after the first and the last); 0 = off
    episodes: int = 20  # per code (causal_infogail: in all, its encoder chooses the codes)
    first_seed: int = 9000  # the held-back block: first_seed .. first_seed + episodes - 1
    versus_experts: bool = False  # also weigh the distance as a fraction of the scripted experts', capped at 1

    def validate(self) -> None:
        if self.every < 0 or self.episodes < 1:
            raise ValueError(f"--loop.select.every={self.every} and --loop.select.episodes={self.episodes}: "
                             "give every >= 0 (0 = off) and 1 or more episodes")  # fmt: skip
        seeds = self.seeds()
        if seeds.start not in TRAIN_SEEDS or seeds[-1] not in TRAIN_SEEDS:
            raise ValueError(
                f"--loop.select.first_seed={self.first_seed}: seeds {seeds.start}..{seeds[-1]} leave "
                f"TRAIN_SEEDS {TRAIN_SEEDS}, and EVAL_SEEDS {EVAL_SEEDS} stay unseen: lower it"
            )

    def seeds(self) -> range:
        return range(self.first_seed, self.first_seed + self.episodes)

    def reserved_seeds(self) -> range:
        """Seeds the rollouts skip: none when selection is off."""
        return self.seeds() if self.every else range(0)

    def due(self, iteration: int, last: bool) -> bool:
        """Whether the loop selects after `iteration` (1-based): the first, every `every`-th, the last."""
        return bool(self.every) and (iteration == 1 or iteration % self.every == 0 or last)


def selection_specs(select: SelectionConfig, codes: list[int]) -> list[EpisodeSpec]:
    """Each held-back seed once per code (-1: the policy picks its codes), driven without noise."""
    return [EpisodeSpec(seed, code, noise_seed=0, noise_scale=0.0) for code in codes for seed in select.seeds()]


def experts_distance(task: str, select: SelectionConfig, max_frames: int, fps: int, backend: str) -> float:
    """The scripted experts' mean distance on the held-back seeds, over the family's stated tasks (turn:
    inside and outside), as torcs-eval's `dist_vs_experts` measures it on EVAL_SEEDS (driven here by the
    experts' own loop, `drive_episode`: evaluation sits above training)."""
    distances = []
    for stated in family_tasks(task):
        env = frame_env(stated, fps, backend, episode_steps=max_frames)
        expert = make_expert("scripted", stated)
        for seed in select.seeds():
            rollout = drive_episode(expert, env, make_scenario(stated, seed), max_frames, seed)
            distances.append(float(rollout.info["dist_raced"]))
        env.close()
    return float(np.mean(distances))


def selection_score(paths, k: int, experts_dist: float | None = None, behaviours: bool = True) -> dict:
    """The selection's measures of the paths driven on `selection_specs`: score, success (the worst
    code's), distance; with `experts_dist`, the distance's fraction of it also weighs the score. Without
    `behaviours` (traffic: the judge names none) the codes' map to behaviours is not weighed."""
    by_code = {code: [p.is_success_own_sides for p in paths if p.code == code] for code in {p.code for p in paths}}
    success = float(min(np.mean(runs) for runs in by_code.values()))
    coded = [p for p in paths if p.code >= 0] if behaviours else []
    code_acc = best_assignment_accuracy([p.code for p in coded], [p.behaviour for p in coded], k) if coded else 1.0
    dist = float(np.mean([p.dist_raced for p in paths]))
    row = {"select_success": success, "select_code_acc": code_acc, "select_dist": dist}
    versus = 1.0
    if experts_dist:
        row["select_dist_vs_experts"] = dist / experts_dist
        versus = min(1.0, row["select_dist_vs_experts"])
    return {"select_score": success * code_acc * versus, **row}


def is_better(row: dict, best: dict | None) -> bool:
    """Higher score, then longer distance; the first checkpoint is the best so far."""
    if best is None:
        return True
    return (row["select_score"], row["select_dist"]) > (best["select_score"], best["select_dist"])
