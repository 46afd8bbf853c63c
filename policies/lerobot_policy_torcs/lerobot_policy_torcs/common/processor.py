"""Pre/post processors of every torcs policy type: drop undeclared keys, batch, device, normalise.

`KeepDeclaredInputsStep` is what keeps latent labels away from the policies: only the declared
input features (and the action, the training target) survive; the per-frame task text, indices and
any other column (`latent_label` among them) are dropped before anything reaches a model.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from lerobot.configs import FeatureType, PipelineFeatureType, PolicyFeature
from lerobot.lerobot_types import TransitionKey
from lerobot.processor import (
    ObservationProcessorStep,
    PolicyProcessorPipeline,
    ProcessorStep,
    ProcessorStepRegistry,
)
from lerobot.processor.factory import make_default_policy_processor_steps, make_policy_processor_pipelines

from lerobot_policy_torcs.common.config import SENSORS_KEY, STATE_KEY, TorcsPolicyConfig

KEEP_DECLARED_INPUTS = "torcs_keep_declared_inputs"
APPEND_SENSORS = "torcs_append_sensors_to_state"
HOLD_STATE_COLUMNS = "torcs_hold_state_columns"
MIN_STATE_STD = 0.1  # in the state's own units (km/h, action units, damage points)


@ProcessorStepRegistry.register(KEEP_DECLARED_INPUTS)
@dataclass
class KeepDeclaredInputsStep(ProcessorStep):
    """Keep the observation keys in `keys`; drop every other observation key, all complementary
    data (task text, indices, padding flags) and the info dict."""

    keys: list[str] = field(default_factory=list)

    def __call__(self, transition: dict) -> dict:
        out = dict(transition)
        observation = out.get(TransitionKey.OBSERVATION) or {}
        out[TransitionKey.OBSERVATION] = {k: v for k, v in observation.items() if k in self.keys}
        out[TransitionKey.COMPLEMENTARY_DATA] = {}
        out[TransitionKey.INFO] = {}
        return out

    def get_config(self) -> dict[str, Any]:
        return {"keys": list(self.keys)}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        observation = features.get(PipelineFeatureType.OBSERVATION, {})
        return {**features, PipelineFeatureType.OBSERVATION: {k: v for k, v in observation.items() if k in self.keys}}


@ProcessorStepRegistry.register(APPEND_SENSORS)
@dataclass
class AppendSensorsToStateStep(ObservationProcessorStep):
    """Append the normalised observation.sensors columns `indices` to observation.state and drop the
    rest of observation.sensors, so that every network reads one auxiliary vector (`state_sensors`)."""

    indices: list[int] = field(default_factory=list)

    def observation(self, observation: dict) -> dict:
        sensors = observation.pop(SENSORS_KEY)
        observation[STATE_KEY] = torch.cat([observation[STATE_KEY], sensors[..., self.indices]], dim=-1)
        return observation

    def get_config(self) -> dict[str, Any]:
        return {"indices": list(self.indices)}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        observation = dict(features.get(PipelineFeatureType.OBSERVATION, {}))
        observation.pop(SENSORS_KEY, None)
        if STATE_KEY in observation:
            state = observation[STATE_KEY]
            observation[STATE_KEY] = PolicyFeature(type=state.type, shape=(state.shape[0] + len(self.indices),))
        return {**features, PipelineFeatureType.OBSERVATION: observation}


@ProcessorStepRegistry.register(HOLD_STATE_COLUMNS)
@dataclass
class HoldStateColumnsStep(ObservationProcessorStep):
    """Set the normalised observation.state columns `columns` to 0 (their demonstration mean): inputs a
    policy must not read (`previous_actions=false`), kept in place so that the state's size is unchanged."""

    columns: list[int] = field(default_factory=list)

    def observation(self, observation: dict) -> dict:
        state = observation[STATE_KEY].clone()
        state[..., self.columns] = 0.0
        observation[STATE_KEY] = state
        return observation

    def get_config(self) -> dict[str, Any]:
        return {"columns": list(self.columns)}

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


def make_torcs_pre_post_processors(
    config: TorcsPolicyConfig, dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None
) -> tuple[PolicyProcessorPipeline, PolicyProcessorPipeline]:
    """rename -> keep declared inputs -> batch -> device -> normalise (-> hold the previous actions at
    their mean) (-> append `state_sensors` to the state); unnormalise -> cpu."""
    config.validate_features()
    steps = make_default_policy_processor_steps(config, floor_state_std(config, dataset_stats))
    keep = KeepDeclaredInputsStep(keys=list(config.input_features))
    hold = [HoldStateColumnsStep(config.held_state_columns)] if config.held_state_columns else []
    append = [AppendSensorsToStateStep(config.sensor_indices)] if config.sensor_indices else []
    return make_policy_processor_pipelines(
        input_steps=[steps.rename_observations, keep, steps.add_batch_dim, steps.to_device, steps.normalize]
        + [*hold, *append],
        output_steps=[steps.unnormalize, steps.to_cpu],
    )


def floor_state_std(config: TorcsPolicyConfig, dataset_stats: dict[str, dict] | None) -> dict[str, dict] | None:
    """The stats with every state input's std floored at MIN_STATE_STD. Columns that are constant in
    the demonstrations (speedZ, the brakes at t-1 and t-2, damage) have std 0, and mean/std
    normalisation would turn a policy's first brake or scratch into a value of 1e7."""
    if dataset_stats is None:
        return None
    stats = dict(dataset_stats)
    for key, feature in config.input_features.items():
        if feature.type is FeatureType.STATE and "std" in stats.get(key, {}):
            std = np.asarray(stats[key]["std"], dtype=np.float32)
            stats[key] = {**stats[key], "std": np.maximum(std, MIN_STATE_STD)}
    return stats
