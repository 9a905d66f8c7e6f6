"""Stochastic rotor wake: a seeded Ornstein-Uhlenbeck process per rotor.

Each rotor's thrust (and wall force) is multiplied by ``1 + sigma * x`` where ``x`` is a unit-variance
OU process with correlation time ``correlation_time`` and ``sigma = base_intensity + proximity_gain *
intensity``; ``intensity`` is how strongly the rotor feels a surface (|T/T_inf - 1| plus its wall
torque coefficient), so fluctuations grow in proximity, as the paper stresses. The process never
draws random numbers itself: callers pass standard normals from the env's seeded generator, so the
same seed gives the same wake whatever the batching.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ipe_gym.config import positive
from ipe_gym.kernels import kernel


@kernel
def wake_gust(state, drive, decay, sigma, gust):
    """Advance one vehicle's four OU states by one step with the drives ``drive`` (already scaled)
    and write the thrust multipliers 1 + sigma * state into ``gust``."""
    for r in range(4):
        state[r] = decay * state[r] + drive[r]
        gust[r] = 1.0 + sigma[r] * state[r]


@dataclass(frozen=True)
class WakeNoise:
    base_intensity: float
    proximity_gain: float
    correlation_time: float
    timestep: float

    @property
    def decay(self) -> float:
        """Per-step OU decay exp(-dt / tau)."""
        return float(np.exp(-self.timestep / self.correlation_time))

    @property
    def drive(self) -> float:
        """Per-step innovation scale sqrt(1 - decay^2), which keeps unit variance."""
        return float(np.sqrt(1.0 - self.decay**2))

    def sigma(self, intensity: np.ndarray) -> np.ndarray:
        """Relative standard deviation for an IPE intensity."""
        return self.base_intensity + self.proximity_gain * intensity


def make_wake(wake: Mapping[str, Any], noise_scale: float, timestep: float) -> WakeNoise:
    """The wake process of the config section ``wake`` (all intensities times ``noise_scale``)."""
    enabled = bool(wake.get("enabled"))
    scale = positive(noise_scale, "noise_scale", allow_zero=True) * (1.0 if enabled else 0.0)
    return WakeNoise(
        base_intensity=scale * positive(wake.get("base_intensity"), "wake.base_intensity", allow_zero=True),
        proximity_gain=scale * positive(wake.get("proximity_gain"), "wake.proximity_gain", allow_zero=True),
        correlation_time=positive(wake.get("correlation_time"), "wake.correlation_time"),
        timestep=timestep,
    )
