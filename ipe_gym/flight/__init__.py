"""Flight stack: sensor noise models, the state estimator, the cascaded PID and mixer, and the
rotation helpers they share. Each has a compiled per-vehicle kernel the simulator's loop calls."""

from ipe_gym.flight.control import AttitudeRateController, Mixer, PositionController
from ipe_gym.flight.estimator import AttitudeEKF, TranslationObserver
from ipe_gym.flight.rotations import qeuler, qexp, qmul, quat_from_euler, wrap_angle

__all__ = [
    "AttitudeEKF",
    "AttitudeRateController",
    "Mixer",
    "PositionController",
    "TranslationObserver",
    "qeuler",
    "qexp",
    "qmul",
    "quat_from_euler",
    "wrap_angle",
]
