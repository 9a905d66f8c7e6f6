"""Fly IPECeiling-v0 up toward the ceiling and watch the motor command drop.

python examples/fly_ceiling.py
"""

import argparse

import gymnasium as gym
import numpy as np

import ipe_gym  # noqa: F401  (registers the env ids)

if __name__ == "__main__":
    argparse.ArgumentParser(description=__doc__.split("\n\n")[0]).parse_args()  # --help; no stray arguments
    env = gym.make("IPECeiling-v0")  # velocity actions in [-1, 1] times env.max_speed (0.25 m/s)
    obs, info = env.reset(seed=0, options={"position": (0.0, 0.0, 1.2)})
    radius = env.unwrapped.rotor_radius
    print(
        f"rotor radius R = {radius} m, control {env.unwrapped.control_frequency:g} Hz, "
        f"physics {env.unwrapped.physics_frequency:g} Hz"
    )
    print(f"{'t (s)':>6} {'d_c/R':>6} {'mean u':>7} {'thrust ratio':>12}")
    for step in range(200):
        climbing = info["d_ceiling"] > 1.3 * radius
        action = np.array([0.0, 0.0, 0.2 if climbing else 0.0], dtype=np.float32)  # 5 cm/s up, then hold
        obs, reward, terminated, truncated, info = env.step(action)
        if step % 20 == 0:
            print(
                f"{info['time']:6.2f} {info['d_ceiling'] / radius:6.2f} {obs['motor'].mean():7.4f} "
                f"{info['thrust_ratio'].mean():12.4f}"
            )
        if terminated:
            print("collision" if info["collision"] else "left the arena")
            break
    env.close()
