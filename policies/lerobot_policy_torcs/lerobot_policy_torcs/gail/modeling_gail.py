"""`gail`: the adversarial imitation policy; `infogail` and `causal_infogail` extend it.

Networks (common/): a Gaussian policy whose mean is the squashed actor output, a value baseline
(same trunk architecture, its own weights), and a WGAN critic D(image, aux, action), higher for
expert pairs. The online loop (torcs_lerobot.training) owns rollouts, rewards, GAE and TRPO/PPO;
this class owns the networks and their losses.

Action distribution: Normal(mean, exp(log_std)) per dimension, where the mean is already squashed
(steer tanh in [-1,1], accel/brake sigmoid in [0,1]) and `log_std` is a learned vector. Samples
are not squashed: the env clips them to its bounds (as the official InfoGAIL code drives), and
log-probabilities are those of the unclipped sample.
"""

from __future__ import annotations

import torch
from lerobot.policies.pretrained import PreTrainedPolicy
from torch import Tensor, nn
from torch.distributions import Distribution, Independent, Normal

from lerobot_policy_torcs.common.actor import LatentActorMixin, make_trunk
from lerobot_policy_torcs.common.config import ACTION_DIM, ACTION_KEY, IMAGE_KEY, STATE_KEY, AdversarialConfig
from lerobot_policy_torcs.common.networks import CriticTrunk
from lerobot_policy_torcs.gail.configuration_gail import GAILConfig

ACTION_LOW = (-1.0, 0.0, 0.0)
ACTION_HIGH = (1.0, 1.0, 1.0)
BRAKE = 2  # the action's brake dimension (steer, accel, brake)


def make_critic_trunk(config: AdversarialConfig, out_dim: int, extra_dim: int = 0) -> CriticTrunk:
    return CriticTrunk(
        config.critic_image_size, config.critic_channels, config.state_dim, ACTION_DIM, extra_dim,
        config.critic_hidden_dims, out_dim,
    )  # fmt: skip


class GAILPolicy(LatentActorMixin, PreTrainedPolicy):
    """Policy, value baseline and WGAN critic; `forward` is the supervised loss (for lerobot-train)."""

    config_class = GAILConfig
    name = "gail"

    def __init__(self, config: AdversarialConfig, dataset_stats=None, dataset_meta=None, **kwargs) -> None:
        super().__init__(config)
        config.validate_features()
        self._build_actor(dataset_stats)
        log_std = torch.full((ACTION_DIM,), float(config.log_std_init))
        if config.brake_log_std_init is not None:
            log_std[BRAKE] = float(config.brake_log_std_init)
        self.log_std = nn.Parameter(log_std)
        self.value_net = make_trunk(config, self.frozen_encoder, 1)
        self.critic = make_critic_trunk(config, 1)
        self.register_buffer("action_low", torch.tensor(ACTION_LOW), persistent=False)
        self.register_buffer("action_high", torch.tensor(ACTION_HIGH), persistent=False)

    # -- policy ---------------------------------------------------------------------------------
    def action_distribution(self, batch: dict[str, Tensor], latent: Tensor | None) -> Distribution:
        """Independent Normal over (B,3) raw actions around the squashed mean (see the module doc)."""
        mean = self.mean_action(batch, latent)
        return Independent(Normal(mean, self.log_std.exp().expand_as(mean)), 1)

    def log_prob(self, batch: dict[str, Tensor], latent: Tensor | None, action: Tensor) -> Tensor:
        return self.action_distribution(batch, latent).log_prob(action)

    def entropy(self, batch: dict[str, Tensor], latent: Tensor | None) -> Tensor:
        return self.action_distribution(batch, latent).entropy()

    def act(self, batch: dict[str, Tensor], latent: Tensor | None) -> Tensor:
        if not self.config.stochastic_actions:
            return self.mean_action(batch, latent)
        sample = self.action_distribution(batch, latent).sample()
        return torch.maximum(torch.minimum(sample, self.action_high), self.action_low)

    def value(self, batch: dict[str, Tensor], latent: Tensor | None) -> Tensor:
        """(B,) the baseline's estimate of the return."""
        return self.value_net(self.visual_input(batch), batch[STATE_KEY], latent).squeeze(1)

    # -- critic ---------------------------------------------------------------------------------
    def critic_score(self, batch: dict[str, Tensor], action: Tensor) -> Tensor:
        """(B,) WGAN critic D(image, aux, action): higher = more expert-like."""
        return self.critic(batch[IMAGE_KEY], batch[STATE_KEY], action).squeeze(1)

    def critic_loss(self, expert_batch: dict[str, Tensor], policy_batch: dict[str, Tensor]) -> tuple[Tensor, dict]:
        """WGAN critic loss E_pi[D] - E_expert[D] (+ gradient penalty when configured). With weight
        clipping (gradient_penalty = 0) call `clip_critic_weights()` after each optimiser step."""
        expert = self.critic_score(expert_batch, expert_batch[ACTION_KEY])
        generated = self.critic_score(policy_batch, policy_batch[ACTION_KEY])
        distance = expert.mean() - generated.mean()
        loss = -distance
        info = {"wasserstein": float(distance.detach())}
        if self.config.gradient_penalty > 0:
            penalty = self._gradient_penalty(expert_batch, policy_batch)
            loss = loss + self.config.gradient_penalty * penalty
            info["gradient_penalty"] = float(penalty.detach())
        return loss, info

    def _gradient_penalty(self, expert_batch: dict[str, Tensor], policy_batch: dict[str, Tensor]) -> Tensor:
        """(|grad D| - 1)^2 at random interpolates of expert and policy (image, aux, action) (Gulrajani et al. 2017)."""
        n = min(len(expert_batch[ACTION_KEY]), len(policy_batch[ACTION_KEY]))
        keys = (IMAGE_KEY, STATE_KEY, ACTION_KEY)
        eps = torch.rand(n, device=expert_batch[ACTION_KEY].device)
        mixed = {}
        for key in keys:
            e, p = expert_batch[key][:n], policy_batch[key][:n]
            w = eps.view(n, *([1] * (e.dim() - 1)))
            mixed[key] = (w * e + (1 - w) * p).detach().requires_grad_(True)
        score = self.critic_score(mixed, mixed[ACTION_KEY])
        grads = torch.autograd.grad(score.sum(), [mixed[k] for k in keys], create_graph=True)
        norm = torch.cat([g.flatten(1) for g in grads], dim=1).norm(dim=1)
        return ((norm - 1) ** 2).mean()

    @torch.no_grad()
    def clip_critic_weights(self) -> None:
        """Clip every critic weight to +-critic_clip (WGAN, Arjovsky et al. 2017); no-op with a gradient penalty."""
        if self.config.gradient_penalty > 0:
            return
        for p in self.critic_parameters():
            p.clamp_(-self.config.critic_clip, self.config.critic_clip)

    # -- posterior (none without a code) ---------------------------------------------------------
    def posterior_logits(self, batch: dict[str, Tensor], action: Tensor, prev_latent: Tensor | None = None) -> Tensor:
        raise ValueError(f"policy {self.name!r} has no latent code and no posterior: use --policy.type=infogail")

    def posterior_loss(self, batch: dict[str, Tensor], action: Tensor, latent: Tensor, prev_latent=None) -> Tensor:
        """Cross-entropy of Q(c | image, aux, action) against the code the action was drawn with."""
        logits = self.posterior_logits(batch, action, prev_latent)
        return nn.functional.cross_entropy(logits, latent.argmax(dim=1))

    # -- parameter groups -----------------------------------------------------------------------
    def actor_parameters(self) -> list[nn.Parameter]:
        return [*super().actor_parameters(), self.log_std]

    def value_parameters(self) -> list[nn.Parameter]:
        return [p for p in self.value_net.parameters() if p.requires_grad]

    def critic_parameters(self) -> list[nn.Parameter]:
        return list(self.critic.parameters())

    def posterior_parameters(self) -> list[nn.Parameter]:
        return []
