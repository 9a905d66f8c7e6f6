"""Motor and propeller variation: each rotor's thrust coefficient and motor time constant differ
from the nominal ones by a few percent, drawn at every reset (a rebuilt or re-propped vehicle).

Rotor r delivers ``k_r`` times the nominal thrust, k_r = 1 + thrust_spread * z, and follows its
command with the time constant tau_r = tau * (1 + time_constant_spread * z'), z, z' standard normal
(clipped to +-3). ``noise_scale`` scales both spreads. The lag is exact per substep: MuJoCo's
first-order actuator moves 1 - exp(-dt / tau) of the way to its target, this rotor
1 - exp(-dt / tau_r), so its response factor is their ratio.
"""

from __future__ import annotations

import numpy as np

from ipe_gym.components import NonNegative, register
from ipe_gym.kernels import Float64Pointer
from ipe_gym.physics.nuisance import Nuisance, NuisanceConfig


class MotorVariationConfig(NuisanceConfig):
    """``nuisance.motor_variation``: see the vehicle base YAML for units and sources."""

    thrust_spread: NonNegative = 0.06  # relative std of each rotor's thrust coefficient
    time_constant_spread: NonNegative = 0.1  # relative std of each motor's time constant


@register
class MotorVariation(Nuisance[MotorVariationConfig]):
    """Per-rotor thrust and time-constant mismatch (module docstring)."""

    name, Config = "motor_variation", MotorVariationConfig

    def state_size(self) -> int:
        return 2 * self.rotors  # thrust factor, response factor per rotor

    def factors(self, z_thrust: np.ndarray, z_lag: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Thrust and response factors for standard normals (clipped to +-3), ``noise_scale`` applied."""
        c, k = self.config, self.noise_scale
        thrust = 1.0 + k * c.thrust_spread * np.clip(z_thrust, -3.0, 3.0)
        tau = self.vehicle.motor_time_constant * (1.0 + k * c.time_constant_spread * np.clip(z_lag, -3.0, 3.0))
        dt, nominal = self.timestep, self.vehicle.motor_time_constant
        response = -np.expm1(-dt / np.maximum(tau, 0.05 * nominal)) / -np.expm1(-dt / nominal)
        return np.maximum(thrust, 0.05), response

    def reset(self, state: np.ndarray, rng: np.random.Generator) -> None:
        thrust, response = self.factors(rng.standard_normal(self.rotors), rng.standard_normal(self.rotors))
        state[0::2], state[1::2] = thrust, response

    @staticmethod
    def kernel(
        rotors: int,
        state: Float64Pointer,
        p: Float64Pointer,
        noise: Float64Pointer,
        inputs: Float64Pointer,
        outputs: Float64Pointer,
    ) -> None:
        for r in range(rotors):
            outputs[r] = outputs[r] * state[2 * r]
            outputs[rotors + r] = outputs[rotors + r] * state[2 * r + 1]
