"""Evaluating a trained policy: drive it on held-out seeds for each code and measure what it did.

The measures of InfoGAIL (Li, Song, Ermon 2017): distance raced before termination, which behaviour
each latent code produced (the project's judge, `behaviour_of`, through `info["behaviour"]`),
code -> behaviour accuracy under the best assignment of codes to behaviours, and the posterior's
accuracy on labelled expert pairs recorded on evaluation seeds (its Table 1). Seeds come from
`EVAL_SEEDS` only; nothing here feeds back into training.
"""

from __future__ import annotations

import itertools

import numpy as np


def best_assignment_accuracy(codes: np.ndarray, truths: np.ndarray, k: int) -> float:
    """Fraction of items whose code maps to their true label, under the best one-to-one map of codes
    to labels (codes are unsupervised: which index means "left" is arbitrary). Items whose truth is
    -1 (no behaviour shown) count as wrong."""
    codes, truths = np.asarray(codes), np.asarray(truths)
    if len(codes) == 0:
        return float("nan")
    best = 0.0
    for mapping in itertools.permutations(range(k)):
        mapped = np.asarray(mapping)[codes]
        best = max(best, float(np.mean(mapped == truths)))
    return best
