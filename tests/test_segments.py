"""Segmental k-means (the causal model's sub-task codes): the dynamic programme over cut points on a
hand-made sequence, the whole fit on sequences made of known runs, c_{t-1} bookkeeping, and the
checks on its input."""

from __future__ import annotations

import numpy as np
import pytest

from torcs_lerobot.training.assignment import best_assignment_accuracy
from torcs_lerobot.training.bc_init import previous_demo_latents
from torcs_lerobot.training.config import AdversarialLoopConfig, BCInitConfig, ExpertDatasetConfig, TorcsTrainConfig
from torcs_lerobot.training.segments import (
    balanced_kmeans,
    best_segmentation,
    fit_templates,
    lloyd_balanced,
    run_codes,
    segment_codes,
    start_cuts,
)


def test_balanced_kmeans_restarts_leave_the_poor_local_optimum():
    # 5 points at each corner of a 6 x 2 rectangle: split left / right (the better partition) or top /
    # bottom; both are fixed points of Lloyd's iterations, so one random start ends in either
    corners = np.array([[-3.0, -1.0], [-3.0, 1.0], [3.0, -1.0], [3.0, 1.0]])
    features = np.repeat(corners, 5, axis=0) + np.random.default_rng(0).normal(0.0, 0.05, (20, 2))
    left = features[:, 0] < 0
    one_start = [lloyd_balanced(features, 2, np.random.default_rng(seed), rounds=20) for seed in range(20)]
    assert any(best_assignment_accuracy(codes, left, 2) < 1.0 for codes in one_start)
    for seed in range(20):
        rng, one = np.random.default_rng(seed), np.random.default_rng(seed)
        codes = balanced_kmeans(features, 2, rng)
        assert best_assignment_accuracy(codes, left, 2) == 1.0 and np.bincount(codes).tolist() == [10, 10]
        first = lloyd_balanced(features, 2, one, rounds=20)
        if best_assignment_accuracy(first, left, 2) == 1.0:
            assert np.array_equal(codes, first)  # the first start is kept unless a later one is better
        # the other starts draw from spawned generators: the caller's stream goes on as after one start
        assert rng.random() == one.random()


def test_best_segmentation_finds_the_cut_and_the_codes():
    sequence = np.array([[0.0]] * 6 + [[1.0]] * 4)
    templates = np.stack([np.zeros((10, 1)), np.ones((10, 1)), np.full((10, 1), 5.0)])
    runs, error = best_segmentation(sequence, templates, segments=2, min_length=2)
    assert runs == [(0, 0, 6), (1, 6, 10)] and error == 0.0
    # a template is aligned with its run's start: a ramp fits only from where the run begins
    ramp = np.arange(10.0)[:, None]
    sequence = np.concatenate([np.zeros((3, 1)), ramp[:7]])
    runs, _ = best_segmentation(sequence, np.stack([np.zeros((10, 1)), ramp]), segments=2, min_length=2)
    assert runs == [(0, 0, 3), (1, 3, 10)]


def test_best_segmentation_gives_consecutive_runs_different_codes_and_a_minimum_length():
    sequence = np.zeros((8, 1))
    templates = np.stack([np.zeros((8, 1)), np.ones((8, 1))])
    runs, error = best_segmentation(sequence, templates, segments=2, min_length=3)
    assert [code for code, _, _ in runs] in ([0, 1], [1, 0])
    assert all(end - start >= 3 for _, start, end in runs) and error == 3.0  # the cheapest: 3 frames of code 1


def test_templates_are_means_since_the_run_began_then_its_steady_state():
    sequences = [np.arange(4.0)[:, None], np.arange(4.0)[:, None] + 2]
    runs = [[(0, 0, 2), (1, 2, 4)], [(0, 0, 4)]]
    templates = fit_templates(sequences, runs, k=3, length=4)
    assert templates[0, :, 0].tolist() == [1.0, 2.0, 4.0, 5.0]  # two runs for 2 steps, then one
    assert templates[1, :, 0].tolist() == [2.0, 3.0, 3.0, 3.0]  # held at its last mean
    assert np.isinf(templates[2]).all()  # unused: fits nothing


def runs_of_known_sub_tasks(rng: np.random.Generator, episodes: int = 16):
    """Features like the mixed runs': a swing out and back to one side, then a step to one side
    and a long hold; each run's length and noise vary. Returns (features, episode index, labels)."""
    features, index, labels = [], [], []
    for episode in range(episodes):
        side, lane = episode % 2, (episode // 2) % 2
        first = int(rng.integers(35, 50))
        swing = np.sin(np.linspace(0, np.pi, first)) * (1 if side else -1)
        step = np.tanh(np.linspace(0, 6, 140 - first)) * (1 if lane else -1)
        steer = np.gradient(np.concatenate([swing, step]))
        sequence = np.stack([steer * 10, np.concatenate([swing, step])], axis=1) + rng.normal(0, 0.05, (140, 2))
        features.append(sequence)
        index.append(np.full(140, episode))
        labels.append(np.concatenate([np.full(first, side), np.full(140 - first, 2 + lane)]))
    return np.concatenate(features), np.concatenate(index), np.concatenate(labels)


def test_segment_codes_recover_known_runs():
    features, index, labels = runs_of_known_sub_tasks(np.random.default_rng(0))
    codes = segment_codes(features, index, k=4, segments=2, rng=np.random.default_rng(1))
    assert best_assignment_accuracy(codes, labels, 4) >= 0.97
    # the single cut per episode, close to the true one
    for episode in range(16):
        mine, truth = codes[index == episode], labels[index == episode]
        assert (np.diff(mine) != 0).sum() == 1
        assert abs(np.argmax(np.diff(mine) != 0) - np.argmax(np.diff(truth) != 0)) <= 3


def test_segment_codes_refuse_demonstrations_too_short_for_the_runs():
    with pytest.raises(ValueError, match="--loop.bc.segments=4: the shortest demonstration has only 12 frames"):
        segment_codes(np.zeros((12, 1)), np.zeros(12, dtype=int), k=2, segments=4, rng=np.random.default_rng(0))


def test_segment_codes_refuse_fewer_pieces_than_codes():
    with pytest.raises(ValueError, match="2 demonstration pieces to cluster into 4 codes: record more"):
        segment_codes(np.zeros((20, 1)), np.zeros(20, dtype=int), k=4, segments=2, rng=np.random.default_rng(0),
                      ordered=False)  # fmt: skip
    # ordered: each run's pieces (one per demonstration) among its own 2 codes
    with pytest.raises(ValueError, match="1 demonstration pieces to cluster into 2 codes: record more"):
        segment_codes(np.zeros((20, 1)), np.zeros(20, dtype=int), k=4, segments=2, rng=np.random.default_rng(0))


def test_ordered_runs_take_their_own_block_of_codes():
    assert run_codes(4, 2, ordered=True).tolist() == [[True, True, False, False], [False, False, True, True]]
    assert run_codes(4, 2, ordered=False).all()
    # a sequence that fits code 2's template best from the start still begins with run 0's codes
    sequence = np.array([[2.0]] * 4 + [[0.0]] * 4)
    templates = np.stack([np.zeros((8, 1)), np.ones((8, 1)), np.full((8, 1), 2.0), np.full((8, 1), 3.0)])
    free, _ = best_segmentation(sequence, templates, segments=2, min_length=2)
    ordered, _ = best_segmentation(sequence, templates, 2, 2, run_codes(4, 2, ordered=True))
    assert free == [(2, 0, 4), (0, 4, 8)]
    assert [code for code, _, _ in ordered] in ([1, 2], [0, 2], [1, 3]) and ordered[0][0] in (0, 1)


def test_segment_codes_keep_the_sub_task_order():
    # ordered (the default): every first run among codes 0-1 and every second among 2-3
    features, index, labels = runs_of_known_sub_tasks(np.random.default_rng(1))
    codes = segment_codes(features, index, k=4, segments=2, rng=np.random.default_rng(1))
    assert best_assignment_accuracy(codes, labels, 4) >= 0.97
    assert {int(codes[index == episode][0]) for episode in range(16)} == {0, 1}
    assert {int(codes[index == episode][-1]) for episode in range(16)} == {2, 3}


def test_start_cuts_cover_each_sequence_at_random_shares_of_at_least_the_minimum_length():
    rng = np.random.default_rng(0)
    starts = [start_cuts([100, 140], segments=3, min_length=10, rng=rng) for _ in range(20)]
    for bounds in starts:
        for length, cut in zip([100, 140], bounds):
            assert cut[0] == 0 and cut[-1] == length and (np.diff(cut) >= 9).all()  # 10 less rounding
    assert len({tuple(bounds[0]) for bounds in starts}) > 10  # each start its own cut points


def test_previous_demo_latents_start_each_episode_without_a_code():
    codes = np.array([0, 0, 1, 1, 1])
    previous = previous_demo_latents(codes, np.array([0, 0, 0, 1, 1]), 2)
    assert previous.tolist() == [[0, 0], [1, 0], [1, 0], [0, 0], [0, 1]]  # zeros: no previous code


@pytest.mark.parametrize(
    ("policy_type", "bc", "message"),
    [("infogail", {"codes": "vae"}, "vae: causal_infogail only"),
     ("causal_infogail", {"codes": "em"}, "choose random or inferred or vae"),
     ("causal_infogail", {"segments": 0}, "--loop.bc.segments=0"),
     ("causal_infogail", {"segment_order": "any"}, "--loop.bc.segment_order=any: choose fixed or free"),
     ("causal_infogail", {"segments": 3}, "latent_dim=2 codes do not split evenly over --loop.bc.segments=3"),
     ("causal_infogail", {"segments": 3, "codes": "vae"}, "is not a LeRobot dataset"),  # VAE: no segments
     ("infogail", {"first_frames": 3, "first_frames_share": 1.5}, "--loop.bc.first_frames_share=1.5"),
     ("infogail", {"first_frames": -1}, "--loop.bc.first_frames=-1")],
)  # fmt: skip
def test_bad_code_settings_name_the_option(policy_type, bc, message, tmp_path):
    from lerobot.configs import PreTrainedConfig
    from lerobot.utils.import_utils import register_third_party_plugins

    register_third_party_plugins()
    cfg = TorcsTrainConfig(
        policy=PreTrainedConfig.get_choice_class(policy_type)(),
        dataset=ExpertDatasetConfig(root=str(tmp_path)),
        loop=AdversarialLoopConfig(bc=BCInitConfig(**bc)),
        output_dir=str(tmp_path / "out"),
    )
    with pytest.raises(ValueError, match=message):
        cfg.validate()
