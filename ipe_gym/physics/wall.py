"""In-wall effect of one rotor: a horizontal force toward the wall and a torque into it.

Form chosen (the paper's eq. (4) leaves gamma_h empirical): both scale with the rotor's thrust and
decay exponentially with the normalised wall distance x = d_w / R,

    F_h = force_ratio  * exp(-decay * x) * T                (N, toward the wall)
    tau = torque_ratio * exp(-decay * x) * T * R            (N m, tilting the thrust toward the wall)

so the vehicle is pulled into the wall and rolled toward it (paper, section II and Fig. 2(c)); the
attitude loop must then command the rotors nearest the wall harder than the far ones, which is the
motor-pair difference of Fig. 2(f). A model's ``kernel(x, p, out)`` writes the two
coefficients (force per newton of thrust, torque per newton of thrust and metre of rotor radius);
calling the model on an array returns both as arrays.
"""

from __future__ import annotations

import math

from ipe_gym.components import ComponentConfig, NonNegative, Positive, register
from ipe_gym.kernels import Float64Pointer
from ipe_gym.physics.proximity import IPEModel


@register
class ExponentialWall(IPEModel):
    """Exponentially decaying in-wall force and torque (module docstring)."""

    name, family = "exponential_wall", "wall"

    class Config(ComponentConfig):
        force_ratio: NonNegative = 0.03  # horizontal force per newton of thrust at the wall
        torque_ratio: NonNegative = 0.287  # torque per newton of thrust and metre of radius at the wall
        decay: Positive = 0.5  # per rotor radius of distance

    @staticmethod
    def kernel(x: float, p: Float64Pointer, out: Float64Pointer) -> None:
        shape = math.exp(-p[2] * x)
        out[0] = p[0] * shape
        out[1] = p[1] * shape


@register
class NoWallEffect(IPEModel):
    """No in-wall effect."""

    name, family = "none", "wall"

    class Config(ComponentConfig):
        pass

    @staticmethod
    def kernel(x: float, p: Float64Pointer, out: Float64Pointer) -> None:
        out[0] = 0.0
        out[1] = 0.0
