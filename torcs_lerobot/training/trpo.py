"""Trust-region policy optimisation step (Schulman et al. 2015), as InfoGAIL's official code runs it.

Natural-gradient direction by conjugate gradient on Fisher-vector products (the Hessian of the mean
KL to the old policy, damped), scaled to the trust region, then a backtracking line search that
accepts the first step whose improvement is at least `accept_ratio` of the linear prediction and
whose KL stays within `max_kl`; otherwise the parameters are left unchanged.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import torch
from torch import nn


@dataclass
class TrpoConfig:
    max_kl: float = 0.01
    damping: float = 0.1
    cg_iters: int = 10
    backtracks: int = 10
    accept_ratio: float = 0.1


@dataclass
class TrpoStats:
    accepted: bool
    step_fraction: float  # of the full trust-region step; 0 when rejected
    kl: float
    improvement: float  # surrogate gain actually reached


def flat_grad(output: torch.Tensor, params: Sequence[nn.Parameter], create_graph: bool = False) -> torch.Tensor:
    grads = torch.autograd.grad(output, params, create_graph=create_graph, allow_unused=True)
    return torch.cat([(torch.zeros_like(p) if g is None else g).reshape(-1) for g, p in zip(grads, params)])


def get_flat(params: Sequence[nn.Parameter]) -> torch.Tensor:
    return torch.cat([p.detach().reshape(-1) for p in params])


def set_flat(params: Sequence[nn.Parameter], flat: torch.Tensor) -> None:
    offset = 0
    with torch.no_grad():
        for p in params:
            p.copy_(flat[offset : offset + p.numel()].view_as(p))
            offset += p.numel()


def conjugate_gradient(
    matvec: Callable[[torch.Tensor], torch.Tensor], b: torch.Tensor, iters: int, tol: float = 1e-10
) -> torch.Tensor:
    """Solve A x = b for symmetric positive-definite A given only x -> A x."""
    x = torch.zeros_like(b)
    r = b.clone()
    p = b.clone()
    r_dot = r @ r
    for _ in range(iters):
        if r_dot < tol:
            break
        ap = matvec(p)
        alpha = r_dot / (p @ ap)
        x += alpha * p
        r -= alpha * ap
        new_r_dot = r @ r
        p = r + (new_r_dot / r_dot) * p
        r_dot = new_r_dot
    return x


FisherProduct = Callable[[torch.Tensor], torch.Tensor]


def kl_hessian_product(kl: torch.Tensor, params: Sequence[nn.Parameter]) -> FisherProduct:
    """v -> (Hessian of `kl` at the current parameters) v by double backward: works for any policy,
    at the cost of a backward pass through the whole network per product."""
    kl_grad = flat_grad(kl, params, create_graph=True)

    def product(v: torch.Tensor) -> torch.Tensor:
        grads = torch.autograd.grad(kl_grad @ v, params, retain_graph=True, allow_unused=True)
        return torch.cat([(torch.zeros_like(p) if g is None else g).reshape(-1) for g, p in zip(grads, params)])

    return product


def trpo_step(
    params: Sequence[nn.Parameter],
    objective: Callable[[], tuple[torch.Tensor, torch.Tensor]],
    config: TrpoConfig,
    fisher_product: FisherProduct | None = None,
) -> TrpoStats:
    """One TRPO update of `params`, maximising the surrogate under mean KL <= max_kl.

    `objective()` gives (surrogate, kl) at the current parameters from one evaluation of the policy
    (the line search needs both at each trial step): the objective (e.g. mean ratio * advantage +
    entropy bonus) and the mean KL(old || current), which is 0 with zero gradient at the start.
    `fisher_product` is v -> F v, undamped, when there is a cheaper one than the double backward of
    the full KL (on a subsample of the steps, as rllab and modular_rl do, or fisher.gaussian_fisher_product);
    the line search always checks the full KL.
    """
    params = list(params)
    old_params = get_flat(params)
    old_surrogate, _ = objective()
    gradient = flat_grad(old_surrogate, params)
    old_surrogate = float(old_surrogate.detach())
    if not torch.isfinite(gradient).all() or gradient.abs().max() == 0:
        return TrpoStats(False, 0.0, 0.0, 0.0)

    undamped = fisher_product if fisher_product is not None else kl_hessian_product(objective()[1], params)

    def fvp(v: torch.Tensor) -> torch.Tensor:
        return undamped(v) + config.damping * v

    direction = conjugate_gradient(fvp, gradient, config.cg_iters)
    shs = 0.5 * (direction @ fvp(direction))
    if not torch.isfinite(shs) or shs <= 0:
        return TrpoStats(False, 0.0, 0.0, 0.0)
    full_step = direction * torch.sqrt(config.max_kl / shs)  # 0.5 s'Fs = max_kl
    expected = float(gradient @ full_step)

    fraction = 1.0
    for _ in range(config.backtracks):
        set_flat(params, old_params + fraction * full_step)
        with torch.no_grad():
            surrogate, kl = objective()
            improvement, new_kl = float(surrogate) - old_surrogate, float(kl)
        if improvement > 0 and improvement / (expected * fraction) > config.accept_ratio and new_kl <= config.max_kl:
            return TrpoStats(True, fraction, new_kl, improvement)
        fraction *= 0.5
    set_flat(params, old_params)
    return TrpoStats(False, 0.0, 0.0, 0.0)
