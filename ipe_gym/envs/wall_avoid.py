"""IPEWallAvoid: start to goal past one wall obstacle (paper Fig. 8(c)), a goal task.

Scene: ``assets/scenes/wall_avoid.yaml``.
"""

from ipe_gym.envs.base import IPEEnv


class IPEWallAvoidEnv(IPEEnv):
    """Fly start to goal past one wall obstacle; task, reward terms and reset randomization in the
    scene YAML (see :mod:`ipe_gym.envs.goal_task`); constructor arguments as :class:`ipe_gym.envs.base.IPEEnv`."""

    default_scene = "wall_avoid"
