"""Train/test split by trial: neighbouring samples of one flight are nearly identical, so a split
by sample would leak the test set into training."""

from __future__ import annotations

import numpy as np


def split_by_trial(groups: np.ndarray, train_fraction: float = 0.7, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Boolean masks (train, test) over samples; round(train_fraction * trials) whole trials train."""
    trials = np.unique(groups)
    if len(trials) < 2:
        raise ValueError(f"a split by trial needs at least 2 trials, got {len(trials)}")
    if not 0 < train_fraction < 1:
        raise ValueError(f"train_fraction must be in (0, 1), got {train_fraction}")
    n_train = min(len(trials) - 1, max(1, int(round(train_fraction * len(trials)))))
    chosen = np.random.default_rng(seed).permutation(trials)[:n_train]
    train = np.isin(groups, chosen)
    return train, ~train
