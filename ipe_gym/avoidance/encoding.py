"""The observation encoding of the RL baselines: the env's Dict as one scaled float32 vector.

Agents see the IPE signals only (motor commands, side pairs, IMU, attitude error) plus the task's
goal vector, velocity and attitude estimates; a baseline adds the Shannon information of each motor
command (eq. (7)); ``oracle=True`` adds the true distances and wall direction (a reference agent).
Offsets and scales are fixed and documented (each channel component's ``encoding``), so a saved
agent needs no running statistics; the motor commands are centred on the hover command of the
vehicle the env flies (:func:`hover_command`), which a saved agent stores.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ipe_gym.components import REGISTRY
from ipe_gym.envs.channels import HOVER, channel_names
from ipe_gym.features.baseline import GaussianBaseline
from ipe_gym.features.channels import CHANNELS
from ipe_gym.features.information import information

IPE_KEYS = (*CHANNELS, *channel_names("task"))
ORACLE_KEYS = channel_names("oracle")
# (offset, scale) per observation key, from the channel components: encoded = (value - offset) /
# scale, clipped to +-CLIP; an offset HOVER is the hover command of the vehicle flown (cf134 0.62,
# quad1250 0.69)
SCALES: dict[str, tuple[Any, float]] = {key: REGISTRY.get("channel", key).encoding for key in (*IPE_KEYS, *ORACLE_KEYS)}
SIZES = {key: len(REGISTRY.get("channel", key).columns) for key in (*IPE_KEYS, *ORACLE_KEYS)}
# the hover offset of agents saved before the encoder stored its own: all were trained on cf134
SAVED_WITHOUT_HOVER = 0.62
CLIP = 10.0


def hover_command(env: gym.Env | gym.vector.VectorEnv) -> float:
    """The motor command at which the vehicle of ``env`` (a single or vector env) hovers, mean over
    its rotors, to 0.01: the precision the encoding needs (its scale is 0.1)."""
    inner: Any = env.unwrapped  # an IPEEnv or IPEVectorEnv: each has its simulator
    simulator = inner.simulator
    fraction = simulator.hover_thrust / simulator.curve.max_thrust
    return round(float(np.mean(simulator.curve.command(fraction))), 2)


class ObservationEncoder:
    """Dict observation (single or batched) -> scaled float32 vector.

    Args:
        oracle: include the true distances (the env must be made with ``oracle=True``).
        baseline: a Gaussian baseline (or its JSON) with the motor channels: adds their information.
        hover: the motor command the motor offsets centre on; None takes it from the first env the
            encoder is bound to (:meth:`bind`, which :class:`ipe_gym.avoidance.sb3_env.SB3VectorEnv` calls).
    """

    def __init__(
        self, oracle: bool = False, baseline: GaussianBaseline | str | Path | None = None, hover: float | None = None
    ):
        self.keys = IPE_KEYS + (ORACLE_KEYS if oracle else ())
        self.oracle = oracle
        self.hover = hover
        self.baseline_path = str(baseline) if isinstance(baseline, (str, Path)) else None
        if isinstance(baseline, (str, Path)):
            baseline = GaussianBaseline.load(baseline)
        self.baseline = None if baseline is None else baseline.select(CHANNELS["motor"])
        information_size = len(CHANNELS["motor"]) if self.baseline is not None else 0
        self.size = sum(SIZES[k] for k in self.keys) + information_size
        self.space = spaces.Box(-CLIP, CLIP, (self.size,), np.float32)

    def bind(self, env: gym.Env | gym.vector.VectorEnv) -> ObservationEncoder:
        """Take the hover command from ``env``'s vehicle, unless it is set already; returns self.

        A set one is kept: an agent is fed the encoding it was trained on, whatever it flies. Binding
        a new encoder (training) to another vehicle than its baseline's is a ValueError: the
        information of one vehicle's commands under another's baseline means nothing."""
        if self.hover is None:
            if self.baseline is not None:
                inner: Any = env.unwrapped  # an IPEEnv or IPEVectorEnv: each has its config
                self.baseline.select(self.baseline.channels, vehicle=inner.config["vehicle"])
            self.hover = hover_command(env)
        return self

    def __call__(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        if self.hover is None:
            raise ValueError(
                "the encoder does not know the vehicle's hover command: bind(env) it to the env, or pass hover="
            )
        parts = []
        for key in self.keys:
            if key not in observation:
                raise ValueError(
                    f"the observation has no {key!r}: use a task env"
                    + (" made with oracle=True" if key in ORACLE_KEYS else "")
                )
            offset, scale = SCALES[key]
            offset = self.hover if offset == HOVER else offset
            parts.append((np.asarray(observation[key], dtype=float) - np.asarray(offset)) / scale)
        if self.baseline is not None:
            motor = np.atleast_2d(np.asarray(observation["motor"], dtype=float))
            info = information(motor, self.baseline).reshape(np.shape(observation["motor"]))
            parts.append(info / 5.0)  # nats; hover values are about 2
        return np.clip(np.concatenate(parts, axis=-1), -CLIP, CLIP).astype(np.float32)

    def describe(self) -> dict[str, Any]:
        return {
            "keys": list(self.keys),
            "oracle": self.oracle,
            "information_baseline": self.baseline_path,
            "hover": self.hover,
        }

    @classmethod
    def from_description(cls, description: dict[str, Any]) -> ObservationEncoder:
        return cls(
            oracle=bool(description["oracle"]),
            baseline=description.get("information_baseline"),
            hover=description.get("hover", SAVED_WITHOUT_HOVER),
        )
