"""Add an obstacle type from user code: one class, one registration call.

The type is a pillar, a vertical cylinder standing on z = 0: ``center`` [x, y] (m), ``radius``
(m), ``height`` (m) and, like every movable built-in, ``jitter`` [dx, dy, dz] (m). Its side
presents a wall to the vehicle's side rays. No package file or YAML changes: the script puts a
pillar in IPEWall-v0's scene in place of the wall, flies toward it and prints the wall distance the
vehicle measures (it falls as the vehicle closes in), then draws the scene with the benchmark's
drawing code.

    python examples/extend_obstacle.py [scene.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import gymnasium as gym
import mujoco
import numpy as np

import ipe_gym  # noqa: F401  (registers the env ids)
from ipe_gym.cli import run_script
from ipe_gym.components import Positive, Vec2, register
from ipe_gym.obstacles import ACRYLIC, MovableConfig, Obstacle

OUTLINE_SEGMENTS = 48  # sides of the polygon that draws the pillar's circular footprint


class Pillar(Obstacle):
    """A vertical cylinder standing on z = 0; its curved side presents a wall."""

    name, surface = "pillar", "wall"

    class Config(MovableConfig):
        center: Vec2  # m, axis position [x, y]
        radius: Positive  # m
        height: Positive  # m

    @classmethod
    def build(cls, parent, config, name):
        half_height = config.height / 2
        parent.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_CYLINDER,
            size=[config.radius, half_height, 0.0],
            pos=[*config.center, half_height],
            rgba=ACRYLIC,
        )

    @classmethod
    def outline(cls, config, offset):
        angles = 2 * np.pi * np.arange(OUTLINE_SEGMENTS) / OUTLINE_SEGMENTS
        centre = np.add(config.center, offset[:2])
        top = centre + config.radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)
        (x0, x1), z0, z1 = centre[0] + np.array([-1.0, 1.0]) * config.radius, offset[2], config.height + offset[2]
        side = np.array([[x0, z0], [x1, z0], [x1, z1], [x0, z1]])
        return top, side


register(Pillar)

# IPEWall-v0's scene (start at the origin, 1 m up) with the wall swapped for a pillar 0.6 m ahead
PILLAR = {"type": "pillar", "center": [0.6, 0.0], "radius": 0.25, "height": 2.0}
CONFIG = {"noise_scale": 0.0, "scene": {"obstacles": [{"type": "ground", "height": 0.0}, PILLAR]}}


def approach(seconds: float = 2.0, speed: float = 0.4, every: float = 0.2) -> list[tuple[float, float]]:
    """(centre-of-mass x (m), measured wall distance d_wall (m)) every ``every`` s while flying
    along +x toward the pillar at ``speed`` times the env's maximum speed for ``seconds``."""
    env = gym.make("IPEWall-v0", config=CONFIG)  # velocity actions in [-1, 1] times max_speed
    _, info = env.reset(seed=0)
    rows = [(float(info["position"][0]), float(info["d_wall"]))]
    frequency = env.unwrapped.control_frequency
    report = max(1, int(round(every * frequency)))
    for step in range(1, int(round(seconds * frequency)) + 1):
        _, _, terminated, _, info = env.step(np.array([speed, 0.0, 0.0], dtype=np.float32))
        if terminated:
            raise RuntimeError(f"the flight ended early (collision: {info['collision']})")
        if step % report == 0:
            rows.append((float(info["position"][0]), float(info["d_wall"])))
    env.close()
    return rows


def draw(path: str | Path) -> Path:
    """Top (x-y) and side (x-z) views of the scene, drawn by the benchmark's obstacle drawing."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ipe_gym.avoidance.benchmark import draw_obstacles
    from ipe_gym.config import build_config

    config = build_config("wall", CONFIG)
    fig, (top, side) = plt.subplots(1, 2, figsize=(8, 3.5), constrained_layout=True)
    draw_obstacles(top, side, config, np.zeros((1, 3)))  # one movable obstacle, not moved
    start = config["scene"]["start"]["position"]
    top.plot(start[0], start[1], "o", color="tab:blue")
    side.plot(start[0], start[2], "o", color="tab:blue")
    for axes, (ylabel, ylim) in ((top, ("y (m)", (-1.0, 1.0))), (side, ("z (m)", (0.0, 2.1)))):
        axes.set_xlim(-0.5, 1.5)
        axes.set_ylim(*ylim)
        axes.set_aspect("equal")
        axes.set_xlabel("x (m)")
        axes.set_ylabel(ylabel)
    path = Path(path)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "out", nargs="?", default="extend_obstacle.png", help="the drawing to write (default: %(default)s)"
    )
    args = parser.parse_args()
    out = Path(args.out)
    if out.is_dir() or out.suffix.lower() not in (".png", ".pdf", ".svg", ".jpg"):
        raise ValueError(f"{out}: give an image file ending in .png, .pdf, .svg or .jpg")
    print(f"{'x (m)':>7} {'d_wall (m)':>10}")
    for x, d_wall in approach():
        print(f"{x:7.3f} {d_wall:10.4f}")
    print(f"drawn to {draw(out)}")


if __name__ == "__main__":
    run_script(main)
