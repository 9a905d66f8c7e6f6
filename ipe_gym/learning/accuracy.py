"""The paper's accuracy, eq. (11): the mean over test samples of 1 - |d - d_hat| / d_max."""

from __future__ import annotations

import numpy as np


def accuracy(d_true: np.ndarray, d_pred: np.ndarray, d_max: float) -> np.ndarray:
    """Accuracy of each estimator: d_true (N,), d_pred (N,) or (members, N) -> scalar or (members,)."""
    if not d_max > 0:
        raise ValueError(f"d_max must be > 0, got {d_max}")
    d_true, d_pred = np.asarray(d_true, dtype=float), np.asarray(d_pred, dtype=float)
    if d_true.size == 0 or d_pred.shape[-1] != d_true.shape[-1]:
        raise ValueError(f"need predictions for every one of the {d_true.size} test samples, got shape {d_pred.shape}")
    return 1.0 - np.mean(np.abs(d_true - d_pred) / d_max, axis=-1)


def summarize(scores: np.ndarray) -> dict[str, float]:
    """Median, interquartile range, min and max of per-network accuracies, in percent."""
    scores = 100.0 * np.asarray(scores, dtype=float)
    q25, median, q75 = np.percentile(scores, [25, 50, 75])
    return {"median": float(median), "iqr": float(q75 - q25), "min": float(scores.min()), "max": float(scores.max()),
            "networks": int(scores.size)}
