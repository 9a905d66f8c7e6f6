"""Online versions of the features, as Gymnasium observation wrappers (causal, O(1) per step).

Each adds keys to the env's Dict observation; on the same flight they give the same numbers as the
array functions of :mod:`ipe_gym.features.information` and :mod:`ipe_gym.features.filters` (a test
checks it). Wrap the filter first if features should see filtered signals.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ipe_gym.envs.base import ipe_env
from ipe_gym.features.baseline import GaussianBaseline
from ipe_gym.features.channels import CHANNELS
from ipe_gym.features.filters import IIRLowPass, iir_alpha
from ipe_gym.features.information import information


def _check_keys(env: gym.Env, keys: Sequence[str]) -> spaces.Dict:
    """The env's Dict observation space, once every key is a signal of it."""
    space = env.observation_space
    if not isinstance(space, spaces.Dict):
        raise ValueError("the feature wrappers need a Dict observation space")
    for key in keys:
        if key not in space.spaces or key not in CHANNELS:
            raise ValueError(f"observation key {key!r} is not a signal of this env (signals: {', '.join(CHANNELS)})")
    return space


def _with_keys(space: spaces.Dict, new: dict[str, spaces.Box]) -> spaces.Dict:
    return spaces.Dict({**space.spaces, **new})


class LowPassObservation(gym.ObservationWrapper):
    """Replaces the ``keys`` signals by their eq. (13) low-pass at ``cutoff_hz`` (alpha by eq. (14))."""

    def __init__(self, env: gym.Env, cutoff_hz: float = 2.0, keys: Sequence[str] = tuple(CHANNELS)):
        super().__init__(env)
        _check_keys(env, keys)
        self.keys = tuple(keys)
        self.alpha = iir_alpha(cutoff_hz, ipe_env(env).control_frequency)
        self.filters = {k: IIRLowPass(self.alpha) for k in self.keys}
        self._started = False

    def reset(self, **kwargs: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        self._started = False
        return super().reset(**kwargs)

    def observation(self, observation: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        out = dict(observation)
        if not self._started:  # y[-1] = u[0], as iir_lowpass starts: no start-up transient
            for k in self.keys:
                self.filters[k].reset(initial=observation[k].astype(np.float64))
            self._started = True
        for k in self.keys:
            out[k] = self.filters[k](observation[k]).astype(np.float32)
        return out


class InformationObservation(gym.ObservationWrapper):
    """Adds ``info_<key>``: the Shannon information of each ``keys`` signal against ``baseline``."""

    def __init__(self, env: gym.Env, baseline: GaussianBaseline, keys: Sequence[str] = ("motor", "motor_pairs")):
        super().__init__(env)
        space = _check_keys(env, keys)
        self.keys = tuple(keys)
        vehicle = ipe_env(env).config["vehicle"]
        self.baselines = {k: baseline.select(CHANNELS[k], vehicle) for k in self.keys}
        self.observation_space = _with_keys(
            space, {f"info_{k}": spaces.Box(-np.inf, np.inf, space[k].shape, np.float32) for k in self.keys}
        )

    def observation(self, observation: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        out = dict(observation)
        for k in self.keys:
            out[f"info_{k}"] = information(observation[k][None].astype(np.float64), self.baselines[k])[0].astype(
                np.float32
            )
        return out


class PseudoEntropyObservation(gym.ObservationWrapper):
    """Adds ``entropy_<key>``: the pseudo-entropy over the last ``window`` + 1 samples, kept as a
    running sum (O(1) per step)."""

    def __init__(
        self, env: gym.Env, baseline: GaussianBaseline, window: int = 40, keys: Sequence[str] = ("motor", "motor_pairs")
    ):
        super().__init__(env)
        space = _check_keys(env, keys)
        if isinstance(window, bool) or not isinstance(window, int) or window < 0:
            raise ValueError(f"window must be a whole number >= 0, got {window!r}")
        self.keys, self.window = tuple(keys), window
        vehicle = ipe_env(env).config["vehicle"]
        self.baselines = {k: baseline.select(CHANNELS[k], vehicle) for k in self.keys}
        self.observation_space = _with_keys(
            space, {f"entropy_{k}": spaces.Box(-np.inf, np.inf, space[k].shape, np.float32) for k in self.keys}
        )
        self._terms: dict[str, deque] = {}
        self._sums: dict[str, np.ndarray] = {}

    def reset(self, **kwargs: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        self._terms = {k: deque() for k in self.keys}
        self._sums = {k: np.zeros(len(CHANNELS[k])) for k in self.keys}
        return super().reset(**kwargs)

    def observation(self, observation: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        out = dict(observation)
        for k in self.keys:
            info = information(observation[k][None].astype(np.float64), self.baselines[k])[0]
            term = np.exp(-info) * info
            self._terms[k].append(term)
            self._sums[k] = self._sums[k] + term
            if len(self._terms[k]) > self.window + 1:
                self._sums[k] = self._sums[k] - self._terms[k].popleft()
            out[f"entropy_{k}"] = self._sums[k].astype(np.float32)
        return out
