"""Normalised motor command u in [0, 1] to thrust, and back.

The first-order lag of thrust behind command is MuJoCo's own actuator dynamics (``filterexact``,
time constant ``motor.time_constant``), so only the static curve lives here.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from ipe_gym.components import ComponentConfig, Positive, validate_config


@dataclass(frozen=True)
class ThrustCurve:
    """T = max_thrust * u**exponent (exponent 2: thrust grows with the square of rotor speed)."""

    max_thrust: float
    exponent: float

    def thrust_fraction(self, command: np.ndarray) -> np.ndarray:
        """T / T_max for commands u (clipped to [0, 1])."""
        return np.clip(command, 0.0, 1.0) ** self.exponent

    def command(self, thrust_fraction: np.ndarray) -> np.ndarray:
        """The command u whose thrust is ``thrust_fraction`` * T_max (clipped to [0, 1])."""
        return np.clip(thrust_fraction, 0.0, 1.0) ** (1.0 / self.exponent)


CURVE_EXPONENTS = {"quadratic": 2.0, "linear": 1.0}


class MotorConfig(ComponentConfig):
    """``motor``: see the vehicle base YAML for units and sources."""

    thrust_curve: Literal["quadratic", "linear"]
    max_thrust: Positive  # N per rotor
    time_constant: Positive  # s
    yaw_torque_ratio: Positive  # m, reaction torque per newton of thrust


def motor_config(motor: Mapping[str, Any]) -> MotorConfig:
    return validate_config(MotorConfig, motor, "motor")


def make_thrust_curve(motor: Mapping[str, Any]) -> ThrustCurve:
    """The thrust curve of the config section ``motor``."""
    c = motor_config(motor)
    return ThrustCurve(c.max_thrust, CURVE_EXPONENTS[c.thrust_curve])
