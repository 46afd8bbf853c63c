"""`--policy.mirror_symmetric`: the mean action averaged with its mirror image's.

Why: the corner tasks are symmetric (a left-hand corner in its inside lane, mirrored, is a right-hand
corner in its inside lane), and `--dataset.mirror` shows the policy both, yet nothing made it drive
the two alike: one `infogail_turn` run held its outside lane in every left-hand corner and crossed the
centre line in 7 of 100 right-hand ones. With

    mean(s) = (f(s) + M f(M s)) / 2,

where M reflects what the ego sees and does about the track's centre line (the camera flipped left
to right, the side-carrying state columns negated, the range finders reversed: the same columns as
`--dataset.mirror`, torcs_lerobot.envs.mirror_columns) and f is the actor network, mean(M s) = M mean(s)
holds for every weight setting: symmetrisation over the two-element reflection group, the simplest
of the equivariant policy networks of van der Pol et al. 2020 ("MDP homomorphic networks"). The
latent code is kept as it is, so it must mean the same in the mirror: a corner's inside lane, not a
pass side (a code would then drive the average of a left and a right pass).

The networks read *normalised* inputs, so M is applied in normalised units: for column k, mirrored
from column j with sign s, x'_k = (s (std_j x_j + mean_j) - mean_k) / std_k, an affine map built from
the preprocessor's own statistics (std floored as the preprocessor floors it). The camera's
normalisation is per channel, so flipping the normalised frame is flipping the frame.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import Tensor
from torcs_lerobot.envs.mirror_columns import mirror_names
from torcs_lerobot.envs.torcs_env import ACTION_NAMES, AUX_NAMES

from lerobot_policy_torcs.common.config import SENSORS_KEY, STATE_KEY, VisualPolicyConfig
from lerobot_policy_torcs.common.processor import floor_state_std

ACTION_MIRROR_SIGN = tuple(mirror_names(ACTION_NAMES)[1].tolist())  # steer negated; accel, brake kept


def _normalised_stats(config: VisualPolicyConfig, stats: dict | None) -> tuple[np.ndarray, np.ndarray]:
    """(mean, std) of each column of the auxiliary vector the networks read, std floored as the
    preprocessor floors it; (0, 1) without stats (a policy about to load its map from a checkpoint)."""
    if stats is None:
        return np.zeros(config.state_dim), np.ones(config.state_dim)
    floored = floor_state_std(config, stats)
    parts = [(floored[STATE_KEY], slice(None))]
    if config.state_sensors:
        parts.append((floored[SENSORS_KEY], config.sensor_indices))
    mean = np.concatenate([np.asarray(s["mean"], dtype=np.float64).reshape(-1)[i] for s, i in parts])
    std = np.concatenate([np.asarray(s["std"], dtype=np.float64).reshape(-1)[i] for s, i in parts])
    return mean, std


def state_mirror_map(config: VisualPolicyConfig, stats: dict | None) -> tuple[Tensor, Tensor]:
    """(weight, bias) such that `state @ weight.T + bias` is the normalised auxiliary vector of the
    mirror image. Columns the preprocessor holds at 0 stay at 0."""
    names = [*AUX_NAMES, *config.state_sensors]
    if len(names) != config.state_dim:
        raise ValueError(
            f"--policy.mirror_symmetric: observation.state has {config.state_dim - len(config.state_sensors)} "
            f"columns, torcs-record writes {len(AUX_NAMES)} ({', '.join(AUX_NAMES)}); record with torcs-record "
            "or leave mirror_symmetric off"
        )
    mean, std = _normalised_stats(config, stats)
    source, sign = mirror_names(names)
    weight = np.zeros((len(names), len(names)))
    weight[np.arange(len(names)), source] = sign * std[source] / std
    bias = (sign * mean[source] - mean) / std
    weight[config.held_state_columns] = 0.0
    bias[config.held_state_columns] = 0.0
    return torch.tensor(weight, dtype=torch.float32), torch.tensor(bias, dtype=torch.float32)
