"""Stochastic rotor wake: a seeded Ornstein-Uhlenbeck process per rotor.

Each rotor's thrust (and wall force) is multiplied by ``1 + sigma * x`` where ``x`` is a unit-variance
OU process with correlation time ``correlation_time`` and ``sigma = base_intensity + proximity_gain *
intensity``; ``intensity`` is how strongly the rotor feels a surface (|T/T_inf - 1| plus its wall
torque coefficient), so fluctuations grow in proximity, as the paper stresses. The process never
draws random numbers itself: callers pass standard normals from the env's seeded generator, so the
same seed gives the same wake whatever the batching.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ipe_gym.components import ComponentConfig, NonNegative, Positive, validate_config
from ipe_gym.config import checked_noise_scale
from ipe_gym.kernels import kernel


@kernel
def wake_gust(state, drive, decay, sigma, gust):
    """Advance one vehicle's OU states (one per rotor) by one step with the drives ``drive`` (already
    scaled) and write the thrust multipliers 1 + sigma * state into ``gust``."""
    for r in range(state.shape[0]):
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


class WakeConfig(ComponentConfig):
    """``wake``: see the vehicle base YAML for units and sources."""

    enabled: bool
    base_intensity: NonNegative  # relative thrust std far from any surface
    proximity_gain: NonNegative  # extra relative std per unit of IPE intensity
    correlation_time: Positive  # s


def make_wake(wake: Mapping[str, Any], noise_scale: float, timestep: float) -> WakeNoise:
    """The wake process of the config section ``wake`` (all intensities times ``noise_scale``)."""
    c = validate_config(WakeConfig, wake, "wake")
    scale = checked_noise_scale(noise_scale) * (1.0 if c.enabled else 0.0)
    return WakeNoise(base_intensity=scale * c.base_intensity, proximity_gain=scale * c.proximity_gain,
                     correlation_time=c.correlation_time, timestep=timestep)
