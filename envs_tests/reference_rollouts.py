"""Reference rollouts of the shipped envs, saved once so that later changes can be checked bitwise.

    python envs_tests/reference_rollouts.py      # rewrites envs_tests/data/reference_rollouts.npz

Only rerun it when a change is *meant* to alter the numbers, and say so in the commit.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

import ipe_gym  # noqa: F401

PATH = Path(__file__).parent / "data" / "reference_rollouts.npz"
# one id per vehicle and per kind of surface, goal tasks included; 60 control steps each (3 s)
ENV_IDS = ("IPEGround-v0", "IPECeiling-v0", "IPEWall-v0", "IPECourse-v0", "IPECeilingSim-v0", "IPEWallAvoid-v0")
STEPS = 60
INFO_KEYS = ("position", "velocity", "attitude", "thrust_ratio", "d_ground", "d_ceiling", "d_wall")


def rollout(env_id: str, seed: int = 3) -> dict[str, np.ndarray]:
    """Observations and true state of a seeded rollout with seeded random velocity actions."""
    env = gym.make(env_id)
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    trace: dict[str, list] = {}
    for _ in range(STEPS):
        action = rng.uniform(-1.0, 1.0, env.action_space.shape).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        for key, value in obs.items():
            trace.setdefault(f"obs/{key}", []).append(np.asarray(value).copy())
        for key in INFO_KEYS:
            trace.setdefault(f"info/{key}", []).append(np.asarray(info[key]).copy())
        trace.setdefault("reward", []).append(float(reward))
        trace.setdefault("collision", []).append(bool(info["collision"]))
        if terminated or truncated:
            break
    env.close()
    return {key: np.array(values) for key, values in trace.items()}


def vector_rollout(env_id: str = "IPECourse-v0", n: int = 3, seed: int = 5) -> dict[str, np.ndarray]:
    vec = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point")
    rng = np.random.default_rng(seed)
    obs, info = vec.reset(seed=seed)
    motors, positions = [], []
    for _ in range(STEPS):
        obs, reward, terminated, truncated, info = vec.step(
            rng.uniform(-1, 1, vec.action_space.shape).astype(np.float32)
        )
        motors.append(obs["motor"].copy())
        positions.append(np.asarray(info["position"]).copy())
    vec.close()
    return {"obs/motor": np.array(motors), "info/position": np.array(positions)}


def all_rollouts() -> dict[str, np.ndarray]:
    out = {}
    for env_id in ENV_IDS:
        out.update({f"{env_id}/{key}": value for key, value in rollout(env_id).items()})
    out.update({f"vector/{key}": value for key, value in vector_rollout().items()})
    return out


if __name__ == "__main__":
    PATH.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(PATH, **all_rollouts())
    print(f"wrote {PATH}")
