"""IPEProcedural: a new obstacle layout at every reset (:mod:`ipe_gym.layouts`), a one-goal task.

Scene: ``assets/scenes/procedural.yaml``.
"""

from ipe_gym.envs.base import IPEEnv


class IPEProceduralEnv(IPEEnv):
    """Procedural layouts of ramps, ceiling plates and features and walls (cf134); constructor
    arguments as :class:`ipe_gym.envs.base.IPEEnv`, with ``layout_split`` (``"train"`` or
    ``"test"``, default test) and ``difficulty`` (0-3, default 1)."""

    default_scene = "procedural"
