"""ipe-gym: MuJoCo Gymnasium envs of quadrotors that feel ground, ceiling and wall.

``import ipe_gym`` registers the env ids (``IPEGround-v0``, ``IPECeiling-v0``, ``IPEWall-v0``,
``IPECeilingSim-v0``, ``IPECourse-v0``, ``IPEMaze-v0``).
"""

from importlib.metadata import PackageNotFoundError, version

from ipe_gym.envs import ENV_IDS, register_envs

try:
    __version__ = version("ipe-gym")
except PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0"

register_envs()

__all__ = ["ENV_IDS", "__version__", "register_envs"]
