"""Sub-task codes of demonstrations by segmental k-means, labels unseen: the causal model's start.

Directed-InfoGAIL (Sharma et al. 2019) gives every frame a code c_t that follows c_{t-1}, so a
demonstration is a few runs of one code each. Its VAE pre-training has to find those runs from the
action reconstruction alone; on our mixed runs the camera already explains almost every action,
so the code goes unused and the VAE collapses to one code for every frame. Segmental k-means
(Rabiner's segmental k-means for HMMs, with one template sequence per code) finds the runs from
how the car moves sideways instead:

    cut each demonstration into `segments` pieces at random shares; balanced k-means of the pieces
    repeat: templates  the mean feature of each code at each step since its segment began
            segments   per demonstration, the cut points and codes (consecutive codes differ)
                       that fit the templates best: a dynamic programme over the cut points

The features are the steering, the lateral position on the track (SCR's `trackPos`) and the
distance to the nearest other car (SCR's `opponents`), the last two from `observation.sensors` where
a dataset has it: passing on one side or taking a lane is sideways motion, a pass happens around the
car ahead, and a template aligned to its segment's start tells an overtaking swing from a lane
change. The number of segments per demonstration is the user's prior (the mixed task has two
sub-tasks per run), and so is their order: with `ordered` (the default), every demonstration's j-th
run takes one of its own k / segments codes (mixed: two for the pass sides, two for the lanes).
Hand-written because no library fits aligned templates with cut points.
"""

from __future__ import annotations

from itertools import pairwise

import numpy as np
from scipy.optimize import linear_sum_assignment

from torcs_lerobot.envs.torcs_env import ACTION_NAMES
from torcs_lerobot.training.expert import ExpertData

STEER = ACTION_NAMES.index("steer")
SENSORS_KEY = "observation.sensors"


def balanced_kmeans(
    features: np.ndarray, k: int, rng: np.random.Generator, rounds: int = 20, starts: int = 10
) -> np.ndarray:
    """(E,) Lloyd's k-means of (E, F) features, every cluster kept at E/K members (rounded up), from
    `starts` random balanced starts: the partition with the least within-cluster squared distance.
    One start can end in a poor local optimum: on the turn demonstrations recorded DART-style, 1 start
    of 3 split them by corner direction (summed squared distance 651 against 351 for the lane split).
    The first start draws from `rng`, the others from generators spawned from it (which leaves `rng`'s
    own stream as one start left it), and a later start is kept only when strictly better. Written
    here (a few lines) because the assignment must stay balanced."""
    if len(features) < k:
        raise ValueError(f"{len(features)} demonstration pieces to cluster into {k} codes: record more "
                         "demonstrations or give fewer codes (--policy.latent_dim)")  # fmt: skip
    best, best_cost = None, np.inf
    for start_rng in [rng, *rng.spawn(starts - 1)]:
        codes = lloyd_balanced(features, k, start_rng, rounds)
        cost = sum(((features[codes == code] - features[codes == code].mean(axis=0)) ** 2).sum() for code in range(k))
        if cost < best_cost:
            best, best_cost = codes, cost
    return best


def lloyd_balanced(features: np.ndarray, k: int, rng: np.random.Generator, rounds: int) -> np.ndarray:
    """(E,) one run of balanced Lloyd iterations from a random balanced assignment."""
    codes = balanced_assignment(rng.random((len(features), k)))
    for _ in range(rounds):
        centres = np.stack([features[codes == code].mean(axis=0) for code in range(k)])
        new_codes = balanced_assignment(((features[:, None] - centres[None]) ** 2).sum(axis=2))
        if np.array_equal(new_codes, codes):
            break
        codes = new_codes
    return codes


def balanced_assignment(cost: np.ndarray) -> np.ndarray:
    """(E,) code per item minimising the summed cost (E, K), each code given to E/K items (rounded
    up): a linear assignment onto K blocks of slots."""
    n_items, k = cost.shape
    slots = -(-n_items // k)
    rows, columns = linear_sum_assignment(np.repeat(cost, slots, axis=1))
    codes = np.empty(n_items, dtype=np.int64)
    codes[rows] = columns // slots
    return codes


def segment_features(expert: ExpertData) -> np.ndarray:
    """(N, F) per frame: the steering and, where the dataset records SCR's sensors, `trackPos` and the
    distance to the nearest other car (the least of the 36 `opponents` ranges); each scaled by its
    spread."""
    columns = [expert.actions[:, STEER]]
    names = expert.meta.features.get(SENSORS_KEY, {}).get("names") or []
    if SENSORS_KEY in expert.observations and "trackPos" in names:
        sensors = expert.observations[SENSORS_KEY]
        columns.append(sensors[:, names.index("trackPos")])
        opponents = [i for i, name in enumerate(names) if name.startswith("opponents_")]
        columns.append(sensors[:, opponents].min(axis=1))
    features = np.stack(columns, axis=1).astype(np.float64)
    return features / (features.std(axis=0) + 1e-6)


def segment_codes(
    features: np.ndarray, episode_index: np.ndarray, k: int, segments: int, rng: np.random.Generator,
    ordered: bool = True, starts: int = 10, min_length: int = 5, rounds: int = 50,
) -> np.ndarray:  # fmt: skip
    """(N,) the code of every frame: `segments` runs per demonstration episode, found by segmental
    k-means of the (N, F) `features` into `k` templates; of `starts` random starts, the one that
    ends with the least squared error (k-means' usual restarts: it stops in local optima).
    `ordered`: every demonstration drives its sub-tasks in the same order (mixed: a pass, then a
    corner), so the j-th run takes one of its own k / segments codes (`run_codes`)."""
    episodes = [np.flatnonzero(episode_index == episode) for episode in np.unique(episode_index)]
    shortest = min(map(len, episodes))
    if shortest < segments * min_length:
        raise ValueError(f"--loop.bc.segments={segments}: the shortest demonstration has only {shortest} frames")
    allowed = run_codes(k, segments, ordered)
    sequences = [features[rows] for rows in episodes]
    fits = [_segmental_kmeans(sequences, allowed, rng, min_length, rounds) for _ in range(starts)]
    runs = min(fits, key=lambda fit: fit[1])[0]
    codes = np.empty(len(features), dtype=np.int64)
    for rows, episode_runs in zip(episodes, runs):
        for code, start, end in episode_runs:
            codes[rows[start:end]] = code
    return codes


def run_codes(k: int, segments: int, ordered: bool) -> np.ndarray:
    """(segments, K) which codes each run of a demonstration may take. Ordered: run j the j-th block
    of k / segments codes. Without the order, on the mixed demonstrations a pass side and the corner
    lane on that side could end up one code (both hold the car there): with every cut within 5 frames
    of the hidden labels', the codes agreed with them on only 0.67-0.75 of the frames."""
    if not ordered:
        return np.ones((segments, k), dtype=bool)
    if k % segments:
        raise ValueError(f"--policy.latent_dim={k} codes do not split evenly over --loop.bc.segments="
                         f"{segments} ordered sub-tasks: give a multiple of the segments, or "
                         "--loop.bc.segment_order=free")  # fmt: skip
    return np.repeat(np.eye(segments, dtype=bool), k // segments, axis=1)


def _segmental_kmeans(sequences: list[np.ndarray], allowed: np.ndarray, rng: np.random.Generator, min_length: int,
                      rounds: int) -> tuple[list[list[tuple]], float]:  # fmt: skip
    """One start: (the runs (code, start, end) of every sequence, their summed squared error)."""
    segments, k = allowed.shape
    # Start: pieces cut at random shares of every sequence, clustered as whole pieces (cut to the
    # shortest piece). One k-means start per segmentation start: segment_codes keeps the best of its own.
    cuts = start_cuts([len(sequence) for sequence in sequences], segments, min_length, rng)
    pieces = [sequence[start:end] for sequence, bounds in zip(sequences, cuts) for start, end in pairwise(bounds)]
    shortest = min(map(len, pieces))
    piece_features = np.stack([piece[:shortest].reshape(-1) for piece in pieces])
    if allowed.all():
        piece_codes = balanced_kmeans(piece_features, k, rng, starts=1).reshape(-1, segments)
    else:  # each run's pieces among that run's own codes
        by_run = piece_features.reshape(len(sequences), segments, -1)
        own = [np.flatnonzero(allowed[run]) for run in range(segments)]
        piece_codes = np.stack([own[run][balanced_kmeans(by_run[:, run], len(own[run]), rng, starts=1)]
                                for run in range(segments)], axis=1)  # fmt: skip
    runs = [list(zip(codes, bounds[:-1], bounds[1:])) for codes, bounds in zip(piece_codes, cuts)]
    longest = max(map(len, sequences))
    error = np.inf
    for _ in range(rounds):
        templates = fit_templates(sequences, runs, k, longest)
        fits = [best_segmentation(sequence, templates, segments, min_length, allowed) for sequence in sequences]
        new_runs, error = [fit[0] for fit in fits], sum(fit[1] for fit in fits)
        if new_runs == runs:
            break
        runs = new_runs
    return runs, error


def start_cuts(lengths: list[int], segments: int, min_length: int, rng: np.random.Generator) -> list[np.ndarray]:
    """Per sequence, the `segments + 1` bounds of a start's runs: the same random shares of every
    sequence (a Dirichlet draw), no run shorter than `min_length`. Equal pieces would start every
    start from the same cut, and the cut is what the dynamic programme moves least: on the bench's
    mixed demonstrations (the pass ends about a third of the way in) equal-piece starts ended with
    the cut 10-30 frames late, at a higher squared error than random-share starts reach, and the
    codes agreed with the hidden labels on 0.86 of the frames against 0.95 (ordered runs, 8 seeds)."""
    floor = min_length / min(lengths)
    shares = floor + (1 - segments * floor) * rng.dirichlet(np.ones(segments))
    return [np.round(np.cumsum([0.0, *shares]) * length).astype(int) for length in lengths]


def fit_templates(sequences: list[np.ndarray], runs: list[list[tuple]], k: int, length: int) -> np.ndarray:
    """(K, length, F) each code's mean feature at each step since its segment began; past the
    longest segment of a code, its last mean (a steady state)."""
    total = np.zeros((k, length, sequences[0].shape[1]))
    count = np.zeros((k, length))
    for sequence, episode_runs in zip(sequences, runs):
        for code, start, end in episode_runs:
            total[code, : end - start] += sequence[start:end]
            count[code, : end - start] += 1
    for code in range(k):
        seen = np.flatnonzero(count[code])
        if len(seen) == 0:  # an unused code: a template no frame will fit better than a used one
            total[code] = np.inf
            continue
        total[code, seen] /= count[code, seen, None]
        total[code, seen[-1] + 1 :] = total[code, seen[-1]]
    return total


def best_segmentation(
    sequence: np.ndarray, templates: np.ndarray, segments: int, min_length: int, allowed: np.ndarray | None = None
) -> tuple[list[tuple], float]:
    """The `segments` runs (code, start, end) of `sequence` (T, F) that fit the templates with the least
    squared error (returned with them), each run at least `min_length` frames, consecutive codes
    different, run j's code one that `allowed[j]` (segments, K) permits (any code when None)."""
    k, n = len(templates), len(sequence)
    barred = np.where(np.ones((segments, k), dtype=bool) if allowed is None else allowed, 0.0, np.inf)
    # cost[c, s, e]: squared error of frames s..e-1 against template c aligned at s
    cost = np.full((k, n + 1, n + 1), np.inf)
    for start in range(n):
        error = ((sequence[None, start:] - templates[:, : n - start]) ** 2).sum(axis=2)
        cost[:, start, start + 1 :] = np.cumsum(error, axis=1)
    too_short = np.arange(n + 1)[None, :] - np.arange(n + 1)[:, None] < min_length
    cost[:, too_short] = np.inf
    # best[j][e, c]: least cost of j+1 runs covering frames 0..e-1, the last with code c
    best = [cost[:, 0, :].T + barred[0]]
    back = []
    others = [np.delete(np.arange(k), code) for code in range(k)]  # the codes a run of c may follow
    for run in range(1, segments):
        previous = best[-1]  # (n+1, K) at the run's start s
        # which[s, c]: the previous run's best code other than c, and its cost
        which = np.stack([others[code][previous[:, others[code]].argmin(axis=1)] for code in range(k)], axis=1)
        excluding = np.take_along_axis(previous, which, axis=1)
        total = excluding.T[:, :, None] + cost  # (K, s, e)
        start = total.argmin(axis=1)  # (K, e)
        best.append(np.take_along_axis(total, start[:, None, :], axis=1)[:, 0, :].T + barred[run])
        back.append((start.T, which))
    code = int(best[-1][n].argmin())
    error = float(best[-1][n, code])
    runs, end = [], n
    for start_of, which in reversed(back):
        start = int(start_of[end, code])
        runs.append((code, start, end))
        code, end = int(which[start, code]), start
    runs.append((code, 0, end))
    return [(int(c), int(s), int(e)) for c, s, e in reversed(runs)], error
