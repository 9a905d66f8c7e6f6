"""Add an IPE model from user code: one class, one registration call.

The model is a linear in-ground effect that fades to nothing at ``reach`` rotor radii,

    T/T_inf = 1 + gain * max(0, 1 - (d/R) / reach),

selected for the ground of IPEGround-v0 through the usual config keys; no package file or YAML
changes. The script hovers at three heights and prints the thrust ratio the simulator applies,
next to the formula's value.

    python examples/extend_ipe_model.py
"""

from __future__ import annotations

import argparse

import gymnasium as gym
import numpy as np

import ipe_gym  # noqa: F401  (registers the env ids)
from ipe_gym.components import ComponentConfig, Positive, register
from ipe_gym.physics import IPEModel


class LinearGround(IPEModel):
    """T/T_inf = 1 + gain * max(0, 1 - x / reach), x = d/R (an illustration, not a fitted model)."""

    name, family = "linear_ground", "thrust_ratio"

    class Config(ComponentConfig):
        gain: Positive = 0.2  # ratio - 1 at the surface (dimensionless)
        reach: Positive = 4.0  # rotor radii at which the effect has faded out

    @staticmethod
    def kernel(x, p):  # x = d/R (already floored at min_distance_ratio), p = [gain, reach]
        return 1.0 + p[0] * max(0.0, 1.0 - x / p[1])


register(LinearGround)

CONFIG = {"proximity": {"ground": {"model": "linear_ground", "linear_ground": {"gain": 0.3, "reach": 5.0}}}}


def hover_ratios(heights_over_r=(1.5, 3.0, 6.0), steps: int = 10) -> list[tuple[float, float, float]]:
    """(d/R of the nearest hub, simulated mean thrust ratio, formula) while hovering at each height."""
    env = gym.make("IPEGround-v0", config=CONFIG)
    radius = env.unwrapped.rotor_radius
    gain, reach = CONFIG["proximity"]["ground"]["linear_ground"].values()
    rows = []
    for h in heights_over_r:
        _, info = env.reset(seed=0, options={"position": (0.0, 0.0, 0.3)})
        hub_height = info["d_ground"] - info["position"][2]  # hubs above the centre of mass (m)
        _, info = env.reset(seed=0, options={"position": (0.0, 0.0, h * radius - hub_height)})
        for _ in range(steps):
            _, _, _, _, info = env.step(np.zeros(3, dtype=np.float32))
        x = info["d_ground"] / radius
        rows.append((x, float(info["thrust_ratio"].mean()), 1.0 + gain * max(0.0, 1.0 - x / reach)))
    env.close()
    return rows


if __name__ == "__main__":
    argparse.ArgumentParser(description=__doc__.split("\n\n")[0]).parse_args()  # --help; no stray arguments
    print(f"{'d/R':>6} {'simulated':>10} {'formula':>8}")
    for x, simulated, formula in hover_ratios():
        print(f"{x:6.2f} {simulated:10.4f} {formula:8.4f}")
