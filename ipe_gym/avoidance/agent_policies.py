"""The saved-agent policies ``ppo`` and ``sac``: a trained stable-baselines3 agent flown through
:class:`ipe_gym.avoidance.agents.AgentPolicy`, which reads only its ``agent.json`` and ``agent.pt``."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ipe_gym.avoidance.policies import Policy, PolicySetup
from ipe_gym.components import register

if TYPE_CHECKING:  # for annotations only: this loads PyTorch
    from ipe_gym.avoidance.agents import AgentPolicy


class SavedAgentPolicy(Policy):
    """A trained stable-baselines3 agent of algorithm ``name``, loaded by
    :class:`ipe_gym.avoidance.agents.AgentPolicy` (which runs no code from the agent's files)."""

    needs_agents = True
    argument = "PATH"

    def __init__(self, agent: AgentPolicy):
        self.agent = agent
        self.needs_oracle = agent.needs_oracle  # as the agent was trained
        self.sensing_channels = agent.sensing_channels  # a residual agent's base reads its estimator's

    @classmethod
    def build(cls, setup: PolicySetup) -> SavedAgentPolicy:
        from ipe_gym.avoidance.agents import AgentPolicy

        if setup.argument:
            policy = cls(AgentPolicy(setup.argument, task=setup.task))
            # named by its folder, so several agents of one algorithm tell apart in a table
            policy.label = f"{cls.name}:{Path(setup.argument).name}"
            return policy
        return cls(AgentPolicy(setup.agents_folder() / f"{cls.name}_{setup.task}", task=setup.task))

    def reset(self, observation: Mapping[str, np.ndarray], info: Mapping[str, Any]) -> None:
        self.agent.reset(observation, info)

    def act(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        return self.agent.act(observation)


@register
class PPOPolicy(SavedAgentPolicy):
    name = "ppo"
    summary = "a trained PPO agent: <agents>/ppo_<task>, or ppo=PATH"


@register
class SACPolicy(SavedAgentPolicy):
    name = "sac"
    summary = "a trained SAC agent: <agents>/sac_<task>, or sac=PATH"
