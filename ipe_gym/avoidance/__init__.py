"""Collision avoidance from felt distances: the potential field of eq. (15), its distance sources,
the policies and the benchmark (paper section VII)."""

from typing import Any

# the built-in policies register on import, in the order the help and tables list them
# isort: off
from ipe_gym.avoidance import field_policies  # noqa: F401
from ipe_gym.avoidance import agent_policies  # noqa: F401

# isort: on
from ipe_gym.avoidance.field_policies import FieldPolicy
from ipe_gym.avoidance.policies import Policy, PolicySetup, make_policy, policy_names
from ipe_gym.avoidance.potential_field import Distances, PotentialField, load_avoidance_config, repulsion_speed

# the distance sources load PyTorch: imported on first use, so listing the policies stays quick
_SOURCES = ("EstimatorSource", "OracleSource", "PowerModelSource", "WallSide")


def __getattr__(name: str) -> Any:
    if name in _SOURCES:
        from ipe_gym.avoidance import sources

        return getattr(sources, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "Distances",
    "EstimatorSource",
    "FieldPolicy",
    "OracleSource",
    "Policy",
    "PolicySetup",
    "PotentialField",
    "PowerModelSource",
    "WallSide",
    "load_avoidance_config",
    "make_policy",
    "policy_names",
    "repulsion_speed",
]
