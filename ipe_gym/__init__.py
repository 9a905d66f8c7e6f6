"""ipe-gym: MuJoCo Gymnasium envs of quadrotors that feel ground, ceiling and wall.

``import ipe_gym`` registers the env ids: the sensing envs ``IPEGround-v0``, ``IPECeiling-v0``,
``IPEWall-v0`` and ``IPECeilingSim-v0``, and the goal tasks ``IPEGroundAvoid-v0``,
``IPECeilingAvoid-v0``, ``IPEWallAvoid-v0``, ``IPECourse-v0`` and ``IPEMaze-v0`` (``TASK_IDS``).
"""

from importlib.metadata import PackageNotFoundError, version

from ipe_gym.envs import ENV_IDS, TASK_IDS, register_envs

try:
    __version__ = version("ipe-gym")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0"

register_envs()

__all__ = ["ENV_IDS", "TASK_IDS", "__version__", "register_envs"]
