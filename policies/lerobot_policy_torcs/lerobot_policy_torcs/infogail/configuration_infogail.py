"""Configuration of `infogail`: GAIL plus a K-way one-hot code and its posterior."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig

from lerobot_policy_torcs.common.config import AdversarialConfig


@PreTrainedConfig.register_subclass("infogail")
@dataclass
class InfoGAILConfig(AdversarialConfig):
    latent_dim: int = 2

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.latent_dim < 2:
            raise ValueError(f"bad --policy.latent_dim={self.latent_dim}: {self.type} needs K >= 2 codes")
