"""In-proximity-effect physics: pure NumPy, no MuJoCo.

- ``proximity``: thrust ratio T/T_inf of a rotor at distance d from a surface below or above.
- ``wall``: horizontal force and torque of a rotor near a wall.
- ``motors``: normalised command to thrust.
- ``wake``: seeded, time-correlated rotor-wake fluctuations.
- ``rays``: where the rays that measure distances sit on each rotor disk.
- ``effects``: per-rotor effects of all surfaces from the ray distances.
"""

from ipe_gym.physics.effects import ProximityEffects, RotorEffects
from ipe_gym.physics.proximity import (
    THRUST_RATIO_MODELS,
    CheesemanBennett,
    Exponential,
    MomentumCeiling,
    NoEffect,
    make_thrust_ratio_model,
)
from ipe_gym.physics.wall import WALL_MODELS, ExponentialWall, NoWallEffect, make_wall_model

__all__ = [
    "THRUST_RATIO_MODELS",
    "WALL_MODELS",
    "CheesemanBennett",
    "Exponential",
    "ExponentialWall",
    "MomentumCeiling",
    "NoEffect",
    "NoWallEffect",
    "ProximityEffects",
    "RotorEffects",
    "make_thrust_ratio_model",
    "make_wall_model",
]
