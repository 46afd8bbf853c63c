"""The adversarial reward of InfoGAIL (Li, Song, Ermon 2017) with its reward augmentation.

r_t = survival_bonus + critic_weight * D(s_t, a_t) + posterior_weight * log Q(c | s_t, a_t)
      + progress_weight * metres_t + penalty_t

D is the WGAN critic (higher = more expert-like), Q the posterior over the latent code; the survival
bonus and the failure penalty (-200 on the step that ends the episode with a collision, damage,
leaving the track or stalling, exactly as the env gives it) are the "reward augmentation". The
official code uses bonus 2 and critic weight 0.1 for pass, 1.2 and 0.2 for turn. InfoGAIL's Table 2
(traffic) augments the reward "for fast driving": `progress_weight` x the metres raced on the step
(0, the default, leaves it out, as the official pass and turn code does).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from torcs_lerobot.envs.torcs_env import FAILURE_REWARD


@dataclass
class RewardConfig:
    survival_bonus: float = 2.0
    critic_weight: float = 0.1
    posterior_weight: float = 1.0  # 0 turns the information term off (GAIL)
    progress_weight: float = 0.0  # per metre raced on the step: the reward for fast driving (Table 2)
    failure_penalty: float = FAILURE_REWARD


@dataclass
class RewardTerms:
    """Each term per step (T,), and their sum; kept apart so that they can be logged and tested."""

    survival: torch.Tensor
    critic: torch.Tensor
    posterior: torch.Tensor
    progress: torch.Tensor
    penalty: torch.Tensor

    @property
    def total(self) -> torch.Tensor:
        return self.survival + self.critic + self.posterior + self.progress + self.penalty


def log_posterior(logits: torch.Tensor, latent: torch.Tensor) -> torch.Tensor:
    """log Q(c | s, a) of the one-hot codes `latent` (B, K) under posterior logits (B, K)."""
    return (torch.log_softmax(logits, dim=-1) * latent).sum(dim=-1)


def adversarial_reward(
    critic_scores: torch.Tensor,
    log_q: torch.Tensor | None,
    failed: torch.Tensor,
    config: RewardConfig,
    metres: torch.Tensor | None = None,
) -> RewardTerms:
    """The reward terms of one path: critic scores (T,), log posterior (T,) or None, failure mask (T,),
    metres raced per step (T,) (needed when `config.progress_weight` is not 0)."""
    if config.progress_weight and metres is None:
        raise ValueError("progress_weight needs the metres raced per step (Path.metres)")
    critic_scores = critic_scores.detach()
    zeros = torch.zeros_like(critic_scores)
    return RewardTerms(
        survival=zeros + config.survival_bonus,
        critic=config.critic_weight * critic_scores,
        posterior=zeros if log_q is None else config.posterior_weight * log_q.detach(),
        progress=zeros if not config.progress_weight else config.progress_weight * metres.to(zeros.dtype),
        penalty=failed.to(critic_scores.dtype) * config.failure_penalty,
    )
