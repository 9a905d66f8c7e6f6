"""IPECeilingSim: the quadrotor near a ceiling, the paper's simulation study (quad1250).

Scene: ``assets/scenes/ceiling_sim.yaml``.
"""

from ipe_gym.envs.base import IPEEnv


class IPECeilingSimEnv(IPEEnv):
    """Near a ceiling, the paper's simulation study (quad1250).

    Constructor arguments as :class:`ipe_gym.envs.base.IPEEnv`.
    """

    default_scene = "ceiling_sim"
