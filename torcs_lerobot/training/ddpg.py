"""The off-policy DDPG loop (Lillicrap et al. 2016) on the SCR state variables: the brief's baseline.

Reward is the env's own: metres raced per step, -200 on a collision, leaving the track or stalling.
No demonstrations are used; a dataset only gives the features and normalisation the policy is
built with. The losses and target networks are the policy's (`td_loss`, `actor_loss`,
`soft_update_targets`); this loop owns the replay buffer, the exploration noise and the schedule.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from torcs_lerobot.training.buffer import take
from torcs_lerobot.training.checkpoint import last_checkpoint, load_loop_state, save_checkpoint
from torcs_lerobot.training.config import TorcsTrainConfig
from torcs_lerobot.training.expert import load_dataset_meta
from torcs_lerobot.training.factory import Batcher, build_policy
from torcs_lerobot.training.metrics import MetricsLog
from torcs_lerobot.training.optim import step
from torcs_lerobot.training.rollout import make_vector_env, next_training_seed, policy_observations, rollout_seeds

log = logging.getLogger(__name__)
KEYS = ("observation.state", "observation.sensors")  # DDPG sees no image: the env renders none


class TransitionBuffer:
    """A ring buffer of (s, a, r, s', terminated) for the off-policy updates."""

    def __init__(self, capacity: int) -> None:
        self.capacity, self.size, self.cursor = capacity, 0, 0
        self.data: dict[str, np.ndarray] = {}

    def add(self, transition: dict[str, np.ndarray]) -> None:
        """Add a batch of transitions (one row per env)."""
        n = len(transition["action"])
        if not self.data:
            self.data = {key: np.zeros((self.capacity, *v.shape[1:]), v.dtype) for key, v in transition.items()}
        rows = (self.cursor + np.arange(n)) % self.capacity
        for key, value in transition.items():
            self.data[key][rows] = value
        self.cursor = (self.cursor + n) % self.capacity
        self.size = min(self.size + n, self.capacity)

    def sample(self, n: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        return take(self.data, rng.integers(0, self.size, size=n))


def train_ddpg(cfg: TorcsTrainConfig) -> Path:
    out, ddpg = Path(cfg.output_dir), cfg.ddpg
    t_start = time.monotonic()
    rng = np.random.default_rng(cfg.seed)
    torch.manual_seed(cfg.seed)

    meta, stats = load_dataset_meta(cfg.dataset.root)
    resume_from = last_checkpoint(out) if cfg.resume else None
    policy, preprocessor, postprocessor = build_policy(cfg.policy, meta, stats, resume_from)
    batch_of = Batcher(preprocessor, next(policy.parameters()).device)
    optimizers = {
        "actor": torch.optim.Adam(policy.actor_parameters(), lr=cfg.policy.actor_lr),
        "critic": torch.optim.Adam(policy.critic_parameters(), lr=cfg.policy.critic_lr),
    }
    first_seed = cfg.env.first_seed if cfg.env.first_seed is not None else 1000
    state = {"iteration": 0, "env_steps": 0, "next_seed": first_seed, "episodes": 0}
    if resume_from is not None:
        state = load_loop_state(resume_from, optimizers)

    envs = make_vector_env(cfg.env.task, cfg.env.num_envs, backend=cfg.env.backend, vectorization=cfg.env.vectorization,
                           fps=cfg.env.fps, max_frames=cfg.env.max_frames, observe_image=False)  # fmt: skip
    seeds = rollout_seeds(state["next_seed"])
    episode_seeds = [next(seeds) for _ in range(envs.num_envs)]
    observation, _ = envs.reset(seed=episode_seeds)
    observation = {key: policy_observations(observation)[key] for key in KEYS}
    low, high = envs.single_action_space.low, envs.single_action_space.high
    buffer = TransitionBuffer(ddpg.buffer_size)
    metrics = MetricsLog(out)
    episode_return = np.zeros(envs.num_envs)
    finished: list[tuple[float, float]] = []  # (distance, return) of the episodes since the last row
    losses = {"critic_loss": float("nan"), "actor_loss": float("nan")}

    bar = tqdm(total=ddpg.steps, initial=state["env_steps"], desc=f"ddpg {cfg.env.task}", unit="step")
    while state["env_steps"] < ddpg.steps:
        # 1. Act: uniform actions during warm-up, then the actor plus Gaussian noise.
        if state["env_steps"] < ddpg.warmup_steps:
            action = rng.uniform(low, high, size=(envs.num_envs, len(low))).astype(np.float32)
        else:
            with torch.no_grad():
                action = policy.actor(batch_of(observation)).cpu().numpy()
            action = np.clip(action + rng.normal(0.0, ddpg.noise_std, action.shape), low, high).astype(np.float32)
        next_observation, reward, terminated, truncated, infos = envs.step(action)
        next_observation = {key: policy_observations(next_observation)[key] for key in KEYS}
        buffer.add({**{f"obs/{k}": v for k, v in observation.items()}, "action": action,
                    "reward": reward.astype(np.float32), "terminated": terminated,
                    **{f"next/{k}": v for k, v in next_observation.items()}})  # fmt: skip
        episode_return += reward
        state["env_steps"] += envs.num_envs
        bar.update(envs.num_envs)

        # 2. Episodes that ended start again on the next training seed.
        done = terminated | truncated
        if done.any():
            for i in np.flatnonzero(done):
                finished.append((float(infos["dist_raced"][i]), float(episode_return[i])))
                episode_return[i] = 0.0
                episode_seeds[i] = next(seeds)
                state["episodes"] += 1
            state["next_seed"] = next_training_seed(int(max(episode_seeds)))
            reset_observation, _ = envs.reset(seed=list(map(int, episode_seeds)), options={"reset_mask": done})
            for key in KEYS:
                next_observation[key][done] = policy_observations(reset_observation)[key][done]
        observation = next_observation

        # 3. Learn: TD step on the critic, policy-gradient step on the actor, soft target update.
        if state["env_steps"] >= ddpg.warmup_steps and buffer.size >= ddpg.batch_size:
            for _ in range(ddpg.updates_per_step):
                sample = buffer.sample(ddpg.batch_size, rng)
                batch = batch_of({k: sample[f"obs/{k}"] for k in KEYS})
                next_batch = batch_of({k: sample[f"next/{k}"] for k in KEYS})
                action_t = torch.as_tensor(sample["action"], device=batch_of.device)
                reward_t = torch.as_tensor(sample["reward"], device=batch_of.device)
                done_t = torch.as_tensor(sample["terminated"], device=batch_of.device)
                critic_loss = policy.td_loss(batch, action_t, reward_t, next_batch, done_t)
                step(optimizers["critic"], critic_loss)
                actor_loss = policy.actor_loss(batch)
                step(optimizers["actor"], actor_loss)
                policy.soft_update_targets()
            losses = {"critic_loss": float(critic_loss.detach()), "actor_loss": float(actor_loss.detach())}

        # 4. A metric row every log_every env steps; a checkpoint every save_freq rows and at the end.
        at_end = state["env_steps"] >= ddpg.steps
        if state["env_steps"] // ddpg.log_every > state["iteration"] or at_end:
            state["iteration"] += 1
            dist = np.array([d for d, _ in finished]) if finished else np.array([np.nan])
            row = {"iteration": state["iteration"], "minutes": (time.monotonic() - t_start) / 60,
                   "env_steps": state["env_steps"], "episodes": state["episodes"],
                   "dist_mean": float(np.nanmean(dist)), "dist_std": float(np.nanstd(dist)),
                   "env_return": float(np.mean([r for _, r in finished])) if finished else None, **losses}  # fmt: skip
            metrics.write(row)
            bar.set_postfix(dist=f"{row['dist_mean']:.0f}", critic=f"{losses['critic_loss']:.2f}")
            finished = []
            out_of_time = cfg.time_limit_min is not None and time.monotonic() - t_start > 60 * cfg.time_limit_min
            if state["iteration"] % cfg.save_freq == 0 or at_end or out_of_time:
                total = max(ddpg.steps // ddpg.log_every, state["iteration"])
                save_checkpoint(out, state["iteration"], total, cfg, policy, preprocessor, postprocessor,
                                optimizers, state)  # fmt: skip
            if out_of_time:
                break
    envs.close()
    return out
