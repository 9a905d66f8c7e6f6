"""Shannon information and pseudo-entropy of signals against a Gaussian baseline, on arrays.

I(beta) = -log p(beta) with p = N(mu, sigma) (eqs. (6)-(7)), so I = log(sqrt(2 pi) sigma) +
(beta - mu)^2 / (2 sigma^2), and a deviation Delta from the mean raises I by Delta^2 / (2 sigma^2)
(eq. (9)). The pseudo-entropy (eq. (10)) sums -p log p = p I over the window j = k - w_h .. k, i.e.
w_h + 1 samples; the first w_h samples of a flight sum over the samples there are. Arrays are
(time, channel); features never look across the first axis's start, so compute them per trial.
"""

from __future__ import annotations

import numpy as np

from ipe_gym.features.baseline import GaussianBaseline

_LOG_SQRT_2PI = 0.5 * np.log(2.0 * np.pi)


def information(values: np.ndarray, baseline: GaussianBaseline) -> np.ndarray:
    """I = -log N(values; mu, sigma) per sample and channel, (T, k) -> (T, k), in nats."""
    z = (np.asarray(values, dtype=float) - baseline.mean) / baseline.std
    return _LOG_SQRT_2PI + np.log(baseline.std) + 0.5 * z * z


def pseudo_entropy(values: np.ndarray, baseline: GaussianBaseline, window: int = 40) -> np.ndarray:
    """H~[k] = sum_{j = k - window}^{k} -p(beta_j) log p(beta_j) per channel, (T, k) -> (T, k)."""
    if isinstance(window, bool) or not isinstance(window, (int, np.integer)) or window < 0:
        raise ValueError(f"the pseudo-entropy window must be a whole number >= 0, got {window!r}")
    info = information(values, baseline)
    terms = np.exp(-info) * info  # -p log p, with p = exp(-I)
    cumulative = np.cumsum(terms, axis=0)
    out = cumulative.copy()
    out[window + 1 :] -= cumulative[: -(window + 1)] if window + 1 < len(terms) else 0.0
    return out
