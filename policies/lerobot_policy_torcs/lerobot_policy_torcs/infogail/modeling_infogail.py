"""`infogail`: GAIL whose policy takes a latent code c, plus a posterior Q(c | image, aux, action).

The posterior is the critic's network with a softmax over the K codes; the online loop adds
log Q(c | s, a) to the reward so that each code keeps producing a distinguishable behaviour.
"""

from __future__ import annotations

from torch import Tensor, nn

from lerobot_policy_torcs.common.config import IMAGE_KEY, STATE_KEY
from lerobot_policy_torcs.gail.modeling_gail import GAILPolicy, make_critic_trunk
from lerobot_policy_torcs.infogail.configuration_infogail import InfoGAILConfig


class InfoGAILPolicy(GAILPolicy):
    config_class = InfoGAILConfig
    name = "infogail"

    def __init__(self, config: InfoGAILConfig, dataset_stats=None, dataset_meta=None, **kwargs) -> None:
        super().__init__(config, dataset_stats, dataset_meta, **kwargs)
        self.posterior = make_critic_trunk(config, config.latent_dim, self._posterior_extra_dim())

    def _posterior_extra_dim(self) -> int:
        return 0

    def posterior_logits(self, batch: dict[str, Tensor], action: Tensor, prev_latent: Tensor | None = None) -> Tensor:
        """(B,K) logits of Q(c | image, aux, action); softmax gives the code probabilities."""
        return self.posterior(batch[IMAGE_KEY], batch[STATE_KEY], action)

    def posterior_parameters(self) -> list[nn.Parameter]:
        return list(self.posterior.parameters())
