"""Propeller vibration in the IMU: each rotor shakes the airframe once per revolution (its imbalance)
and ``blades`` times per revolution (blade passage), and the IMU samples that shaking.

Rotor r turns at f_r = max_rotor_speed * sqrt(T_r / T_max) revolutions per second (thrust goes as the
square of speed), its phase integrated substep by substep. Its imbalance force grows as speed squared,
so every amplitude is given at hover and scales with T_r / T_hover: the 1/rev force rotates in the rotor
plane (``acc_imbalance`` on body x and y, ``gyro_imbalance`` on the body rates about x and y), the
blade-pass line acts along the thrust axis (``acc_blade_pass`` on body z). Each rotor's amplitude is
scaled at a reset by ``|1 + amplitude_spread * z|`` and its phase drawn uniformly.

Aliasing is honest: the vibration is evaluated only at the sample instants, and no anti-aliasing
filter is modelled (an assumption; the BMI088's digital filters are configurable). A 620 Hz blade
pass sampled at 500 Hz shows at 120 Hz; at the accelerometer's 100 Hz it folds to 20 Hz.
``noise_scale`` scales every amplitude.
"""

from __future__ import annotations

import math
from typing import Annotated

import numpy as np
from pydantic import Field

from ipe_gym.components import NonNegative, Positive, register
from ipe_gym.kernels import Float64Pointer
from ipe_gym.physics.nuisance import Nuisance, NuisanceConfig


class ImuVibrationConfig(NuisanceConfig):
    """``nuisance.imu_vibration``: see the vehicle base YAML for units and sources."""

    max_rotor_speed: Positive = 500.0  # rev/s at full thrust (30 000 rpm)
    blades: Annotated[int, Field(ge=1, strict=True)] = 2
    acc_imbalance: NonNegative = 0.3  # m/s^2 at hover, 1/rev, body x and y
    acc_blade_pass: NonNegative = 0.15  # m/s^2 at hover, blades/rev, body z
    gyro_imbalance: NonNegative = 0.02  # rad/s at hover, 1/rev, body x and y
    amplitude_spread: NonNegative = 0.3  # relative std of each rotor's amplitude per episode


@register
class ImuVibration(Nuisance[ImuVibrationConfig]):
    """Rotor vibration sampled by the IMU (module docstring)."""

    name, Config = "imu_vibration", ImuVibrationConfig

    def state_size(self) -> int:
        return 2 * self.rotors  # phase (rad), amplitude factor, per rotor

    def params(self) -> np.ndarray:
        c, k = self.config, self.noise_scale
        return np.array(
            [
                self.timestep,
                c.max_rotor_speed,
                float(c.blades),
                k * c.acc_imbalance,
                k * c.acc_blade_pass,
                k * c.gyro_imbalance,
                self.vehicle.hover_fraction,
            ]
        )

    def reset(self, state: np.ndarray, rng: np.random.Generator) -> None:
        phase = rng.uniform(0.0, 2.0 * np.pi, self.rotors)
        amplitude = np.abs(1.0 + self.config.amplitude_spread * rng.standard_normal(self.rotors))
        state[0::2], state[1::2] = phase, amplitude

    @staticmethod
    def kernel(
        rotors: int,
        state: Float64Pointer,
        p: Float64Pointer,
        noise: Float64Pointer,
        inputs: Float64Pointer,
        outputs: Float64Pointer,
    ) -> None:
        # p = [dt, max rev/s, blades, acc 1/rev, acc blade pass, gyro 1/rev, hover fraction]
        acc, gyro = 2 * rotors + 6, 2 * rotors + 9
        for r in range(rotors):
            thrust = max(inputs[rotors + r], 0.0)
            phase = state[2 * r] + 2.0 * math.pi * p[1] * math.sqrt(thrust) * p[0]
            phase = phase - 2.0 * math.pi * math.floor(phase / (2.0 * math.pi))
            state[2 * r] = phase
            size = state[2 * r + 1] * thrust / p[6]
            spin = 1.0 if r % 2 == 0 else -1.0  # neighbouring rotors turn the other way
            c, s = math.cos(phase), spin * math.sin(phase)
            outputs[acc] += p[3] * size * c
            outputs[acc + 1] += p[3] * size * s
            outputs[acc + 2] += p[4] * size * math.sin(p[2] * phase)
            outputs[gyro] += p[5] * size * s
            outputs[gyro + 1] += p[5] * size * c
