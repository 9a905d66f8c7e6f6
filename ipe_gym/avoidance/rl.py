"""Reinforcement-learning baselines with stable-baselines3 on the avoidance tasks.

Agents see the IPE signals only (motor commands, side pairs, IMU, attitude error) plus the task's
goal vector, velocity and attitude estimates; ``information=True`` adds the Shannon information of
each motor command against a Gaussian baseline (eq. (7)); ``oracle=True`` adds the true distances
and wall direction (a reference agent). :class:`ObservationEncoder` turns the env's Dict into one
scaled float32 vector with fixed, documented offsets and scales, so a saved agent needs no running
statistics; its motor commands are centred on the hover command of the vehicle the env flies
(:func:`hover_command`), which a saved agent stores. :class:`SB3VectorEnv` adapts the native
vector env (every vehicle stepped by one compiled call) to SB3's ``VecEnv`` API, resetting
finished vehicles at once as SB3 expects.

Saved agents: a training folder holds ``agent.zip`` (SB3's own archive, for ``PPO.load`` in your
own code), ``agent.pt`` (the policy's weights, a plain tensor state dict) and ``agent.json`` (plain
settings: algorithm, policy architecture by name, spaces, encoder, env). :class:`AgentPolicy`, which
the benchmark uses, reads only ``agent.json`` and ``agent.pt`` (with ``torch.load(weights_only=True)``)
and rebuilds the policy from the settings, so loading an agent runs no code from its files.
``agent.zip`` is never opened there: SB3's loader unpickles parts of it, and a crafted archive
runs its payload.
"""

from __future__ import annotations

import csv
import io
import json
import math
import pickle
import time
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ipe_gym.atomic import write_bytes
from ipe_gym.components import REGISTRY
from ipe_gym.envs.channels import HOVER, channel_names
from ipe_gym.features.baseline import GaussianBaseline
from ipe_gym.features.channels import CHANNELS
from ipe_gym.features.information import information

try:  # the learning extra; without it the encoder still works and the adapter says what to install
    from stable_baselines3.common.vec_env import VecEnv, VecMonitor
except ImportError:  # pragma: no cover - depends on the install
    VecEnv = VecMonitor = None

IPE_KEYS = (*CHANNELS, *channel_names("task"))
ORACLE_KEYS = channel_names("oracle")
# (offset, scale) per observation key, from the channel components: encoded = (value - offset) /
# scale, clipped to +-CLIP; an offset of None is the hover command of the vehicle flown (cf134 0.62,
# quad1250 0.69)
SCALES: dict[str, tuple[Any, float]] = {
    key: (None if offset == HOVER else offset, scale)
    for key in (*IPE_KEYS, *ORACLE_KEYS)
    for offset, scale in [REGISTRY.get("channel", key).encoding]
}
SIZES = {key: len(REGISTRY.get("channel", key).columns) for key in (*IPE_KEYS, *ORACLE_KEYS)}
# the hover offset of agents saved before the encoder stored its own: all were trained on cf134
SAVED_WITHOUT_HOVER = 0.62
CLIP = 10.0
ALGORITHMS = ("ppo", "sac")
AGENT_FORMAT = "ipe-gym agent 2"


def hover_command(env: gym.Env) -> float:
    """The motor command at which the vehicle of ``env`` (a single or vector env) hovers, mean over
    its rotors, to 0.01: the precision the encoding needs (its scale is 0.1)."""
    simulator = env.unwrapped.simulator
    fraction = simulator.hover_thrust / simulator.curve.max_thrust
    return round(float(np.mean(simulator.curve.command(fraction))), 2)


class ObservationEncoder:
    """Dict observation (single or batched) -> scaled float32 vector.

    Args:
        oracle: include the true distances (the env must be made with ``oracle=True``).
        baseline: a Gaussian baseline (or its JSON) with the motor channels: adds their information.
        hover: the motor command the motor offsets centre on; None takes it from the first env the
            encoder is bound to (:meth:`bind`, which :class:`SB3VectorEnv` calls).
    """

    def __init__(self, oracle: bool = False, baseline: GaussianBaseline | str | Path | None = None,
                 hover: float | None = None):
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

    def bind(self, env: gym.Env) -> ObservationEncoder:
        """Take the hover command from ``env``'s vehicle, unless it is set already; returns self.

        A set one is kept: an agent is fed the encoding it was trained on, whatever it flies."""
        if self.hover is None:
            self.hover = hover_command(env)
        return self

    def __call__(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        if self.hover is None:
            raise ValueError("the encoder does not know the vehicle's hover command: bind(env) it to the env, "
                             "or pass hover=")
        parts = []
        for key in self.keys:
            if key not in observation:
                raise ValueError(f"the observation has no {key!r}: use a task env"
                                 + (" made with oracle=True" if key in ORACLE_KEYS else ""))
            offset, scale = SCALES[key]
            offset = self.hover if offset is None else offset
            parts.append((np.asarray(observation[key], dtype=float) - np.asarray(offset)) / scale)
        if self.baseline is not None:
            motor = np.atleast_2d(np.asarray(observation["motor"], dtype=float))
            info = information(motor, self.baseline).reshape(np.shape(observation["motor"]))
            parts.append(info / 5.0)  # nats; hover values are about 2
        return np.clip(np.concatenate(parts, axis=-1), -CLIP, CLIP).astype(np.float32)

    def describe(self) -> dict[str, Any]:
        return {"keys": list(self.keys), "oracle": self.oracle, "information_baseline": self.baseline_path,
                "hover": self.hover}

    @classmethod
    def from_description(cls, description: dict[str, Any]) -> ObservationEncoder:
        return cls(oracle=bool(description["oracle"]), baseline=description.get("information_baseline"),
                   hover=description.get("hover", SAVED_WITHOUT_HOVER))


def _sb3():
    try:
        import stable_baselines3
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError("the RL baselines need stable-baselines3: pip install 'ipe-gym[learning]'") from exc
    return stable_baselines3


def _infos_of(infos: dict[str, Any], num_envs: int) -> list[dict[str, Any]]:
    """One info dict per vehicle from the vector env's batched infos (Gymnasium's ``_key`` masks dropped)."""
    columns = {}
    for key, value in infos.items():
        if not key.startswith("_"):
            value = np.asarray(value)
            # per key, not per vehicle and key: this runs every step
            columns[key] = value.tolist() if value.ndim == 1 else list(value.copy())
    return [{key: column[i] for key, column in columns.items()} for i in range(num_envs)]


def _info_of(infos: dict[str, Any], i: int) -> dict[str, Any]:
    """Vehicle i's info from the vector env's batched infos."""
    return {key: (value[i].item() if np.ndim(value[i]) == 0 else np.array(value[i]))
            for key, value in infos.items() if not key.startswith("_")}


class VehicleView:
    """One vehicle of the native vector env, as SB3's ``get_attr`` / ``set_attr`` / ``env_method`` see an env.

    Its own state: ``index``, ``np_random`` (the vehicle's generator), ``elapsed_steps``, ``time``
    (s), ``data`` (its MjData), ``true_state()`` and ``reset(seed, options)`` (this vehicle only).
    Other attributes read through to the vector env, which all vehicles share (``config``, ``spec``,
    ``max_episode_steps``, ...). Attributes set on a view belong to that vehicle alone.
    """

    def __init__(self, adapter: SB3VectorEnv, index: int):
        object.__setattr__(self, "_adapter", adapter)
        object.__setattr__(self, "index", index)

    @property
    def _native(self):
        return self._adapter.env.unwrapped

    @property
    def np_random(self) -> np.random.Generator | None:
        return self._native._rngs[self.index]

    @property
    def elapsed_steps(self) -> int:
        return int(self._native._elapsed[self.index])

    @property
    def time(self) -> float:
        return float(self._native._time[self.index])

    @property
    def data(self):
        return self._native.simulator.datas[self.index]

    @property
    def observation_space(self) -> spaces.Box:
        return self._adapter.observation_space  # what SB3 sees: the encoded vector

    @property
    def action_space(self) -> spaces.Box:
        return self._native.single_action_space

    def true_state(self) -> dict[str, np.ndarray]:
        return self._native.simulator.true_state(self.index)

    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict]:
        return self._adapter.reset_vehicle(self.index, seed=seed, options=options)

    def get_wrapper_attr(self, name: str) -> Any:
        return getattr(self, name)

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_"):  # private names stay private (and a half-built view cannot recurse)
            raise AttributeError(name)
        try:
            return getattr(self._native, name)
        except AttributeError:
            raise AttributeError(f"vehicle {self.index} of {self._adapter.env_id} has no attribute {name!r}") from None

    def __setattr__(self, name: str, value: Any) -> None:
        if isinstance(getattr(type(self), name, None), property):
            raise AttributeError(f"{name!r} of a vehicle is read-only")
        object.__setattr__(self, name, value)


class SB3VectorEnv(VecEnv if VecEnv is not None else object):
    """The native vector env of ``env_id`` behind SB3's ``VecEnv`` API.

    Observations are ``encoder``'s flat vectors; a finished vehicle is reset within the step that
    ended it, its last observation in ``infos[i]["terminal_observation"]`` and ``TimeLimit.truncated``
    set as SB3 expects, and its reset info in ``reset_infos[i]``. ``seed(s)`` seeds vehicle i with
    ``s + i`` at the next ``reset()``, as ``set_options`` sets its reset options (SB3's contract),
    so vehicle i matches a single env reset with seed ``s + i``. ``seed`` here is that first seed;
    ``env_kwargs`` go to the native vector env (``max_episode_steps`` defaults to the id's).
    Episode statistics come from wrapping it in SB3's ``VecMonitor`` (:func:`make_sb3_vec_env`).
    Pickling keeps the constructor arguments and the pending seeds and options; unpickling builds
    a fresh env, which needs ``reset()`` like a new one (flight state is not carried over).
    """

    def __init__(self, env_id: str, num_envs: int, encoder: ObservationEncoder | None = None,
                 seed: int | None = None, **env_kwargs: Any):
        _sb3()
        self.env_id, self.encoder, self.env_kwargs = env_id, encoder or ObservationEncoder(), dict(env_kwargs)
        env_kwargs.setdefault("max_episode_steps", gym.spec(env_id).max_episode_steps)
        self.env = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point",
                                oracle=self.encoder.oracle, **env_kwargs)
        self.encoder.bind(self.env)
        self.vehicles = [VehicleView(self, i) for i in range(num_envs)]
        super().__init__(num_envs, self.encoder.space, self.env.single_action_space)  # reads render_mode via get_attr
        self._actions: np.ndarray | None = None
        if seed is not None:
            self.seed(seed)

    def reset(self) -> np.ndarray:
        seeds, options = list(self._seeds), self._options
        if len(options) != self.num_envs:
            raise ValueError(f"set_options takes one dict or a list of {self.num_envs} (one per vehicle), "
                             f"got {len(options)}")
        encoded = np.empty((self.num_envs, self.encoder.size), dtype=np.float32)
        # one native reset for all vehicles, unless they were given different options
        if all(not o for o in options):
            groups = [(np.ones(self.num_envs, dtype=bool), {})]
        else:
            groups = [(np.arange(self.num_envs) == i, dict(options[i])) for i in range(self.num_envs)]
        for mask, opts in groups:
            obs, infos = self.env.reset(seed=seeds, options={**opts, "reset_mask": mask})
            encoded[mask] = self.encoder(obs)[mask]
            for i in np.flatnonzero(mask):
                self.reset_infos[i] = _info_of(infos, i)
        self._reset_seeds()
        self._reset_options()
        self._actions = None
        return encoded

    def reset_vehicle(self, index: int, seed: int | None = None,
                      options: dict[str, Any] | None = None) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset vehicle ``index`` alone; returns its encoded observation and info."""
        seeds = [seed if i == index else None for i in range(self.num_envs)]
        mask = np.arange(self.num_envs) == index
        obs, infos = self.env.reset(seed=seeds, options={**(options or {}), "reset_mask": mask})
        self.reset_infos[index] = _info_of(infos, index)
        return self.encoder(obs)[index], self.reset_infos[index]

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions, dtype=np.float32)

    def step_wait(self):
        if self._actions is None:
            raise RuntimeError("call reset() and then step_async(actions) before step_wait()")
        obs, reward, terminated, truncated, infos = self.env.step(self._actions)
        self._actions = None
        done = terminated | truncated
        encoded = self.encoder(obs)
        out_infos = _infos_of(infos, self.num_envs)
        for i in range(self.num_envs):
            out_infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        if done.any():
            fresh, fresh_infos = self.env.reset(options={"reset_mask": done})
            fresh_encoded = self.encoder(fresh)
            for i in np.flatnonzero(done):
                out_infos[i]["terminal_observation"] = encoded[i].copy()
                encoded[i] = fresh_encoded[i]
                self.reset_infos[i] = _info_of(fresh_infos, i)
        return encoded, reward.astype(np.float32), done.astype(bool), out_infos

    def close(self) -> None:
        self.env.close()

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        return [getattr(self.vehicles[i], attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        targets = list(self._get_indices(indices))
        view = self.vehicles[0]
        shared = attr_name not in view.__dict__ and not hasattr(type(view), attr_name)
        if shared and hasattr(self.env.unwrapped, attr_name):
            # a setting of the vector env itself: it cannot differ between vehicles
            if sorted(targets) != list(range(self.num_envs)):
                raise ValueError(f"{attr_name!r} is shared by all vehicles of the native vector env: "
                                 "set it for all of them (indices=None)")
            setattr(self.env.unwrapped, attr_name, value)
            return
        for i in targets:
            setattr(self.vehicles[i], attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        if not callable(getattr(VehicleView, method_name, None)) or method_name.startswith("_"):
            raise AttributeError(f"a vehicle of the native vector env has no method {method_name!r} "
                                 "(it has reset, true_state, get_wrapper_attr)")
        return [getattr(self.vehicles[i], method_name)(*method_args, **method_kwargs)
                for i in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False] * len(list(self._get_indices(indices)))

    def get_images(self):
        raise NotImplementedError("the native vector env does not render")

    def __getstate__(self) -> dict[str, Any]:
        return {"env_id": self.env_id, "num_envs": self.num_envs, "encoder": self.encoder,
                "env_kwargs": self.env_kwargs,
                "seeds": list(self._seeds), "options": self._options}

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(state["env_id"], state["num_envs"], state["encoder"], **state["env_kwargs"])
        self._seeds, self._options = list(state["seeds"]), state["options"]


def make_sb3_vec_env(env_id: str, num_envs: int, encoder: ObservationEncoder, seed: int = 0, **env_kwargs):
    """:class:`SB3VectorEnv` of ``env_id`` wrapped in SB3's ``VecMonitor`` (``info["episode"]``)."""
    _sb3()
    return VecMonitor(SB3VectorEnv(env_id, num_envs, encoder, seed=seed, **env_kwargs))


# activation functions an agent.json may name; the names are the file format
ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu", "gelu", "silu")
# policy keyword arguments that agent.json may hold, per algorithm, with their plain JSON type
POLICY_SETTINGS: dict[str, dict[str, type]] = {
    "ppo": {"net_arch": object, "activation_fn": str, "use_sde": bool, "log_std_init": float, "ortho_init": bool,
            "full_std": bool, "use_expln": bool, "squash_output": bool, "share_features_extractor": bool},
    "sac": {"net_arch": object, "activation_fn": str, "use_sde": bool, "log_std_init": float, "use_expln": bool,
            "clip_mean": float, "n_critics": int, "share_features_extractor": bool},
}
NET_ARCH_KEYS = {"ppo": ("pi", "vf"), "sac": ("pi", "qf")}


def _activation_classes() -> dict[str, type]:
    from torch import nn

    return {"tanh": nn.Tanh, "relu": nn.ReLU, "elu": nn.ELU, "leaky_relu": nn.LeakyReLU, "gelu": nn.GELU,
            "silu": nn.SiLU}


def _check_layers(value: Any, key: str) -> list[int]:
    if not isinstance(value, list) or not all(isinstance(n, int) and not isinstance(n, bool) and n > 0 for n in value):
        raise ValueError(f"{key} must be a list of layer widths (whole numbers > 0), got {value!r}")
    return list(value)


def _check_net_arch(algorithm: str, value: Any, key: str) -> list[int] | dict[str, list[int]] | None:
    if value is None or isinstance(value, list):
        return None if value is None else _check_layers(value, key)
    if isinstance(value, dict):
        allowed = NET_ARCH_KEYS[algorithm]
        for name in value:
            if name not in allowed:
                raise ValueError(f"unknown key '{key}.{name}' (known: {', '.join(allowed)})")
        return {name: _check_layers(layers, f"{key}.{name}") for name, layers in value.items()}
    raise ValueError(f"{key} must be a list of layer widths or a dict of them, got {value!r}")


def check_policy_settings(algorithm: str, settings: Any, key: str = "policy") -> dict[str, Any]:
    """Validated plain policy settings (the ``policy`` section of ``agent.json``); errors name the key."""
    if not isinstance(settings, dict):
        raise ValueError(f"{key} must be a mapping of policy settings, got {type(settings).__name__}")
    allowed = POLICY_SETTINGS[algorithm]
    out: dict[str, Any] = {}
    for name, value in settings.items():
        if name not in allowed:
            raise ValueError(f"unknown key '{key}.{name}' (known for {algorithm}: {', '.join(allowed)})")
        kind = allowed[name]
        if name == "net_arch":
            out[name] = _check_net_arch(algorithm, value, f"{key}.net_arch")
        elif name == "activation_fn":
            if value not in ACTIVATIONS:
                raise ValueError(f"{key}.activation_fn must be one of {', '.join(ACTIVATIONS)}, got {value!r}")
            out[name] = value
        elif kind is bool:
            if not isinstance(value, bool):
                raise ValueError(f"{key}.{name} must be true or false, got {value!r}")
            out[name] = value
        elif kind is int:
            if not isinstance(value, int) or isinstance(value, bool) or value < 1:
                raise ValueError(f"{key}.{name} must be a whole number >= 1, got {value!r}")
            out[name] = value
        else:
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                raise ValueError(f"{key}.{name} must be a finite number, got {value!r}")
            out[name] = float(value)
    return out


def describe_policy(algorithm: str, policy_kwargs: dict[str, Any], use_sde: bool) -> dict[str, Any]:
    """The plain settings that rebuild a policy made with ``policy_kwargs``; a ValueError names any
    keyword that has no plain description (it would need pickling to save)."""
    names = {cls: name for name, cls in _activation_classes().items()}
    plain: dict[str, Any] = {"use_sde": bool(use_sde)}
    for name, value in (policy_kwargs or {}).items():
        if name == "activation_fn" and not isinstance(value, str):
            if value not in names:
                raise ValueError(f"hyperparameters.policy_kwargs.activation_fn {value!r} cannot be saved by name "
                                 f"(known: {', '.join(ACTIVATIONS)})")
            value = names[value]
        plain[name] = value
    try:
        return check_policy_settings(algorithm, plain, key="hyperparameters.policy_kwargs")
    except ValueError as exc:
        raise ValueError(f"{exc}; the safe agent format saves only these plain settings") from None


def _box_description(space: spaces.Box) -> dict[str, Any]:
    def bound(values: np.ndarray) -> float | list:
        return float(values.flat[0]) if np.all(values == values.flat[0]) else values.tolist()  # one number if uniform

    return {"low": bound(space.low), "high": bound(space.high), "shape": list(space.shape), "dtype": str(space.dtype)}


def _box_from_description(description: Any, key: str) -> spaces.Box:
    if not isinstance(description, dict):
        raise ValueError(f"{key} must be a mapping with low, high, shape and dtype")
    for name in ("low", "high", "shape", "dtype"):
        if name not in description:
            raise ValueError(f"{key}.{name} is missing")
    if description["dtype"] != "float32":
        raise ValueError(f"{key}.dtype must be 'float32', got {description['dtype']!r}")
    shape = description["shape"]
    if not isinstance(shape, list) or not all(isinstance(n, int) and not isinstance(n, bool) and n > 0 for n in shape):
        raise ValueError(f"{key}.shape must be a list of whole numbers > 0, got {shape!r}")
    try:
        low = np.broadcast_to(np.asarray(description["low"], dtype=np.float32), shape)
        high = np.broadcast_to(np.asarray(description["high"], dtype=np.float32), shape)
    except (TypeError, ValueError):
        raise ValueError(f"{key}.low and {key}.high must be numbers or lists of shape {shape}") from None
    if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high)) and np.all(low < high)):
        raise ValueError(f"{key}: low must be below high, both finite")
    return spaces.Box(low.copy(), high.copy(), tuple(shape), np.float32)


def _no_learning_rate(progress_remaining: float) -> float:
    return 0.0  # a loaded policy only acts; its optimizer is never stepped


def build_policy(algorithm: str, observation_space: spaces.Box, action_space: spaces.Box, settings: dict[str, Any]):
    """SB3's policy of ``algorithm`` (PPO's ActorCriticPolicy, SAC's SACPolicy) from plain settings."""
    _sb3()
    if algorithm == "ppo":
        from stable_baselines3.common.policies import ActorCriticPolicy as policy_class
    else:
        from stable_baselines3.sac.policies import SACPolicy as policy_class
    kwargs = dict(settings)
    if "activation_fn" in kwargs:
        kwargs["activation_fn"] = _activation_classes()[kwargs["activation_fn"]]
    return policy_class(observation_space, action_space, _no_learning_rate, **kwargs)


def save_safe_agent(model, folder: Path, algorithm: str, policy_settings: dict[str, Any]) -> dict[str, Any]:
    """Write ``agent.pt`` (the policy's tensors only) atomically; returns the settings ``agent.json`` needs."""
    import torch

    buffer = io.BytesIO()
    torch.save({name: tensor.detach().cpu() for name, tensor in model.policy.state_dict().items()}, buffer)
    write_bytes(folder / "agent.pt", buffer.getvalue())
    return {"format": AGENT_FORMAT, "weights": "agent.pt", "policy": policy_settings,
            "observation_space": _box_description(model.observation_space),
            "action_space": _box_description(model.action_space)}


def _task_of(env_id: str) -> str | None:
    from ipe_gym.envs import TASK_IDS

    return next((task for task, task_env in TASK_IDS.items() if task_env == env_id), None)


def train_agent(algorithm: str, env_id: str, out: str | Path, timesteps: int, num_envs: int = 8, seed: int = 0,
                oracle: bool = False, information_baseline: str | Path | None = None,
                hyperparameters: dict[str, Any] | None = None, progress: bool = True) -> Path:
    """Train a PPO or SAC agent; writes ``<out>/agent.zip`` (SB3's archive), ``agent.pt`` and
    ``agent.json`` (the safe pair the benchmark loads: weights, and encoder, policy settings, env,
    budget), ``learning_curve.csv`` and ``learning_curve.png``. Returns the agent.zip path."""
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm must be one of {', '.join(ALGORITHMS)}, got {algorithm!r}")
    if not isinstance(timesteps, int) or timesteps < 1:
        raise ValueError(f"timesteps must be a whole number >= 1, got {timesteps!r}")
    sb3 = _sb3()
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    out = Path(out)
    encoder = ObservationEncoder(oracle=oracle, baseline=information_baseline)
    params = {"seed": seed, "device": "cpu", "verbose": 0, **(hyperparameters or {})}
    if algorithm == "ppo":
        params = {"n_steps": 256, "batch_size": 256, "learning_rate": 3e-4, "gamma": 0.99, "ent_coef": 0.0,
                  "policy_kwargs": {"net_arch": [64, 64]}, **params}
    else:
        params = {"learning_starts": 2000, "batch_size": 256, "train_freq": 1, "gradient_steps": 1,
                  "policy_kwargs": {"net_arch": [64, 64]}, **params}
    policy_kwargs = dict(params.get("policy_kwargs") or {})
    if isinstance(policy_kwargs.get("activation_fn"), str):  # by name, as agent.json stores it
        name = policy_kwargs["activation_fn"]
        if name not in ACTIVATIONS:
            raise ValueError(f"hyperparameters.policy_kwargs.activation_fn must be one of {', '.join(ACTIVATIONS)}, "
                             f"got {name!r}")
        policy_kwargs["activation_fn"] = _activation_classes()[name]
    params["policy_kwargs"] = policy_kwargs
    # checked before training, so an unsaveable setting fails in a second, not after the budget
    policy_settings = describe_policy(algorithm, policy_kwargs, bool(params.get("use_sde", False)))
    env = make_sb3_vec_env(env_id, num_envs, encoder, seed=seed)
    out.mkdir(parents=True, exist_ok=True)  # after the checks: a mistake leaves no empty folder
    torch.manual_seed(seed)
    torch.set_num_threads(1)  # small networks: threads cost more than they give, and the env runs beside
    model = (sb3.PPO if algorithm == "ppo" else sb3.SAC)("MlpPolicy", env, **params)
    episodes: list[dict[str, float]] = []

    from tqdm import tqdm

    class Curve(BaseCallback):
        """Collects finished episodes (VecMonitor's ``episode`` infos) for the learning curve; drives a progress bar."""

        def _on_training_start(self) -> None:
            self.bar = tqdm(total=timesteps, desc=f"training {algorithm.upper()}", unit="step", disable=not progress)

        def _on_training_end(self) -> None:
            self.bar.close()

        def _on_step(self) -> bool:
            self.bar.update(min(self.training_env.num_envs, self.bar.total - self.bar.n))
            for info in self.locals["infos"]:
                if "episode" in info:
                    episodes.append({"timestep": self.num_timesteps, "return": float(info["episode"]["r"]),
                                     "length": int(info["episode"]["l"]), "success": float(info["is_success"]),
                                     "collision": float(info["collision"])})
            return True

    started = time.perf_counter()
    model.learn(total_timesteps=timesteps, callback=Curve())
    elapsed = time.perf_counter() - started
    env.close()
    agent = out / "agent.zip"
    model.save(out / "agent.tmp.zip")
    (out / "agent.tmp.zip").replace(agent)  # atomic: a crash leaves no half-written agent
    meta = {"algorithm": algorithm, "env_id": env_id, "task": _task_of(env_id), "timesteps": timesteps,
            "num_envs": num_envs, "seed": seed, "encoder": encoder.describe(),
            **save_safe_agent(model, out, algorithm, policy_settings),
            "train_seconds": round(elapsed, 1), "episodes": len(episodes),
            "hyperparameters": {k: v for k, v in params.items() if k != "policy_kwargs"}}
    write_bytes(out / "agent.json", json.dumps(meta, indent=2, default=str).encode())
    _write_curve(out, episodes, f"{algorithm.upper()} on {env_id} ({timesteps} steps, {num_envs} envs)")
    return agent


def convert_trusted_agent(folder: str | Path) -> Path:
    """Add ``agent.pt`` and the plain settings to an agent folder saved by an older ipe-gym (agent.zip
    and agent.json only), so the benchmark can load it. This calls SB3's loader, which can run code
    from ``agent.zip``: use it only on files you made yourself or otherwise trust."""
    sb3 = _sb3()
    folder = Path(folder)
    meta_path = folder / "agent.json"
    meta = json.loads(meta_path.read_text())
    algorithm = meta.get("algorithm")
    if algorithm not in ALGORITHMS:
        raise ValueError(f"{meta_path}: 'algorithm' must be one of {', '.join(ALGORITHMS)}, got {algorithm!r}")
    model = (sb3.PPO if algorithm == "ppo" else sb3.SAC).load(folder / "agent.zip", device="cpu")
    settings = describe_policy(algorithm, model.policy_kwargs, bool(getattr(model, "use_sde", False)))
    meta.update(save_safe_agent(model, folder, algorithm, settings))
    meta.setdefault("task", _task_of(meta.get("env_id", "")))
    write_bytes(meta_path, json.dumps(meta, indent=2, default=str).encode())
    return folder / "agent.pt"


def _write_curve(out: Path, episodes: Sequence[dict[str, float]], title: str) -> None:
    import io

    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=["timestep", "return", "length", "success", "collision"])
    writer.writeheader()
    writer.writerows(episodes)
    write_bytes(out / "learning_curve.csv", text.getvalue().encode())
    if not episodes:
        return
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = np.array([e["timestep"] for e in episodes])
    window = max(1, len(episodes) // 20)

    def trailing_mean(values):
        """Mean of the last ``window`` episodes (fewer at the start), one value per episode."""
        total = np.cumsum(np.concatenate([[0.0], values]))
        k = np.arange(1, len(values) + 1)
        start = np.maximum(0, k - window)
        return (total[k] - total[start]) / (k - start)

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7, 5), sharex=True, constrained_layout=True)
    returns = np.array([e["return"] for e in episodes])
    top.plot(steps, returns, ".", alpha=0.25, ms=3)
    top.plot(steps, trailing_mean(returns), "k-", label=f"mean of the last {window} episodes")
    top.set_ylabel("episode return")
    top.legend()
    top.set_title(title)
    bottom.plot(steps, trailing_mean(np.array([e["success"] for e in episodes])), label="success")
    bottom.plot(steps, trailing_mean(np.array([e["collision"] for e in episodes])), label="collision")
    bottom.set_ylabel(f"rate (last {window} episodes)")
    bottom.set_xlabel("environment steps")
    bottom.set_ylim(-0.05, 1.05)
    bottom.legend()
    fig.savefig(out / "learning_curve.png", dpi=120)
    plt.close(fig)


def _load_weights(path: Path) -> dict[str, Any]:
    """A plain tensor state dict; anything else in the file is refused before it can run."""
    import torch

    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        # weights_only refuses every global outside torch's tensor types, i.e. any code the pickle would call
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ValueError(f"{path} holds more than plain weights (loading it would run code), refused: "
                         f"{first}") from None
    except Exception as exc:  # a truncated or foreign file: torch raises RuntimeError, EOFError, zip errors, ...
        raise ValueError(f"{path} is not a readable weights file ({type(exc).__name__}: {exc})") from None
    if not isinstance(state, dict) or not all(isinstance(k, str) and isinstance(v, torch.Tensor)
                                              for k, v in state.items()):
        raise ValueError(f"{path} is not a state dict of tensors")
    return state


class AgentPolicy:
    """A saved agent (``train_agent``'s folder, or a file in it) as a benchmark policy.

    Reads only ``agent.json`` (plain JSON) and ``agent.pt`` (``torch.load(weights_only=True)``) and
    rebuilds SB3's policy from the settings: nothing in the folder is unpickled or executed, and
    ``agent.zip`` is not opened. ``task``, the benchmark task, warns when the agent was trained on
    another task's env.
    """

    def __init__(self, path: str | Path, name: str | None = None, task: str | None = None):
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"agent {path} does not exist, so it holds no trained agent: pass the folder a "
                                    "training run wrote (agent.json and agent.pt, e.g. runs/agents/ppo_ground from "
                                    "examples/train_ppo.py)")
        folder = path if path.is_dir() else path.parent
        meta_path = folder / "agent.json"
        if not meta_path.is_file():
            raise FileNotFoundError(f"{folder} holds no trained agent (agent.json and agent.pt): "
                                    "train one with examples/train_ppo.py")
        try:
            self.meta = json.loads(meta_path.read_text())
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise ValueError(f"{meta_path} is not valid JSON: {exc}") from None
        if not isinstance(self.meta, dict):
            raise ValueError(f"{meta_path} must hold a JSON object")
        meta = self.meta
        algorithm = meta.get("algorithm")
        if algorithm not in ALGORITHMS:
            raise ValueError(f"{meta_path}: 'algorithm' must be one of {', '.join(ALGORITHMS)}, got {algorithm!r}")
        if "format" in meta and meta["format"] != AGENT_FORMAT:
            raise ValueError(f"{meta_path}: 'format' must be {AGENT_FORMAT!r}, got {meta['format']!r}")
        if "format" not in meta:
            raise ValueError(f"{folder} holds an agent in an older format (agent.zip only): the benchmark does not "
                             "open agent.zip, whose loading can run code. Retrain it with examples/train_ppo.py, or, "
                             "if you made it yourself, add the safe files with "
                             f"ipe_gym.avoidance.rl.convert_trusted_agent('{folder}')")
        settings = check_policy_settings(algorithm, meta.get("policy"), key=f"{meta_path.name}: policy")
        observation_space = _box_from_description(meta.get("observation_space"), f"{meta_path.name}: observation_space")
        action_space = _box_from_description(meta.get("action_space"), f"{meta_path.name}: action_space")
        encoder_description = meta.get("encoder")
        if not isinstance(encoder_description, dict) or not isinstance(encoder_description.get("oracle"), bool):
            raise ValueError(f"{meta_path.name}: encoder must be a mapping with oracle true or false")
        hover = encoder_description.get("hover", SAVED_WITHOUT_HOVER)
        if isinstance(hover, bool) or not isinstance(hover, (int, float)) or not 0 < hover <= 1:
            raise ValueError(f"{meta_path.name}: encoder.hover must be a motor command in (0, 1], got {hover!r}")
        self.encoder = ObservationEncoder.from_description(self._resolve_baseline(encoder_description, folder))
        if observation_space.shape != self.encoder.space.shape:
            raise ValueError(f"{meta_path.name}: observation_space.shape {list(observation_space.shape)} does not "
                             f"match the encoder's {self.encoder.size} values")
        weights = meta.get("weights")
        if not isinstance(weights, str) or Path(weights).name != weights:
            raise ValueError(f"{meta_path.name}: weights must name a file beside it, got {weights!r}")
        if not (folder / weights).is_file():
            raise FileNotFoundError(f"{folder} has no {weights}, the agent's weights")
        state = _load_weights(folder / weights)
        self.policy = build_policy(algorithm, observation_space, action_space, settings)
        try:
            self.policy.load_state_dict(state, strict=True)
        except RuntimeError as exc:
            raise ValueError(f"{folder / weights} does not fit the policy {meta_path.name} describes: "
                             f"{str(exc).splitlines()[0]}") from None
        self.policy.set_training_mode(False)
        self.needs_oracle = self.encoder.oracle
        self.name = name or algorithm
        self.env_id = meta.get("env_id")
        if task is not None:
            self._warn_if_other_task(task, folder)

    @staticmethod
    def _resolve_baseline(description: dict[str, Any], folder: Path) -> dict[str, Any]:
        """The encoder description with its information baseline found: as stored, else beside the agent."""
        stored = description.get("information_baseline")
        if stored is None:
            return description
        for candidate in (Path(stored), folder / Path(stored).name):
            if candidate.is_file():
                return {**description, "information_baseline": str(candidate)}
        raise FileNotFoundError(f"the information baseline {stored} of agent {folder} does not exist")

    def _warn_if_other_task(self, task: str, folder: Path) -> None:
        from ipe_gym.envs import TASK_IDS

        benchmarked = TASK_IDS.get(task)
        if benchmarked is not None and self.env_id != benchmarked:
            trained = _task_of(self.env_id) if isinstance(self.env_id, str) else None
            warnings.warn(f"agent {folder} was trained on {self.env_id}"
                          + (f" (task {trained})" if trained else "")
                          + f" and is benchmarked on task {task} ({benchmarked}): its results measure transfer",
                          UserWarning, stacklevel=3)

    def reset(self, observation, info) -> None:
        pass

    def act(self, observation) -> np.ndarray:
        action, _ = self.policy.predict(self.encoder(observation), deterministic=True)
        return np.asarray(action, dtype=np.float32)


# the documented training budgets of the examples: (timesteps, vehicles in the vector env)
BUDGETS = {"ppo": (300_000, 16), "sac": (100_000, 8)}


def main(algorithm: str, argv: Sequence[str] | None = None) -> Path:
    """The command line of ``examples/train_ppo.py`` and ``examples/train_sac.py``."""
    import argparse

    from ipe_gym.envs import TASK_IDS

    timesteps, envs = BUDGETS[algorithm]
    parser = argparse.ArgumentParser(description=f"Train a {algorithm.upper()} agent on an avoidance task.")
    parser.add_argument("--task", default="ground", choices=sorted(TASK_IDS))
    parser.add_argument("--timesteps", type=int, default=timesteps)
    parser.add_argument("--envs", type=int, default=envs, help="vehicles in the vector env")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--oracle", action="store_true", help="also observe the true distances (reference agent)")
    parser.add_argument("--information", default=None, help="baseline JSON: add the motor commands' information")
    parser.add_argument("--out", default=None, help=f"default: runs/agents/{algorithm}_<task>[_oracle]")
    args = parser.parse_args(argv)
    out = args.out or f"runs/agents/{algorithm}_{args.task}{'_oracle' if args.oracle else ''}"
    try:
        path = train_agent(algorithm, TASK_IDS[args.task], out, args.timesteps, num_envs=args.envs, seed=args.seed,
                           oracle=args.oracle, information_baseline=args.information)
    except (ValueError, FileNotFoundError) as exc:  # a user's mistake: one line, like the ipe-gym command
        parser.exit(2, f"ipe-gym: error: {exc}\n")
    print(f"wrote {path}, agent.pt, agent.json and the learning curve beside it")
    return path
