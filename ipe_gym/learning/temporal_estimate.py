"""What a temporal estimator answers (:class:`TemporalEstimate`), and how its ensemble's members
combine into it (:func:`mix_members`). Both the offline path
(:class:`ipe_gym.learning.temporal.TemporalEstimator`) and the online one
(:class:`ipe_gym.learning.temporal_online.OnlineTemporal`) build their estimates here."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from ipe_gym.kernels import kernel


@kernel
def mix_members(
    mu: np.ndarray,  # (M, N, 3): every member's mean of ln(d / d_cap), and log_sigma its log sigma
    log_sigma: np.ndarray,
    side: np.ndarray,  # (M, N, 2): every member's wall side
    temperature: np.ndarray,  # (3,) float64: per surface
    mean: np.ndarray,  # (N, 3), sigma (N, 3) float64, unit_side (N, 2): written
    sigma: np.ndarray,
    unit_side: np.ndarray,
) -> None:
    """The members' mixture: the mean of their means; as sigma, the root of the mean of their
    variances plus the variance of their means, times the surface's temperature; their mean side
    as a unit vector (zero when it is zero or not finite). One compiled pass: at the online
    estimator's 32 vehicles it replaced a dozen NumPy calls that took longer than the heads."""
    members, n, surfaces = mu.shape
    for i in range(n):
        for k in range(surfaces):
            total, spread = 0.0, 0.0
            for m in range(members):
                total += mu[m, i, k]
                spread += math.exp(2.0 * log_sigma[m, i, k])
            centre = total / members
            deviation = 0.0
            for m in range(members):
                deviation += (mu[m, i, k] - centre) ** 2
            mean[i, k] = centre
            sigma[i, k] = math.sqrt((spread + deviation) / members) * temperature[k]
        norm = 0.0
        for j in range(side.shape[2]):
            total = 0.0
            for m in range(members):
                total += side[m, i, j]
            unit_side[i, j] = total / members
            norm += unit_side[i, j] ** 2
        norm = math.sqrt(norm)
        for j in range(side.shape[2]):
            unit_side[i, j] = unit_side[i, j] / norm if norm > 0.0 else 0.0


@dataclass(frozen=True)
class TemporalEstimate:
    """Estimates for a batch of windows, in log distance: ``log_mean`` and ``log_sigma`` (N, 3) of
    ln(d / d_cap) (ground, ceiling, wall), the wall's side in the heading frame (N, 2, unit;
    forward, left), every member's log mean (M, N, 3), the cap d_cap (m) and the interval's z.

    Log distance makes the uncertainty relative, as the in-ground and in-ceiling effects fade with
    d/R: an estimate at 2R is sharp, one at 8R vague. The bounds in metres are exp of the log bounds,
    so an interval's coverage is the same in either unit."""

    log_mean: np.ndarray
    log_sigma: np.ndarray
    wall_side: np.ndarray
    members: np.ndarray
    d_cap: float
    z: float

    def bound(self, k: float) -> np.ndarray:
        """(N, 3) m: d_cap exp(log_mean + k log_sigma); k < 0 gives a lower bound."""
        return self.d_cap * np.exp(self.log_mean + k * self.log_sigma)

    @property
    def distance(self) -> np.ndarray:
        """The point estimate (N, 3) m, the median clipped to the cap."""
        return np.minimum(self.bound(0.0), self.d_cap)

    @property
    def lower(self) -> np.ndarray:
        return self.bound(-self.z)

    @property
    def upper(self) -> np.ndarray:
        return self.bound(self.z)

    @property
    def p_none(self) -> np.ndarray:
        """(N, 3) P(nothing within d_cap)."""
        return stats.norm.sf(-self.log_mean / self.log_sigma)

    def scaled(self, temperature: np.ndarray) -> TemporalEstimate:
        return TemporalEstimate(
            self.log_mean, self.log_sigma * temperature, self.wall_side, self.members, self.d_cap, self.z
        )
