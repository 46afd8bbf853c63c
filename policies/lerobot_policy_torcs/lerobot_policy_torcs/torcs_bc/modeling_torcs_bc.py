"""`torcs_bc`: the image policy of InfoGAIL (Li, Song, Ermon 2017) trained by behaviour cloning."""

from __future__ import annotations

from lerobot.policies.pretrained import PreTrainedPolicy

from lerobot_policy_torcs.common.actor import LatentActorMixin
from lerobot_policy_torcs.torcs_bc.configuration_torcs_bc import TorcsBCConfig


class TorcsBCPolicy(LatentActorMixin, PreTrainedPolicy):
    """Deterministic regression policy: image + aux (+ code) -> steer, accel, brake."""

    config_class = TorcsBCConfig
    name = "torcs_bc"

    def __init__(self, config: TorcsBCConfig, dataset_stats=None, dataset_meta=None, **kwargs) -> None:
        super().__init__(config)
        config.validate_features()
        self._build_actor(dataset_stats)
