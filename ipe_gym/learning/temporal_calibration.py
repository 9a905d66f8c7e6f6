"""Calibrating a trained temporal estimator on held-out trials (:mod:`ipe_gym.learning.temporal`
trains it and calls these on its validation trials; the evaluation measures them on test trials):

- :func:`coverage`: how often the central interval holds the true distance;
- :func:`fit_temperature`: the factor on sigma per surface that makes it hold ``level`` of them;
- :func:`fit_lag`: the delay of the true distance the median estimate matches best.

They read a :class:`ipe_gym.learning.temporal_estimate.TemporalEstimate` and the true distances only.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ipe_gym.learning.temporal_estimate import TemporalEstimate

CENSOR_TOLERANCE = 1e-6  # m: a distance this close to the cap is the cap


def coverage(estimate: TemporalEstimate, distance: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
    """(3,) fraction of samples whose true distance (N, 3) m the interval covers; a censored one
    (at the cap) is covered when the interval reaches the cap. ``rows`` (N,) bool: those samples only."""
    cap = estimate.d_cap
    censored = distance >= cap - CENSOR_TOLERANCE
    inside = (distance >= estimate.lower) & (distance <= estimate.upper)
    covered = np.where(censored, estimate.upper >= cap, inside)
    return (covered if rows is None else covered[rows]).mean(axis=0)


def fit_temperature(estimate: TemporalEstimate, distance: np.ndarray, level: float) -> np.ndarray:
    """(3,) per-surface factors on sigma that make the central interval cover ``level`` (bisection)."""
    low, high = np.full(3, 0.05), np.full(3, 50.0)
    for _ in range(50):
        t = np.sqrt(low * high)
        short = coverage(estimate.scaled(t), distance) < level
        low, high = np.where(short, t, low), np.where(short, high, t)
    return high


MAX_LAG = 2.0  # s, the longest delay fit_lag tries (the window is 3 s)


def fit_lag(
    estimate: TemporalEstimate,
    distance: np.ndarray,
    group: np.ndarray,
    control_hz: float,
    rows: np.ndarray | None = None,
    max_lag: float = MAX_LAG,
) -> np.ndarray:
    """(3,) s per surface: the delay tau of the true distance that the median estimate matches best,
    the least mean absolute difference of ln d^(t) and ln d(t - tau), 0 to ``max_lag``, on the
    pairs of rows tau apart in one trial where the surface is within the cap at either time (0
    where it never is). ``distance`` (N, 3) m and ``group`` (N,) trial ids are in time order;
    ``rows`` (N,) their increasing row numbers, if they are not consecutive.

    The pairs of a longer tau leave out each trial's first tau rows, so the scored rows shrink as
    tau grows. Scored instead on one fixed set (the rows at least ``max_lag`` into their trial,
    the surface within the cap now), the wall's fit goes to the end of the range (1.9 s): the
    "nothing" answers then match the far past best, when the wall was beyond the cap. So with a
    censored estimate the lag is an operational number, not a delay in the signal; the field's
    closed-loop results are what it was chosen on (docs/temporal/report.md)."""
    cap = estimate.d_cap
    est = np.log(np.minimum(estimate.distance, cap) / cap)
    true = np.log(np.clip(distance, 1e-3, cap) / cap)
    index = np.arange(len(group)) if rows is None else np.asarray(rows)
    if len(index) > 1 and not (np.diff(index) > 0).all():
        raise ValueError("fit_lag needs its rows in increasing order")
    pairs = []  # per delay: the positions now and tau rows earlier in the same trial
    for tau in range(int(round(max_lag * control_hz)) + 1):
        earlier = np.minimum(np.searchsorted(index, index - tau), len(index) - 1)
        ok = (index[earlier] == index - tau) & (group[earlier] == group)
        pairs.append((np.flatnonzero(ok), earlier[ok]))
    lags = np.zeros(3)
    for k in range(3):
        errors = []
        for now, then in pairs:
            near = (true[now, k] < 0) | (true[then, k] < 0)
            errors.append(np.abs(est[now, k] - true[then, k])[near].mean() if near.any() else np.inf)
        lags[k] = int(np.argmin(errors)) / control_hz if np.isfinite(min(errors)) else 0.0
    return lags
