"""Sub-task codes of demonstrations by segmental k-means, labels unseen: the causal model's start.

Directed-InfoGAIL (Sharma et al. 2019) gives every frame a code c_t that follows c_{t-1}, so a
demonstration is a few runs of one code each. Its VAE pre-training has to find those runs from the
action reconstruction alone; on our mixed runs the camera already explains almost every action,
so the code goes unused and the VAE collapses to one code for every frame. Segmental k-means
(Rabiner's segmental k-means for HMMs, with one template sequence per code) finds the runs from
how the car moves sideways instead:

    cut each demonstration into `segments` equal pieces; balanced k-means of the pieces
    repeat: templates  the mean feature of each code at each step since its segment began
            segments   per demonstration, the cut points and codes (consecutive codes differ)
                       that fit the templates best: a dynamic programme over the cut points

The features are the steering, the lateral position on the track (SCR's `trackPos`) and the
distance to the nearest other car (SCR's `opponents`), the last two from `observation.sensors` where
a dataset has it: passing on one side or taking a lane is sideways motion, a pass happens around the
car ahead, and a template aligned to its segment's start tells an overtaking swing from a lane
change. The number of segments per demonstration is the user's prior (the mixed task has two
sub-tasks per run). Hand-written because no library fits aligned templates with cut points.
"""

from __future__ import annotations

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
    starts: int = 5, min_length: int = 5, rounds: int = 50,
) -> np.ndarray:  # fmt: skip
    """(N,) the code of every frame: `segments` runs per demonstration episode, found by segmental
    k-means of the (N, F) `features` into `k` templates; of `starts` random starts, the one that
    ends with the least squared error (k-means' usual restarts: it stops in local optima)."""
    episodes = [np.flatnonzero(episode_index == episode) for episode in np.unique(episode_index)]
    shortest = min(map(len, episodes))
    if shortest < segments * min_length:
        raise ValueError(f"--loop.bc.segments={segments}: the shortest demonstration has only {shortest} frames")
    sequences = [features[rows] for rows in episodes]
    fits = [_segmental_kmeans(sequences, k, segments, rng, min_length, rounds) for _ in range(starts)]
    runs = min(fits, key=lambda fit: fit[1])[0]
    codes = np.empty(len(features), dtype=np.int64)
    for rows, episode_runs in zip(episodes, runs):
        for code, start, end in episode_runs:
            codes[rows[start:end]] = code
    return codes


def _segmental_kmeans(sequences: list[np.ndarray], k: int, segments: int, rng: np.random.Generator, min_length: int,
                      rounds: int) -> tuple[list[list[tuple]], float]:  # fmt: skip
    """One start: (the runs (code, start, end) of every sequence, their summed squared error)."""
    # Start: equal pieces, clustered as whole sequences (cut to the shortest piece).
    pieces = [piece for sequence in sequences for piece in np.array_split(sequence, segments)]
    cut = min(map(len, pieces))
    # one k-means start per segmentation start: segment_codes keeps the best of its own `starts`
    piece_features = np.stack([piece[:cut].reshape(-1) for piece in pieces])
    piece_codes = balanced_kmeans(piece_features, k, rng, starts=1).reshape(-1, segments)
    cuts = [np.cumsum([0, *map(len, np.array_split(sequence, segments))]) for sequence in sequences]
    runs = [list(zip(codes, bounds[:-1], bounds[1:])) for codes, bounds in zip(piece_codes, cuts)]
    longest = max(map(len, sequences))
    error = np.inf
    for _ in range(rounds):
        templates = fit_templates(sequences, runs, k, longest)
        fits = [best_segmentation(sequence, templates, segments, min_length) for sequence in sequences]
        new_runs, error = [fit[0] for fit in fits], sum(fit[1] for fit in fits)
        if new_runs == runs:
            break
        runs = new_runs
    return runs, error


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
    sequence: np.ndarray, templates: np.ndarray, segments: int, min_length: int
) -> tuple[list[tuple], float]:
    """The `segments` runs (code, start, end) of `sequence` (T, F) that fit the templates with the least
    squared error (returned with them), each run at least `min_length` frames, consecutive codes
    different."""
    k, n = len(templates), len(sequence)
    # cost[c, s, e]: squared error of frames s..e-1 against template c aligned at s
    cost = np.full((k, n + 1, n + 1), np.inf)
    for start in range(n):
        error = ((sequence[None, start:] - templates[:, : n - start]) ** 2).sum(axis=2)
        cost[:, start, start + 1 :] = np.cumsum(error, axis=1)
    too_short = np.arange(n + 1)[None, :] - np.arange(n + 1)[:, None] < min_length
    cost[:, too_short] = np.inf
    # best[j][e, c]: least cost of j+1 runs covering frames 0..e-1, the last with code c
    best = [cost[:, 0, :].T]
    back = []
    others = [np.delete(np.arange(k), code) for code in range(k)]  # the codes a run of c may follow
    for _ in range(1, segments):
        previous = best[-1]  # (n+1, K) at the run's start s
        # which[s, c]: the previous run's best code other than c, and its cost
        which = np.stack([others[code][previous[:, others[code]].argmin(axis=1)] for code in range(k)], axis=1)
        excluding = np.take_along_axis(previous, which, axis=1)
        total = excluding.T[:, :, None] + cost  # (K, s, e)
        start = total.argmin(axis=1)  # (K, e)
        best.append(np.take_along_axis(total, start[:, None, :], axis=1)[:, 0, :].T)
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
