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

import numpy as np

from ipe_gym.components import NonNegative, Positive, register
from ipe_gym.config import checked_noise_scale
from ipe_gym.physics.nuisance import Nuisance, NuisanceConfig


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


class WakeConfig(NuisanceConfig):
    """``wake``: see the vehicle base YAML for units and sources."""

    enabled: bool = True
    base_intensity: NonNegative = 0.01  # relative thrust std far from any surface
    proximity_gain: NonNegative = 0.15  # extra relative std per unit of IPE intensity
    correlation_time: Positive = 0.05  # s


@register
class Wake(Nuisance):
    """The rotor wake (module docstring) as the simulator's first nuisance effect. ``wake.enabled:
    false`` zeroes its intensity; it still takes its draws, so the other noise streams of a seed stay
    where they are."""

    name, section, Config = "wake", ("wake",), WakeConfig

    def __init__(self, config: WakeConfig, *, noise_scale: float, timestep: float, rotors: int):
        super().__init__(config, noise_scale=noise_scale, timestep=timestep, rotors=rotors)
        # every intensity times noise_scale; a disabled wake keeps its state but moves nothing
        scale = checked_noise_scale(noise_scale) * (1.0 if config.enabled else 0.0)
        self.process = WakeNoise(base_intensity=scale * config.base_intensity,
                                 proximity_gain=scale * config.proximity_gain,
                                 correlation_time=config.correlation_time, timestep=timestep)

    @property
    def active(self) -> bool:
        return True

    def state_size(self) -> int:
        return self.rotors  # one unit OU state per rotor

    def noise_per_substep(self) -> int:
        return self.rotors

    def params(self) -> np.ndarray:
        w = self.process
        return np.array([w.decay, w.drive, w.base_intensity, w.proximity_gain])

    def reset(self, state: np.ndarray, rng: np.random.Generator) -> None:
        state[:] = rng.standard_normal(self.rotors)  # start in the stationary distribution

    @staticmethod
    def kernel(rotors, state, p, noise, intensity, gain):
        # p = [decay, drive, base_intensity, proximity_gain]: state <- decay state + drive noise,
        # thrust factor 1 + sigma state with sigma = base + gain * intensity
        for r in range(rotors):
            sigma = p[2] + p[3] * intensity[r]
            state[r] = p[0] * state[r] + p[1] * noise[r]
            gain[r] = gain[r] * (1.0 + sigma * state[r])
