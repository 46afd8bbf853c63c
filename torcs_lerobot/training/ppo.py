"""PPO's clipped surrogate (Schulman et al. 2017), the optional alternative to the TRPO step."""

from __future__ import annotations

import torch


def ppo_loss(log_prob: torch.Tensor, old_log_prob: torch.Tensor, advantages: torch.Tensor, clip: float) -> torch.Tensor:
    """Negative clipped surrogate to minimise: -mean(min(r A, clip(r, 1-e, 1+e) A)), r = pi/pi_old."""
    ratio = torch.exp(log_prob - old_log_prob)
    clipped = torch.clamp(ratio, 1.0 - clip, 1.0 + clip)
    return -torch.min(ratio * advantages, clipped * advantages).mean()
