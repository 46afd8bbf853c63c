"""The shared pieces of the online loop: GAE, the TRPO step, PPO's loss, the reward, the path buffer."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from torcs_lerobot.evaluation.policy_eval import expert_results
from torcs_lerobot.tasks import TRAIN_SEEDS
from torcs_lerobot.training.adversarial import path_metrics
from torcs_lerobot.training.buffer import Path, PathBuffer, stack_paths
from torcs_lerobot.training.gae import compute_gae, discounted_sum
from torcs_lerobot.training.ppo import ppo_loss
from torcs_lerobot.training.reward import RewardConfig, adversarial_reward, log_posterior
from torcs_lerobot.training.rollout import next_training_seed, rollout_seeds
from torcs_lerobot.training.selection import (
    SelectionConfig,
    experts_distance,
    is_better,
    selection_score,
    selection_specs,
)
from torcs_lerobot.training.trpo import TrpoConfig, conjugate_gradient, trpo_step


def test_gae_matches_a_hand_computed_path():
    rewards = torch.tensor([1.0, 2.0, 3.0])
    values = torch.tensor([0.5, 1.0, 1.5])
    # gamma = lam = 0.5: deltas 1.0, 1.75, 2.5; A2 = 2.5, A1 = 1.75 + 0.25 * 2.5, A0 = 1.0 + 0.25 * A1
    advantages, returns = compute_gae(rewards, values, last_value=2.0, gamma=0.5, lam=0.5)
    assert advantages.tolist() == pytest.approx([1.59375, 2.375, 2.5])
    assert returns.tolist() == pytest.approx([2.09375, 3.375, 4.0])
    # a terminated path bootstraps with 0: delta2 = 1.5
    advantages, _ = compute_gae(rewards, values, last_value=0.0, gamma=0.5, lam=0.5)
    assert advantages.tolist() == pytest.approx([1.53125, 2.125, 1.5])
    assert discounted_sum(rewards, 0.5) == pytest.approx(1 + 1 + 0.75)
    with pytest.raises(ValueError, match="1-d"):
        compute_gae(rewards, values[:2], 0.0, 0.9, 0.9)


def test_conjugate_gradient_solves_a_spd_system():
    a = torch.tensor([[4.0, 1.0], [1.0, 3.0]])
    b = torch.tensor([1.0, 2.0])
    x = conjugate_gradient(lambda v: a @ v, b, iters=10)
    assert torch.allclose(a @ x, b, atol=1e-5)


def _gaussian_problem(seed: int = 0):
    """A 2-d Gaussian policy, fixed actions and advantages that pull the mean far away."""
    torch.manual_seed(seed)
    mean = torch.nn.Parameter(torch.zeros(2))
    log_std = torch.nn.Parameter(torch.zeros(2))
    actions = torch.randn(256, 2)
    advantages = actions[:, 0] * 10.0  # favour large first coordinates
    old = torch.distributions.Normal(mean.detach().clone(), log_std.detach().exp().clone())
    old_log_prob = old.log_prob(actions).sum(-1)

    def current():
        return torch.distributions.Normal(mean, log_std.exp())

    def surrogate():
        return (torch.exp(current().log_prob(actions).sum(-1) - old_log_prob) * advantages).mean()

    def kl():
        return torch.distributions.kl_divergence(old, current()).sum(-1).mean()

    return [mean, log_std], surrogate, kl


@pytest.mark.parametrize("max_kl", [0.001, 0.01, 0.1])
def test_trpo_step_improves_within_max_kl(max_kl):
    params, surrogate, kl = _gaussian_problem()
    before = float(surrogate().detach())
    stats = trpo_step(params, lambda: (surrogate(), kl()), TrpoConfig(max_kl=max_kl))
    assert stats.accepted
    assert float(kl()) <= max_kl
    assert float(kl()) > 0.2 * max_kl  # the step uses the trust region, it is not a timid one
    assert float(surrogate()) > before
    assert params[0][0] > 0  # moved towards the favoured side


def test_trpo_step_rejects_and_restores_when_nothing_improves():
    params, surrogate, kl = _gaussian_problem()
    start = [p.detach().clone() for p in params]

    # Its gradient at the start points up, but every step the line search tries makes it worse.
    def bowl():
        return params[0].sum() - 1e9 * (params[0] ** 2).sum()

    stats = trpo_step(params, lambda: (bowl(), kl()), TrpoConfig())
    assert not stats.accepted
    assert all(torch.equal(p, s) for p, s in zip(params, start))


def test_ppo_loss_clips_the_ratio():
    old = torch.zeros(2)
    advantages = torch.tensor([1.0, -1.0])
    # ratio e^1 ~ 2.7 for both: the positive advantage is clipped at 1.2, the negative one is not
    loss = ppo_loss(torch.ones(2), old, advantages, clip=0.2)
    assert float(loss) == pytest.approx(-(1.2 * 1.0 + np.e * -1.0) / 2)


def test_reward_terms_are_what_the_config_says():
    critic = torch.tensor([1.0, -2.0, 0.5])
    logits = torch.tensor([[0.0, 0.0], [2.0, 0.0], [0.0, 3.0]])
    latent = torch.tensor([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    log_q = log_posterior(logits, latent)
    assert log_q.tolist() == pytest.approx(
        [np.log(0.5), 2.0 - np.log(np.exp(2.0) + 1.0), 3.0 - np.log(np.exp(3.0) + 1.0)], abs=1e-6
    )
    failed = torch.tensor([False, False, True])
    config = RewardConfig(survival_bonus=2.0, critic_weight=0.1, posterior_weight=0.5, failure_penalty=-200.0)
    terms = adversarial_reward(critic, log_q, failed, config)
    expected = 2.0 + 0.1 * critic + 0.5 * log_q + torch.tensor([0.0, 0.0, -200.0])
    assert torch.allclose(terms.total, expected)
    assert terms.penalty.tolist() == [0.0, 0.0, -200.0]
    # GAIL: no information term at all
    gail = adversarial_reward(critic, None, failed, RewardConfig(survival_bonus=1.2, critic_weight=0.2))
    assert torch.allclose(gail.total, 1.2 + 0.2 * critic + torch.tensor([0.0, 0.0, -200.0]))


def test_progress_term_pays_per_metre_raced_and_needs_the_metres():
    """The reward for fast driving (InfoGAIL's Table 2): progress_weight x the metres of each step, the
    metres read from the env's reward without its failure penalty."""
    path = Path(observations={}, actions=np.zeros((3, 3)), latents=None, env_rewards=np.array([2.0, 1.5, 0.5 - 200.0]),
                terminated=True, final_observation={}, seed=0)  # fmt: skip
    assert path.metres.tolist() == [2.0, 1.5, 0.5]
    critic, failed = torch.zeros(3), torch.as_tensor(path.failed)
    config = RewardConfig(survival_bonus=0.0, critic_weight=0.0, progress_weight=0.5)
    terms = adversarial_reward(critic, None, failed, config, torch.as_tensor(path.metres))
    assert terms.progress.tolist() == [1.0, 0.75, 0.25]
    assert terms.total.tolist() == [1.0, 0.75, 0.25 - 200.0]
    with pytest.raises(ValueError, match="metres"):
        adversarial_reward(critic, None, failed, config)
    assert adversarial_reward(critic, None, failed, RewardConfig()).progress.tolist() == [0.0, 0.0, 0.0]


def _path(length: int, seed: int, terminated: bool) -> Path:
    observations = {"observation.state": np.full((length, 10), seed, dtype=np.float32)}
    return Path(
        observations,
        np.zeros((length, 3), np.float32),
        None,
        np.ones(length),
        terminated,
        {"observation.state": np.zeros(10, np.float32)},
        seed,
    )


def test_path_buffer_keeps_the_most_recent_paths():
    buffer = PathBuffer(capacity=3)
    buffer.add([_path(4, seed, terminated=seed == 2) for seed in range(5)])
    assert [p.seed for p in buffer.paths] == [2, 3, 4]
    assert buffer.paths[0].failed.tolist() == [False, False, False, True]
    sampled = buffer.sample_paths(2, np.random.default_rng(0))
    assert len({p.seed for p in sampled}) == 2
    observations, actions, latents = stack_paths(sampled)
    assert observations["observation.state"].shape == (8, 10) and actions.shape == (8, 3) and latents is None
    with pytest.raises(ValueError, match="critic_observations"):
        stack_paths(sampled, for_critic=True)
    for path in sampled:
        path.critic_observations = {"observation.state": path.observations["observation.state"][:, :2]}
    assert stack_paths(sampled, for_critic=True)[0]["observation.state"].shape == (8, 2)
    with pytest.raises(ValueError, match="capacity"):
        PathBuffer(0)


def test_rollout_seeds_repeat_each_seed_and_stay_in_the_training_seeds():
    last = TRAIN_SEEDS.stop - 1
    stream = rollout_seeds(last - 1, repeat=2)
    assert [next(stream) for _ in range(6)] == [last - 1, last - 1, last, last, 0, 0]
    assert next_training_seed(last) == TRAIN_SEEDS.start  # what a checkpoint records after the last seed
    with pytest.raises(ValueError, match="outside TRAIN_SEEDS"):
        next(rollout_seeds(TRAIN_SEEDS.stop))


def test_rollouts_skip_the_seeds_held_back_for_checkpoint_selection():
    select = SelectionConfig(every=5, episodes=3, first_seed=10)
    stream = rollout_seeds(9, repeat=1, reserved=select.reserved_seeds())
    assert [next(stream) for _ in range(3)] == [9, 13, 14]
    assert SelectionConfig(every=0, first_seed=10).reserved_seeds() == range(0)  # selection off: nothing held back
    assert [select.due(i, last=False) for i in range(1, 11)] == [i in (1, 5, 10) for i in range(1, 11)]
    assert select.due(7, last=True) and not SelectionConfig().due(1, last=True)
    with pytest.raises(ValueError, match="leave TRAIN_SEEDS"):
        SelectionConfig(every=1, episodes=5, first_seed=TRAIN_SEEDS.stop - 2).validate()
    with pytest.raises(ValueError, match="select.every"):
        SelectionConfig(every=-1).validate()


def test_selection_drives_each_held_back_seed_per_code_without_noise_and_scores_the_whole_task():
    specs = selection_specs(SelectionConfig(every=1, episodes=2, first_seed=50), codes=[0, 1])
    assert [(s.seed, s.code, s.noise_scale) for s in specs] == [(50, 0, 0.0), (51, 0, 0.0), (50, 1, 0.0), (51, 1, 0.0)]

    def path(code, behaviour, success, dist):
        p = _path(2, 0, terminated=False)
        p.code, p.behaviour, p.is_success_own_sides, p.dist_raced = code, behaviour, success, dist
        return p

    # every episode done, but both codes show the same behaviour: half the score
    same = selection_score([path(0, 0, True, 10.0), path(1, 0, True, 10.0)], k=2)
    assert same["select_success"] == 1.0 and same["select_code_acc"] == 0.5 and same["select_score"] == 0.5
    # codes apart, but code 1 never does the task: the worst code's success, as the per-code targets read
    apart = selection_score([path(0, 1, True, 8.0), path(1, 0, False, 8.0), path(1, 0, True, 8.0)], k=2)
    assert apart["select_success"] == 0.5 and apart["select_score"] == 0.5 and apart["select_dist"] == 8.0
    assert is_better(same, None) and not is_better(apart, same) and is_better(same, apart)  # ties: the longer drive
    uncoded = selection_score([path(-1, -1, True, 5.0), path(-1, -1, False, 5.0)], k=4)
    assert (
        uncoded["select_score"] == 0.5 and uncoded["select_code_acc"] == 1.0 and "select_dist_vs_experts" not in uncoded
    )
    # traffic: the judge names no behaviour (-1 throughout), so the codes' map is not weighed (it would read 0)
    traffic = [path(0, -1, True, 9.0), path(1, -1, True, 9.0), path(1, -1, False, 9.0)]
    assert selection_score(traffic, k=2)["select_score"] == 0.0
    unweighed = selection_score(traffic, k=2, behaviours=False)
    assert unweighed["select_score"] == 0.5 and unweighed["select_code_acc"] == 1.0


def test_path_metrics_leave_code_to_behaviour_out_where_the_judge_names_no_behaviour():
    paths = []
    for code in (0, 1):
        p = _path(3, code, terminated=False)
        p.code, p.behaviour, p.is_success, p.dist_raced = code, -1, True, 10.0 + code
        paths.append(p)
    zeros = torch.zeros(3)
    scored = [{"terms": adversarial_reward(zeros, None, zeros.bool(), RewardConfig())} for _ in paths]
    traffic = path_metrics(paths, scored, 0.95, k=2, behaviours=False)
    assert traffic["dist_code1"] == 11.0 and traffic["success_code0"] == 1.0
    assert not [key for key in traffic if "behaviour" in key]
    assert path_metrics(paths, scored, 0.95, k=2)["code_behaviour_acc"] == 0.0  # what traffic used to log


def test_selection_versus_the_experts_weighs_a_slow_drive_down_and_caps_a_fast_one_at_one():
    def path(code, dist):
        p = _path(2, 0, terminated=False)
        p.code, p.behaviour, p.is_success_own_sides, p.dist_raced = code, code, True, dist
        return p

    slow = selection_score([path(0, 60.0), path(1, 60.0)], k=2, experts_dist=80.0)
    assert slow["select_dist_vs_experts"] == 0.75 and slow["select_score"] == 0.75
    fast = selection_score([path(0, 90.0), path(1, 90.0)], k=2, experts_dist=80.0)
    assert fast["select_dist_vs_experts"] == 1.125 and fast["select_score"] == 1.0
    assert is_better(fast, slow) and not is_better(slow, fast)


def test_the_experts_distance_on_the_held_back_seeds_covers_both_stated_tasks_of_the_family():
    select = SelectionConfig(every=1, episodes=2, first_seed=9000)
    both = experts_distance("turn", select, max_frames=20, fps=10, backend="embedded")
    driven = [expert_results(task, [9000, 9001], 20) for task in ("turn_inside", "turn_outside")]
    assert both > 0.0 and both == pytest.approx(np.mean([e.dist_raced for runs in driven for e in runs]))
