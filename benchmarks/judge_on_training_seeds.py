"""A policy on training seeds (9000 on by default), to choose settings without touching EVAL_SEEDS.

    python -m benchmarks.judge_on_training_seeds CHECKPOINT TASK [--episodes N] [--max-frames F] [--first-seed S]
        [--expert-episodes E]

Prints, per code, success as asked, success on the sides the driver chose, distance and collision rate;
then, for a latent policy, the posterior's accuracy on expert pairs driven on the next `--expert-episodes`
training seeds (mixed: the sub-task per frame), the measure torcs-eval reports on evaluation seeds.
"""

from __future__ import annotations

import argparse
import json

import numpy as np
import torch

from torcs_lerobot.evaluation.eval_cli import LATENT_FAMILIES, drive_here
from torcs_lerobot.evaluation.policy_eval import codes_to_drive, make_eval_env, posterior_accuracies, summarise
from torcs_lerobot.tasks import TRAIN_SEEDS, family_of
from torcs_lerobot.training.factory import Batcher, load_policy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("checkpoint", help="a pretrained_model folder")
    parser.add_argument("task", help="the task family the policy drives (pass, turn, mixed, traffic)")
    parser.add_argument("--episodes", type=int, default=20, help="per code")
    parser.add_argument("--max-frames", type=int, default=140)
    parser.add_argument("--first-seed", type=int, default=9000)
    parser.add_argument("--expert-episodes", type=int, default=0, help="per task, after the driven seeds")
    args = parser.parse_args()
    path, task, frames = args.checkpoint, args.task, args.max_frames
    seeds = list(range(args.first_seed, args.first_seed + args.episodes + args.expert_episodes))
    if not all(seed in TRAIN_SEEDS for seed in seeds):
        parser.error(
            f"seeds {seeds[0]}..{seeds[-1]} leave TRAIN_SEEDS {TRAIN_SEEDS}: "
            "lower --first-seed, --episodes or --expert-episodes"
        )
    policy, preprocessor, _ = load_policy(path)
    image = policy.config.input_features.get("observation.image")
    image_size = tuple(image.shape[1:]) if image is not None else (110, 200)  # as torcs-eval
    env = make_eval_env(task, frames, image_size, observe_image=image is not None)
    codes = codes_to_drive(policy.config)
    batch_of = Batcher(preprocessor, torch.device("cpu"))
    jobs = [(seed, code, False) for code in codes for seed in seeds[: args.episodes]]
    outcomes = drive_here(env, policy, batch_of, jobs)
    for code in codes:
        mine = [result for (_, c, _), (result, _) in zip(jobs, outcomes) if c == code]
        if not mine:
            continue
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
    if args.expert_episodes and getattr(policy.config, "latent_dim", 0) and family_of(task) in LATENT_FAMILIES:
        family, expert_seeds = family_of(task), seeds[args.episodes :]
        accuracies, _ = posterior_accuracies(policy, batch_of, family, expert_seeds, frames, image_size)
        print(json.dumps(accuracies))


if __name__ == "__main__":
    main()
