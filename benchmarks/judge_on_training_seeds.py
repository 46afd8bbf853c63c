"""A policy on training seeds (9000 on by default), to choose settings without touching EVAL_SEEDS.

    python -m benchmarks.judge_on_training_seeds CHECKPOINT TASK [EPISODES] [MAX_FRAMES] [FIRST_SEED]

Prints, per code, success as asked, success on the sides the driver chose, distance and collision rate.
"""

from __future__ import annotations

import json
import sys

import numpy as np
import torch

from torcs_lerobot.evaluation.eval_cli import drive_here
from torcs_lerobot.evaluation.policy_eval import make_eval_env, summarise
from torcs_lerobot.tasks import TRAIN_SEEDS
from torcs_lerobot.training.factory import Batcher, load_policy


def main() -> None:
    path, task = sys.argv[1], sys.argv[2]
    episodes, frames, first = (int(a) for a in (sys.argv[3:] + ["20", "140", "9000"][len(sys.argv[3:]) :])[:3])
    seeds = list(range(first, first + episodes))
    assert all(seed in TRAIN_SEEDS for seed in seeds), "training seeds only"
    policy, preprocessor, _ = load_policy(path)
    image = policy.config.input_features.get("observation.image")
    env = make_eval_env(task, frames, tuple(image.shape[1:]), observe_image=image is not None)
    k = getattr(policy.config, "latent_dim", 0)
    codes = list(range(k)) if k and policy.config.type != "causal_infogail" else [-1]
    jobs = [(seed, code, False) for code in codes for seed in seeds]
    outcomes = drive_here(env, policy, Batcher(preprocessor, torch.device("cpu")), jobs)
    for code in codes:
        mine = [result for (_, c, _), (result, _) in zip(jobs, outcomes) if c == code]
        s = summarise(mine)
        keep = ("success_rate", "success_own_sides_rate", "dist_mean", "collision_rate", "off_track_rate")
        print(
            json.dumps(
                {
                    "code": code,
                    **{key: round(s[key], 3) for key in keep},
                    "behaviours": np.bincount([r.behaviour + 1 for r in mine], minlength=3).tolist(),
                }
            )
        )


if __name__ == "__main__":
    main()
