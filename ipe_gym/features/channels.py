"""Names of the scalar signal channels of the paper's signals, one per element of each observation key.

The paper's signals are the sensing channels every env observes by default (``observations.channels``
of ``assets/vehicles/base.yaml``); their column names come from the channel components
(:mod:`ipe_gym.envs.channels`), for the paper's four-rotor vehicles. An env with other channels or
rotors records its own columns (``env.channels``).
"""

from __future__ import annotations

from ipe_gym.envs.channels import columns_of
from ipe_gym.vehicles import base_config

CHANNELS: dict[str, tuple[str, ...]] = columns_of(base_config()["observations"]["channels"])
#: every signal column, in observation order
ALL_CHANNELS: tuple[str, ...] = tuple(name for names in CHANNELS.values() for name in names)
