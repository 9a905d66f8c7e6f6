"""Flight stack, batched over envs: sensor models, the state estimator, the cascaded PID and mixer."""

from ipe_gym.flight.control import AttitudeRateController, Mixer, PositionController
from ipe_gym.flight.estimator import AttitudeEKF, TranslationObserver
from ipe_gym.flight.rotations import euler_from_quat, quat_multiply, rotation_from_quat

__all__ = [
    "AttitudeEKF",
    "AttitudeRateController",
    "Mixer",
    "PositionController",
    "TranslationObserver",
    "euler_from_quat",
    "quat_multiply",
    "rotation_from_quat",
]
