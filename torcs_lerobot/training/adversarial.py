"""The online loop of GAIL, InfoGAIL and causal InfoGAIL, top to bottom (one iteration per pass).

    rollouts (vector envs, a code per episode)  -> replay buffer of recent paths
    critic   (WGAN: expert vs replay batches)   -> posterior Q(c | s, a) on the replay's codes
    reward   (critic + log Q + augmentation)    -> baseline fit and GAE
    policy   (TRPO, or PPO)                     -> metrics, checkpoint

InfoGAIL: Li, Song, Ermon 2017; causal InfoGAIL follows Directed-InfoGAIL (Sharma et al. 2019):
the code c_t of each step is chosen online by the encoder Q(c_t | s_t, a_t, c_{t-1}) on the policy's
own states (`choose_latent`), after a VAE pre-training of encoder and decoder on the mixed runs.
"""

from __future__ import annotations

import itertools
import logging
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
from torch.distributions import Independent, Normal, kl_divergence
from tqdm import tqdm

from torcs_lerobot.tasks import shows_behaviour
from torcs_lerobot.training.assignment import best_assignment_accuracy
from torcs_lerobot.training.bc_init import (
    demo_imitation_batch,
    demo_posterior_loss,
    initialise_from_demonstrations,
    previous_demo_latents,
)
from torcs_lerobot.training.buffer import Path as RolloutPath
from torcs_lerobot.training.buffer import PathBuffer, downsampled_for_critic, stack_paths, take
from torcs_lerobot.training.checkpoint import (
    last_checkpoint,
    load_loop_state,
    save_checkpoint,
    update_best_checkpoint,
)
from torcs_lerobot.training.config import TorcsTrainConfig
from torcs_lerobot.training.expert import load_expert_data
from torcs_lerobot.training.factory import Batcher, build_policy
from torcs_lerobot.training.fisher import gaussian_fisher_product, mean_jacobians
from torcs_lerobot.training.gae import compute_gae, discounted_sum
from torcs_lerobot.training.metrics import MetricsLog, PhaseTimes, log_episodes
from torcs_lerobot.training.mirror import with_mirrored
from torcs_lerobot.training.optim import step
from torcs_lerobot.training.ppo import ppo_loss
from torcs_lerobot.training.ray_rollouts import RayRollouts
from torcs_lerobot.training.reward import adversarial_reward, log_posterior
from torcs_lerobot.training.rollout import (
    LocalRollouts,
    episode_specs,
    make_actor,
    make_vector_env,
    next_training_seed,
    rollout_seeds,
)
from torcs_lerobot.training.selection import experts_distance, is_better, selection_score, selection_specs
from torcs_lerobot.training.trpo import kl_hessian_product, trpo_step

log = logging.getLogger(__name__)
CHUNK = 256  # steps per forward pass when scoring whole paths
# The Fisher from explicit Jacobians of the mean when dense ones would hold at most this many floats
# (1 GiB; fisher.py stores less); a bigger actor (e.g. trunk_channels=256 on a GPU) uses the double backward.
JACOBIAN_MAX_FLOATS = 2**28


def train_adversarial(cfg: TorcsTrainConfig) -> Path:
    out = Path(cfg.output_dir)
    loop, pcfg = cfg.loop, cfg.policy
    t_start = time.monotonic()
    rng = np.random.default_rng(cfg.seed)
    torch.manual_seed(cfg.seed)

    # -- Demonstrations, policy, optimisers ---------------------------------------------------------
    expert = load_expert_data(cfg.dataset.root, cfg.dataset.video_backend)
    if cfg.dataset.mirror:
        expert = with_mirrored(expert)
        log.info("demonstrations: %d frames with their mirror images (--dataset.mirror)", len(expert))
    resume_from = last_checkpoint(out) if cfg.resume else None
    policy, preprocessor, postprocessor = build_policy(pcfg, expert.meta, expert.stats, resume_from)
    device = next(policy.parameters()).device
    batch_of = Batcher(preprocessor, device)
    # Critic and posterior read the camera downsampled (CriticTrunk): each frame is downsampled once,
    # the demonstrations' here, the rollouts' as they arrive (buffer.downsampled_for_critic).
    small = tuple(pcfg.critic_image_size)
    critic_expert = replace(expert, observations=downsampled_for_critic(expert.observations, small))
    k = pcfg.latent_dim
    causal = pcfg.type == "causal_infogail"
    optimizers = {
        # WGAN: RMSprop with weight clipping (Arjovsky et al. 2017), Adam with a gradient penalty.
        "critic": torch.optim.Adam(policy.critic_parameters(), lr=pcfg.critic_lr, betas=(0.5, 0.9))
        if pcfg.gradient_penalty > 0
        else torch.optim.RMSprop(policy.critic_parameters(), lr=pcfg.critic_lr),
        "value": torch.optim.Adam(policy.value_parameters(), lr=pcfg.value_lr),
    }
    if k:
        optimizers["posterior"] = torch.optim.Adam(policy.posterior_parameters(), lr=pcfg.posterior_lr)
    if loop.update == "ppo":
        optimizers["actor"] = torch.optim.Adam(policy.actor_parameters(), lr=loop.ppo_lr)

    first_seed = cfg.env.first_seed if cfg.env.first_seed is not None else max(expert.seeds, default=-1) + 1
    state = {"iteration": 0, "next_seed": first_seed, "episodes": 0, "demo_codes": None, "best": None}
    times = PhaseTimes()
    if resume_from is not None:
        state = load_loop_state(resume_from, optimizers)
        log.info("resumed from %s at iteration %d", resume_from, state["iteration"])
    elif causal and loop.bc.codes == "vae":  # Directed-InfoGAIL's VAE pre-training initialises the decoder
        with times("bc_init"):
            pretrain_vae(policy, expert, batch_of, loop, rng)
    else:
        with times("bc_init"):
            codes_found = initialise_from_demonstrations(policy, expert, batch_of, loop.bc, k, rng, causal)
        state["demo_codes"] = None if codes_found is None else codes_found.tolist()
    # The demonstrations' inferred codes (bc_init.py) keep anchoring Q during the loop.
    demo_codes = np.asarray(state.get("demo_codes") or [], dtype=np.int64)
    anchor = k > 0 and loop.posterior_demo_weight > 0 and len(demo_codes) == len(expert)
    demo_previous = previous_demo_latents(demo_codes, expert.episode_index, k) if anchor and causal else None

    # -- Envs and the streams of seeds and codes ----------------------------------------------------
    rollouts = make_rollouts(cfg, policy, preprocessor, postprocessor, batch_of, causal)
    codes = code_stream(loop.codes, k, state["episodes"], rng) if k and not causal else None
    # Alternated codes drive each seed once per code: with one code per seed, a scenario that changes
    # with the seed's parity (turn: left- and right-hand corners) would always meet the same code.
    paired = codes is not None and loop.codes == "alternate"
    seeds = rollout_seeds(state["next_seed"], repeat=k if paired else 1, reserved=loop.select.reserved_seeds())
    select_codes = list(range(k)) if k and not causal else [-1]
    behaviours = shows_behaviour(cfg.env.task)  # whether code -> behaviour is measured (traffic: no)
    select_versus = None  # the experts' distance on the held-back seeds, when the score weighs it
    if loop.select.every and loop.select.versus_experts:
        select_versus = experts_distance(cfg.env.task, loop.select, cfg.env.max_frames, cfg.env.fps, cfg.env.backend)
    buffer = PathBuffer(loop.buffer_size)
    metrics = MetricsLog(out)
    expert_probe = rng.choice(len(expert), size=min(512, len(expert)), replace=False)

    bar = tqdm(range(state["iteration"], loop.iterations), desc=f"{pcfg.type} {cfg.env.task}", unit="it",
               initial=state["iteration"], total=loop.iterations)  # fmt: skip
    t_last = time.monotonic() - t_start  # when the last iteration ended
    select_seconds = 0.0  # how long the last selection drive took
    for iteration in bar:
        # 1. Rollouts: each episode on the next training seed, with the next code.
        policy.eval()
        n_paths = loop.first_paths if iteration == 0 else loop.paths_per_iteration
        with times("rollouts"):
            paths = rollouts.collect(episode_specs(n_paths, seeds, codes, cfg.seed, state["episodes"]))
            for path in paths:
                path.critic_observations = downsampled_for_critic(path.observations, small)
        state["episodes"] += len(paths)
        state["next_seed"] = next_training_seed(max(path.seed for path in paths))
        buffer.add(paths)
        log_episodes(out, iteration + 1, paths)
        policy.train()

        # 2. Critic: expert pairs against pairs from the replay buffer's recent paths.
        replay = buffer.sample_paths(loop.buffer_sample, rng)
        replay_obs, replay_actions, replay_latents = stack_paths(replay, for_critic=True)
        critic_info = {}
        with times("critic"):
            for _ in range(loop.critic_steps_first if iteration == 0 else loop.critic_steps):
                rows = rng.integers(0, len(replay_actions), size=loop.critic_batch)
                expert_obs, expert_actions = critic_expert.sample(loop.critic_batch, rng)
                loss, critic_info = policy.critic_loss(
                    batch_of(expert_obs, expert_actions), batch_of(take(replay_obs, rows), replay_actions[rows])
                )
                step(optimizers["critic"], loss)
                policy.clip_critic_weights()

        # 3. Posterior: Q learns which code produced each replayed (s, a) and, anchored, which code
        #    the BC initialisation inferred for each demonstration frame (what each code means).
        posterior_loss = float("nan")
        with times("posterior"):
            if k:
                prev = previous_latents_of(replay) if causal else None  # c_{t-1}, row for row with replay_*
                for _ in range(loop.posterior_steps):
                    rows = rng.integers(0, len(replay_actions), size=loop.posterior_batch)
                    batch = batch_of(take(replay_obs, rows), replay_actions[rows])
                    latent = torch.as_tensor(replay_latents[rows], device=device)
                    prev_latent = None if prev is None else torch.as_tensor(prev[rows], device=device)
                    loss = policy.posterior_loss(batch, batch["action"], latent, prev_latent)
                    loss = loop.posterior_rollout_weight * loss
                    if anchor:
                        rows = rng.integers(0, len(expert), size=loop.posterior_batch)
                        loss = loss + loop.posterior_demo_weight * demo_posterior_loss(
                            policy, critic_expert, batch_of, demo_codes, demo_previous, k, rows
                        )
                    step(optimizers["posterior"], loss)
                    posterior_loss = float(loss.detach())

        # 4. Reward, baseline, advantages of the new paths.
        with times("reward"), torch.no_grad():
            scored = [score_path(policy, batch_of, path, loop, k, causal) for path in paths]
        observations, actions, latents = stack_paths(paths)
        advantages = torch.cat([s["advantages"] for s in scored])
        returns = torch.cat([s["returns"] for s in scored])
        advantages = advantages / (advantages.std() + 1e-8)  # the official code divides by the std
        batch = batch_of(observations, actions)
        latent = None if latents is None else torch.as_tensor(latents, device=device)
        with times("value"):
            value_loss = fit_value(policy, optimizers["value"], batch, latent, returns, loop, rng)

        # 5. Policy: a TRPO step (or PPO epochs) on the surrogate plus the entropy bonus, minus the BC
        #    error on demonstration frames when --loop.bc_weight > 0.
        with times("policy"):
            imitation = None  # drawn only when used, so that runs without it keep their random stream
            if loop.bc_weight:
                rows = rng.integers(0, len(expert), size=loop.bc_batch)
                imitation = demo_imitation_batch(policy, expert, batch_of, demo_codes, k, rows)
            update_info = update_policy(policy, optimizers.get("actor"), batch, latent, advantages, loop, rng,
                                        imitation)  # fmt: skip

        # 6. Metrics, progress bar, checkpoint.
        row = {"iteration": iteration + 1, "minutes": (time.monotonic() - t_start) / 60, "episodes": state["episodes"],
               "env_steps": int(sum(map(len, paths))), **path_metrics(paths, scored, loop.gamma, k, behaviours),
               **critic_info, "posterior_loss": posterior_loss, "value_loss": value_loss, **update_info,
               **rollouts.wire}  # fmt: skip
        if k and not causal:
            with times("metrics"):
                row["posterior_acc_demos"] = demo_posterior_accuracy(policy, batch_of, critic_expert, expert_probe, k)
        state["iteration"] = iteration + 1
        # Stop when another iteration as long as this one, and a last selection drive, would overrun the budget.
        elapsed = time.monotonic() - t_start
        needed = 2 * elapsed - t_last + select_seconds
        out_of_time = cfg.time_limit_min is not None and needed > 60 * cfg.time_limit_min
        last = state["iteration"] == loop.iterations or out_of_time
        # 7. Checkpoint selection: the policy's mean on the held-back training seeds (training/selection.py).
        selected = loop.select.due(state["iteration"], last)
        if selected:
            policy.eval()
            with times("select"):
                driven = rollouts.collect(selection_specs(loop.select, select_codes))
                row |= selection_score(driven, k, select_versus, behaviours)
            select_seconds = times.seconds["select"]
            row["select_best"] = is_better(row, state.get("best"))
            if row["select_best"]:
                state["best"] = {key: row[key] for key in ("iteration", "select_score", "select_dist")}
        t_last = time.monotonic() - t_start  # the next iteration is timed from here, without this drive
        metrics.write(row | times.row())
        code_acc = {"code_acc": f"{row['code_behaviour_acc']:.2f}"} if "code_behaviour_acc" in row else {}
        bar.set_postfix(success=f"{row['success_rate']:.2f}", dist=f"{row['dist_mean']:.0f}",
                        ret=f"{row['return_discounted']:.1f}", **code_acc,
                        w=f"{row.get('wasserstein', 0):.3f}")  # fmt: skip
        if state["iteration"] % cfg.save_freq == 0 or last or selected:
            checkpoint_dir = save_checkpoint(out, state["iteration"], loop.iterations, cfg, policy, preprocessor,
                                             postprocessor, optimizers, state)  # fmt: skip
            if selected and row["select_best"]:
                update_best_checkpoint(checkpoint_dir)
        if out_of_time:
            log.info("time limit of %.1f min reached after iteration %d", cfg.time_limit_min, state["iteration"])
            break
    rollouts.close()
    return out


# -- the pieces the loop calls -----------------------------------------------------------------------
def make_rollouts(cfg: TorcsTrainConfig, policy, preprocessor, postprocessor, batch_of: Batcher, causal: bool):
    """Where the episodes are driven: a local vector env, or Ray actors (`--env.vectorization=ray`)."""
    env = cfg.env
    kwargs = dict(task=env.task, backend=env.backend, fps=env.fps, max_frames=env.max_frames, image_size=env.image_size)
    if env.vectorization == "ray":
        return RayRollouts(policy, preprocessor, postprocessor, kwargs, env.num_envs, causal, address=env.ray_address,
                           workers=env.ray_workers, cpus_per_worker=env.ray_cpus_per_worker,
                           task_timeout_s=env.ray_timeout_s)  # fmt: skip
    envs = make_vector_env(num_envs=env.num_envs, vectorization=env.vectorization, **kwargs)
    return LocalRollouts(envs, make_actor(policy, batch_of, causal), policy.config.latent_dim)


def code_stream(mode: str, k: int, start: int, rng: np.random.Generator):
    """Codes per episode: alternated 0, 1, 0, 1 ... (the official code) or drawn uniformly."""
    if mode == "alternate":
        return itertools.islice(itertools.cycle(range(k)), start % k, None)
    return (int(rng.integers(k)) for _ in itertools.count())


def previous_latents_of(paths) -> np.ndarray | None:
    """c_{t-1} of every step of `paths` (zeros at each path's start), in stack_paths order."""
    return np.concatenate([np.concatenate([np.zeros_like(p.latents[:1]), p.latents[:-1]]) for p in paths])


def score_path(policy, batch_of: Batcher, path: RolloutPath, loop, k: int, causal: bool) -> dict:
    """Reward terms, values, advantages and returns of one path (critic and posterior on its
    `critic_observations`, the baseline on its full observations)."""
    scores, log_q, values = [], [], []
    prev = previous_latents_of([path]) if causal else None
    for start in range(0, len(path), CHUNK):
        rows = np.arange(len(path))[start : start + CHUNK]
        batch = batch_of(take(path.observations, rows))
        small = batch_of(take(path.critic_observations, rows), path.actions[rows])
        latent = None if path.latents is None else torch.as_tensor(path.latents[rows], device=batch_of.device)
        scores.append(policy.critic_score(small, small["action"]))
        values.append(policy.value(batch, latent))
        if k and loop.reward.posterior_weight:
            prev_latent = None if prev is None else torch.as_tensor(prev[rows], device=batch_of.device)
            log_q.append(log_posterior(policy.posterior_logits(small, small["action"], prev_latent), latent))
    failed = torch.as_tensor(path.failed, device=batch_of.device)
    metres = torch.as_tensor(path.metres, device=batch_of.device)
    terms = adversarial_reward(torch.cat(scores), torch.cat(log_q) if log_q else None, failed, loop.reward, metres)
    values = torch.cat(values)
    last_value = 0.0
    if not path.terminated:  # cut by the frame limit: bootstrap from the baseline
        final = batch_of({key: value[None] for key, value in path.final_observation.items()})
        last_latent = None if path.latents is None else torch.as_tensor(path.latents[-1:], device=batch_of.device)
        last_value = float(policy.value(final, last_latent))
    advantages, returns = compute_gae(terms.total, values, last_value, loop.gamma, loop.lam)
    return {"terms": terms, "advantages": advantages, "returns": returns}


def fit_value(policy, optimizer, batch, latent, returns, loop, rng) -> float:
    """Regress the baseline on the GAE returns with minibatches."""
    n, loss = len(returns), torch.tensor(float("nan"))
    for _ in range(loop.value_steps):
        rows = torch.as_tensor(rng.integers(0, n, size=min(loop.value_batch, n)))
        sub = {key: value[rows] for key, value in batch.items() if torch.is_tensor(value)}
        loss = torch.nn.functional.mse_loss(policy.value(sub, None if latent is None else latent[rows]), returns[rows])
        step(optimizer, loss)
    return float(loss.detach())


def update_policy(policy, optimizer, batch, latent, advantages, loop, rng, imitation=None) -> dict:
    """TRPO (the official code's update) or PPO on the surrogate E[ratio * A] + entropy_coef * H, minus
    bc_weight x the BC error on `imitation` (a demonstration batch and its codes) when given."""
    action = batch["action"]
    # TRPO's first objective is evaluated at the old parameters: its forward pass also gives the old policy.
    first = policy.action_distribution(batch, latent) if loop.update == "trpo" else None
    with torch.no_grad():
        old = detached(first) if first is not None else policy.action_distribution(batch, latent)
        old_log_prob = old.log_prob(action)

    def bc_penalty() -> torch.Tensor:
        return loop.bc_weight * policy.imitation_error(*imitation).mean() if imitation is not None else 0.0

    info = {}
    if imitation is not None:
        with torch.no_grad():
            info["bc_error_demos"] = float(policy.imitation_error(*imitation).mean())
    if loop.update == "ppo":
        info |= ppo_update(policy, optimizer, batch, latent, action, old_log_prob, advantages, loop, rng, bc_penalty)
        with torch.no_grad():
            return info | {"kl": float(kl_divergence(old, policy.action_distribution(batch, latent)).mean())}

    def objective() -> tuple[torch.Tensor, torch.Tensor]:
        """(surrogate, mean KL to the old policy) from one forward pass of the actor."""
        nonlocal first
        current = first if first is not None else policy.action_distribution(batch, latent)
        first = None
        ratio = torch.exp(current.log_prob(action) - old_log_prob)
        surrogate = (ratio * advantages).mean() + loop.entropy_coef * current.entropy().mean() - bc_penalty()
        return surrogate, kl_divergence(old, current).mean()

    # The Fisher-vector products run on a subsample of the steps (the line search checks them all),
    # from the mean's Jacobians on them where those fit in JACOBIAN_MAX_FLOATS (exact, and cheaper: fisher.py).
    size = max(1, int(loop.fisher_fraction * len(action)))
    rows = torch.as_tensor(rng.choice(len(action), size=size, replace=False))
    fisher_batch = {key: value[rows] for key, value in batch.items() if torch.is_tensor(value)}
    fisher_latent = None if latent is None else latent[rows]
    parameters = policy.actor_parameters()
    if size * action.shape[1] * sum(p.numel() for p in parameters) <= JACOBIAN_MAX_FLOATS:
        fisher = gaussian_fisher_product(mean_jacobians(policy, fisher_batch, fisher_latent), policy.log_std)
    else:
        with torch.no_grad():
            fisher_old = policy.action_distribution(fisher_batch, fisher_latent)
        fisher_kl = kl_divergence(fisher_old, policy.action_distribution(fisher_batch, fisher_latent)).mean()
        fisher = kl_hessian_product(fisher_kl, parameters)

    update = trpo_step(parameters, objective, loop.trpo, fisher)
    return info | {"trpo_accepted": update.accepted, "trpo_step": update.step_fraction, "kl": update.kl}


def detached(distribution: Independent) -> Independent:
    """The same Normal policy, cut from the graph (the old policy of an update)."""
    base = distribution.base_dist
    return Independent(Normal(base.loc.detach(), base.scale.detach()), distribution.reinterpreted_batch_ndims)


def ppo_update(policy, optimizer, batch, latent, action, old_log_prob, advantages, loop, rng, bc_penalty) -> dict:
    """PPO epochs over shuffled minibatches of this iteration's steps."""
    n, loss = len(action), torch.tensor(float("nan"))
    for _ in range(loop.ppo_epochs):
        for rows in torch.as_tensor(rng.permutation(n)).split(loop.ppo_batch):
            sub = {key: value[rows] for key, value in batch.items() if torch.is_tensor(value)}
            sub_latent = None if latent is None else latent[rows]
            log_prob = policy.log_prob(sub, sub_latent, action[rows])
            loss = ppo_loss(log_prob, old_log_prob[rows], advantages[rows], loop.ppo_clip)
            loss = loss - loop.entropy_coef * policy.entropy(sub, sub_latent).mean() + bc_penalty()
            step(optimizer, loss)
    return {"ppo_loss": float(loss.detach())}


def path_metrics(paths, scored, gamma: float, k: int, behaviours: bool = True) -> dict:
    """Success (the judge's, on the whole task), distance, returns, failure rates, and per code:
    success, distance and, where the task shows one (`behaviours`), the behaviour shown."""
    dist = np.array([p.dist_raced for p in paths])
    row = {
        "success_rate": float(np.mean([p.is_success for p in paths])),
        "success_own_sides_rate": float(np.mean([p.is_success_own_sides for p in paths])),
        "dist_mean": float(dist.mean()), "dist_std": float(dist.std()),
        "length_mean": float(np.mean([len(p) for p in paths])),
        "return_discounted": float(np.mean([discounted_sum(s["terms"].total, gamma) for s in scored])),
        "env_return": float(np.mean([p.env_rewards.sum() for p in paths])),
        "failure_rate": float(np.mean([p.terminated for p in paths])),
        "critic_term": float(np.mean([s["terms"].critic.mean() for s in scored])),
        "posterior_term": float(np.mean([s["terms"].posterior.mean() for s in scored])),
        "progress_term": float(np.mean([s["terms"].progress.mean() for s in scored])),
    }  # fmt: skip
    coded = [p for p in paths if p.code >= 0]
    for code in range(k if coded else 0):
        mine = [p for p in coded if p.code == code]
        row[f"dist_code{code}"] = float(np.mean([p.dist_raced for p in mine])) if mine else float("nan")
        row[f"success_code{code}"] = float(np.mean([p.is_success for p in mine])) if mine else float("nan")
        for behaviour in range(k if behaviours else 0):
            shown = [p.behaviour == behaviour for p in mine]
            row[f"code{code}_behaviour{behaviour}"] = float(np.mean(shown)) if mine else float("nan")
    if coded and behaviours:
        row["code_behaviour_acc"] = best_assignment_accuracy([p.code for p in coded], [p.behaviour for p in coded], k)
    return row


@torch.no_grad()
def demo_posterior_accuracy(policy, batch_of: Batcher, expert, rows: np.ndarray, k: int) -> float:
    """Q's accuracy on the training demonstrations' hidden labels (a learning curve only; the
    reported figure is torcs-eval's, on expert pairs recorded on evaluation seeds)."""
    batch = batch_of(take(expert.observations, rows), expert.actions[rows])
    predicted = policy.posterior_logits(batch, batch["action"]).argmax(-1).cpu().numpy()
    return best_assignment_accuracy(predicted, expert.labels[rows], k)


def pretrain_vae(policy, expert, batch_of: Batcher, loop, rng) -> None:
    """causal_infogail: VAE pre-training of encoder and decoder (`policy.vae_loss`) on windows of
    consecutive demonstration frames, the Gumbel-softmax temperature annealed by the policy."""
    optimizer = torch.optim.Adam(policy.vae_parameters(), lr=loop.vae_lr)
    length = loop.vae_window
    # t such that frames t .. t+length-1 lie in one episode (frames are stored episode by episode).
    starts = np.flatnonzero(expert.episode_index[: len(expert) - length + 1] == expert.episode_index[length - 1 :])
    if len(starts) == 0:
        raise ValueError(f"--loop.vae_window={length} is longer than every demonstration episode")
    for i in tqdm(range(loop.vae_steps), desc="VAE pre-training", leave=False):
        rows = (rng.choice(starts, size=loop.vae_batch)[:, None] + np.arange(length)).reshape(-1)
        flat = batch_of(take(expert.observations, rows), expert.actions[rows])
        sequence = {key: v.reshape(loop.vae_batch, length, *v.shape[1:])
                    for key, v in flat.items() if torch.is_tensor(v)}  # fmt: skip
        loss, _ = policy.vae_loss(sequence, policy.gumbel_temperature(i))
        step(optimizer, loss)
