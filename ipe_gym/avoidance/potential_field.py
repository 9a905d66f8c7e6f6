"""The potential-field controller of the paper's Fig. 3 and eq. (15).

The outer loop tracks the goal with an attractive velocity; each estimated distance d^_o adds a
repulsive velocity v_o (eq. (15)) pointing away from its surface: up for the ground, down for the
ceiling, away from the wall in the horizontal plane. The sum, clipped to the env's speed, is the
velocity action: it moves the position setpoint, as eq. (15)'s v_o "affects the next desired position".
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ipe_gym.asset_files import asset_root
from ipe_gym.components import ComponentConfig, NonNegative, Positive, validate_config
from ipe_gym.config import ConfigSource, as_mapping, load_yaml, merge
from ipe_gym.physics.surfaces import SURFACES, Surface

# unit repulsion directions of the horizontal surfaces (world frame)
AWAY_FROM = {"ground": np.array([0.0, 0.0, 1.0]), "ceiling": np.array([0.0, 0.0, -1.0])}


def repulsion_speed(distance: np.ndarray | float, r: float, s: float, beta: float) -> np.ndarray:
    """Eq. (15): the repulsive speed (m/s) at estimated distance ``distance`` (m); r, s in m, beta in 1/s.

    As written in the paper: beta (r + s) below r, beta (r + s - d) from r to r + s, 0 beyond; so the
    speed rises linearly to beta s at d = r and then steps up to its maximum beta (r + s)."""
    d = np.asarray(distance, dtype=float)
    inside = np.where(d < r, beta * (r + s), beta * (r + s - d))
    return np.where(d > r + s, 0.0, inside)


class Repulsion(ComponentConfig):
    """Eq. (15)'s parameters for one obstacle: r and s in m, beta in 1/s."""

    r: NonNegative
    s: Positive
    beta: Positive


class Attraction(ComponentConfig):
    gain: Positive  # 1/s, velocity toward the goal per metre of goal error
    max_speed: Positive  # m/s


class Repulsions(ComponentConfig):
    """eq. (15)'s parameters of every surface of SURFACES, one field each (a missing one is named)."""

    ground: Repulsion
    ceiling: Repulsion
    wall: Repulsion


class AvoidanceConfig(ComponentConfig):
    """``assets/avoidance.yaml`` (see it for units and sources); ``policies`` is each policy's own."""

    attraction: Attraction
    repulsion: Repulsions
    estimate_rate_hz: Positive
    wall_side_lowpass_hz: Positive
    wall_side_threshold: NonNegative
    senses: dict[str, list[Surface]]
    policies: dict[str, dict[str, Any]]


def load_avoidance_config(config: ConfigSource = None) -> dict[str, Any]:
    """``assets/avoidance.yaml`` with the user's overrides (mapping or YAML path); bad keys are ValueErrors.

    ``policies`` (name -> settings) is passed on as given: each policy validates its own section."""
    overrides = as_mapping(config)
    policies = overrides.pop("policies", None) or {}
    if not isinstance(policies, Mapping) or not all(isinstance(v, Mapping) or v is None for v in policies.values()):
        raise ValueError(f"config key 'policies' must map policy names to their settings, got {policies!r}")
    merged = merge(load_yaml(asset_root() / "avoidance.yaml"), overrides)
    merged["policies"] = {str(name): dict(settings or {}) for name, settings in policies.items()}
    validate_config(AvoidanceConfig, merged, "")  # errors name the dotted key, e.g. 'repulsion.wall.s'
    return merged


@dataclass(frozen=True)
class Distances:
    """What a distance source tells the field: m per obstacle (inf: nothing sensed), and the unit
    vector toward the wall (world frame, zero if unknown)."""

    ground: float = np.inf
    ceiling: float = np.inf
    wall: float = np.inf
    wall_direction: np.ndarray = field(default_factory=lambda: np.zeros(3))


class PotentialField:
    """Attraction to the goal plus eq. (15)'s repulsion from each obstacle in ``obstacles``.

    Args:
        config: overrides of ``assets/avoidance.yaml`` (its ``attraction`` and ``repulsion`` keys).
        obstacles: which distances to react to; None reacts to all three.
        max_speed: m/s, the attraction's cap; None: ``attraction.max_speed`` of the config.
    """

    def __init__(
        self, config: ConfigSource = None, obstacles: tuple[str, ...] | None = None, max_speed: float | None = None
    ):
        cfg = load_avoidance_config(config)
        self.gain = float(cfg["attraction"]["gain"])
        self.max_speed = float(cfg["attraction"]["max_speed"] if max_speed is None else max_speed)
        self.repulsion: Mapping[str, Mapping[str, float]] = cfg["repulsion"]
        self.obstacles = tuple(SURFACES if obstacles is None else obstacles)

    def attraction(self, goal_delta: np.ndarray) -> np.ndarray:
        """(3,) m/s toward the goal: gain times the error, capped at ``max_speed`` (direction kept)."""
        v = self.gain * np.asarray(goal_delta, dtype=float)
        speed = np.linalg.norm(v)
        return v * (self.max_speed / speed) if speed > self.max_speed else v

    def repulsion_velocity(self, distances: Distances) -> np.ndarray:
        """(3,) m/s, the sum of every sensed obstacle's eq. (15) push."""
        v = np.zeros(3)
        for obstacle in self.obstacles:
            p = self.repulsion[obstacle]
            speed = float(repulsion_speed(getattr(distances, obstacle), p["r"], p["s"], p["beta"]))
            if speed == 0.0:
                continue
            if obstacle == "wall":
                v -= speed * np.asarray(distances.wall_direction, dtype=float)
            else:
                v += speed * AWAY_FROM[obstacle]
        return v

    def velocity(self, goal_delta: np.ndarray, distances: Distances) -> np.ndarray:
        """(3,) m/s: attraction plus repulsion."""
        return self.attraction(goal_delta) + self.repulsion_velocity(distances)

    def action(self, goal_delta: np.ndarray, distances: Distances, env_max_speed: float) -> np.ndarray:
        """The env's velocity action (3,) in [-1, 1] for this step."""
        return np.clip(self.velocity(goal_delta, distances) / env_max_speed, -1.0, 1.0).astype(np.float32)
