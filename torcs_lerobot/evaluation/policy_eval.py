"""Evaluating a trained policy: drive it on held-out seeds for each code and measure what it did.

The measures of InfoGAIL (Li, Song, Ermon 2017): distance raced before termination, which behaviour
each latent code produced (the project's judge, `behaviour_of`, through `info["behaviour"]`),
code -> behaviour accuracy under the best assignment of codes to behaviours, and the posterior's
accuracy on labelled expert pairs recorded on evaluation seeds (its Table 1). Seeds come from
`EVAL_SEEDS` only; nothing here feeds back into training.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch

from torcs_lerobot.envs import ENV_ID
from torcs_lerobot.experts import make_expert
from torcs_lerobot.tasks import family_tasks
from torcs_lerobot.training.assignment import best_assignment_accuracy
from torcs_lerobot.training.buffer import take
from torcs_lerobot.training.rollout import policy_observations
from torcs_recording.store import read_recording_info

FAILURE_KINDS = ("collision", "off_track", "stalled", "backwards")


# -- loading and driving ----------------------------------------------------------------------------


def trained_task(path: str | Path) -> str | None:
    """The task a checkpoint learnt: the task torcs-record wrote for its demonstrations, else its
    `--env.task` (torcs-train's train_config.json); None when its folder tells neither."""
    config = Path(path) / "train_config.json"
    try:
        train_config = json.loads(config.read_text())
    except (FileNotFoundError, json.JSONDecodeError):  # none, or the YAML that earlier torcs-train builds wrote
        return None
    roots = str((train_config.get("dataset") or {}).get("root") or "")
    recorded = [read_recording_info(root.strip()).get("task") for root in roots.split(",") if root.strip()]
    recorded = [task for task in recorded if task]
    if recorded:
        return recorded[0]
    return (train_config.get("env") or {}).get("task")


@dataclass
class EpisodeResult:
    seed: int
    code: int  # -1: no code (or chosen per step by an encoder)
    dist_raced: float
    env_return: float
    frames: int
    failures: list[str]
    behaviour: int
    is_success: bool
    is_success_own_sides: bool  # the same, on the sides the episode chose (mixed: see judge_episode)
    trajectory: list[list[float]] = field(default_factory=list)  # ego world x, y per frame


def make_eval_env(
    task: str,
    max_frames: int,
    image_size: tuple[int, int],
    fps: int = 10,
    observe_image: bool = True,
    *,
    backend: str = "embedded",
    camera: str = "ours",
    render_mode: str | None = "rgb_array",
) -> gym.Env:
    """The env a policy is judged in: `fps` decisions a second, `max_frames` of them at most."""
    return gym.make(ENV_ID, task=task, control_steps_per_step=50 // fps, image_size=tuple(image_size),
                    episode_steps=max_frames, observe_image=observe_image, backend=backend, camera=camera,
                    render_mode=render_mode)  # fmt: skip


def run_episode(
    env,
    seed: int,
    code: int,
    act: Callable[[dict], np.ndarray],
    start: Callable[[], None] = lambda: None,
    after_step: Callable[[], None] = lambda: None,
) -> EpisodeResult:
    """One episode of `env` on `seed`, judged by the env: `start()` right after the reset, then
    `act(observation)` gives each action and `after_step()` runs after each step (the one loop that
    policies and the scripted experts are driven by)."""
    observation, info = env.reset(seed=int(seed))
    start()
    trajectory = [info["state"]["poses"][0, :2].tolist()]
    total, frames, done = 0.0, 0, False
    while not done:
        observation, reward, terminated, truncated, info = env.step(act(observation))
        total, frames, done = total + float(reward), frames + 1, terminated or truncated
        trajectory.append(info["state"]["poses"][0, :2].tolist())
        after_step()
    return EpisodeResult(int(seed), code, float(info["dist_raced"]), total, frames, list(info["failures"]),
                         int(info["behaviour"]), bool(info["is_success"]), bool(info["is_success_own_sides"]),
                         trajectory)  # fmt: skip


def codes_to_drive(config) -> list[int]:
    """The codes a policy is driven with, each on every seed: its latent codes, or -1 (no code, or the
    causal encoder, which picks its own per step)."""
    k = getattr(config, "latent_dim", 0)
    return list(range(k)) if k and config.type != "causal_infogail" else [-1]


def drive_policy(env, policy, batch_of, seed: int, code: int, video: list | None = None) -> EpisodeResult:
    """One deterministic episode (the policy mean) with latent code `code` (-1: the policy's own choice)."""
    k = getattr(policy.config, "latent_dim", 0)
    latent = torch.nn.functional.one_hot(torch.tensor([code]), k).float().to(batch_of.device) if code >= 0 else None

    @torch.no_grad()
    def act(observation: dict) -> np.ndarray:
        batch = batch_of({key: value[None] for key, value in policy_observations(observation).items()})
        action = policy.select_action(batch, latent) if latent is not None else policy.select_action(batch)
        return action[0].cpu().numpy()

    record = (lambda: video.append(env.render())) if video is not None else (lambda: None)
    return run_episode(env, seed, code, act, start=policy.reset, after_step=record)


def summarise(episodes: list[EpisodeResult]) -> dict:
    """Distance (mean, spread, distribution), returns and failure rates of a set of episodes."""
    dist = np.array([e.dist_raced for e in episodes])
    counts, edges = np.histogram(dist, bins=10)
    return {
        "episodes": len(episodes),
        "dist_mean": float(dist.mean()), "dist_std": float(dist.std()), "dist_min": float(dist.min()),
        "dist_median": float(np.median(dist)), "dist_max": float(dist.max()),
        "dist_histogram": counts.tolist(), "dist_bin_edges": edges.tolist(),
        "return_mean": float(np.mean([e.env_return for e in episodes])),
        "frames_mean": float(np.mean([e.frames for e in episodes])),
        "success_rate": float(np.mean([e.is_success for e in episodes])),
        "success_own_sides_rate": float(np.mean([e.is_success_own_sides for e in episodes])),
        **{f"{kind}_rate": float(np.mean([kind in e.failures for e in episodes])) for kind in FAILURE_KINDS},
    }  # fmt: skip


# -- the scripted experts on evaluation seeds: the distance reference and InfoGAIL's Table 1 pairs ----
def drive_expert(env, expert, seed: int, pairs: dict[str, list] | None = None) -> EpisodeResult:
    """One episode of the scripted `expert` in `env` on `seed`, judged by the env like a policy's; with
    `pairs`, each frame's observation (under policy keys), action, label and ego x, y are appended."""

    def act(observation: dict) -> np.ndarray:
        view = env.unwrapped.view
        control = expert.act(view)
        action = np.array([control.steer, control.accel, control.brake], dtype=np.float32)
        if pairs is not None:
            pairs["observations"].append(policy_observations(observation))
            pairs["actions"].append(action)
            pairs["labels"].append(expert.label(view))
            pairs["xy"].append(view.poses[0, :2].copy())
        return action

    return run_episode(env, seed, -1, act, start=lambda: expert.reset(env.unwrapped.scenario, env.unwrapped.view))


def expert_results(task: str, seeds, max_frames: int, fps: int = 10, backend: str = "embedded") -> list[EpisodeResult]:
    """The scripted expert of `task` on `seeds`, without the camera: what a policy's distance is
    measured against (the experts' distance on the same seeds) and the success it should reach."""
    env = make_eval_env(task, max_frames, (110, 200), fps, observe_image=False, backend=backend, render_mode=None)
    expert = make_expert("scripted", task)
    results = [drive_expert(env, expert, seed) for seed in seeds]
    env.close()
    return results


def expert_pairs(task: str, seeds, max_frames: int, image_size: tuple[int, int], fps: int = 10) -> dict:
    """Drive the scripted expert of `task` on `seeds` through the env: observations under policy keys,
    actions and the per-frame labels, each frame's episode index and the ego's world x, y."""
    env = make_eval_env(task, max_frames, image_size, fps)
    expert = make_expert("scripted", task)
    rows: dict[str, list] = {"observations": [], "actions": [], "labels": [], "xy": []}
    lengths = [drive_expert(env, expert, seed, rows).frames for seed in seeds]
    env.close()
    observations = {key: np.stack([o[key] for o in rows["observations"]]) for key in rows["observations"][0]}
    return {"observations": observations, "actions": np.stack(rows["actions"]), "labels": np.array(rows["labels"]),
            "episodes": np.repeat(np.arange(len(lengths)), lengths), "xy": np.array(rows["xy"])}  # fmt: skip


@torch.no_grad()
def posterior_codes(policy, batch_of, pairs: dict, causal: bool, chunk: int = 256) -> np.ndarray:
    """argmax Q(c | s, a) for every expert pair; the causal encoder runs frame by frame on c_{t-1}."""
    n = len(pairs["actions"])
    if not causal:
        codes = []
        for start in range(0, n, chunk):
            rows = np.arange(start, min(n, start + chunk))
            batch = batch_of(take(pairs["observations"], rows), pairs["actions"][rows])
            codes.append(policy.posterior_logits(batch, batch["action"]).argmax(-1).cpu().numpy())
        return np.concatenate(codes)
    k = policy.config.latent_dim
    codes = np.zeros(n, dtype=np.int64)
    prev = None
    for t in range(n):
        if t == 0 or pairs["episodes"][t] != pairs["episodes"][t - 1]:
            prev = torch.zeros(1, k, device=batch_of.device)
        batch = batch_of(take(pairs["observations"], np.array([t])), pairs["actions"][t : t + 1])
        codes[t] = int(policy.posterior_logits(batch, batch["action"], prev).argmax(-1))
        prev = torch.nn.functional.one_hot(torch.tensor([codes[t]]), k).float().to(batch_of.device)
    return codes


def posterior_accuracies(
    policy, batch_of, family: str, seeds: Sequence[int], max_frames: int, image_size: tuple[int, int], fps: int = 10
) -> tuple[dict, dict[str, dict]]:
    """The posterior on labelled expert pairs driven on `seeds` (InfoGAIL's Table 1): the report's
    accuracies and the pairs of each task. Mixed scores the sub-task per frame (its kind, pass or
    turn, for K < 4 codes) beside the floor one code for every frame would reach."""
    k = policy.config.latent_dim
    causal = policy.config.type == "causal_infogail"
    frames = max_frames if family != "mixed" else 140
    experts = {t: expert_pairs(t, seeds, frames, image_size, fps) for t in family_tasks(family)}
    predicted = np.concatenate([posterior_codes(policy, batch_of, p, causal) for p in experts.values()])
    labels = np.concatenate([p["labels"] for p in experts.values()])
    report: dict = {"expert_pairs": int(len(labels))}
    if family == "mixed":
        labels = labels // 2 if k < 4 else labels
        report["subtask_accuracy_per_frame"] = best_assignment_accuracy(predicted, labels, max(k, labels.max() + 1))
        report["subtask_accuracy_one_code"] = float(np.bincount(labels).max() / len(labels))
    else:
        report["posterior_accuracy_expert_pairs"] = best_assignment_accuracy(predicted, labels, k)
    return report, experts
