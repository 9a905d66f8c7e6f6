"""Hover-command calibration: how much the motor commands change when hovering at d/R from a surface.

The vehicle hovers noiselessly (``noise_scale: 0``) at each distance in position mode until the
integrators settle, then the commands are averaged. For ground and ceiling the metric is the mean
command of the four motors; for the wall it is the difference between the front pair (M1, M4,
nearest the wall at +x) and the back pair (M2, M3) as a percentage of the mean command. Each is
reported as the change from hovering far (``FAR_RATIO`` R) from the surface, the quantity the paper's
Fig. 2(d)-(f) shows.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable, Mapping

import numpy as np

from ipe_gym.envs.base import IPEEnv

SURFACES = ("ground", "ceiling", "wall")
FAR_RATIO = 25.0
DEFAULT_RATIOS = (1.2, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0)
_CEILING_HEIGHT, _WALL_FACE_X, _WALL_HOVER_Z = 1.5, 0.5, 1.0  # from assets/scenes/ceiling.yaml, wall.yaml


@dataclass(frozen=True)
class CalibrationRow:
    surface: str
    distance_ratio: float  # d/R
    metric: float  # mean command (ground, ceiling) or pair difference in % of the mean (wall)
    change_percent: float  # change from hovering far away, % of the mean command


def _hover_position(surface: str, ratio: float, radius: float, rotor_height: float, hub_x: float) -> np.ndarray:
    d = ratio * radius
    if surface == "ground":
        return np.array([0.0, 0.0, d - rotor_height])
    if surface == "ceiling":
        return np.array([0.0, 0.0, _CEILING_HEIGHT - rotor_height - d])
    return np.array([_WALL_FACE_X - hub_x - d, 0.0, _WALL_HOVER_Z])


def _metric(surface: str, motor: np.ndarray) -> float:
    mean = float(motor.mean())
    if surface == "wall":
        front, back = (motor[0] + motor[3]) / 2, (motor[1] + motor[2]) / 2
        return float(100.0 * (front - back) / mean)
    return mean


def calibrate(
    surface: str,
    distance_ratios: Iterable[float] = DEFAULT_RATIOS,
    config: Mapping[str, Any] | None = None,
    settle: float = 4.0,
    average: float = 2.0,
) -> list[CalibrationRow]:
    """Hover-command change at each d/R from ``surface`` (``"ground"``, ``"ceiling"``, ``"wall"``).

    ``config`` overrides the vehicle and scene defaults like ``gym.make(config=...)``; noise is
    always off. ``settle`` and ``average`` are seconds of simulated hover.
    """
    if surface not in SURFACES:
        raise ValueError(f"surface must be one of {', '.join(SURFACES)}, got {surface!r}")
    overrides = {**dict(config or {}), "noise_scale": 0.0}
    env = IPEEnv(scene=surface, config=overrides, action_mode="position")
    try:
        sim = env.simulator
        hubs = sim.scene.layout.rotor_positions
        rotor_height, hub_x = float(hubs[:, 2].mean()), float(np.abs(hubs[:, 0]).max())
        settle_steps = int(round(settle * env.control_frequency))
        average_steps = max(1, int(round(average * env.control_frequency)))

        def hover(ratio: float) -> float:
            position = _hover_position(surface, ratio, env.rotor_radius, rotor_height, hub_x)
            env.reset(seed=0, options={"position": tuple(position)})
            action = position.astype(np.float32)
            motors = []
            for k in range(settle_steps + average_steps):
                obs, _, terminated, _, info = env.step(action)
                if terminated:
                    raise RuntimeError(f"hover at d/R = {ratio} from the {surface} ended early (collision: {info['collision']})")
                if k >= settle_steps:
                    motors.append(obs["motor"])
            return _metric(surface, np.mean(motors, axis=0))

        far = hover(FAR_RATIO)
        rows = []
        for ratio in distance_ratios:
            value = hover(float(ratio))
            change = value - far if surface == "wall" else 100.0 * (value / far - 1.0)
            rows.append(CalibrationRow(surface, float(ratio), value, change))
        return rows
    finally:
        env.close()


def format_table(rows: list[CalibrationRow]) -> str:
    """A plain-text table of calibration rows."""
    lines = [f"{'surface':<8} {'d/R':>5} {'metric':>9} {'change %':>9}"]
    for row in rows:
        lines.append(f"{row.surface:<8} {row.distance_ratio:>5.2f} {row.metric:>9.4f} {row.change_percent:>+9.2f}")
    return "\n".join(lines)
