"""In-proximity-effect physics: pure NumPy, no MuJoCo.

- ``proximity``: IPE model components; thrust ratio T/T_inf of a rotor near a surface below or above.
- ``wall``: horizontal force and torque of a rotor near a wall.
- ``motors``: normalised command to thrust.
- ``nuisance``: nuisance-effect components, in this order: ``wake`` (seeded time-correlated rotor-wake
  fluctuations growing near surfaces), ``battery``, ``motor_variation``, ``payload``, ``air`` (drafts and
  gusts), ``imu_vibration``.
- ``rays``: where the rays that measure distances sit on each rotor disk.
- ``effects``: per-rotor effects of all surfaces from the ray distances.
"""

from ipe_gym.physics.effects import ProximityEffects, RotorEffects
from ipe_gym.physics.nuisance import Nuisance, NuisanceConfig
from ipe_gym.physics.proximity import (
    CheesemanBennett,
    Exponential,
    IPEModel,
    MomentumCeiling,
    NoEffect,
    make_ipe_model,
    model_classes,
)
from ipe_gym.physics.surfaces import SURFACES

# isort: off
# the nuisance effects run, and take their draws, in registration order: the wake first
from ipe_gym.physics.wake import Wake
from ipe_gym.physics.battery import Battery
from ipe_gym.physics.motor_variation import MotorVariation
from ipe_gym.physics.payload import Payload
from ipe_gym.physics.air import Air
from ipe_gym.physics.imu_vibration import ImuVibration

# isort: on
from ipe_gym.physics.wall import ExponentialWall, NoWallEffect

__all__ = [
    "SURFACES",
    "Air",
    "Battery",
    "ImuVibration",
    "MotorVariation",
    "Payload",
    "Wake",
    "CheesemanBennett",
    "Exponential",
    "ExponentialWall",
    "IPEModel",
    "MomentumCeiling",
    "NoEffect",
    "NoWallEffect",
    "Nuisance",
    "NuisanceConfig",
    "ProximityEffects",
    "RotorEffects",
    "make_ipe_model",
    "model_classes",
]
