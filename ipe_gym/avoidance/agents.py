"""Saved RL agents in a format that loads without running code from the files.

A training folder holds ``agent.zip`` (SB3's own archive, for ``PPO.load`` in your own code),
``agent.pt`` (the policy's weights, a plain tensor state dict) and ``agent.json`` (plain settings:
algorithm, policy architecture by name, spaces, encoder, env). :class:`AgentPolicy`, which the
benchmark uses, reads only ``agent.json`` and ``agent.pt`` (with ``torch.load(weights_only=True)``)
and rebuilds the policy from the settings, so loading an agent runs no code from its files.
``agent.zip`` is never opened there: SB3's loader unpickles parts of it, and a crafted archive runs
its payload. :func:`convert_trusted_agent` adds the safe pair to an agent an older ipe-gym saved.
"""

from __future__ import annotations

import io
import json
import math
import pickle
import warnings
from collections.abc import Callable, Mapping
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING, Any

import numpy as np
from gymnasium import spaces

from ipe_gym.atomic import write_bytes
from ipe_gym.avoidance.encoding import SAVED_WITHOUT_HOVER, ObservationEncoder
from ipe_gym.avoidance.residual import FEATURES, ResidualBase
from ipe_gym.envs import task_of_env
from ipe_gym.runs import first_line

if TYPE_CHECKING:  # annotations only: stable-baselines3 is optional
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.policies import BasePolicy

ALGORITHMS = ("ppo", "sac")
AGENT_FORMAT = "ipe-gym agent 2"


def require_sb3() -> ModuleType:
    """stable-baselines3, or an ImportError that says how to install it."""
    try:
        import stable_baselines3
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError("the RL baselines need stable-baselines3: pip install 'ipe-gym[learning]'") from exc
    return stable_baselines3


# activation functions an agent.json may name; the names are the file format
ACTIVATIONS = ("tanh", "relu", "elu", "leaky_relu", "gelu", "silu")
# policy keyword arguments that agent.json may hold, per algorithm, with their plain JSON type
POLICY_SETTINGS: dict[str, dict[str, type]] = {
    "ppo": {
        "net_arch": object,
        "activation_fn": str,
        "use_sde": bool,
        "log_std_init": float,
        "ortho_init": bool,
        "full_std": bool,
        "use_expln": bool,
        "squash_output": bool,
        "share_features_extractor": bool,
    },
    "sac": {
        "net_arch": object,
        "activation_fn": str,
        "use_sde": bool,
        "log_std_init": float,
        "use_expln": bool,
        "clip_mean": float,
        "n_critics": int,
        "share_features_extractor": bool,
    },
}
NET_ARCH_KEYS = {"ppo": ("pi", "vf"), "sac": ("pi", "qf")}


def _activation_classes() -> dict[str, type]:
    from torch import nn

    return {
        "tanh": nn.Tanh,
        "relu": nn.ReLU,
        "elu": nn.ELU,
        "leaky_relu": nn.LeakyReLU,
        "gelu": nn.GELU,
        "silu": nn.SiLU,
    }


def activation_class(name: Any, key: str) -> type:
    """The torch activation an ``activation_fn`` name stands for; a ValueError names ``key`` otherwise."""
    if name not in ACTIVATIONS:
        raise ValueError(f"{key} must be one of {', '.join(ACTIVATIONS)}, got {name!r}")
    return _activation_classes()[name]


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
            activation_class(value, f"{key}.activation_fn")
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
                raise ValueError(
                    f"hyperparameters.policy_kwargs.activation_fn {value!r} cannot be saved by name "
                    f"(known: {', '.join(ACTIVATIONS)})"
                )
            value = names[value]
        plain[name] = value
    try:
        return check_policy_settings(algorithm, plain, key="hyperparameters.policy_kwargs")
    except ValueError as exc:
        raise ValueError(f"{exc}; the safe agent format saves only these plain settings") from None


def _box_description(space: spaces.Space) -> dict[str, Any]:
    if not isinstance(space, spaces.Box):
        raise TypeError(f"a saved agent's spaces are Boxes, got {type(space).__name__}")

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


def build_policy(
    algorithm: str, observation_space: spaces.Box, action_space: spaces.Box, settings: dict[str, Any]
) -> BasePolicy:
    """SB3's policy of ``algorithm`` (PPO's ActorCriticPolicy, SAC's SACPolicy) from plain settings."""
    require_sb3()
    from stable_baselines3.common.policies import ActorCriticPolicy
    from stable_baselines3.sac.policies import SACPolicy

    policy_class: Callable[..., BasePolicy] = ActorCriticPolicy if algorithm == "ppo" else SACPolicy
    kwargs = dict(settings)
    if "activation_fn" in kwargs:
        kwargs["activation_fn"] = activation_class(kwargs["activation_fn"], "policy.activation_fn")
    return policy_class(observation_space, action_space, _no_learning_rate, **kwargs)


def save_safe_agent(
    model: BaseAlgorithm, folder: Path, algorithm: str, policy_settings: dict[str, Any]
) -> dict[str, Any]:
    """Write ``agent.pt`` (the policy's tensors only) atomically; returns the settings ``agent.json`` needs."""
    import torch

    buffer = io.BytesIO()
    torch.save({name: tensor.detach().cpu() for name, tensor in model.policy.state_dict().items()}, buffer)
    write_bytes(folder / "agent.pt", buffer.getvalue())
    return {
        "format": AGENT_FORMAT,
        "weights": "agent.pt",
        "policy": policy_settings,
        "observation_space": _box_description(model.observation_space),
        "action_space": _box_description(model.action_space),
    }


def _load_weights(path: Path) -> dict[str, Any]:
    """A plain tensor state dict; anything else in the file is refused before it can run."""
    import torch

    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as exc:
        # weights_only refuses every global outside torch's tensor types, i.e. any code the pickle would call
        raise ValueError(
            f"{path} holds more than plain weights (loading it would run code), refused: {first_line(exc)}"
        ) from None
    except Exception as exc:  # noqa: BLE001  (a truncated or foreign file: torch raises RuntimeError, EOFError, zip errors, ...)
        raise ValueError(f"{path} is not a readable weights file ({type(exc).__name__}: {exc})") from None
    if not isinstance(state, dict) or not all(
        isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in state.items()
    ):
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
            raise FileNotFoundError(
                f"agent {path} does not exist, so it holds no trained agent: pass the folder a "
                "training run wrote (agent.json and agent.pt, e.g. runs/agents/ppo_ground from "
                "examples/train_ppo.py)"
            )
        folder = path if path.is_dir() else path.parent
        meta_path = folder / "agent.json"
        if not meta_path.is_file():
            given = path if path.is_dir() else f"{path} (a file, in {folder.resolve()})"
            raise FileNotFoundError(
                f"{given} holds no trained agent (agent.json and agent.pt): pass the folder a training run "
                "wrote, or train one with examples/train_ppo.py"
            )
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
            raise ValueError(
                f"{folder} holds an agent in an older format (agent.zip only): the benchmark does not "
                "open agent.zip, whose loading can run code. Retrain it with examples/train_ppo.py, or, "
                "if you made it yourself, add the safe files with "
                f"ipe_gym.avoidance.agents.convert_trusted_agent('{folder}')"
            )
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
        frames = meta.get("frames", 1)
        if isinstance(frames, bool) or not isinstance(frames, int) or frames < 1:
            raise ValueError(f"{meta_path.name}: frames must be a whole number >= 1, got {frames!r}")
        self.frames = frames
        self.residual: ResidualBase | None = None
        if meta.get("residual") is not None:
            base_task = task or meta.get("task")
            if not isinstance(base_task, str):
                raise ValueError(f"{meta_path.name}: a residual agent needs its task, and 'task' is {base_task!r}")
            self.residual = ResidualBase.from_description(
                meta["residual"], base_task, folder, key=f"{meta_path.name}: residual"
            )
        size = self.encoder.size + (FEATURES if self.residual is not None else 0)
        if observation_space.shape != (frames * size,):
            raise ValueError(
                f"{meta_path.name}: observation_space.shape {list(observation_space.shape)} does not "
                f"match the encoder's {self.encoder.size} values"
                + (f" and the residual base's {FEATURES}" if self.residual is not None else "")
                + f" times {frames} frames"
            )
        self._stack = np.zeros(frames * size, dtype=np.float32)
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
            raise ValueError(
                f"{folder / weights} does not fit the policy {meta_path.name} describes: {first_line(exc)}"
            ) from None
        self.policy.set_training_mode(False)
        self.needs_oracle = self.encoder.oracle or (self.residual is not None and self.residual.needs_oracle)
        self.sensing_channels = () if self.residual is None else self.residual.sensing_channels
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

        trained_on = (self.meta.get("env_kwargs") or {}).get("layout_split")
        if trained_on == "test":
            warnings.warn(
                f"agent {folder} was trained on the test split of procedural layouts: its results on that "
                "split are not held out (train on layout_split='train')",
                UserWarning,
                stacklevel=3,
            )

        benchmarked = TASK_IDS.get(task)
        if benchmarked is not None and self.env_id != benchmarked:
            trained = task_of_env(self.env_id) if isinstance(self.env_id, str) else None
            warnings.warn(
                f"agent {folder} was trained on {self.env_id}"
                + (f" (task {trained})" if trained else "")
                + f" and is benchmarked on task {task} ({benchmarked}): its results measure transfer",
                UserWarning,
                stacklevel=3,
            )

    def reset(self, observation: Mapping[str, np.ndarray], info: Mapping[str, Any]) -> None:
        # as SB3's VecFrameStack starts an episode: zeros, the first observation arrives with act()
        self._stack[:] = 0.0
        if self.residual is not None:
            self.residual.reset(0, observation, info)

    def act(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        encoded = self.encoder(observation)
        if self.residual is not None:  # as SB3VectorEnv: the base reads the observation, its features follow
            self.residual.update(0, observation)
            encoded = np.concatenate([encoded, self.residual.features[0]])
        if self.frames > 1:  # the newest frame last, as VecFrameStack stacks a flat Box
            self._stack = np.roll(self._stack, -encoded.size)
            self._stack[-encoded.size :] = encoded
            encoded = self._stack
        action, _ = self.policy.predict(encoded, deterministic=True)
        if self.residual is not None:
            return self.residual.combine(np.asarray(action)[None])[0]
        return np.asarray(action, dtype=np.float32)


def convert_trusted_agent(folder: str | Path) -> Path:
    """Add ``agent.pt`` and the plain settings to an agent folder saved by an older ipe-gym (agent.zip
    and agent.json only), so the benchmark can load it. This calls SB3's loader, which can run code
    from ``agent.zip``: use it only on files you made yourself or otherwise trust."""
    sb3 = require_sb3()
    folder = Path(folder)
    meta_path = folder / "agent.json"
    meta = json.loads(meta_path.read_text())
    algorithm = meta.get("algorithm")
    if algorithm not in ALGORITHMS:
        raise ValueError(f"{meta_path}: 'algorithm' must be one of {', '.join(ALGORITHMS)}, got {algorithm!r}")
    model = (sb3.PPO if algorithm == "ppo" else sb3.SAC).load(folder / "agent.zip", device="cpu")
    settings = describe_policy(algorithm, model.policy_kwargs, bool(getattr(model, "use_sde", False)))
    meta.update(save_safe_agent(model, folder, algorithm, settings))
    meta.setdefault("task", task_of_env(meta.get("env_id", "")))
    write_bytes(meta_path, json.dumps(meta, indent=2, default=str).encode())
    return folder / "agent.pt"
