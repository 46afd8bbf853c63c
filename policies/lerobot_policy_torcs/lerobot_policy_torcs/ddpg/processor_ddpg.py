"""Processors of `ddpg` (the shared torcs pipeline: observation.sensors only, fixed scales in the model)."""

from __future__ import annotations

from lerobot_policy_torcs.common.processor import make_torcs_pre_post_processors
from lerobot_policy_torcs.ddpg.configuration_ddpg import DDPGConfig


def make_ddpg_pre_post_processors(config: DDPGConfig, dataset_stats=None):
    return make_torcs_pre_post_processors(config, dataset_stats)
