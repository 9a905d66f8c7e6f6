"""Almost stochastic order (Dror et al., 2019; del Barrio et al., 2018), as in the paper's eq. (12).

``aso(scores_a, scores_b)`` returns eps_min, the upper bound on the violation ratio eps_W2 at the
given confidence: higher scores are better, and eps_min < tau (the paper uses tau = 0.2) means A
almost stochastically dominates B. It means the same as the reference implementation
``deepsig.aso`` and agrees with it within bootstrap noise (a test checks): quantile functions of the
empirical scores on the grid t = dt, 2 dt, ..., 1 - dt; eps_W2 = the integral of (F_B^-1 - F_A^-1)^2
where A's quantile is below B's, over the squared Wasserstein-2 distance; sigma estimated from
``num_bootstrap`` resamples of both score sets; eps_min = eps_W2 - sigma / c * Phi^-1(1 - level),
c = sqrt(n_a n_b / (n_a + n_b)), clipped to [0, 1].

With ``num_comparisons`` m > 1 the test is corrected for multiple comparisons. The default,
``correction="bonferroni"``, is the correction the paper names: each of the m tests runs at
alpha / m, i.e. at the confidence 1 - (1 - level) / m (0.9967 for m = 15 at level 0.95).
``correction="deepsig"`` reproduces deepsig >= 1.2.4, which raises the confidence to
level + (1 - level) / m instead (0.9533 for m = 15); that equals Bonferroni only for m = 2, and is
kept to compare with results computed by deepsig.

Unlike the reference, the bootstrap is one vectorised computation (milliseconds, not seconds), and it
draws from its own generator (``seed``), never from NumPy's global random state.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Literal

import numpy as np
from scipy.stats import norm

DT = 0.005  # the reference's integration step
CORRECTIONS = ("bonferroni", "deepsig")
Correction = Literal["bonferroni", "deepsig"]
Scores = Sequence[float] | np.ndarray  # one configuration's scores, e.g. its networks' accuracies


def corrected_confidence(confidence_level: float, num_comparisons: int, correction: Correction = "bonferroni") -> float:
    """The confidence at which each of ``num_comparisons`` tests runs (see the module docstring)."""
    if correction not in CORRECTIONS:
        raise ValueError(f"correction must be one of {', '.join(CORRECTIONS)}, got {correction!r}")
    if num_comparisons == 1:
        return confidence_level
    alpha = 1.0 - confidence_level
    if correction == "bonferroni":
        return 1.0 - alpha / num_comparisons
    return confidence_level + alpha / num_comparisons


def _grid(dt: float = DT) -> np.ndarray:
    return np.arange(dt, 1, dt)


def _quantiles(sorted_scores: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Empirical quantile function of sorted scores (..., n) at t: the ceil(n t)-th smallest."""
    n = sorted_scores.shape[-1]
    index = np.clip(np.ceil(n * t).astype(int) - 1, 0, n - 1)
    return sorted_scores[..., index]


def _violation(f: np.ndarray, g: np.ndarray, dt: float) -> np.ndarray:
    """eps_W2 from quantiles f of A and g of B on the grid (..., T)."""
    diff = g - f
    w2 = np.sum(diff**2, axis=-1) * dt
    violated = np.where(f < g, diff, 0.0)
    part = np.sum(violated[..., 1:] ** 2, axis=-1) * dt  # the reference leaves out the first grid point
    return np.where(w2 == 0, 0.5, part / np.where(w2 == 0, 1.0, w2))


def violation_ratio(scores_a: Scores, scores_b: Scores, dt: float = DT) -> float:
    """eps_W2(A, B): how much of the Wasserstein distance violates "A is better than B"."""
    t = _grid(dt)
    a, b = np.sort(np.asarray(scores_a, float)), np.sort(np.asarray(scores_b, float))
    return float(_violation(_quantiles(a, t), _quantiles(b, t), dt))


def aso(
    scores_a: Scores,
    scores_b: Scores,
    confidence_level: float = 0.95,
    num_comparisons: int = 1,
    num_bootstrap: int = 1000,
    seed: int | None = None,
    dt: float = DT,
    correction: Correction = "bonferroni",
) -> float:
    """eps_min of "A almost stochastically dominates B" (higher scores are better); ``correction``
    chooses how ``num_comparisons`` > 1 raises the confidence (module docstring)."""
    a, b = np.asarray(scores_a, dtype=float).ravel(), np.asarray(scores_b, dtype=float).ravel()
    if a.size == 0 or b.size == 0:
        raise ValueError("both score sets must be non-empty")
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise ValueError("scores must be finite")
    if not 0 < confidence_level < 1:
        raise ValueError(f"confidence_level must be in (0, 1), got {confidence_level}")
    if isinstance(num_comparisons, bool) or not isinstance(num_comparisons, (int, np.integer)) or num_comparisons < 1:
        raise ValueError(f"num_comparisons must be a whole number >= 1, got {num_comparisons!r}")
    if isinstance(num_bootstrap, bool) or not isinstance(num_bootstrap, (int, np.integer)) or num_bootstrap < 2:
        raise ValueError(f"num_bootstrap must be a whole number >= 2, got {num_bootstrap!r}")
    level = corrected_confidence(confidence_level, int(num_comparisons), correction)
    t = _grid(dt)
    a_sorted, b_sorted = np.sort(a), np.sort(b)
    ratio = _violation(_quantiles(a_sorted, t), _quantiles(b_sorted, t), dt)
    rng = np.random.default_rng(seed)
    # resample each set from its quantile function, as the reference does, all resamples at once
    boot_a = np.sort(_quantiles(a_sorted, rng.uniform(0, 1, (num_bootstrap, a.size))), axis=1)
    boot_b = np.sort(_quantiles(b_sorted, rng.uniform(0, 1, (num_bootstrap, b.size))), axis=1)
    samples = _violation(_quantiles(boot_a, t), _quantiles(boot_b, t), dt)
    const = np.sqrt(a.size * b.size / (a.size + b.size))
    sigma = np.std(const * (samples - ratio))
    return float(np.clip(ratio - sigma / const * norm.ppf(1 - level), 0.0, 1.0))


def aso_matrix(
    scores: Mapping[str, Scores],
    confidence_level: float = 0.95,
    num_bootstrap: int = 1000,
    seed: int | None = None,
    correction: Correction = "bonferroni",
) -> tuple[list[str], np.ndarray]:
    """eps_min of every ordered pair, corrected over the n(n-1)/2 comparisons (Bonferroni by default,
    as the paper's Tables II and III): entry [i, j] compares configuration i (A) with j (B); the
    diagonal is NaN."""
    names = list(scores)
    if len(names) < 2:
        raise ValueError("aso_matrix needs at least two score sets")
    comparisons = len(names) * (len(names) - 1) // 2
    matrix = np.full((len(names), len(names)), np.nan)
    rng = np.random.default_rng(seed)
    for i, a in enumerate(names):
        for j, b in enumerate(names):
            if i != j:
                matrix[i, j] = aso(
                    scores[a],
                    scores[b],
                    confidence_level,
                    comparisons,
                    num_bootstrap,
                    seed=int(rng.integers(2**32)),
                    correction=correction,
                )
    return names, matrix
