"""Rollouts: drive a policy in vector envs and cut the stream of steps into `Path`s, one per episode.

Each episode starts on the next seed of a rollout seed stream (training seeds above the datasets'
recorded ones, never `EVAL_SEEDS`) with its own latent code; every env that ends an episode is reset
on the step it ends (`reset_mask`, before any autoreset), so every path has a known seed and code.
The judge's `info["behaviour"]` at the episode's end is stored with the path.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator
from functools import partial

import gymnasium as gym
import numpy as np

from torcs_lerobot.envs import ENV_ID
from torcs_lerobot.envs.vector import make_vector_env as make_torcs_vector_env
from torcs_lerobot.tasks import EVAL_SEEDS, TRAIN_SEEDS
from torcs_lerobot.training.buffer import IMAGE_KEY, Path

VECTORIZATIONS = ("torcs", "async", "sync")
# act(observations (N, ...) under policy keys, latents (N, K) or None, started (N,) bool) -> (actions, latents)
Act = Callable[[dict[str, np.ndarray], np.ndarray | None, np.ndarray], tuple[np.ndarray, np.ndarray | None]]


def _make_env(env_kwargs: dict):
    # A spawned worker unpickles this function by importing this module, which imports torcs_lerobot and so
    # registers ENV_ID there too.
    # episode_steps, not gymnasium's max_episode_steps: the env judges the episode it truncates itself.
    return gym.make(ENV_ID, **env_kwargs)


def make_vector_env(
    task: str,
    num_envs: int,
    *,
    backend: str = "embedded",
    vectorization: str = "torcs",
    fps: int = 10,
    max_frames: int = 60,
    image_size: tuple[int, int] = (110, 200),
    observe_image: bool = True,
) -> gym.vector.VectorEnv:
    """`num_envs` copies of the env: "torcs" (torcs_lerobot.envs.vector: a few workers holding several
    envs each, frames in shared memory), gymnasium's "async" (one process per env) or "sync". The
    caller resets each env itself (a done env is reset through `reset_mask` before its next step)."""
    if vectorization not in VECTORIZATIONS:
        raise ValueError(f"--env.vectorization={vectorization!r}: choose one of {', '.join(VECTORIZATIONS)}")
    if 50 % fps:
        raise ValueError(f"--env.fps={fps}: choose a divisor of TORCS's 50 Hz control rate, e.g. 10")
    env_kwargs = dict(task=task, backend=backend, control_steps_per_step=50 // fps, image_size=tuple(image_size),
                      episode_steps=max_frames, observe_image=observe_image)  # fmt: skip
    if vectorization == "torcs":
        return make_torcs_vector_env(num_envs, **env_kwargs)
    factory = partial(_make_env, env_kwargs)
    mode = gym.vector.AutoresetMode.DISABLED
    if vectorization == "sync":
        return gym.vector.SyncVectorEnv([factory] * num_envs, autoreset_mode=mode)
    return gym.vector.AsyncVectorEnv([factory] * num_envs, autoreset_mode=mode, context="spawn")


def rollout_seeds(first: int, repeat: int = 1) -> Iterator[int]:
    """Training seeds from `first` on, each `repeat` times in a row, cycling within TRAIN_SEEDS:
    never an evaluation seed."""
    if first not in TRAIN_SEEDS:
        raise ValueError(f"first rollout seed {first} is outside TRAIN_SEEDS {TRAIN_SEEDS}")
    seed = first
    while True:
        assert seed not in EVAL_SEEDS
        yield from itertools.repeat(seed, repeat)
        seed = next_training_seed(seed)


def next_training_seed(seed: int) -> int:
    """The training seed after `seed`; after the last one, the first (never an evaluation seed)."""
    return seed + 1 if seed + 1 in TRAIN_SEEDS else TRAIN_SEEDS.start


def policy_observations(observation: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The env's keys -> the datasets' keys (images CHW uint8), so rollouts and demonstrations match."""
    return {
        IMAGE_KEY: np.ascontiguousarray(np.moveaxis(observation["pixels"], -1, -3)),
        "observation.state": observation["agent_pos"].astype(np.float32),
        "observation.sensors": observation["sensors"].astype(np.float32),
    }


def _row(observations: dict[str, np.ndarray], i: int) -> dict[str, np.ndarray]:
    return {key: value[i] for key, value in observations.items()}


def _info_at(infos: dict, key: str, i: int, default):
    """Entry i of a vector env's info key, or `default` where that env did not report it."""
    if key in infos and infos.get(f"_{key}", np.ones(len(infos[key]), bool))[i]:
        return infos[key][i]
    return default


def collect_paths(
    envs: gym.vector.VectorEnv,
    act: Act,
    n_paths: int,
    seeds: Iterator[int],
    codes: Iterator[int] | None,
    latent_dim: int = 0,
) -> list[Path]:
    """Drive until `n_paths` episodes have ended; `codes` gives each new episode its code (None: no code)."""
    n = envs.num_envs
    started = np.ones(n, dtype=bool)
    episode_seeds = [next(seeds) for _ in range(n)]
    observation, _ = envs.reset(seed=episode_seeds)
    observation = policy_observations(observation)
    episode_codes = np.array([next(codes) if codes is not None else -1 for _ in range(n)])
    latents = np.eye(latent_dim, dtype=np.float32)[episode_codes] if codes is not None else None
    steps: list[list[tuple]] = [[] for _ in range(n)]
    paths: list[Path] = []
    launched = n  # episodes begun so far
    active = np.ones(n, dtype=bool)
    while active.any():
        actions, step_latents = act(observation, latents, started)
        next_observation, rewards, terminated, truncated, infos = envs.step(actions)
        next_observation = policy_observations(next_observation)
        done = terminated | truncated
        for i in np.flatnonzero(active):
            step_latent = None if step_latents is None else step_latents[i].copy()
            steps[i].append((_row(observation, i), actions[i].copy(), step_latent, float(rewards[i])))
            if not done[i]:
                continue
            paths.append(_make_path(steps[i], bool(terminated[i]), _row(next_observation, i), episode_seeds[i],
                                    int(episode_codes[i]), infos, i))  # fmt: skip
            steps[i] = []
        started = done & active
        if done.any():
            # Autoreset is off and a done env may not be stepped again: reset every done env. Those
            # beyond `n_paths` replay their last seed and drive on unrecorded until the others end.
            again = started & (launched + np.cumsum(started) <= n_paths)
            active &= ~(done & ~again)
            for i in np.flatnonzero(again):
                episode_seeds[i] = next(seeds)
                launched += 1
                if codes is not None:
                    episode_codes[i] = next(codes)
                    latents[i] = np.eye(latent_dim, dtype=np.float32)[episode_codes[i]]
            if active.any():
                reset_observation, _ = envs.reset(seed=list(map(int, episode_seeds)), options={"reset_mask": done})
                reset_observation = policy_observations(reset_observation)
                for key in next_observation:
                    next_observation[key][done] = reset_observation[key][done]
            started = again
        observation = next_observation
    return paths[:n_paths]


def _make_path(steps: list[tuple], terminated: bool, final: dict, seed: int, code: int, infos: dict, i: int) -> Path:
    observations = {key: np.stack([s[0][key] for s in steps]) for key in steps[0][0]}
    latents = None if steps[0][2] is None else np.stack([s[2] for s in steps])
    failures = _info_at(infos, "failures", i, [])
    return Path(
        observations=observations,
        actions=np.stack([s[1] for s in steps]).astype(np.float32),
        latents=latents,
        env_rewards=np.array([s[3] for s in steps], dtype=np.float32),
        terminated=terminated,
        final_observation=final,
        seed=seed,
        code=code,
        behaviour=int(_info_at(infos, "behaviour", i, -1)),
        is_success=bool(_info_at(infos, "is_success", i, False)),
        failures=list(failures) if failures is not None else [],
        dist_raced=float(_info_at(infos, "dist_raced", i, 0.0)),
    )
