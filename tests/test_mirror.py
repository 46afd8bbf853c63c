"""--dataset.mirror: each demonstration's mirror image is the drive of the other side, checked against
real recordings of that other side (torcs-record, the embedded simulator)."""

from __future__ import annotations

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from _policy_fixtures import RECORD_ARGS, pass_datasets, run_console, tiny_infogail_config  # noqa: F401

from torcs_lerobot.envs.mirror_columns import mirror_names
from torcs_lerobot.envs.torcs_env import AUX_NAMES
from torcs_lerobot.sim.sensors import SCR_VECTOR_NAMES
from torcs_lerobot.training.expert import load_expert_data
from torcs_lerobot.training.factory import Batcher, build_policy, load_policy
from torcs_lerobot.training.mirror import mirror_label_map, with_mirrored

SENSORS, STATE = "observation.sensors", "observation.state"


def _column(expert, key: str, name: str, names: list[str]) -> np.ndarray:
    return expert.observations[key][:, names.index(name)]


def test_mirroring_twice_is_the_identity_and_pairs_the_rays_and_sectors():
    for names in (SCR_VECTOR_NAMES, AUX_NAMES):
        source, sign = mirror_names(names)
        values = np.random.default_rng(0).normal(size=(4, len(names))).astype(np.float32)
        once = values[:, source] * sign
        assert np.array_equal(once[:, source] * sign, values)
    source, sign = mirror_names(SCR_VECTOR_NAMES)
    pairs = {SCR_VECTOR_NAMES[i]: SCR_VECTOR_NAMES[j] for i, j in enumerate(source)}
    assert pairs["track_0"] == "track_18" and pairs["track_9"] == "track_9"
    assert pairs["opponents_17"] == "opponents_18" and pairs["opponents_0"] == "opponents_35"
    assert pairs["wheelSpinVel_0"] == "wheelSpinVel_1" and pairs["focus_1"] == "focus_3"
    negated = {SCR_VECTOR_NAMES[i] for i in np.flatnonzero(sign < 0)}
    assert negated == {"angle", "speedY", "trackPos"}


def test_label_names_move_to_their_mirror_meaning():
    assert mirror_label_map({"0": "pass_right", "1": "pass_left", "2": "turn_outside", "3": "turn_inside"}) == {
        0: 1, 1: 0, 2: 2, 3: 3
    }  # fmt: skip
    assert mirror_label_map({"0": "outside lane", "1": "inside lane"}) == {0: 0, 1: 1}
    with pytest.raises(ValueError, match="no mirror label 'pass_right'"):
        mirror_label_map({"0": "pass_left"})


def _opponent_side(expert) -> np.ndarray:
    """Per frame with a car within 15 m: +1 when the nearest sector looks right of the ego, -1 left."""
    start = SCR_VECTOR_NAMES.index("opponents_0")
    sectors = expert.observations[SENSORS][:, start : start + 36]
    near = sectors.min(axis=1) < 15.0
    return np.sign(sectors[near].argmin(axis=1) - 17.5)


def test_a_mirrored_pass_left_drives_like_the_recorded_pass_right(pass_datasets):  # noqa: F811
    left = load_expert_data(str(pass_datasets["pass_left"]))
    right = load_expert_data(str(pass_datasets["pass_right"]))
    both = with_mirrored(left)
    n = len(left)
    mirrored = replace(
        both, observations={key: value[n:] for key, value in both.observations.items()}, actions=both.actions[n:],
        labels=both.labels[n:], episode_index=both.episode_index[n:],
    )  # fmt: skip
    assert len(both) == 2 * n and len(np.unique(both.episode_index)) == 2 * len(np.unique(left.episode_index))
    assert set(mirrored.labels.tolist()) == set(right.labels.tolist()) != set(left.labels.tolist())
    # the side the slower car is seen on, the ego's offset on the track and its steering all match
    # the recorded pass on the right, not the one on the left
    assert _opponent_side(left).mean() > 0.5 and _opponent_side(right).mean() < -0.5
    assert _opponent_side(mirrored).mean() < -0.5
    for data, sign in ((left, 1), (right, -1), (mirrored, -1)):
        track_pos = _column(data, SENSORS, "trackPos", SCR_VECTOR_NAMES)
        assert np.sign(track_pos[np.argmax(np.abs(track_pos))]) == sign  # widest offset: on the passing side
        assert np.sign(data.actions[:20, 0].sum()) == sign  # the first frames steer out to the side
    assert np.array_equal(mirrored.actions[:, 0], -left.actions[:, 0])
    assert np.array_equal(
        _column(mirrored, STATE, "steer_t-1", AUX_NAMES), -_column(left, STATE, "steer_t-1", AUX_NAMES)
    )
    assert np.array_equal(mirrored.observations["observation.image"], left.observations["observation.image"][..., ::-1])


@pytest.fixture(scope="module")
def turn_inside(tmp_path_factory):
    """turn_inside on seeds 0 and 1: a left-hand and a right-hand corner."""
    root = tmp_path_factory.mktemp("mirror_turn") / "turn_inside"
    run_console("torcs-record", "--task", "turn_inside", *RECORD_ARGS, "--root", root, "--repo-id", "local/turn_inside")
    return load_expert_data(str(root))


def test_a_mirrored_corner_is_the_other_corner_direction_in_the_same_lane(turn_inside):
    both = with_mirrored(turn_inside)
    n = len(turn_inside)
    assert np.array_equal(both.labels[n:], turn_inside.labels)  # the inside lane stays the inside lane
    for episode in np.unique(turn_inside.episode_index):
        rows = np.flatnonzero(turn_inside.episode_index == episode)
        steer = turn_inside.actions[rows, 0].sum()
        track_pos = _column(turn_inside, SENSORS, "trackPos", SCR_VECTOR_NAMES)[rows]
        # inside lane: the ego sits on the side the corner turns to (SCR: + = left, steering + = left)
        assert np.sign(track_pos[-20:].mean()) == np.sign(steer)
        mirrored_rows = rows + n
        assert both.episode_index[mirrored_rows][0] not in turn_inside.episode_index
        assert np.sign(both.actions[mirrored_rows, 0].sum()) == -np.sign(steer)
        mirrored_pos = both.observations[SENSORS][mirrored_rows, SCR_VECTOR_NAMES.index("trackPos")]
        assert np.sign(mirrored_pos[-20:].mean()) == np.sign(both.actions[mirrored_rows, 0].sum())


def test_demonstrations_without_column_names_are_refused_with_the_fix(turn_inside):
    unnamed = {key: {k: v for k, v in spec.items() if k != "names"} for key, spec in turn_inside.meta.features.items()}
    with pytest.raises(ValueError, match="--dataset.mirror needs the column names of observation.state"):
        with_mirrored(replace(turn_inside, meta=SimpleNamespace(features=unnamed)))


def test_a_mirror_symmetric_policy_drives_each_mirror_image_as_the_mirror_of_its_drive(turn_inside, tmp_path):
    torch.manual_seed(0)
    sensors = ("angle", "trackPos", *(f"track_{i}" for i in range(19)))
    config = tiny_infogail_config(latent_dim=2, mirror_symmetric=True, state_sensors=sensors, previous_actions=False)
    policy, preprocessor, postprocessor = build_policy(config, turn_inside.meta, turn_inside.stats, None)
    with torch.no_grad():  # untrained weights that steer: the actor's last layer starts near zero
        for parameter in policy.actor.parameters():
            parameter.normal_(0.0, 0.3)
    batch_of = Batcher(preprocessor, torch.device("cpu"))
    both, n = with_mirrored(turn_inside), len(turn_inside)
    frames = np.arange(0, n, 7)
    seen = batch_of({key: value[frames] for key, value in both.observations.items()})
    mirror = batch_of({key: value[frames + n] for key, value in both.observations.items()})
    reflect = torch.tensor([-1.0, 1.0, 1.0])
    with torch.no_grad():
        for code in (0, 1):
            latent = torch.eye(2)[[code] * len(frames)]
            action = policy.mean_action(seen, latent)
            assert action[:, 0].abs().max() > 0.05  # it steers, so the check below can fail
            assert torch.allclose(policy.mean_action(mirror, latent), action * reflect, atol=1e-5)
        # the actor alone is not symmetric: the average is what makes it so
        policy.config.mirror_symmetric = False
        assert not torch.allclose(policy.mean_action(mirror, latent), policy.mean_action(seen, latent) * reflect)
        policy.config.mirror_symmetric = True
        # the mirror map is saved with the weights
        policy.save_pretrained(tmp_path)
        preprocessor.save_pretrained(tmp_path)
        postprocessor.save_pretrained(tmp_path)
        loaded, loaded_preprocessor, _ = load_policy(tmp_path)
        loaded_batch = Batcher(loaded_preprocessor, torch.device("cpu"))(
            {key: value[frames + n] for key, value in both.observations.items()}
        )
        assert torch.allclose(loaded.mean_action(loaded_batch, latent), policy.mean_action(mirror, latent))


def test_mirror_symmetry_is_refused_where_a_mirror_image_is_not_defined():
    with pytest.raises(ValueError, match="give all of track_0..track_18 or none"):
        tiny_infogail_config(latent_dim=2, mirror_symmetric=True, state_sensors=("track_0", "track_1"))
    with pytest.raises(ValueError, match="works with --policy.encoder=cnn"):
        tiny_infogail_config(latent_dim=2, mirror_symmetric=True, encoder="resnet50", encoder_weights=None)
