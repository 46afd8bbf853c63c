"""`ddpg`: actor mu(s) and critic Q(s, a) on the 29 SCR state variables, with target networks.

The off-policy loop (torcs_lerobot.training) owns the replay buffer and the exploration noise; the
losses are here: `td_loss` for the critic, `actor_loss` for the actor, `soft_update_targets` after
each step. `forward` is behaviour cloning of the actor, so that stock lerobot-train works too.
"""

from __future__ import annotations

import copy

import torch
import torch.nn.functional as F
from lerobot.policies.pretrained import PreTrainedPolicy
from torch import Tensor, nn
from torcs_lerobot.sim import SCR_VECTOR_NAMES

from lerobot_policy_torcs.common.config import ACTION_DIM, ACTION_KEY, SENSORS_KEY
from lerobot_policy_torcs.common.networks import MLP, SquashedHead, init_small_
from lerobot_policy_torcs.ddpg.configuration_ddpg import STATE_SCALES, DDPGConfig


class DDPGPolicy(PreTrainedPolicy):
    config_class = DDPGConfig
    name = "ddpg"

    def __init__(self, config: DDPGConfig, dataset_stats=None, dataset_meta=None, **kwargs) -> None:
        super().__init__(config)
        config.validate_features()
        names = list(SCR_VECTOR_NAMES)
        self.register_buffer(
            "state_index", torch.tensor([names.index(n) for n in config.state_variables]), persistent=False
        )
        self.register_buffer(
            "state_scale", torch.tensor([STATE_SCALES[n] for n in config.state_variables]), persistent=False
        )
        state_dim = len(config.state_variables)
        self.actor_net = nn.Sequential(MLP(state_dim, config.hidden_dims, ACTION_DIM), SquashedHead())
        self.critic_net = MLP(state_dim + ACTION_DIM, config.hidden_dims, 1)
        init_small_(self.actor_net[0][-1])
        self.actor_target = copy.deepcopy(self.actor_net).requires_grad_(False)
        self.critic_target = copy.deepcopy(self.critic_net).requires_grad_(False)

    def state(self, batch: dict[str, Tensor]) -> Tensor:
        """(B,29) the chosen SCR variables, taken from observation.sensors by name and scaled."""
        return batch[SENSORS_KEY].index_select(1, self.state_index) / self.state_scale

    # -- networks -------------------------------------------------------------------------------
    def actor(self, batch: dict[str, Tensor]) -> Tensor:
        """(B,3) mu(s): steer tanh, accel and brake sigmoid."""
        return self.actor_net(self.state(batch))

    def q_value(self, batch: dict[str, Tensor], action: Tensor) -> Tensor:
        """(B,) Q(s, a)."""
        return self.critic_net(torch.cat([self.state(batch), action], dim=1)).squeeze(1)

    def target_actor(self, batch: dict[str, Tensor]) -> Tensor:
        return self.actor_target(self.state(batch))

    def target_q_value(self, batch: dict[str, Tensor], action: Tensor) -> Tensor:
        return self.critic_target(torch.cat([self.state(batch), action], dim=1)).squeeze(1)

    # -- losses ---------------------------------------------------------------------------------
    def td_loss(
        self, batch: dict[str, Tensor], action: Tensor, reward: Tensor, next_batch: dict[str, Tensor], done: Tensor
    ) -> Tensor:
        """MSE of Q(s, a) against r + gamma (1 - done) Q'(s', mu'(s')) from the target networks."""
        with torch.no_grad():
            target = reward + self.config.gamma * (1.0 - done.float()) * self.target_q_value(
                next_batch, self.target_actor(next_batch)
            )
        return F.mse_loss(self.q_value(batch, action), target)

    def actor_loss(self, batch: dict[str, Tensor]) -> Tensor:
        """-Q(s, mu(s)): the deterministic policy gradient through the critic."""
        return -self.q_value(batch, self.actor(batch)).mean()

    @torch.no_grad()
    def soft_update_targets(self, tau: float | None = None) -> None:
        """theta' <- tau theta + (1 - tau) theta' for both target networks."""
        tau = self.config.tau if tau is None else tau
        for net, target in ((self.actor_net, self.actor_target), (self.critic_net, self.critic_target)):
            for p, p_target in zip(net.parameters(), target.parameters(), strict=True):
                p_target.lerp_(p, tau)

    # -- LeRobot policy API ---------------------------------------------------------------------
    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict]:
        """Behaviour cloning of the actor (MSE), for lerobot-train."""
        mse = F.mse_loss(self.actor(batch), batch[ACTION_KEY])
        return mse, {"mse": float(mse.detach())}

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        return self.actor(batch)

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        return self.select_action(batch)[:, None]

    def reset(self) -> None:
        """Stateless between steps."""

    def actor_parameters(self) -> list[nn.Parameter]:
        return list(self.actor_net.parameters())

    def critic_parameters(self) -> list[nn.Parameter]:
        return list(self.critic_net.parameters())

    def get_optim_params(self) -> list[nn.Parameter]:
        return self.actor_parameters()
