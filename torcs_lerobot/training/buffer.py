"""Paths (one episode of a policy) and the replay buffer of recent paths the critic learns from.

Observations are stored under the policy's keys as the datasets hold them ("observation.image"
(T, 3, H, W) uint8, "observation.state", "observation.sensors"), so that expert and policy batches
go through the same conversion (`to_policy_batch`) and the same preprocessor.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
import torch
from lerobot_policy_torcs.common.networks import downsample

from torcs_lerobot.envs.torcs_env import FAILURE_REWARD

IMAGE_KEY = "observation.image"


@dataclass
class Path:
    observations: dict[str, np.ndarray]  # (T, ...) per key
    actions: np.ndarray  # (T, 3) as sampled from the policy
    latents: np.ndarray | None  # (T, K) one-hot code per step, None without a code (GAIL)
    env_rewards: np.ndarray  # (T,) the env's reward (metres raced, -200 on failure)
    terminated: bool  # ended by a failure; otherwise cut by the frame limit
    final_observation: dict[str, np.ndarray]  # s_T, to bootstrap the value of a cut path
    seed: int
    code: int = -1  # the episode's code (-1: none, or chosen per step by an encoder)
    behaviour: int = -1  # what the judge says the episode showed (info["behaviour"])
    is_success: bool = False  # the judge's verdict on the whole task (info["is_success"])
    is_success_own_sides: bool = False  # the same on the sides the episode chose (mixed: see judge_episode)
    failures: list[str] = field(default_factory=list)
    dist_raced: float = 0.0
    # `observations` with the camera downsampled for critic and posterior (downsampled_for_critic), once per path
    critic_observations: dict[str, np.ndarray] | None = None

    def __len__(self) -> int:
        return len(self.actions)

    @property
    def failed(self) -> np.ndarray:
        """(T,) True on the step that ended the episode with a failure."""
        mask = np.zeros(len(self), dtype=bool)
        mask[-1] = self.terminated
        return mask

    @property
    def metres(self) -> np.ndarray:
        """(T,) metres raced on each step: the env's reward without its failure penalty."""
        return self.env_rewards - np.where(self.failed, FAILURE_REWARD, 0.0)


def to_policy_batch(observations: dict[str, np.ndarray | torch.Tensor], device: torch.device | str) -> dict:
    """Stored observations -> float tensors on `device` (images scaled to [0, 1] as LeRobot loads them)."""
    batch = {}
    for key, value in observations.items():
        tensor = torch.as_tensor(value).to(device)
        batch[key] = tensor.float() / 255.0 if key == IMAGE_KEY else tensor.float()
    return batch


def downsampled_for_critic(observations: dict[str, np.ndarray], size: tuple[int, int]) -> dict[str, np.ndarray]:
    """`observations` with the camera frames downsampled to the critic's `size` once, kept uint8 like the
    camera's (the other arrays shared, not copied). Critic and posterior draw 20-40 batches per loop
    iteration from the same frames; downsampling each frame once instead of in every batch (and
    normalising the small frame instead of the full one) made an iteration of the pass preset about a
    fifth faster. The preprocessor's per-channel normalisation commutes with the (weights summing to
    one) resampling, so the networks see the frames they saw before, up to the uint8 rounding."""
    frames = torch.as_tensor(observations[IMAGE_KEY])
    small = torch.cat([downsample(chunk.float(), size) for chunk in frames.split(256)]) if len(frames) else frames
    return observations | {IMAGE_KEY: small.round().clamp_(0, 255).to(torch.uint8).numpy()}


def take(observations: dict[str, np.ndarray], index: np.ndarray) -> dict[str, np.ndarray]:
    """The rows `index` of every observation array."""
    return {key: value[index] for key, value in observations.items()}


def stack_paths(
    paths: list[Path], for_critic: bool = False
) -> tuple[dict[str, np.ndarray], np.ndarray, np.ndarray | None]:
    """Concatenate the steps of `paths`: (observations, actions, latents); `for_critic`: the
    observations downsampled for critic and posterior (`Path.critic_observations`)."""
    views = [p.critic_observations if for_critic else p.observations for p in paths]
    if any(view is None for view in views):
        raise ValueError("stack_paths(for_critic=True) needs Path.critic_observations (downsampled_for_critic)")
    observations = {key: np.concatenate([view[key] for view in views]) for key in views[0]}
    actions = np.concatenate([p.actions for p in paths])
    latents = None if paths[0].latents is None else np.concatenate([p.latents for p in paths])
    return observations, actions, latents


class PathBuffer:
    """The `capacity` most recent paths (InfoGAIL keeps 75 and samples 50 per critic phase)."""

    def __init__(self, capacity: int) -> None:
        if capacity < 1:
            raise ValueError(f"replay buffer capacity must be >= 1, got {capacity}")
        self.paths: deque[Path] = deque(maxlen=capacity)

    def __len__(self) -> int:
        return len(self.paths)

    def add(self, paths: list[Path]) -> None:
        self.paths.extend(paths)

    def sample_paths(self, n: int, rng: np.random.Generator) -> list[Path]:
        """`n` distinct paths (all of them when the buffer holds fewer)."""
        chosen = rng.choice(len(self.paths), size=min(n, len(self.paths)), replace=False)
        return [self.paths[i] for i in chosen]
