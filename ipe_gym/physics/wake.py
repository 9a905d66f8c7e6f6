"""Stochastic rotor wake: seeded, time-correlated fluctuation of each rotor's thrust that grows, and
quickens, near a surface.

Each rotor's thrust (and wall force) is multiplied by ``1 + sigma * y``, where ``y`` is a
unit-variance Gauss-Markov process and

    sigma = base_intensity + sum_s gain_s * I_s,   bandwidth = (1 + sum_s bandwidth_gain_s * I_s) / tau

over the surfaces s = ground, ceiling, wall, with ``I_s`` how strongly the rotor feels s (``|T/T_inf - 1|``
for ground and ceiling, the torque coefficient for the wall) and ``tau`` the correlation time far from
any surface. ``order: 1`` makes ``y`` an Ornstein-Uhlenbeck process (a first-order spectrum, -20 dB per
decade above its corner); ``order: 2`` passes it through a second identical stage (-40 dB per decade,
the roll-off of a Dryden turbulence spectrum), rescaled to unit variance. The process never draws
random numbers itself: callers pass standard normals from the env's seeded generator, so the same
seed gives the same wake whatever the batching.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from ipe_gym.components import ComponentConfig, NonNegative, Positive, register
from ipe_gym.kernels import Float64Pointer
from ipe_gym.physics.nuisance import Nuisance, NuisanceConfig, VehicleContext


class SurfaceTurbulence(ComponentConfig):
    """How one surface's proximity feeds the wake."""

    gain: NonNegative = 0.15  # extra relative thrust std per unit of intensity
    bandwidth_gain: NonNegative = 0.0  # relative bandwidth increase per unit of intensity


class WakeConfig(NuisanceConfig):
    """``wake``: see the vehicle base YAML for units and sources."""

    enabled: bool = True
    base_intensity: NonNegative = 0.01  # relative thrust std far from any surface
    correlation_time: Positive = 0.05  # s, far from any surface
    order: Literal[1, 2] = 1  # 1: Ornstein-Uhlenbeck; 2: two stages (Dryden-like roll-off)
    ground: SurfaceTurbulence = SurfaceTurbulence()
    ceiling: SurfaceTurbulence = SurfaceTurbulence()
    wall: SurfaceTurbulence = SurfaceTurbulence()


@register
class Wake(Nuisance[WakeConfig]):
    """The rotor wake (module docstring). ``wake.enabled: false`` zeroes its intensity; it still takes
    its draws, so the other noise streams of a seed stay where they are."""

    name, section, Config = "wake", ("wake",), WakeConfig

    def __init__(self, config: WakeConfig, *, noise_scale: float, vehicle: VehicleContext):
        super().__init__(config, noise_scale=noise_scale, vehicle=vehicle)
        # every intensity times noise_scale; a disabled wake keeps its state but moves nothing
        self.scale = self.noise_scale * (1.0 if config.enabled else 0.0)

    @property
    def active(self) -> bool:
        return True

    def state_size(self) -> int:
        return 2 * self.rotors  # each rotor's two unit-variance stages

    def noise_per_substep(self) -> int:
        return self.rotors

    def params(self) -> np.ndarray:
        c, k = self.config, self.scale
        surfaces = (c.ground, c.ceiling, c.wall)
        return np.array(
            [
                self.timestep / c.correlation_time,
                k * c.base_intensity,
                *(k * s.gain for s in surfaces),
                *(s.bandwidth_gain for s in surfaces),
                float(c.order),
            ]
        )

    def reset(self, state: np.ndarray, rng: np.random.Generator) -> None:
        state[:] = rng.standard_normal(state.size)
        if self.config.order == 2:
            # start in the stationary distribution of the far-field pair: the second stage, a low-pass
            # of the first, has variance (1 + a^2) / (1 + a)^2 and covariance 1 / (1 + a) with it for
            # the stage decay a = exp(-dt / tau); each rotor keeps its two draws
            a = math.exp(-self.timestep / self.config.correlation_time)
            first, fresh = state[0::2].copy(), state[1::2].copy()
            state[1::2] = first / (1.0 + a) + fresh * a / (1.0 + a)

    def hold_steady(self, state: np.ndarray) -> None:
        # the mean, whatever correlation_time is set to: at the default 0.05 s the draw is gone
        # long before the position loop settles, and a slower wake is still a fluctuation
        state[:] = 0.0

    @staticmethod
    def kernel(
        rotors: int,
        state: Float64Pointer,
        p: Float64Pointer,
        noise: Float64Pointer,
        inputs: Float64Pointer,
        outputs: Float64Pointer,
    ) -> None:
        # p = [dt / tau, base, gain ground, ceiling, wall, bandwidth gain ground, ceiling, wall, order]
        for r in range(rotors):
            i = 2 * rotors + 3 * r
            sigma = p[1] + p[2] * inputs[i] + p[3] * inputs[i + 1] + p[4] * inputs[i + 2]
            quicken = 1.0 + p[5] * inputs[i] + p[6] * inputs[i + 1] + p[7] * inputs[i + 2]
            decay = math.exp(-p[0] * quicken)
            first = decay * state[2 * r] + math.sqrt(1.0 - decay * decay) * noise[r]
            state[2 * r] = first
            y = first
            if p[8] > 1.5:
                second = decay * state[2 * r + 1] + (1.0 - decay) * first
                state[2 * r + 1] = second
                y = second * (1.0 + decay) / math.sqrt(1.0 + decay * decay)
            outputs[r] = outputs[r] * (1.0 + sigma * y)
