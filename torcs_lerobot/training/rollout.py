"""Rollouts: drive a policy in vector envs and cut the stream of steps into `Path`s, one per episode.

Each episode is an `EpisodeSpec`: the next seed of a rollout seed stream (training seeds above the
datasets' recorded ones, never `EVAL_SEEDS`), its latent code, and the seed of its own action noise.
Every env that ends an episode is reset on the step it ends (`reset_mask`, before any autoreset), so
every path has a known seed and code. The judge's `info["behaviour"]` at the episode's end is stored
with the path. With the noise drawn per episode, an episode depends on the weights and its spec alone,
not on which env, worker or machine drove it (torcs_lerobot/training/ray_rollouts.py relies on it).
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from functools import partial

import gymnasium as gym
import numpy as np
import torch
from lerobot_policy_torcs.common.config import ACTION_DIM

from torcs_lerobot.envs import ENV_ID
from torcs_lerobot.envs.vector import make_vector_env as make_torcs_vector_env
from torcs_lerobot.tasks import EVAL_SEEDS, TRAIN_SEEDS
from torcs_lerobot.training.buffer import IMAGE_KEY, Path

LOCAL_VECTORIZATIONS = ("torcs", "async", "sync")
VECTORIZATIONS = (*LOCAL_VECTORIZATIONS, "ray")  # ray: training/ray_rollouts.py, actors holding local ones
# act(observations (N, ...) under policy keys, latents (N, K) or None, started (N,) bool, noise (N, 3)
# standard normal) -> (actions, latents)
Act = Callable[[dict[str, np.ndarray], np.ndarray | None, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray | None]]


@dataclass(frozen=True)
class EpisodeSpec:
    """What decides one rollout episode besides the weights: its seed, code (-1: none), noise seed, and
    the noise's scale (0: the policy's mean, as torcs-eval drives it; training/selection.py)."""

    seed: int
    code: int
    noise_seed: int
    noise_scale: float = 1.0


def episode_specs(n: int, seeds: Iterator[int], codes: Iterator[int] | None, run_seed: int, first_episode: int):
    """The next `n` episodes: seeds and codes from their streams; episode e of the run draws its action
    noise from the generator seeded with (run_seed, e), so no two episodes of a run share noise."""
    return [
        EpisodeSpec(int(next(seeds)), int(next(codes)) if codes is not None else -1,
                    int(np.random.SeedSequence([run_seed, first_episode + i]).generate_state(1)[0]))
        for i in range(n)
    ]  # fmt: skip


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
    if vectorization not in LOCAL_VECTORIZATIONS:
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


def rollout_seeds(first: int, repeat: int = 1, reserved: range = range(0)) -> Iterator[int]:
    """Training seeds from `first` on, each `repeat` times in a row, cycling within TRAIN_SEEDS:
    never an evaluation seed, nor one of `reserved` (the checkpoint selection's: training/selection.py)."""
    if first not in TRAIN_SEEDS:
        raise ValueError(f"first rollout seed {first} is outside TRAIN_SEEDS {TRAIN_SEEDS}")
    seed = first
    while True:
        assert seed not in EVAL_SEEDS
        if seed not in reserved:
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


def make_actor(policy, batch_of, causal: bool) -> Act:
    """The rollout's act(): the policy's mean plus its std times the given standard-normal noise (a
    sample of its Gaussian); the causal model picks each c_t with its encoder (`choose_latent`, from
    c_{t-1}, zeros at an episode's start)."""
    previous: dict[str, torch.Tensor] = {}

    @torch.no_grad()
    def act(observations, latents, started, noise):
        batch = batch_of(observations)
        if causal:
            prev = previous.get("latent")
            if prev is None or len(prev) != len(started):
                prev = torch.zeros(len(started), policy.config.latent_dim, device=batch_of.device)
            prev[torch.as_tensor(started, device=batch_of.device)] = 0.0
            latent = previous["latent"] = policy.choose_latent(batch, prev)
        else:
            latent = None if latents is None else torch.as_tensor(latents, device=batch_of.device)
        distribution = policy.action_distribution(batch, latent)
        actions = distribution.mean + distribution.stddev * torch.as_tensor(noise, device=batch_of.device)
        return actions.cpu().numpy(), None if latent is None else latent.cpu().numpy()

    return act


class LocalRollouts:
    """Rollouts on this machine: one vector env, the policy driven in this process."""

    wire: dict = {}  # nothing crosses a network (RayRollouts reports its bytes here)

    def __init__(self, envs: gym.vector.VectorEnv, act: Act, latent_dim: int) -> None:
        self.envs, self.act, self.latent_dim = envs, act, latent_dim

    def collect(self, specs: list[EpisodeSpec]) -> list[Path]:
        return collect_paths(self.envs, self.act, specs, self.latent_dim)

    def close(self) -> None:
        self.envs.close()


def _row(observations: dict[str, np.ndarray], i: int) -> dict[str, np.ndarray]:
    return {key: value[i] for key, value in observations.items()}


def _info_at(infos: dict, key: str, i: int, default):
    """Entry i of a vector env's info key, or `default` where that env did not report it."""
    if key in infos and infos.get(f"_{key}", np.ones(len(infos[key]), bool))[i]:
        return infos[key][i]
    return default


def collect_paths(envs: gym.vector.VectorEnv, act: Act, specs: list[EpisodeSpec], latent_dim: int = 0) -> list[Path]:
    """Drive the episodes `specs` (in order, each env taking the next one as it frees up) until all have
    ended; their paths, in the order of `specs`. A spec with code -1 drives without a code."""
    n = envs.num_envs
    coded = latent_dim > 0 and any(spec.code >= 0 for spec in specs)
    # An env with no spec left replays its last one, unrecorded, until the others end.
    current = [min(i, len(specs) - 1) for i in range(n)]
    noise = [np.random.default_rng(specs[j].noise_seed) for j in current]
    scale = np.array([specs[j].noise_scale for j in current], dtype=np.float32)
    observation, _ = envs.reset(seed=[specs[j].seed for j in current])
    observation = policy_observations(observation)
    latents = np.eye(latent_dim, dtype=np.float32)[[specs[j].code for j in current]] if coded else None
    steps: list[list[tuple]] = [[] for _ in range(n)]
    paths: dict[int, Path] = {}
    launched = min(n, len(specs))  # episodes begun so far
    active = np.arange(n) < len(specs)
    started = np.ones(n, dtype=bool)
    while active.any():
        step_noise = np.stack([g.standard_normal(ACTION_DIM, dtype=np.float32) for g in noise]) * scale[:, None]
        actions, step_latents = act(observation, latents, started, step_noise)
        next_observation, rewards, terminated, truncated, infos = envs.step(actions)
        next_observation = policy_observations(next_observation)
        done = terminated | truncated
        for i in np.flatnonzero(active):
            step_latent = None if step_latents is None else step_latents[i].copy()
            steps[i].append((_row(observation, i), actions[i].copy(), step_latent, float(rewards[i])))
            if done[i]:
                spec = specs[current[i]]
                paths[current[i]] = _make_path(steps[i], bool(terminated[i]), _row(next_observation, i), spec,
                                               infos, i)  # fmt: skip
                steps[i] = []
        started = done & active
        if done.any():
            # Autoreset is off and a done env may not be stepped again: reset every done env.
            for i in np.flatnonzero(started):
                if launched < len(specs):
                    current[i], launched = launched, launched + 1
                    if coded:
                        latents[i] = np.eye(latent_dim, dtype=np.float32)[specs[current[i]].code]
                else:
                    active[i] = False
                noise[i] = np.random.default_rng(specs[current[i]].noise_seed)
                scale[i] = specs[current[i]].noise_scale
            if active.any():
                reset_observation, _ = envs.reset(seed=[specs[j].seed for j in current], options={"reset_mask": done})
                reset_observation = policy_observations(reset_observation)
                for key in next_observation:
                    next_observation[key][done] = reset_observation[key][done]
            started = started & active
        observation = next_observation
    return [paths[j] for j in range(len(specs))]


def _make_path(steps: list[tuple], terminated: bool, final: dict, spec: EpisodeSpec, infos: dict, i: int) -> Path:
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
        seed=spec.seed,
        code=spec.code,
        behaviour=int(_info_at(infos, "behaviour", i, -1)),
        is_success=bool(_info_at(infos, "is_success", i, False)),
        is_success_own_sides=bool(_info_at(infos, "is_success_own_sides", i, False)),
        failures=list(failures) if failures is not None else [],
        dist_raced=float(_info_at(infos, "dist_raced", i, 0.0)),
    )
