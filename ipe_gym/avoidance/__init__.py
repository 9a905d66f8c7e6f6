"""Collision avoidance from felt distances: the potential field of eq. (15), its distance sources,
the policies and the benchmark (paper section VII)."""

from ipe_gym.avoidance.policies import POLICY_NAMES, FieldPolicy, make_policy
from ipe_gym.avoidance.potential_field import (
    Distances,
    PotentialField,
    load_avoidance_config,
    repulsion_speed,
)
from ipe_gym.avoidance.sources import (
    EstimatorSource,
    OracleSource,
    PowerModelSource,
    WallSide,
)

__all__ = [
    "POLICY_NAMES",
    "Distances",
    "EstimatorSource",
    "FieldPolicy",
    "OracleSource",
    "PotentialField",
    "PowerModelSource",
    "WallSide",
    "load_avoidance_config",
    "make_policy",
    "repulsion_speed",
]
