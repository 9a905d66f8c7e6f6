"""IPECeilingAvoid: start to goal past one ceiling obstacle (paper Fig. 8(b)), a goal task.

Scene: ``assets/scenes/ceiling_avoid.yaml``.
"""

from ipe_gym.envs.base import IPEEnv


class IPECeilingAvoidEnv(IPEEnv):
    """Fly start to goal past one ceiling obstacle; task, reward terms and reset randomization in the
    scene YAML (see :mod:`ipe_gym.envs.goal_task`); constructor arguments as :class:`ipe_gym.envs.base.IPEEnv`."""

    default_scene = "ceiling_avoid"
