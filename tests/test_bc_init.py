"""The BC initialisation with inferred codes: balanced assignment, k-means starts, hard EM on real
recorded pass_left + pass_right (and turn_inside + turn_outside) demonstrations (labels read only to
check the result)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
import torch
from _policy_fixtures import IMAGE_SIZE, RECORD_ARGS, pass_datasets, run_console, tiny_infogail_config  # noqa: F401

from torcs_lerobot.training.bc_init import bc_batch_rows, first_frame_rows, fit_latent_bc, kmeans_codes
from torcs_lerobot.training.config import BCInitConfig
from torcs_lerobot.training.expert import load_expert_data
from torcs_lerobot.training.factory import Batcher, build_policy
from torcs_lerobot.training.segments import balanced_assignment


def test_balanced_assignment_is_the_cheapest_with_equal_counts():
    cost = np.array([[0.0, 5.0], [0.0, 4.0], [0.0, 1.0], [3.0, 0.0]])
    codes = balanced_assignment(cost)
    assert np.bincount(codes, minlength=2).tolist() == [2, 2]
    best = min(
        (c for c in itertools.product(range(2), repeat=4) if sum(c) == 2),
        key=lambda c: cost[np.arange(4), list(c)].sum(),
    )
    assert codes.tolist() == list(best) == [0, 0, 1, 1]


def test_balanced_assignment_rounds_up_for_uneven_counts():
    codes = balanced_assignment(np.zeros((5, 2)))
    assert sorted(np.bincount(codes, minlength=2).tolist()) == [2, 3]


def test_first_frame_rows_are_the_first_frames_of_every_episode():
    episode_index = np.array([0, 0, 0, 0, 1, 1, 2, 2, 2, 2, 2])
    assert first_frame_rows(episode_index, 3).tolist() == [0, 1, 2, 4, 5, 6, 7, 8]
    assert first_frame_rows(episode_index, 1).tolist() == [0, 4, 6]
    assert first_frame_rows(episode_index, 0).tolist() == []


def test_bc_batches_draw_their_share_from_the_first_frames():
    first = np.array([0, 4, 6])
    rows = np.concatenate([bc_batch_rows(11, first, 8, 0.5, np.random.default_rng(seed)) for seed in range(200)])
    assert len(rows) == 1600
    assert np.isin(rows, first).mean() == pytest.approx(0.5 + 0.5 * 3 / 11, abs=0.03)
    uniform = bc_batch_rows(11, first_frame_rows(np.zeros(11, dtype=int), 0), 8, 0.5, np.random.default_rng(0))
    assert len(uniform) == 8 and uniform.max() < 11


@pytest.fixture(scope="module")
def expert(pass_datasets):  # noqa: F811
    return load_expert_data(f"{pass_datasets['pass_left']},{pass_datasets['pass_right']}")


def _same_partition(codes: np.ndarray, labels: np.ndarray) -> bool:
    return bool(np.all(codes == labels) or np.all(codes != labels))


def test_kmeans_start_separates_the_pass_sides(expert):
    episodes = np.unique(expert.episode_index)
    labels = np.array([expert.labels[expert.episode_index == e][0] for e in episodes])
    for seed in range(3):
        assert _same_partition(kmeans_codes(expert, episodes, 2, np.random.default_rng(seed)), labels)


@pytest.fixture(scope="module")
def turn_expert(tmp_path_factory):
    """2 + 2 turn demonstrations on seeds 0 and 1: a left-hand and a right-hand corner per lane."""
    base = tmp_path_factory.mktemp("turn")
    for task in ("turn_inside", "turn_outside"):
        run_console("torcs-record", "--task", task, *RECORD_ARGS, "--root", base / task, "--repo-id", f"local/{task}")
    return load_expert_data(f"{base / 'turn_inside'},{base / 'turn_outside'}")


def test_mirrored_kmeans_start_separates_the_turn_lanes(turn_expert):
    episodes = np.unique(turn_expert.episode_index)
    labels = np.array([turn_expert.labels[turn_expert.episode_index == e][0] for e in episodes])
    rng = np.random.default_rng(0)
    # as recorded, the actions split by corner direction (inside left = outside right, steering alike) ...
    assert not _same_partition(kmeans_codes(turn_expert, episodes, 2, rng), labels)
    # ... mirrored to turn left overall, by lane
    assert _same_partition(kmeans_codes(turn_expert, episodes, 2, rng, mirrored=True), labels)


def test_latent_bc_gives_each_episode_one_code_and_uses_the_code(expert):
    torch.manual_seed(0)
    config = tiny_infogail_config()
    policy, preprocessor, _ = build_policy(config, expert.meta, expert.stats, None)
    batch_of = Batcher(preprocessor, torch.device("cpu"))
    bc = BCInitConfig(steps=60, batch_size=16, lr=1e-3, em_rounds=2, posterior_steps=5)
    codes = fit_latent_bc(policy, expert, batch_of, bc, 2, np.random.default_rng(0))
    assert codes.shape == expert.labels.shape
    for episode in np.unique(expert.episode_index):
        assert len(set(codes[expert.episode_index == episode])) == 1
    assert _same_partition(codes, expert.labels)
    # the two codes drive differently on the same frames: the code is an input the policy uses
    batch = batch_of({key: value[:32] for key, value in expert.observations.items()}, expert.actions[:32])
    with torch.no_grad():
        left, right = (policy.mean_action(batch, torch.eye(2)[[c] * 32]) for c in (0, 1))
    assert not torch.allclose(left, right)
    assert tuple(expert.observations["observation.image"].shape[-2:]) == IMAGE_SIZE
