"""Payload: the vehicle carries a little more or less mass than its model, off its centre, drawn at
every reset (a different pack, a re-strapped battery, a marker moved).

The extra mass m_p (kg, normal with ``mass_std``, clipped so the vehicle keeps at least half its
mass) sits at the body-frame offset (x, y, ``offset_z``) with x, y normal with ``offset_std``. It acts
as its weight, -m_p g along world z, applied at that point (so also a torque); its inertia is
neglected (a few percent of the vehicle's). ``noise_scale`` scales both spreads.
"""

from __future__ import annotations

import numpy as np

from ipe_gym.components import Finite, NonNegative, register
from ipe_gym.kernels import Float64Pointer
from ipe_gym.physics.nuisance import Nuisance, NuisanceConfig


class PayloadConfig(NuisanceConfig):
    """``nuisance.payload``: see the vehicle base YAML for units and sources."""

    mass_std: NonNegative = 0.003  # kg
    offset_std: NonNegative = 0.004  # m, of each horizontal coordinate of the centre of mass
    offset_z: Finite = 0.0  # m


@register
class Payload(Nuisance[PayloadConfig]):
    """A per-episode payload mass and offset (module docstring)."""

    name, Config = "payload", PayloadConfig

    def state_size(self) -> int:
        return 4  # mass (kg), offset x, y, z (m, body frame)

    def params(self) -> np.ndarray:
        return np.array([self.vehicle.gravity])

    def reset(self, state: np.ndarray, rng: np.random.Generator) -> None:
        c, k = self.config, self.noise_scale
        z = rng.standard_normal(3)
        state[0] = max(k * c.mass_std * z[0], -0.5 * self.vehicle.mass)
        state[1], state[2], state[3] = k * c.offset_std * z[1], k * c.offset_std * z[2], c.offset_z

    @staticmethod
    def kernel(
        rotors: int,
        state: Float64Pointer,
        p: Float64Pointer,
        noise: Float64Pointer,
        inputs: Float64Pointer,
        outputs: Float64Pointer,
    ) -> None:
        rot = 5 * rotors
        weight = -state[0] * p[0]
        # the offset in the world frame: R @ offset
        wx = inputs[rot] * state[1] + inputs[rot + 1] * state[2] + inputs[rot + 2] * state[3]
        wy = inputs[rot + 3] * state[1] + inputs[rot + 4] * state[2] + inputs[rot + 5] * state[3]
        f = 2 * rotors
        outputs[f + 2] += weight
        # torque = offset x (0, 0, weight)
        outputs[f + 3] += wy * weight
        outputs[f + 4] -= wx * weight
