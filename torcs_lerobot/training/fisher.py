"""TRPO's Fisher-vector products for the Gaussian policies, without a backward pass per product.

For a policy Normal(mean(theta; s), exp(log_std)) the Hessian of the mean KL to the old policy is,
exactly, F = mean_n J_n' diag(exp(-2 log_std)) J_n on theta, 2 I on log_std and 0 between them,
where J_n = d mean(s_n) / d theta. With the per-step Jacobians at hand each product F v is a few
matrix products, where the double backward through the actor's CNN (trpo.kl_hessian_product) costs
a backward pass per product, eleven per TRPO step.

A Linear layer's weight needs no Jacobian of its own: d mean_a / d W = delta_a x', with x the layer's
input and delta_a = d mean_a / d b its bias's Jacobian. The MLP's first layer holds most of the
actor's weights (121k of 173k in the presets), so this keeps the stored Jacobians 3-4x smaller.
Hand-written because no installed library computes these per-sample Jacobians (BackPACK does).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import torch
from lerobot_policy_torcs.common.config import STATE_KEY
from torch import Tensor, nn
from torch.func import functional_call, jacrev, vmap

from torcs_lerobot.training.trpo import FisherProduct


@dataclass(frozen=True)
class LinearJacobian:
    """d mean / d W of a Linear layer y = W x + b, per step, as its two factors."""

    delta: Tensor  # (N, A, out): d mean_a / d y (the bias's Jacobian)
    inputs: Tensor  # (N, in): the layer's input x

    def apply(self, weight_v: Tensor) -> Tensor:
        """(N, A): J V for a weight-shaped V."""
        return torch.einsum("nao,no->na", self.delta, self.inputs @ weight_v.T)

    def apply_transposed(self, u: Tensor) -> Tensor:
        """(out, in): J' u for u of shape (N, A)."""
        return (u[:, :, None] * self.delta).sum(dim=1).T @ self.inputs


Jacobian = Tensor | LinearJacobian  # a dense one is (N, A, *theta.shape)


def mean_jacobians(policy, batch: dict[str, Tensor], latent: Tensor | None) -> list[Jacobian]:
    """Per-step Jacobians of `policy`'s squashed mean action for each trainable actor parameter, in
    `policy.actor_parameters()` order (log_std, which the mean does not depend on, aside)."""
    actor: nn.Module = policy.actor
    trainable = {name: p.detach() for name, p in actor.named_parameters() if p.requires_grad}
    linears = {
        f"{name}.weight": module
        for name, module in actor.named_modules()
        if isinstance(module, nn.Linear) and module.bias is not None and f"{name}.bias" in trainable
    }
    inputs: dict[str, Tensor] = {}
    hooks = [
        module.register_forward_hook(lambda _m, args, _out, key=key: inputs.__setitem__(key, args[0].detach()))
        for key, module in linears.items()
    ]
    visual, state = policy.visual_input(batch), batch[STATE_KEY]
    try:
        with torch.no_grad():
            actor(visual, state, latent)
    finally:
        for hook in hooks:
            hook.remove()
    dense = {name: p for name, p in trainable.items() if name not in linears}
    fixed = {name: trainable[name] for name in linears}

    def mean_of_one(params: dict[str, Tensor], visual: Tensor, state: Tensor, code: Tensor | None) -> Tensor:
        code = None if code is None else code[None]
        raw = functional_call(actor, {**params, **fixed}, (visual[None], state[None], code))
        return policy.squash(raw)[0]

    dense_jacobians = vmap(jacrev(mean_of_one), in_dims=(None, 0, 0, None if latent is None else 0))(
        dense, visual, state, latent
    )
    return [
        LinearJacobian(dense_jacobians[name.removesuffix("weight") + "bias"], inputs[name])
        if name in linears
        else dense_jacobians[name]
        for name in trainable
    ]


def gaussian_fisher_product(jacobians: Sequence[Jacobian], log_std: Tensor) -> FisherProduct:
    """v -> F v over parameters [theta..., log_std] (the module doc's F), from `mean_jacobians`."""
    first = jacobians[0]
    n, action_dim = (first.delta if isinstance(first, LinearJacobian) else first).shape[:2]
    shapes = [
        j.delta.shape[2:] + j.inputs.shape[1:] if isinstance(j, LinearJacobian) else j.shape[2:] for j in jacobians
    ]
    sizes = [int(torch.Size(shape).numel()) for shape in shapes] + [log_std.numel()]
    dense = [None if isinstance(j, LinearJacobian) else j.reshape(n * action_dim, -1) for j in jacobians]
    precision = (-2 * log_std.detach()).exp() / n  # per action dimension; the mean over the steps

    def product(v: Tensor) -> Tensor:
        parts = v.split(sizes)
        jv = v.new_zeros(n, action_dim)
        for jacobian, matrix, part, shape in zip(jacobians, dense, parts, shapes):
            jv += jacobian.apply(part.view(shape)) if matrix is None else (matrix @ part).view(n, action_dim)
        weighted = precision * jv
        out = [
            jacobian.apply_transposed(weighted).reshape(-1) if matrix is None else matrix.T @ weighted.reshape(-1)
            for jacobian, matrix in zip(jacobians, dense)
        ]
        return torch.cat([*out, 2 * parts[-1]])

    return product
