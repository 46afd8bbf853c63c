"""Configuration of `gail`: InfoGAIL's networks without a latent code."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig

from lerobot_policy_torcs.common.config import AdversarialConfig


@PreTrainedConfig.register_subclass("gail")
@dataclass
class GAILConfig(AdversarialConfig):
    def __post_init__(self) -> None:
        super().__post_init__()
        if self.latent_dim != 0:
            raise ValueError(f"bad --policy.latent_dim={self.latent_dim}: gail has no code; use --policy.type=infogail")
