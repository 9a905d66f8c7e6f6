"""IPEGroundAvoid: start to goal past one ground obstacle (paper Fig. 8(a)), a goal task.

Scene: ``assets/scenes/ground_avoid.yaml``.
"""

from ipe_gym.envs.base import IPEEnv


class IPEGroundAvoidEnv(IPEEnv):
    """Fly start to goal past one ground obstacle; task, reward terms and reset randomization in the
    scene YAML (see :mod:`ipe_gym.envs.goal_task`); constructor arguments as :class:`ipe_gym.envs.base.IPEEnv`."""

    default_scene = "ground_avoid"
