"""Battery discharge: the pack's voltage sags over a flight and under load, so the same command gives
less thrust and the hover command rises.

A rotor's thrust goes as the square of its motor voltage, duty * V (fixed-pitch propeller, speed
proportional to voltage), and the thrust curve's ``max_thrust`` holds at ``reference_voltage``, so
without compensation each rotor's thrust is multiplied by (V / V_ref)^2. With ``compensation: true``
the firmware scales the duty by V_ref / V_measured (at most to full duty), as the Crazyflie's battery
compensation does, from a low-passed voltage reading; the command then stays where it was until the
duty saturates or the reading lags the load.

The pack: ``cells`` LiPo cells whose open-circuit voltage follows ``open_circuit_voltage`` (per cell,
at state of charge 0, 0.1, ..., 1), minus ``internal_resistance`` times the current. The current is
the hover current (capacity / hover endurance) times (total thrust / hover thrust)^1.5, the
momentum-theory power law. The state of charge at a reset is drawn uniformly from
``initial_charge``. ``noise_scale`` scales the voltage's deviation from V_ref (0: no effect).
"""

from __future__ import annotations

from typing import Annotated, Any

import numpy as np
from pydantic import Field

from ipe_gym.components import NonNegative, Positive, register
from ipe_gym.kernels import Float64Pointer
from ipe_gym.physics.nuisance import Nuisance, NuisanceConfig

CURVE_POINTS = 11  # open-circuit voltage at state of charge 0, 0.1, ..., 1

Fraction = Annotated[float, Field(ge=0, le=1, allow_inf_nan=False)]


class BatteryConfig(NuisanceConfig):
    """``nuisance.battery``: see the vehicle base YAML for units and sources."""

    cells: Annotated[int, Field(ge=1, strict=True)] = 2
    capacity: Positive = 1.1  # Ah
    hover_endurance: Positive = 840.0  # s of hover on a full pack
    internal_resistance: NonNegative = 0.06  # ohm, pack and leads
    reference_voltage: Positive = 7.6  # V at which motor.max_thrust holds
    initial_charge: Annotated[list[Fraction], Field(min_length=2, max_length=2)] = [0.4, 1.0]
    compensation: bool = False
    measurement_time_constant: Positive = 0.1  # s, low-pass of the firmware's voltage reading
    open_circuit_voltage: Annotated[list[Positive], Field(min_length=CURVE_POINTS, max_length=CURVE_POINTS)] = [
        3.27,
        3.69,
        3.73,
        3.77,
        3.79,
        3.82,
        3.87,
        3.92,
        3.98,
        4.06,
        4.20,
    ]


@register
class Battery(Nuisance[BatteryConfig]):
    """The pack's discharge (module docstring)."""

    name, Config = "battery", BatteryConfig

    def __init__(self, config: BatteryConfig, **kwargs: Any) -> None:
        super().__init__(config, **kwargs)
        low, high = config.initial_charge
        if low > high:
            raise ValueError(
                "config key 'nuisance.battery.initial_charge' must be [low, high] with low <= high, "
                f"got {config.initial_charge}"
            )
        if np.any(np.diff(config.open_circuit_voltage) < 0):
            raise ValueError("config key 'nuisance.battery.open_circuit_voltage' must not fall with the charge")

    def hover_current(self) -> float:
        """A, the mean current of a hover that empties the pack in ``hover_endurance``."""
        return self.config.capacity * 3600.0 / self.config.hover_endurance

    def terminal_voltage(self, charge: float | np.ndarray, current: float | np.ndarray) -> np.ndarray:
        """Pack voltage (V) at a state of charge and a current (A), before ``noise_scale``."""
        curve = self.config.cells * np.asarray(self.config.open_circuit_voltage)
        ocv = np.interp(charge, np.linspace(0.0, 1.0, CURVE_POINTS), curve)
        return ocv - self.config.internal_resistance * np.asarray(current)

    def state_size(self) -> int:
        return 3  # state of charge, measured voltage (V), voltage now (V)

    def params(self) -> np.ndarray:
        c, v = self.config, self.vehicle
        return np.array(
            [
                v.timestep,
                c.capacity * 3600.0,
                self.hover_current(),
                v.rotors * v.hover_fraction,
                c.internal_resistance,
                float(c.compensation),
                c.reference_voltage,
                float(np.exp(-v.timestep / c.measurement_time_constant)),
                self.noise_scale,
                *(c.cells * np.asarray(c.open_circuit_voltage)),
            ]
        )

    def reset(self, state: np.ndarray, rng: np.random.Generator) -> None:
        low, high = self.config.initial_charge
        charge = rng.uniform(low, high)
        v_ref = self.config.reference_voltage
        voltage = v_ref + self.noise_scale * (float(self.terminal_voltage(charge, self.hover_current())) - v_ref)
        state[:] = (charge, voltage, voltage)

    @staticmethod
    def kernel(
        rotors: int,
        state: Float64Pointer,
        p: Float64Pointer,
        noise: Float64Pointer,
        inputs: Float64Pointer,
        outputs: Float64Pointer,
    ) -> None:
        # p = [dt, capacity (A s), hover current (A), hover thrust fraction summed over rotors,
        #      resistance (ohm), compensation, V_ref, measurement decay, scale, pack OCV curve (11)]
        total = 0.0
        for r in range(rotors):
            total += max(inputs[rotors + r], 0.0)
        current = p[2] * (total / p[3]) ** 1.5
        charge = max(state[0] - current * p[0] / p[1], 0.0)
        state[0] = charge
        x = min(charge, 1.0) * 10.0  # CURVE_POINTS - 1 intervals
        k = min(int(x), 9)
        ocv = p[9 + k] + (x - k) * (p[10 + k] - p[9 + k])
        voltage = p[6] + p[8] * (ocv - p[4] * current - p[6])
        state[2] = voltage
        state[1] = p[7] * state[1] + (1.0 - p[7]) * voltage
        for r in range(rotors):
            if p[5] > 0.5:
                u = max(inputs[r], 1e-12) ** 0.5
                duty = min(1.0, u * p[6] / state[1])
                factor = duty * voltage / (p[6] * u)
            else:
                factor = voltage / p[6]
            outputs[r] = outputs[r] * factor * factor
