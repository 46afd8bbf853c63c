"""Processors of `causal_infogail` (the shared torcs pipeline: declared inputs only, dataset-stat normalisation)."""

from __future__ import annotations

from lerobot_policy_torcs.causal_infogail.configuration_causal_infogail import CausalInfoGAILConfig
from lerobot_policy_torcs.common.processor import make_torcs_pre_post_processors


def make_causal_infogail_pre_post_processors(config: CausalInfoGAILConfig, dataset_stats=None):
    return make_torcs_pre_post_processors(config, dataset_stats)
