"""Hover-command calibration: how much the motor commands change when hovering at d/R from a surface.

The vehicle hovers noiselessly (``noise_scale: 0``) at each distance in position mode until the
integrators settle, then the commands are averaged. With ``seeds`` > 0 it hovers with the config's
noise and nuisance effects instead, once per seed, and the changes are averaged over the seeds: the
far and the near hover of a seed share its draws (the same pack, motors and payload), so what
differs between them is the surface and the noise. For ground and ceiling the metric is the mean
command of the four motors; for the wall it is the difference between the front pair (M1, M4,
nearest the wall at +x) and the back pair (M2, M3) as a percentage of the mean command. Each is
reported as the change from hovering far (``FAR_RATIO`` R, or as far as the scene's arena allows)
from the surface, the quantity the paper's Fig. 2(d)-(f) shows. Hover positions come from the
surface's obstacle in the scene and the vehicle's rotor radius, so every vehicle calibrates in the
same shipped scenes.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ipe_gym.config import build_config
from ipe_gym.envs.base import IPEEnv
from ipe_gym.obstacles import AXIS_TOLERANCE, parse_obstacles
from ipe_gym.physics.surfaces import SURFACES

FAR_RATIO = 25.0  # d/R of the far reference hover, where every effect has faded
DEFAULT_RATIOS = (1.2, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0)  # d/R
# unit vector from each surface to the vehicle hovering in front of it, as the metrics assume:
# up from a ground, down from a ceiling, -x from a wall (so M1 and M4, the front pair, face it)
AWAY_FROM = {"ground": (0.0, 0.0, 1.0), "ceiling": (0.0, 0.0, -1.0), "wall": (-1.0, 0.0, 0.0)}


@dataclass(frozen=True)
class CalibrationRow:
    surface: str
    distance_ratio: float  # d/R
    metric: float  # mean command (ground, ceiling) or pair difference in % of the mean (wall)
    change_percent: float  # change from hovering far away, % of the mean command
    reference_ratio: float = FAR_RATIO  # d/R of the far hover the change is taken from


@dataclass(frozen=True)
class HoverGeometry:
    """Where the vehicle hovers at a distance d from the calibrated surface.

    ``position(d)`` is the centre of mass whose nearest rotor hub is d (m) from the surface, and
    ``max_distance`` the largest d that keeps the centre of mass a rotor radius inside the arena."""

    origin: np.ndarray  # (3,) m, the centre of mass at d = 0
    direction: np.ndarray  # (3,) unit vector away from the surface
    max_distance: float  # m

    def position(self, distance: float) -> np.ndarray:
        return self.origin + distance * self.direction


def _surface_obstacle(config: Mapping[str, Any], surface: str) -> tuple[int, Mapping[str, Any], Any, Any]:
    """(index, YAML mapping, type, validated config) of the one obstacle presenting ``surface``."""
    parsed = parse_obstacles(config["scene"]["obstacles"])
    found = [i for i, (obstacle, _) in enumerate(parsed) if obstacle.surface == surface]
    if len(found) != 1:
        where = ", ".join(f"'scene.obstacles[{i}]' (a {parsed[i][0].name})" for i in found)
        raise ValueError(
            f"calibrating the {surface} needs exactly one obstacle presenting it in 'scene.obstacles', "
            f"found {len(found)}{': ' + where if where else ''}"
        )
    index = found[0]
    return index, config["scene"]["obstacles"][index], *parsed[index]


def hover_geometry(
    config: Mapping[str, Any], surface: str, rotor_positions: np.ndarray, radius: float
) -> HoverGeometry:
    """The hover line of ``surface`` in the scene of ``config``, from its obstacle's face and the arena."""
    index, _, obstacle, params = _surface_obstacle(config, surface)
    key = f"scene.obstacles[{index}]"
    face = obstacle.face(params)
    direction = np.array(AWAY_FROM[surface])
    if face is None or not np.allclose(face.normal, direction, rtol=0.0, atol=AXIS_TOLERANCE):
        raise ValueError(
            f"calibrating the {surface} needs a flat face whose normal is {direction.tolist()}, and "
            f"'{key}' (a {obstacle.name}) has none (a wall needs '{key}.yaw' = 0, its face across +x)"
        )
    axis = int(np.flatnonzero(direction)[0])
    origin = face.point.astype(float)
    if axis == 2:
        origin[2] -= float(rotor_positions[:, 2].mean())  # the rotor plane on the face
    else:
        origin[axis] += direction[axis] * float(np.abs(rotor_positions[:, axis]).max())  # the nearest hubs on it
    arena = config["scene"]["arena"]
    low, high = np.asarray(arena["low"], dtype=float) + radius, np.asarray(arena["high"], dtype=float) - radius
    bound = high[axis] if direction[axis] > 0 else low[axis]
    max_distance = float((bound - origin[axis]) * direction[axis])
    inside = np.delete(origin, axis)
    if max_distance <= 0 or np.any(inside < np.delete(low, axis)) or np.any(inside > np.delete(high, axis)):
        raise ValueError(f"the arena ('scene.arena') leaves no room to hover in front of '{key}' (a {surface})")
    return HoverGeometry(origin, direction, max_distance)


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
    seeds: int = 0,
) -> list[CalibrationRow]:
    """Hover-command change at each d/R from ``surface`` (``"ground"``, ``"ceiling"``, ``"wall"``).

    ``config`` overrides the vehicle and scene defaults like ``gym.make(config=...)``; noise is
    off unless ``seeds`` > 0 (module docstring). ``settle`` and ``average`` are seconds of simulated
    hover. The scene keeps only the
    calibrated surface's obstacle, so a second surface (the floor below a ceiling) adds nothing to
    the change. The far reference hovers ``FAR_RATIO`` R away, or as far as the arena allows for a
    large vehicle; each row records the ratio used.
    """
    if surface not in SURFACES:
        raise ValueError(f"surface must be one of {', '.join(SURFACES)}, got {surface!r}")
    ratios = [float(r) for r in distance_ratios]
    for r in ratios:
        if not np.isfinite(r) or r <= 0:
            raise ValueError(f"distance ratios d/R must be > 0, got {r}")
    if isinstance(seeds, bool) or not isinstance(seeds, int) or seeds < 0:
        raise ValueError(f"seeds must be a whole number >= 0, got {seeds!r}")
    overrides = dict(config or {}) if seeds else {**dict(config or {}), "noise_scale": 0.0}
    full = build_config(surface, overrides)
    _, obstacle, _, _ = _surface_obstacle(full, surface)
    overrides["scene"] = {**dict(overrides.get("scene") or {}), "obstacles": [dict(obstacle)]}
    env = IPEEnv(scene=surface, config=overrides, action_mode="position")
    try:
        radius = env.rotor_radius
        geometry = hover_geometry(env.config, surface, env.simulator.scene.layout.rotor_positions, radius)
        reach = geometry.max_distance / radius
        far_ratio = min(FAR_RATIO, reach)
        if ratios and far_ratio <= max(ratios):
            raise ValueError(
                f"the {env.config['vehicle']} can hover at most {reach:.2f} R from the {surface} inside "
                f"'scene.arena', not beyond the largest requested d/R = {max(ratios)}"
            )
        settle_steps = int(round(settle * env.control_frequency))
        average_steps = max(1, int(round(average * env.control_frequency)))

        def hover(ratio: float, seed: int) -> float:
            position = geometry.position(ratio * radius)
            env.reset(seed=seed, options={"position": tuple(position)})
            action = position.astype(np.float32)
            motors = []
            for k in range(settle_steps + average_steps):
                obs, _, terminated, _, info = env.step(action)
                if terminated:
                    raise ValueError(
                        f"hover at d/R = {ratio} from the {surface} ended early (collision: {info['collision']}"
                        f"{f', seed {seed}; with noise, ask for larger --ratios' if seeds else ''})"
                    )
                if k >= settle_steps:
                    motors.append(obs["motor"])
            return _metric(surface, np.mean(motors, axis=0))

        runs = range(max(1, seeds))
        far = [hover(far_ratio, seed) for seed in runs]
        rows = []
        for ratio in ratios:
            values = [hover(ratio, seed) for seed in runs]
            changes = [v - f if surface == "wall" else 100.0 * (v / f - 1.0) for v, f in zip(values, far, strict=True)]
            rows.append(CalibrationRow(surface, ratio, float(np.mean(values)), float(np.mean(changes)), far_ratio))
        return rows
    finally:
        env.close()


def format_table(rows: list[CalibrationRow]) -> str:
    """A plain-text table of calibration rows."""
    lines = [f"{'surface':<8} {'d/R':>5} {'metric':>9} {'change %':>9}"]
    for row in rows:
        lines.append(f"{row.surface:<8} {row.distance_ratio:>5.2f} {row.metric:>9.4f} {row.change_percent:>+9.2f}")
    if rows:
        lines.append(f"(change from hovering at d/R = {rows[0].reference_ratio:.2f})")
    return "\n".join(lines)
