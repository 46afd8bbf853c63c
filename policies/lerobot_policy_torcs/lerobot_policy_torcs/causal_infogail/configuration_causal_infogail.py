"""Configuration of `causal_infogail`: InfoGAIL's settings plus the VAE pre-training of the encoder."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig

from lerobot_policy_torcs.common.config import AdversarialConfig


@PreTrainedConfig.register_subclass("causal_infogail")
@dataclass
class CausalInfoGAILConfig(AdversarialConfig):
    latent_dim: int = 2
    # Gumbel-softmax temperature of the VAE pre-training, annealed exponentially from start to end
    # over `gumbel_anneal_steps` updates (Directed-InfoGAIL anneals 5.0 -> 0.1).
    gumbel_temperature_start: float = 5.0
    gumbel_temperature_end: float = 0.1
    gumbel_anneal_steps: int = 2000
    # Prior p(c_t | c_{t-1}) of the VAE: keep the previous code with this probability.
    prior_stay: float = 0.9
    kl_weight: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.latent_dim < 2:
            raise ValueError(f"bad --policy.latent_dim={self.latent_dim}: {self.type} needs K >= 2 codes")
        if not 0.0 < self.prior_stay < 1.0:
            raise ValueError(f"bad --policy.prior_stay={self.prior_stay}: give a probability strictly in (0, 1)")
