"""The native vector env as stable-baselines3's ``VecEnv``: the adapter the RL baselines train on.

:class:`SB3VectorEnv` steps every vehicle of :class:`ipe_gym.envs.vector.IPEVectorEnv` in one
compiled call, resets finished vehicles at once as SB3 expects, and feeds the agent the encoding of
:mod:`ipe_gym.avoidance.encoding`. :class:`VehicleView` is one vehicle as SB3's ``get_attr`` /
``set_attr`` / ``env_method`` see an env. Training itself is :mod:`ipe_gym.avoidance.rl`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ipe_gym.avoidance.agents import require_sb3
from ipe_gym.avoidance.encoding import CLIP, ObservationEncoder
from ipe_gym.avoidance.residual import FEATURES, ResidualBase, vehicle_observation
from ipe_gym.envs import task_of_env
from ipe_gym.envs.vector import IPEVectorEnv

if TYPE_CHECKING:
    from stable_baselines3.common.vec_env import VecEnv as _VecEnvBase
    from stable_baselines3.common.vec_env import VecMonitor
    from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices
else:
    try:  # the learning extra; without it the encoder still works and the adapter says what to install
        from stable_baselines3.common.vec_env import VecEnv, VecMonitor
    except ImportError:  # pragma: no cover - depends on the install
        VecEnv = VecMonitor = None
    _VecEnvBase = VecEnv if VecEnv is not None else object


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
    return {
        key: (value[i].item() if np.ndim(value[i]) == 0 else np.array(value[i]))
        for key, value in infos.items()
        if not key.startswith("_")
    }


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
    def _native(self) -> IPEVectorEnv:
        native = self._adapter.env.unwrapped
        assert isinstance(native, IPEVectorEnv)  # gym.make_vec of an ipe-gym id, vector_entry_point mode
        return native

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
    def data(self) -> Any:
        """The vehicle's ``mujoco.MjData``."""
        return self._native.simulator.datas[self.index]

    @property
    def observation_space(self) -> spaces.Box:
        return self._adapter.observation_space  # what SB3 sees: the encoded vector

    @property
    def action_space(self) -> spaces.Space:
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


class SB3VectorEnv(_VecEnvBase):
    """The native vector env of ``env_id`` behind SB3's ``VecEnv`` API.

    Observations are ``encoder``'s flat vectors; a finished vehicle is reset within the step that
    ended it, its last observation in ``infos[i]["terminal_observation"]`` and ``TimeLimit.truncated``
    set as SB3 expects, and its reset info in ``reset_infos[i]``. ``seed(s)`` seeds vehicle i with
    ``s + i`` at the next ``reset()``, as ``set_options`` sets its reset options (SB3's contract),
    so vehicle i matches a single env reset with seed ``s + i``. ``seed`` here is that first seed;
    ``env_kwargs`` go to the native vector env (``max_episode_steps`` defaults to the id's).
    Episode statistics come from wrapping it in SB3's ``VecMonitor`` (:func:`make_sb3_vec_env`).
    With a ``residual`` base (:class:`ipe_gym.avoidance.residual.ResidualBase`, one instance per
    vehicle), each observation ends with the base's features and the vehicles fly the base's action
    plus the agent's scaled correction; the env observes the channels the base reads.
    Pickling keeps the constructor arguments and the pending seeds and options; unpickling builds
    a fresh env, which needs ``reset()`` like a new one (flight state is not carried over).
    """

    def __init__(
        self,
        env_id: str,
        num_envs: int,
        encoder: ObservationEncoder | None = None,
        seed: int | None = None,
        residual: ResidualBase | None = None,
        **env_kwargs: Any,
    ):
        require_sb3()
        self.env_id, self.encoder, self.env_kwargs = env_id, encoder or ObservationEncoder(), dict(env_kwargs)
        if residual is not None and residual.n != num_envs:
            raise ValueError(f"the residual base flies {residual.n} vehicles, the env {num_envs}")
        self.residual = residual
        env_kwargs.setdefault("max_episode_steps", gym.spec(env_id).max_episode_steps)
        if residual is not None and residual.sensing_channels:
            if "config" in env_kwargs:
                raise ValueError("a residual agent's env takes its observed channels from its base: pass no config")
            env_kwargs["config"] = residual.env_config()
        self.env = gym.make_vec(
            env_id,
            num_envs=num_envs,
            vectorization_mode="vector_entry_point",
            oracle=self.encoder.oracle or (residual is not None and residual.needs_oracle),
            **env_kwargs,
        )
        self.encoder.bind(self.env)
        self.vehicles = [VehicleView(self, i) for i in range(num_envs)]
        self.size = self.encoder.size + (FEATURES if residual is not None else 0)  # the agent's observation
        space = spaces.Box(-CLIP, CLIP, (self.size,), np.float32)
        super().__init__(num_envs, space, self.env.single_action_space)  # reads render_mode via get_attr
        self._actions: np.ndarray | None = None
        if seed is not None:
            self.seed(seed)

    def reset(self) -> np.ndarray:
        seeds, options = list(self._seeds), self._options
        if len(options) != self.num_envs:
            raise ValueError(
                f"set_options takes one dict or a list of {self.num_envs} (one per vehicle), got {len(options)}"
            )
        encoded = np.empty((self.num_envs, self.size), dtype=np.float32)
        # one native reset for all vehicles, unless they were given different options
        if all(not o for o in options):
            groups: list[tuple[np.ndarray, dict[str, Any]]] = [(np.ones(self.num_envs, dtype=bool), {})]
        else:
            groups = [(np.arange(self.num_envs) == i, dict(options[i])) for i in range(self.num_envs)]
        for mask, opts in groups:
            # VectorEnv types the seed as one int; the native env takes one per vehicle
            obs, infos = self.env.reset(seed=seeds, options={**opts, "reset_mask": mask})  # type: ignore[arg-type]
            for i in np.flatnonzero(mask):
                self.reset_infos[i] = _info_of(infos, int(i))
                self._start_base(int(i), obs, self.reset_infos[i])
            encoded[mask] = self._encode(obs)[mask]
        self._reset_seeds()
        self._reset_options()
        self._actions = None
        return encoded

    def reset_vehicle(
        self, index: int, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset vehicle ``index`` alone; returns its encoded observation and info."""
        seeds = [seed if i == index else None for i in range(self.num_envs)]
        mask = np.arange(self.num_envs) == index
        obs, infos = self.env.reset(seed=seeds, options={**(options or {}), "reset_mask": mask})  # type: ignore[arg-type]
        self.reset_infos[index] = _info_of(infos, index)
        self._start_base(index, obs, self.reset_infos[index])
        return self._encode(obs)[index], self.reset_infos[index]

    def _start_base(self, index: int, obs: dict[str, np.ndarray], info: dict[str, Any]) -> None:
        """A fresh episode of vehicle ``index``: the residual base forgets and reads its first observation."""
        if self.residual is not None:
            single = vehicle_observation(obs, index)
            self.residual.reset(index, single, info)
            self.residual.update(index, single)

    def _encode(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """The agent's observations: the encoding, then the residual base's features (as last updated)."""
        encoded = self.encoder(obs)
        if self.residual is None:
            return encoded
        return np.concatenate([encoded, self.residual.features], axis=1)

    def step_async(self, actions: np.ndarray) -> None:
        actions = np.asarray(actions, dtype=np.float32)
        self._actions = actions if self.residual is None else self.residual.combine(actions)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        if self._actions is None:
            raise RuntimeError("call reset() and then step_async(actions) before step_wait()")
        obs, reward, terminated, truncated, infos = self.env.step(self._actions)
        self._actions = None
        done = terminated | truncated
        if self.residual is not None:
            for i in range(self.num_envs):  # a finished vehicle's features describe its last observation
                self.residual.update(i, vehicle_observation(obs, i))
        encoded = self._encode(obs)
        out_infos = _infos_of(infos, self.num_envs)
        for i in range(self.num_envs):
            out_infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
        if done.any():
            fresh, fresh_infos = self.env.reset(options={"reset_mask": done})
            for i in np.flatnonzero(done):
                out_infos[i]["terminal_observation"] = encoded[i].copy()
                self.reset_infos[i] = _info_of(fresh_infos, int(i))
                self._start_base(int(i), fresh, self.reset_infos[i])
            fresh_encoded = self._encode(fresh)
            encoded[done] = fresh_encoded[done]
        return encoded, reward.astype(np.float32), done.astype(bool), out_infos

    def close(self) -> None:
        self.env.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return [getattr(self.vehicles[i], attr_name) for i in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        targets = list(self._get_indices(indices))
        view = self.vehicles[0]
        shared = attr_name not in view.__dict__ and not hasattr(type(view), attr_name)
        if shared and hasattr(self.env.unwrapped, attr_name):
            # a setting of the vector env itself: it cannot differ between vehicles
            if sorted(targets) != list(range(self.num_envs)):
                raise ValueError(
                    f"{attr_name!r} is shared by all vehicles of the native vector env: "
                    "set it for all of them (indices=None)"
                )
            setattr(self.env.unwrapped, attr_name, value)
            return
        for i in targets:
            setattr(self.vehicles[i], attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        if not callable(getattr(VehicleView, method_name, None)) or method_name.startswith("_"):
            raise AttributeError(
                f"a vehicle of the native vector env has no method {method_name!r} "
                "(it has reset, true_state, get_wrapper_attr)"
            )
        return [
            getattr(self.vehicles[i], method_name)(*method_args, **method_kwargs) for i in self._get_indices(indices)
        ]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False] * len(list(self._get_indices(indices)))

    def get_images(self) -> Sequence[np.ndarray | None]:
        raise NotImplementedError("the native vector env does not render")

    def __getstate__(self) -> dict[str, Any]:
        return {
            "env_id": self.env_id,
            "num_envs": self.num_envs,
            "encoder": self.encoder,
            "env_kwargs": self.env_kwargs,
            "residual": None if self.residual is None else self.residual.describe(),
            "seeds": list(self._seeds),
            "options": self._options,
        }

    def __setstate__(self, state: dict[str, Any]) -> None:
        residual = state.get("residual")
        if residual is not None:
            task = task_of_env(state["env_id"])
            assert task is not None  # a residual agent trains on a task env
            residual = ResidualBase.from_description(residual, task, n=state["num_envs"])
        type(self).__init__(
            self, state["env_id"], state["num_envs"], state["encoder"], residual=residual, **state["env_kwargs"]
        )
        self._seeds, self._options = list(state["seeds"]), state["options"]


def make_sb3_vec_env(
    env_id: str,
    num_envs: int,
    encoder: ObservationEncoder,
    seed: int = 0,
    residual: ResidualBase | None = None,
    **env_kwargs: Any,
) -> VecMonitor:
    """:class:`SB3VectorEnv` of ``env_id`` wrapped in SB3's ``VecMonitor`` (``info["episode"]``)."""
    require_sb3()
    return VecMonitor(SB3VectorEnv(env_id, num_envs, encoder, seed=seed, residual=residual, **env_kwargs))
