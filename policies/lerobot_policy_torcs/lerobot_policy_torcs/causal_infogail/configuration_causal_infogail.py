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
    # Share of the frames with a c_{t-1} whose c_{t-1} is a random code when Q is fitted (training only).
    # c_t = c_{t-1} on almost every demonstration frame, so without it Q learns to copy c_{t-1} and
    # switches late: run frame by frame on its own codes over 10 held-out training-seed mixed runs,
    # 600 more fitting steps from a trained encoder gave 0.889 per frame with 0 and 0.941 with 0.3.
    previous_code_noise: float = 0.3

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.latent_dim < 2:
            raise ValueError(f"bad --policy.latent_dim={self.latent_dim}: {self.type} needs K >= 2 codes")
        if not 0.0 < self.prior_stay < 1.0:
            raise ValueError(f"bad --policy.prior_stay={self.prior_stay}: give a probability strictly in (0, 1)")
        if not 0.0 <= self.previous_code_noise < 1.0:
            raise ValueError(f"bad --policy.previous_code_noise={self.previous_code_noise}: give a share in [0, 1)")
