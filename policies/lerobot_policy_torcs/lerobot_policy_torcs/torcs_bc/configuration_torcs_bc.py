"""Configuration of `torcs_bc`: the InfoGAIL policy network trained by regression on demonstrations."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.configs import PreTrainedConfig

from lerobot_policy_torcs.common.config import VisualPolicyConfig


@PreTrainedConfig.register_subclass("torcs_bc")
@dataclass
class TorcsBCConfig(VisualPolicyConfig):
    """Behaviour cloning (MSE, Adam 1e-4). With `latent_dim=K` every sample gets a random one-hot code,
    as the official InfoGAIL code pre-trains the policy that InfoGAIL starts from."""
