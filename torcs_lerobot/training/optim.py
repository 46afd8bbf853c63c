"""One optimiser step on a loss: what every update of the training loops does."""

from __future__ import annotations

import torch


def step(optimizer: torch.optim.Optimizer, loss: torch.Tensor) -> None:
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    optimizer.step()
