"""Processors of `infogail` (the shared torcs pipeline: declared inputs only, dataset-stat normalisation)."""

from __future__ import annotations

from lerobot_policy_torcs.common.processor import make_torcs_pre_post_processors
from lerobot_policy_torcs.infogail.configuration_infogail import InfoGAILConfig


def make_infogail_pre_post_processors(config: InfoGAILConfig, dataset_stats=None):
    return make_torcs_pre_post_processors(config, dataset_stats)
