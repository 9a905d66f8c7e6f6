"""A field policy as the base of a residual RL agent: the agent adds a correction to its action.

:class:`ResidualBase` flies one instance of a registered field policy per vehicle (``pf-temporal``
on a models folder, say) and gives, per step, its action and what it sensed. A residual agent sees
its usual encoded observation plus :data:`FEATURES` values from the base, and the env flies
``clip(base action + scale * agent action, -1, 1)``; with ``max_speed`` set, that sum is first
shortened to at most the base's own speed or ``max_speed``, whichever is larger, so the agent can
steer the base and help it along when it creeps, but not fly faster than the base's approach. The
base reads the IPE signals only (its estimator's inputs), so the agent does too. Training wires it into
:class:`ipe_gym.avoidance.sb3_env.SB3VectorEnv`; the benchmark into
:class:`ipe_gym.avoidance.agents.AgentPolicy`; both through this class, so the two fly the same
base. Residual policy learning: Silver et al. 2018 (arXiv:1812.06298), Johannink et al. 2019.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ipe_gym.components import REGISTRY

#: How many values a residual agent sees from its base, after its encoded observation. In order, the
#: base's action (3, in [-1, 1]); each surface's proximity exp(-d / PROXIMITY_SCALE) (3, ground,
#: ceiling, wall; 1 at contact, 0 with nothing sensed); the wall's direction in the world's x, y (2,
#: zero if unknown).
FEATURES = 8
#: The proximities' length scale in m, 2.6 R of cf134; at the field's 4-5 R zone they read 0.15-0.21.
PROXIMITY_SCALE = 0.1


class ResidualBase:
    """``n`` instances of the registered field policy ``spec`` on ``task``, one per vehicle.

    Args:
        spec: a registered policy name that is not a saved agent (``pf-temporal``, ``pf-oracle``, ...).
        task: the avoidance task whose field settings (``senses``) the base uses.
        models: the models folder the base policy reads (``pf-temporal``: its temporal estimator).
        config: overrides of ``assets/avoidance.yaml`` for the base, as the benchmark's ``--config``.
        scale: how much of the agent's action is added, in the env's normalised action units.
        n: vehicles.
        max_speed: m/s, the cap on the flown speed where the base flies slower (None: no cap beyond
            the action range). The base's own faster actions, a push away from a surface, are kept.
    """

    def __init__(
        self,
        spec: str,
        task: str,
        models: str | Path | None = None,
        config: Any = None,
        scale: float = 0.5,
        n: int = 1,
        max_speed: float | None = None,
    ):
        from ipe_gym.avoidance.episodes import task_env_info
        from ipe_gym.avoidance.policies import make_policy, policy_names

        if spec not in policy_names():
            raise ValueError(f"residual base {spec!r} is not a registered policy; known: {', '.join(policy_names())}")
        if REGISTRY.get("policy", spec).needs_agents:
            raise ValueError(f"residual base {spec!r} is a saved agent; the base must be a field policy")
        if isinstance(scale, bool) or not isinstance(scale, (int, float)) or not 0 < scale <= 2:
            raise ValueError(f"residual scale must be a number in (0, 2], got {scale!r}")
        if max_speed is not None and (
            isinstance(max_speed, bool) or not isinstance(max_speed, (int, float)) or not 0 < max_speed < np.inf
        ):
            raise ValueError(f"residual max_speed must be a positive number of m/s or null, got {max_speed!r}")
        self.spec, self.task, self.config, self.scale, self.n = spec, task, config, float(scale), n
        self.models = None if models is None else Path(models)
        info = task_env_info(task)
        self.max_speed = None if max_speed is None else float(max_speed)
        # in the env's action units, which are m/s over the env's max_speed on every axis
        self._speed_limit = None if max_speed is None else float(max_speed) / float(info["max_speed"])
        self.policies = [make_policy(spec, task, info, models=self.models, config=config) for _ in range(n)]
        first = self.policies[0]
        self.needs_oracle = bool(first.needs_oracle)
        self.sensing_channels = tuple(first.sensing_channels)
        self.features = np.zeros((n, FEATURES), np.float32)
        self.actions = self.features[:, :3]  # a view: the base's action is the features' first three

    def describe(self) -> dict[str, Any]:
        """What ``agent.json`` stores to rebuild this base (:meth:`from_description`)."""
        return {
            "policy": self.spec,
            "models": None if self.models is None else str(self.models),
            "scale": self.scale,
            "config": self.config,
            "max_speed": self.max_speed,
        }

    @classmethod
    def from_description(
        cls, description: Any, task: str, folder: Path | None = None, key: str = "residual", n: int = 1
    ) -> ResidualBase:
        """The base that ``agent.json``'s ``residual`` section (:meth:`describe`) describes, for ``n``
        vehicles on ``task`` (the benchmark's); its models folder as stored, else in ``folder``."""
        known = ("policy", "models", "scale", "config", "max_speed")
        if not isinstance(description, dict):
            raise ValueError(f"{key} must be a mapping with {', '.join(known)}")
        unknown = sorted(set(description) - set(known))
        if unknown:
            raise ValueError(f"unknown key '{key}.{unknown[0]}' (known: {', '.join(known)})")
        spec, models = description.get("policy"), description.get("models")
        if not isinstance(spec, str):
            raise ValueError(f"{key}.policy must name a registered field policy, got {spec!r}")
        if models is not None:
            if not isinstance(models, str):
                raise ValueError(f"{key}.models must be a folder's path, got {models!r}")
            # as stored (absolute, or relative to where it was trained), else beside the agent
            candidates = [Path(models)] + ([] if folder is None else [folder / Path(models).name])
            found = next((p for p in candidates if p.is_dir()), None)
            if found is None:
                raise FileNotFoundError(f"the models folder {models} of residual agent {folder} does not exist")
            models = str(found)
        scale, max_speed = description.get("scale", 0.5), description.get("max_speed")  # agents before it: no cap
        return cls(spec, task, models, description.get("config"), scale, n=n, max_speed=max_speed)

    def env_config(self) -> dict[str, Any]:
        """The env config override that observes the task's channels and those the base reads."""
        from ipe_gym.avoidance.episodes import observed_channels

        return {"observations": {"channels": observed_channels(self.task, self.sensing_channels)}}

    def reset(self, index: int, observation: Mapping[str, np.ndarray], info: Mapping[str, Any]) -> None:
        self.policies[index].reset(observation, info)

    def update(self, index: int, observation: Mapping[str, np.ndarray]) -> None:
        """Vehicle ``index``'s base action and features for this step's (single-vehicle) observation."""
        policy = self.policies[index]
        self.actions[index] = policy.act(observation)
        sensed = getattr(policy, "last", None)  # a field policy's Distances; None: it senses nothing
        if sensed is None:
            self.features[index, 3:] = 0.0
        else:
            d = np.array([sensed.ground, sensed.ceiling, sensed.wall])
            self.features[index, 3:6] = np.exp(-d / PROXIMITY_SCALE)  # exp(-inf) = 0: nothing sensed
            self.features[index, 6:8] = sensed.wall_direction[:2]

    def combine(self, agent_actions: np.ndarray) -> np.ndarray:
        """The env's actions: the base's plus ``scale`` times the agent's, no faster than the base or
        ``max_speed`` (when set), clipped to [-1, 1]."""
        combined = self.actions + self.scale * np.asarray(agent_actions)
        if self._speed_limit is not None:
            speed = np.linalg.norm(combined, axis=-1, keepdims=True)
            limit = np.maximum(np.linalg.norm(self.actions, axis=-1, keepdims=True), self._speed_limit)
            combined *= np.minimum(1.0, limit / np.maximum(speed, np.finfo(float).tiny))
        return np.clip(combined, -1.0, 1.0).astype(np.float32)


def vehicle_observation(observation: Mapping[str, np.ndarray], index: int) -> dict[str, np.ndarray]:
    """Vehicle ``index``'s observation from a vector env's batched one."""
    return {key: value[index] for key, value in observation.items()}
