"""Scoring unsupervised latent codes against true labels.

Which code index means "left" is arbitrary (InfoGAIL's codes are learnt without labels: Li, Song,
Ermon 2017), so a code is scored under the best one-to-one map of codes to labels. The online loop
logs it each iteration and `torcs-eval` reports it, so it lives here, below both.
"""

from __future__ import annotations

import itertools

import numpy as np


def best_assignment_accuracy(codes: np.ndarray, truths: np.ndarray, k: int) -> float:
    """Fraction of items whose code maps to their true label, under the best one-to-one map of codes
    to labels. Items whose truth is -1 (no behaviour shown) count as wrong."""
    codes, truths = np.asarray(codes), np.asarray(truths)
    if len(codes) == 0:
        return float("nan")
    best = 0.0
    for mapping in itertools.permutations(range(k)):
        mapped = np.asarray(mapping)[codes]
        best = max(best, float(np.mean(mapped == truths)))
    return best
