"""Generalised advantage estimation (Schulman et al. 2016) over one path."""

from __future__ import annotations

import torch


def compute_gae(
    rewards: torch.Tensor, values: torch.Tensor, last_value: float, gamma: float, lam: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """Advantages and value targets of one path of T steps.

    `values` are V(s_0..s_{T-1}); `last_value` is V(s_T), 0 when the path ended by termination (the
    -200 failures) and the baseline's estimate when it was cut by the frame limit. Returns
    (advantages, returns) with returns = advantages + values, the baseline's regression targets.
    """
    if rewards.shape != values.shape or rewards.ndim != 1:
        raise ValueError(f"rewards {tuple(rewards.shape)} and values {tuple(values.shape)} must be equal 1-d shapes")
    next_values = torch.cat([values[1:], values.new_tensor([last_value])])
    deltas = rewards + gamma * next_values - values
    advantages = torch.empty_like(rewards)
    running = rewards.new_tensor(0.0)
    for t in range(len(rewards) - 1, -1, -1):
        running = deltas[t] + gamma * lam * running
        advantages[t] = running
    return advantages, advantages + values


def discounted_sum(rewards: torch.Tensor, gamma: float) -> float:
    """sum_t gamma^t r_t: the discounted return of a path (the curve InfoGAIL plots)."""
    discounts = gamma ** torch.arange(len(rewards), dtype=rewards.dtype)
    return float((discounts * rewards).sum())
