"""Policies and processors through LeRobot's factory only (make_policy, make_pre_post_processors)."""

from __future__ import annotations

from pathlib import Path

import torch
from lerobot.configs.policies import PreTrainedConfig
from lerobot.policies.factory import get_policy_class, make_policy, make_pre_post_processors
from lerobot.utils.constants import PRETRAINED_MODEL_DIR

from torcs_lerobot.training.buffer import to_policy_batch


def build_policy(policy_cfg, ds_meta, dataset_stats: dict, checkpoint: Path | None):
    """A fresh policy from the dataset's features and stats, or the one saved in `checkpoint` (resume)."""
    if checkpoint is not None:
        policy_cfg.pretrained_path = str(checkpoint / PRETRAINED_MODEL_DIR)
    policy = make_policy(policy_cfg, ds_meta=ds_meta)
    pretrained = policy_cfg.pretrained_path if checkpoint is not None else None
    if pretrained is None and getattr(policy_cfg, "mirror_symmetric", False):
        policy.set_mirror_stats(dataset_stats)  # the stats the preprocessor below normalises with
    preprocessor, postprocessor = make_pre_post_processors(
        policy_cfg, pretrained_path=pretrained, dataset_stats=None if pretrained else dataset_stats
    )
    return policy, preprocessor, postprocessor


def load_policy(path: str | Path, device: str = "cpu", **overrides):
    """A saved policy and its processors through LeRobot's factory (any checkpoint's pretrained_model)."""
    config = PreTrainedConfig.from_pretrained(path)
    config.device = device
    for key, value in overrides.items():
        setattr(config, key, value)
    policy = get_policy_class(config.type).from_pretrained(path, config=config)
    policy.eval()
    preprocessor, postprocessor = make_pre_post_processors(
        config, pretrained_path=str(path), preprocessor_overrides={"device_processor": {"device": device}}
    )
    return policy, preprocessor, postprocessor


def load_matching_weights(policy, pretrained_path: str, policy_type: str = "torcs_bc") -> int:
    """Copy every parameter of a saved `policy_type` policy whose name and shape match (the actor
    of a BC checkpoint into an adversarial policy); returns how many tensors were copied."""
    source = get_policy_class(policy_type).from_pretrained(pretrained_path).state_dict()
    target = policy.state_dict()
    matching = {k: v for k, v in source.items() if k in target and target[k].shape == v.shape}
    if not matching:
        raise ValueError(f"--loop.bc.checkpoint={pretrained_path}: no parameter matches the {policy.name} policy")
    policy.load_state_dict(matching, strict=False)
    return len(matching)


class Batcher:
    """Stored observations (+ raw actions) -> preprocessed policy batches on the policy's device."""

    def __init__(self, preprocessor, device: torch.device) -> None:
        self.preprocessor = preprocessor
        self.device = device

    def __call__(self, observations: dict, actions=None) -> dict:
        batch = self.preprocessor(to_policy_batch(observations, self.device))
        if actions is not None:
            # Actions stay raw: the policies' distributions and critics are over physical actions.
            batch["action"] = torch.as_tensor(actions, dtype=torch.float32, device=self.device)
        return batch
