"""Processors of `torcs_bc` (the shared torcs pipeline: declared inputs only, dataset-stat normalisation)."""

from __future__ import annotations

from lerobot_policy_torcs.common.processor import make_torcs_pre_post_processors
from lerobot_policy_torcs.torcs_bc.configuration_torcs_bc import TorcsBCConfig


def make_torcs_bc_pre_post_processors(config: TorcsBCConfig, dataset_stats=None):
    return make_torcs_pre_post_processors(config, dataset_stats)
