"""Processors of `gail` (the shared torcs pipeline: declared inputs only, dataset-stat normalisation)."""

from __future__ import annotations

from lerobot_policy_torcs.common.processor import make_torcs_pre_post_processors
from lerobot_policy_torcs.gail.configuration_gail import GAILConfig


def make_gail_pre_post_processors(config: GAILConfig, dataset_stats=None):
    return make_torcs_pre_post_processors(config, dataset_stats)
