"""BC initialisation of the adversarial policies: from a torcs_bc checkpoint, or on the spot.

On the spot a latent policy either takes random codes (the official InfoGAIL code) or codes
inferred per demonstration (`--loop.bc.codes=inferred`, labels unseen). Behaviour cloning with
random codes learns the mean of the demonstrated modes: on pass_left + pass_right demonstrations
that mean drives straight into the car ahead, and the adversarial loop then has to find both
modes from a policy that crashes on every rollout. Inferred, the code of each demonstration is a
hidden variable fitted by hard EM, the way a mixture of experts is:

    assign each demonstration episode a code (balanced k-means on its action sequences, as
            recorded or, with `--loop.bc.kmeans=mirrored`, each mirrored to turn left overall)
    repeat: M-step  BC steps on (s, a) with the code of the frame's episode
            E-step  give each episode the code under which the policy explains its actions best,
                    every code used equally often (InfoGAIL's uniform prior p(c))

then the posterior Q(c | s, a) is fitted to the same codes, so that the information term of the
reward means something from the first iteration; the adversarial loop keeps fitting Q to them
(`--loop.posterior_demo_weight`).

Why a mirrored start: a pass to the left is the mirror image of one to the right, so the recorded
action sequences split the sides; but the inside lane of a left-hand corner is reached by the same
steering as the outside lane of a right-hand one, so for corners they split by corner direction,
which the observation already tells, and the code stays unused. Mirroring each episode to turn left
overall removes the corner direction and leaves the lane. Which symmetry the codes have is the
user's prior; the likelihood cannot choose: on 80 turn demonstrations, EM from either start ends
with the same summed action error (4.188 as recorded, 4.175 mirrored).

Where a mode is chosen in an episode's first frames (turn: the lane), the later frames show it in the
action history and BC learns to follow that instead of the code; `--loop.bc.first_frames` gives
those first frames a fixed share of every batch (bc_batch_rows).

This is the clustering step that Directed-InfoGAIL (Sharma et al. 2019) does with its VAE
pre-training, with InfoGAIL's one code per episode. For the causal model, whose code changes within
an episode, the codes of the frames come from a segmental k-means instead (segments.py,
`fit_subtask_bc`), and the encoder Q(c_t | s_t, a_t, c_{t-1}) is fitted with the previous frame's
code. The datasets' `latent_label` is never read.
"""

from __future__ import annotations

import logging

import numpy as np
import torch
from lerobot_policy_torcs.common.actor import one_hot
from tqdm import tqdm

from torcs_lerobot.training.buffer import take
from torcs_lerobot.training.expert import ExpertData
from torcs_lerobot.training.factory import Batcher, load_matching_weights
from torcs_lerobot.training.optim import step
from torcs_lerobot.training.segments import STEER, balanced_assignment, balanced_kmeans, segment_codes, segment_features

log = logging.getLogger(__name__)
CHUNK = 256  # frames per forward pass in the E-step
MIN_GAIN = 0.02  # relative drop of the summed action error an E-step must bring to move any code


def initialise_from_demonstrations(
    policy, expert: ExpertData, batch_of: Batcher, bc, k: int, rng, causal: bool = False
) -> np.ndarray | None:
    """A torcs_bc checkpoint's matching weights, else `bc.steps` supervised steps: with random codes
    (policy.forward, the MSE of the official code) or, for a latent policy, inferred codes: one per
    episode by EM, or for the `causal` model one per frame by segmental k-means. Returns the (N,)
    inferred code of every demonstration frame, None when codes were not inferred."""
    if bc.checkpoint:
        copied = load_matching_weights(policy, bc.checkpoint)
        log.info("BC initialisation: %d tensors from %s", copied, bc.checkpoint)
        return None
    if bc.steps <= 0:
        return None
    if k and bc.codes == "inferred":
        return (fit_subtask_bc if causal else fit_latent_bc)(policy, expert, batch_of, bc, k, rng)
    optimizer = torch.optim.Adam(policy.actor_parameters(), lr=bc.lr)
    policy.train()
    for _ in tqdm(range(bc.steps), desc="BC initialisation", leave=False):
        observations, actions = expert.sample(bc.batch_size, rng)
        step(optimizer, policy.forward(batch_of(observations, actions))[0])
    return None


def kmeans_codes(
    expert: ExpertData, episodes: np.ndarray, k: int, rng: np.random.Generator, mirrored: bool = False
) -> np.ndarray:
    """(E,) balanced k-means of the episodes' action sequences (cut to the shortest, each action
    dimension scaled by its spread; `mirrored`: each episode's steering negated where it turns right
    overall): the starting point of EM. From random codes the M-step learns a policy that ignores
    the code, and EM never leaves that symmetric point."""
    sequences = [expert.actions[expert.episode_index == episode] for episode in episodes]
    length = min(map(len, sequences))
    spread = expert.actions.std(axis=0) + 1e-6
    features = np.stack([sequence[:length] / spread for sequence in sequences])
    if mirrored:
        features[..., STEER] *= np.where(features[..., STEER].sum(axis=1, keepdims=True) < 0, -1.0, 1.0)
    return balanced_kmeans(features.reshape(len(episodes), -1), k, rng)


@torch.no_grad()
def episode_costs(policy, expert: ExpertData, batch_of: Batcher, episodes: np.ndarray, k: int) -> np.ndarray:
    """(E, K) summed squared action error of every demonstration episode under every code."""
    frame_costs = np.zeros((len(expert), k))
    for start in range(0, len(expert), CHUNK):
        rows = np.arange(start, min(start + CHUNK, len(expert)))
        batch = batch_of(take(expert.observations, rows), expert.actions[rows])
        for code in range(k):
            latent = one_hot(torch.full((len(rows),), code, device=batch_of.device), k)
            frame_costs[rows, code] = policy.imitation_error(batch, latent).cpu().numpy()
    return np.stack([frame_costs[expert.episode_index == episode].sum(axis=0) for episode in episodes])


def fit_latent_bc(policy, expert: ExpertData, batch_of: Batcher, bc, k: int, rng: np.random.Generator) -> np.ndarray:
    """Hard-EM BC of `policy` over `bc.em_rounds` rounds of `bc.steps` in all, from the k-means start
    `bc.kmeans`, then `bc.posterior_steps` of the posterior on the inferred codes. Returns the (N,)
    inferred code of every demonstration frame."""
    episodes, frame_episode = np.unique(expert.episode_index, return_inverse=True)
    episode_code = kmeans_codes(expert, episodes, k, rng, mirrored=bc.kmeans == "mirrored")
    each = np.arange(len(episodes))
    optimizer = torch.optim.Adam(policy.actor_parameters(), lr=bc.lr)
    steps_per_round = max(1, bc.steps // bc.em_rounds)
    bar = tqdm(total=steps_per_round * bc.em_rounds, desc="BC initialisation (codes by EM)", leave=False)
    for em_round in range(bc.em_rounds):
        codes = episode_code[frame_episode]
        bc_loss = bc_steps(policy, optimizer, expert, batch_of, codes, steps_per_round, bc, k, rng, bar)
        policy.eval()
        costs = episode_costs(policy, expert, batch_of, episodes, k)
        new_code = balanced_assignment(costs)
        # Move only when the new codes explain the demonstrations clearly better: while the policy
        # still ignores its code the costs tie, and their noise would scramble the k-means start.
        better = costs[each, new_code].sum() < (1 - MIN_GAIN) * costs[each, episode_code].sum()
        changed = int((new_code != episode_code).sum()) if better else 0
        episode_code = new_code if better else episode_code
        bar.set_postfix(loss=f"{bc_loss:.4f}", moved=changed)
        log.info("BC EM round %d: loss %.4f, %d of %d episodes changed code", em_round + 1, bc_loss, changed,
                 len(episodes))  # fmt: skip
    bar.close()
    log.info("BC EM from the %s k-means start: summed action error %.4g", bc.kmeans,
             costs[each, episode_code].sum())  # fmt: skip
    frame_codes = episode_code[frame_episode]
    fit_posterior(policy, expert, batch_of, frame_codes, bc, k, rng)
    return frame_codes


def fit_subtask_bc(policy, expert: ExpertData, batch_of: Batcher, bc, k: int, rng: np.random.Generator) -> np.ndarray:
    """causal_infogail: a code per frame by segmental k-means (segments.py, `bc.segments` runs per
    demonstration), then `bc.steps` BC steps of the decoder (the actor) and `bc.posterior_steps` of
    the encoder Q(c_t | s_t, a_t, c_{t-1}) on those codes. Returns the (N,) code of every frame."""
    ordered = bc.segment_order == "fixed"
    frame_codes = segment_codes(segment_features(expert), expert.episode_index, k, bc.segments, rng, ordered)
    log.info("sub-task codes by segmental k-means: %d runs per demonstration, frames per code %s", bc.segments,
             np.bincount(frame_codes, minlength=k).tolist())  # fmt: skip
    optimizer = torch.optim.Adam(policy.actor_parameters(), lr=bc.lr)
    with tqdm(total=bc.steps, desc="BC initialisation (sub-task codes)", leave=False) as bar:
        bc_steps(policy, optimizer, expert, batch_of, frame_codes, bc.steps, bc, k, rng, bar)
    previous = previous_demo_latents(frame_codes, expert.episode_index, k)
    fit_posterior(policy, expert, batch_of, frame_codes, bc, k, rng, previous)
    return frame_codes


def bc_steps(policy, optimizer, expert: ExpertData, batch_of: Batcher, frame_codes: np.ndarray, steps: int, bc, k: int,
             rng: np.random.Generator, bar: tqdm) -> float:  # fmt: skip
    """`steps` BC steps (squared action error) on demonstration frames with their codes; the last loss."""
    policy.train()
    loss = torch.tensor(float("nan"))
    first = first_frame_rows(expert.episode_index, bc.first_frames)
    for _ in range(steps):
        rows = bc_batch_rows(len(expert), first, bc.batch_size, bc.first_frames_share, rng)
        batch = batch_of(take(expert.observations, rows), expert.actions[rows])
        latent = one_hot(torch.as_tensor(frame_codes[rows], device=batch_of.device), k)
        loss = policy.imitation_error(batch, latent).mean()
        step(optimizer, loss)
        bar.update()
    return float(loss.detach())


def first_frame_rows(episode_index: np.ndarray, frames: int) -> np.ndarray:
    """Rows of the first `frames` frames of every demonstration episode (fewer where one is shorter)."""
    is_start = np.r_[True, episode_index[1:] != episode_index[:-1]]  # an episode's frames are contiguous
    starts = np.flatnonzero(is_start)
    position = np.arange(len(episode_index)) - starts[np.cumsum(is_start) - 1]  # frame number in its episode
    return np.flatnonzero(position < frames)


def bc_batch_rows(
    n: int, first: np.ndarray, batch_size: int, first_share: float, rng: np.random.Generator
) -> np.ndarray:
    """A BC batch of demonstration rows: `first_share` of it drawn from `first` (see
    BCInitConfig.first_frames), the rest uniformly from all `n` frames."""
    from_first = round(batch_size * first_share) if len(first) else 0
    return np.r_[rng.choice(first, from_first), rng.integers(0, n, size=batch_size - from_first)]


def previous_demo_latents(frame_codes: np.ndarray, episode_index: np.ndarray, k: int) -> np.ndarray:
    """(N, K) one-hot c_{t-1} of every demonstration frame, zeros at an episode's first frame (as the
    rollouts' `adversarial.previous_latents_of`)."""
    previous = np.zeros((len(frame_codes), k), dtype=np.float32)
    follows = np.flatnonzero(episode_index[1:] == episode_index[:-1]) + 1  # frames with a frame before
    previous[follows, frame_codes[follows - 1]] = 1.0
    return previous


def demo_posterior_loss(policy, expert: ExpertData, batch_of: Batcher, frame_codes: np.ndarray,
                        previous: np.ndarray | None, k: int, rows: np.ndarray) -> torch.Tensor:  # fmt: skip
    """Q's cross-entropy on the demonstration frames `rows` with their inferred codes (and, for the
    causal encoder, `previous`: the previous frame's code, see previous_demo_latents)."""
    batch = batch_of(take(expert.observations, rows), expert.actions[rows])
    latent = one_hot(torch.as_tensor(frame_codes[rows], device=batch_of.device), k)
    prev_latent = None if previous is None else torch.as_tensor(previous[rows], device=batch_of.device)
    return policy.posterior_loss(batch, batch["action"], latent, prev_latent)


def demo_imitation_batch(policy, expert: ExpertData, batch_of: Batcher, frame_codes: np.ndarray, k: int,
                         rows: np.ndarray) -> tuple[dict[str, torch.Tensor], torch.Tensor | None]:  # fmt: skip
    """The demonstration frames `rows` as a BC batch: each with its inferred code (random codes when
    none were inferred, as the official BC initialisation draws them; None without a code)."""
    batch = batch_of(take(expert.observations, rows), expert.actions[rows])
    if not k:
        return batch, None
    if len(frame_codes) != len(expert):
        return batch, policy.sample_latent(len(rows))
    return batch, one_hot(torch.as_tensor(frame_codes[rows], device=batch_of.device), k)


def fit_posterior(policy, expert: ExpertData, batch_of: Batcher, frame_codes: np.ndarray, bc, k: int, rng,
                  previous: np.ndarray | None = None) -> None:  # fmt: skip
    """Cross-entropy steps of Q on the demonstrations with their inferred codes (`previous`: c_{t-1}
    of the causal encoder, see previous_demo_latents)."""
    if bc.posterior_steps <= 0:
        return
    optimizer = torch.optim.Adam(policy.posterior_parameters(), lr=policy.config.posterior_lr)
    policy.train()
    for _ in tqdm(range(bc.posterior_steps), desc="posterior on the inferred codes", leave=False):
        rows = rng.integers(0, len(expert), size=bc.batch_size)
        step(optimizer, demo_posterior_loss(policy, expert, batch_of, frame_codes, previous, k, rows))
