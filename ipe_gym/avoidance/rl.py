"""Reinforcement-learning baselines with stable-baselines3 on the avoidance tasks.

Agents see the IPE signals only (motor commands, side pairs, IMU, attitude error) plus the task's
goal vector, velocity and attitude estimates; ``information=True`` adds the Shannon information of
each motor command against a Gaussian baseline (eq. (7)); ``oracle=True`` adds the true distances
and wall direction (a reference agent). :class:`ObservationEncoder` turns the env's Dict into one
scaled float32 vector with fixed, documented offsets and scales, so a saved agent needs no running
statistics. :class:`SB3VectorEnv` adapts the native vector env (every vehicle stepped by one
compiled call) to SB3's ``VecEnv`` API, resetting finished vehicles at once as SB3 expects.
"""

from __future__ import annotations

import csv
import json
import time
from pathlib import Path
from typing import Any, Sequence

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from ipe_gym.atomic import write_bytes
from ipe_gym.features.baseline import GaussianBaseline
from ipe_gym.features.channels import CHANNELS
from ipe_gym.features.information import information

# (offset, scale) per observation key: encoded = (value - offset) / scale, clipped to +-CLIP
SCALES: dict[str, tuple[Any, float]] = {
    "motor": (0.62, 0.1),  # hover command of cf134
    "motor_pairs": (0.62, 0.1),
    "acc": ((0.0, 0.0, 9.81), 2.0),  # m/s^2
    "gyro": (0.0, 1.0),  # rad/s
    "att_err": (0.0, 0.02),  # rad
    "goal_delta": (0.0, 1.0),  # m
    "velocity": (0.0, 0.25),  # m/s
    "attitude": (0.0, 0.5),  # rad
    "true_distance": (0.25, 0.25),  # m
    "wall_direction": (0.0, 1.0),
}
IPE_KEYS = ("motor", "motor_pairs", "acc", "gyro", "att_err", "goal_delta", "velocity", "attitude")
ORACLE_KEYS = ("true_distance", "wall_direction")
CLIP = 10.0
ALGORITHMS = ("ppo", "sac")


class ObservationEncoder:
    """Dict observation (single or batched) -> scaled float32 vector.

    Args:
        oracle: include the true distances (the env must be made with ``oracle=True``).
        baseline: a Gaussian baseline (or its JSON) with the four motor channels: adds their information.
    """

    def __init__(self, oracle: bool = False, baseline: GaussianBaseline | str | Path | None = None):
        self.keys = IPE_KEYS + (ORACLE_KEYS if oracle else ())
        self.oracle = oracle
        self.baseline_path = str(baseline) if isinstance(baseline, (str, Path)) else None
        if isinstance(baseline, (str, Path)):
            baseline = GaussianBaseline.load(baseline)
        self.baseline = None if baseline is None else baseline.select(CHANNELS["motor"])
        sizes = {"motor": 4, "motor_pairs": 4, "acc": 3, "gyro": 3, "att_err": 3, "goal_delta": 3, "velocity": 3,
                 "attitude": 3, "true_distance": 3, "wall_direction": 3}
        self.size = sum(sizes[k] for k in self.keys) + (4 if self.baseline is not None else 0)
        self.space = spaces.Box(-CLIP, CLIP, (self.size,), np.float32)

    def __call__(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        parts = []
        for key in self.keys:
            if key not in observation:
                raise ValueError(f"the observation has no {key!r}: use a task env"
                                 + (" made with oracle=True" if key in ORACLE_KEYS else ""))
            offset, scale = SCALES[key]
            parts.append((np.asarray(observation[key], dtype=float) - np.asarray(offset)) / scale)
        if self.baseline is not None:
            motor = np.atleast_2d(np.asarray(observation["motor"], dtype=float))
            info = information(motor, self.baseline).reshape(np.shape(observation["motor"]))
            parts.append(info / 5.0)  # nats; hover values are about 2
        return np.clip(np.concatenate(parts, axis=-1), -CLIP, CLIP).astype(np.float32)

    def describe(self) -> dict[str, Any]:
        return {"keys": list(self.keys), "oracle": self.oracle, "information_baseline": self.baseline_path}

    @classmethod
    def from_description(cls, description: dict[str, Any]) -> "ObservationEncoder":
        return cls(oracle=bool(description["oracle"]), baseline=description.get("information_baseline"))


def _sb3():
    try:
        import stable_baselines3
        from stable_baselines3.common.vec_env import VecEnv
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise ImportError("the RL baselines need stable-baselines3: pip install 'ipe-gym[learning]'") from exc
    return stable_baselines3, VecEnv


def make_sb3_vec_env(env_id: str, num_envs: int, encoder: ObservationEncoder, seed: int = 0, **env_kwargs):
    """The native vector env of ``env_id`` behind SB3's ``VecEnv`` API (see :class:`SB3VectorEnv`)."""
    _, VecEnv = _sb3()

    class SB3VectorEnv(VecEnv):
        """SB3 view of :class:`ipe_gym.envs.IPEVectorEnv`: flat observations, immediate resets, and
        ``terminal_observation`` / ``TimeLimit.truncated`` / ``episode`` in the infos."""

        def __init__(self):
            spec = gym.spec(env_id)
            self.env = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point",
                                    max_episode_steps=spec.max_episode_steps, oracle=encoder.oracle, **env_kwargs)
            self.encoder, self.base_seed = encoder, seed
            self.render_mode = None  # SB3 asks; the native vector env does not render
            super().__init__(num_envs, encoder.space, self.env.single_action_space)
            self._returns, self._lengths = np.zeros(num_envs), np.zeros(num_envs, dtype=int)
            self._started = time.perf_counter()
            self._first_reset = True

        def reset(self):
            seed = self.base_seed if self._first_reset else None
            self._first_reset = False
            obs, _ = self.env.reset(seed=seed)
            self._returns[:], self._lengths[:] = 0.0, 0
            return self.encoder(obs)

        def step_async(self, actions):
            self._actions = np.asarray(actions, dtype=np.float32)

        def step_wait(self):
            obs, reward, terminated, truncated, infos = self.env.step(self._actions)
            done = terminated | truncated
            self._returns += reward
            self._lengths += 1
            encoded = self.encoder(obs)
            out_infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
            for i in range(self.num_envs):
                out_infos[i]["is_success"] = bool(infos["is_success"][i])
                out_infos[i]["collision"] = bool(infos["collision"][i])
                out_infos[i]["TimeLimit.truncated"] = bool(truncated[i] and not terminated[i])
            if done.any():
                for i in np.flatnonzero(done):
                    out_infos[i]["terminal_observation"] = encoded[i].copy()
                    out_infos[i]["episode"] = {"r": float(self._returns[i]), "l": int(self._lengths[i]),
                                               "t": round(time.perf_counter() - self._started, 3)}
                    self._returns[i], self._lengths[i] = 0.0, 0
                fresh, _ = self.env.reset(options={"reset_mask": done})
                encoded[done] = self.encoder(fresh)[done]
            return encoded, reward.astype(np.float32), done, out_infos

        def close(self):
            self.env.close()

        def get_attr(self, attr_name, indices=None):
            return [getattr(self, attr_name)] * len(self._get_indices(indices))

        def set_attr(self, attr_name, value, indices=None):
            setattr(self, attr_name, value)

        def env_method(self, method_name, *args, indices=None, **kwargs):
            raise NotImplementedError("the native vector env has no per-vehicle env objects")

        def env_is_wrapped(self, wrapper_class, indices=None):
            return [False] * len(self._get_indices(indices))

        def get_images(self):
            raise NotImplementedError("the native vector env does not render")

    return SB3VectorEnv()


def train_agent(algorithm: str, env_id: str, out: str | Path, timesteps: int, num_envs: int = 8, seed: int = 0,
                oracle: bool = False, information_baseline: str | Path | None = None,
                hyperparameters: dict[str, Any] | None = None, progress: bool = True) -> Path:
    """Train a PPO or SAC agent; writes ``<out>/agent.zip``, ``agent.json`` (encoder, env, budget),
    ``learning_curve.csv`` and ``learning_curve.png``. Returns the agent path."""
    if algorithm not in ALGORITHMS:
        raise ValueError(f"algorithm must be one of {', '.join(ALGORITHMS)}, got {algorithm!r}")
    sb3, _ = _sb3()
    import torch
    from stable_baselines3.common.callbacks import BaseCallback

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    encoder = ObservationEncoder(oracle=oracle, baseline=information_baseline)
    env = make_sb3_vec_env(env_id, num_envs, encoder, seed=seed)
    torch.manual_seed(seed)
    torch.set_num_threads(1)  # small networks: threads cost more than they give, and the env runs beside
    params = {"seed": seed, "device": "cpu", "verbose": 0, **(hyperparameters or {})}
    if algorithm == "ppo":
        params = {"n_steps": 256, "batch_size": 256, "learning_rate": 3e-4, "gamma": 0.99, "ent_coef": 0.0,
                  "policy_kwargs": {"net_arch": [64, 64]}, **params}
        model = sb3.PPO("MlpPolicy", env, **params)
    else:
        params = {"learning_starts": 2000, "batch_size": 256, "train_freq": 1, "gradient_steps": 1,
                  "policy_kwargs": {"net_arch": [64, 64]}, **params}
        model = sb3.SAC("MlpPolicy", env, **params)
    episodes: list[dict[str, float]] = []

    from tqdm import tqdm

    class Curve(BaseCallback):
        """Collects finished episodes for the learning curve and drives a progress bar."""

        def _on_training_start(self) -> None:
            self.bar = tqdm(total=timesteps, desc=f"training {algorithm.upper()}", unit="step", disable=not progress)

        def _on_training_end(self) -> None:
            self.bar.close()

        def _on_step(self) -> bool:
            self.bar.update(min(self.training_env.num_envs, self.bar.total - self.bar.n))
            for info in self.locals["infos"]:
                if "episode" in info:
                    episodes.append({"timestep": self.num_timesteps, "return": info["episode"]["r"],
                                     "length": info["episode"]["l"], "success": float(info["is_success"]),
                                     "collision": float(info["collision"])})
            return True

    started = time.perf_counter()
    model.learn(total_timesteps=timesteps, callback=Curve())
    elapsed = time.perf_counter() - started
    env.close()
    agent = out / "agent.zip"
    model.save(out / "agent.tmp.zip")
    (out / "agent.tmp.zip").replace(agent)  # atomic: a crash leaves no half-written agent
    meta = {"algorithm": algorithm, "env_id": env_id, "timesteps": timesteps, "num_envs": num_envs, "seed": seed,
            "encoder": encoder.describe(), "train_seconds": round(elapsed, 1), "episodes": len(episodes),
            "hyperparameters": {k: v for k, v in params.items() if k != "policy_kwargs"}}
    write_bytes(out / "agent.json", json.dumps(meta, indent=2, default=str).encode())
    _write_curve(out, episodes, f"{algorithm.upper()} on {env_id} ({timesteps} steps, {num_envs} envs)")
    return agent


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


class AgentPolicy:
    """A saved agent (``train_agent``'s folder or its ``agent.zip``) as a benchmark policy."""

    def __init__(self, path: str | Path, name: str | None = None):
        sb3, _ = _sb3()
        path = Path(path)
        folder = path if path.is_dir() else path.parent
        if not (folder / "agent.zip").is_file() or not (folder / "agent.json").is_file():
            raise FileNotFoundError(f"{folder} holds no trained agent (agent.zip and agent.json): "
                                    "train one with examples/train_ppo.py")
        self.meta = json.loads((folder / "agent.json").read_text())
        algorithm = self.meta["algorithm"]
        self.model = {"ppo": sb3.PPO, "sac": sb3.SAC}[algorithm].load(folder / "agent.zip", device="cpu")
        self.encoder = ObservationEncoder.from_description(self.meta["encoder"])
        self.needs_oracle = self.encoder.oracle
        self.name = name or algorithm

    def reset(self, observation, info) -> None:
        pass

    def act(self, observation) -> np.ndarray:
        action, _ = self.model.predict(self.encoder(observation), deterministic=True)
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
    path = train_agent(algorithm, TASK_IDS[args.task], out, args.timesteps, num_envs=args.envs, seed=args.seed,
                       oracle=args.oracle, information_baseline=args.information)
    print(f"wrote {path} and the learning curve beside it")
    return path
