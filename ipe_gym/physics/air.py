"""Ambient air: slow drafts and quicker gusts of the room push the vehicle.

The air velocity w (world frame, m/s) is the sum of two Ornstein-Uhlenbeck processes per axis: a draft
(std ``draft_std`` horizontally, ``draft_vertical_std`` vertically, correlation time ``draft_time``)
and gusts (std ``gust_std`` on every axis, ``gust_time``). It acts on the vehicle as rotor drag,
F = drag * w horizontally, and vertically as the thrust change of a rotor at fixed speed in an
updraft, vertical_drag * w_z: the forces the moving air exerts on a vehicle that holds its position
(the vehicle's own speed, at most 0.25 m/s in the tasks, is not part
of this effect). ``noise_scale`` scales every std.
"""

from __future__ import annotations

import math

import numpy as np

from ipe_gym.components import NonNegative, Positive, register
from ipe_gym.kernels import Float64Pointer
from ipe_gym.physics.nuisance import Nuisance, NuisanceConfig


class AirConfig(NuisanceConfig):
    """``nuisance.air``: see the vehicle base YAML for units and sources."""

    draft_std: NonNegative = 0.1  # m/s, each horizontal axis
    draft_vertical_std: NonNegative = 0.05  # m/s
    draft_time: Positive = 10.0  # s
    gust_std: NonNegative = 0.05  # m/s, each axis
    gust_time: Positive = 0.5  # s
    drag: NonNegative = 0.035  # N per m/s, horizontal
    vertical_drag: NonNegative = 0.12  # N per m/s of updraft


@register
class Air(Nuisance[AirConfig]):
    """Room drafts and gusts (module docstring)."""

    name, Config = "air", AirConfig

    def state_size(self) -> int:
        return 6  # draft velocity (3), gust velocity (3), unit-variance

    def noise_per_substep(self) -> int:
        return 6

    def params(self) -> np.ndarray:
        c, k, dt = self.config, self.noise_scale, self.timestep
        draft, gust = math.exp(-dt / c.draft_time), math.exp(-dt / c.gust_time)
        return np.array(
            [
                draft,
                math.sqrt(1 - draft**2),
                gust,
                math.sqrt(1 - gust**2),
                k * c.draft_std,
                k * c.draft_std,
                k * c.draft_vertical_std,
                k * c.gust_std,
                c.drag,
                c.drag,
                c.vertical_drag,
            ]
        )

    def reset(self, state: np.ndarray, rng: np.random.Generator) -> None:
        state[:] = rng.standard_normal(6)

    def hold_steady(self, state: np.ndarray) -> None:
        # a gust (gust_time, 0.5 s by default) is gone before the loop settles; a draft (draft_time,
        # 10 s) is part of the room the vehicle has been hovering in, so it stays trimmed
        state[3:] = 0.0

    @staticmethod
    def kernel(
        rotors: int,
        state: Float64Pointer,
        p: Float64Pointer,
        noise: Float64Pointer,
        inputs: Float64Pointer,
        outputs: Float64Pointer,
    ) -> None:
        # p = [draft decay, draft drive, gust decay, gust drive, draft std x, y, z, gust std, drag x, y, z]
        f = 2 * rotors
        for k in range(3):
            state[k] = p[0] * state[k] + p[1] * noise[k]
            state[3 + k] = p[2] * state[3 + k] + p[3] * noise[3 + k]
            wind = p[4 + k] * state[k] + p[7] * state[3 + k]
            outputs[f + k] += p[8 + k] * wind
