"""Setpoint paths for data-collection flights, in terms of the distance to one surface.

A trajectory maps (surface geometry, trial generator, number of control steps, dt) to the centre of
mass setpoints (steps + 1, 3) in metres; the flight starts at the first. Distances are given as
d/R, the rotor-to-surface distance over the rotor radius, as in the paper:

- ``sinusoid``: toward and away from the surface between ``near`` and ``far`` (the paper's training
  flights; the simulation study flies d_c/R in [1.2, 6.3] over 5 minutes), with no dither unless
  ``dither`` (m, at ``dither_hz``) is given: the temporal estimator's test flights fly one.
- ``hover``: hold each distance of ``ratios`` for ``dwell`` seconds, moving between them slowly.
- ``waypoints``: random distances in [near, far] with small random lateral offsets, flown at
  ``speed``.
- ``manoeuvre``: the temporal estimator's flights: random waypoints at distances in [near, far]
  with lateral offsets up to ``lateral`` m, each flown at a speed drawn up to ``speed`` (m/s; the
  goal tasks fly up to 0.25, and the dither's own 0.03-0.047 at 1-1.5 cm must fit under the env's cap), a pause of up
  to ``pause`` s at each, and a vertical dither of
  ``dither`` m at ``dither_hz`` on top (the motion that tells a ground from a ceiling). The flight
  starts at ``start`` (d/R; default a random distance in [near, far]): the temporal estimator's
  flights start far, so that their first second, the side shift's reference, is in free air.
- ``approach``: straight legs from ``far`` (d/R) in to a distance drawn in ``near`` and back out,
  each at a speed drawn in ``speed`` (m/s) and an angle to the surface drawn in ``angle`` (degrees;
  90: head-on), level, kept within ``lateral`` m of the start across the normal; at the inner end
  a slide along the surface of up to ``slide`` s at the leg's speed, a hold of up to ``hold`` s at
  each end, and the dither on top: the steady oblique approach, and the slide along the surface,
  that an avoidance episode flies (a manoeuvre's random waypoints rarely fly steadily near a surface).
- ``free``: obstacle-free flight for the baseline: hover, then slow random moves (<= 0.0175 m/s, the
  paper's baseline speed) around the start, far from every surface.
- ``route``: the scene's ``route``, a list of segments ``{zone: k, to: [x, y, z], speed: v}`` flown
  one after another from the start, each sample labelled with its segment's zone (the
  generalization flights of section VI-D and the zones of Fig. 7; see ``assets/scenes/*_multi.yaml``).

Every trajectory returns (setpoints (steps + 1, 3), zones (steps + 1,) int); zone 0 is unlabelled.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ipe_gym.obstacles import parse_obstacles
from ipe_gym.physics.surfaces import SURFACES


@dataclass(frozen=True)
class Surface:
    """Where the surface is: the centre-of-mass coordinate ``axis`` at which the rotors are at d/R.

    position(d/R) = surface + direction * (d/R * R) - rotor_offset along ``axis``; ``home`` is the
    start position (the other two coordinates are kept from it).
    """

    name: str
    axis: int
    surface: float
    direction: float
    rotor_offset: float
    radius: float
    home: np.ndarray
    route: tuple = ()

    def position(self, ratio: float | np.ndarray) -> np.ndarray:
        ratio = np.asarray(ratio, dtype=float)
        points = np.tile(self.home, ratio.shape + (1,)).astype(float)
        points[..., self.axis] = self.surface + self.direction * (ratio * self.radius + self.rotor_offset)
        return points

    @classmethod
    def from_config(cls, config: Mapping[str, Any], surface: str, radius: float, hubs: np.ndarray) -> Surface:
        """The first obstacle of the config's scene that presents ``surface`` (ground, ceiling,
        wall; :attr:`ipe_gym.obstacles.base.Obstacle.surface`), flown at along its face's normal."""
        home = np.asarray(config["scene"]["start"]["position"], dtype=float)
        route = tuple(config["scene"].get("route") or ())
        if surface not in SURFACES:
            raise ValueError(f"surface must be one of {', '.join(SURFACES)}, got {surface!r}")
        for index, (obstacle, params) in enumerate(parse_obstacles(config["scene"]["obstacles"])):
            if obstacle.surface != surface:
                continue
            face = obstacle.face(params)
            axis = None if face is None else face.axis
            if face is None or axis is None:
                raise ValueError(
                    f"{surface} trajectories need a flat face across a coordinate axis, and "
                    f"'scene.obstacles[{index}]' (a {obstacle.name}) has none (a wall needs yaw 0)"
                )
            direction = float(face.normal[axis])
            # the hub nearest the surface: the rotor plane for ground and ceiling, the hubs'
            # farthest reach along the axis for a wall
            reach = float(hubs[:, 2].mean()) if axis == 2 else float(np.abs(hubs[:, axis]).max())
            return cls(surface, axis, float(face.point[axis]), direction, -direction * reach, radius, home, route)
        raise ValueError(f"the scene has no {surface} obstacle")


Trajectory = Callable[[Surface, np.random.Generator, int, float], tuple[np.ndarray, np.ndarray]]


def _unlabelled(path: Callable[[Surface, np.random.Generator, int, float], np.ndarray]) -> Trajectory:
    def labelled(surface: Surface, rng: np.random.Generator, steps: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
        points = path(surface, rng, steps, dt)
        return points, np.zeros(len(points), dtype=np.int16)

    return labelled


def _dithered(flown: np.ndarray, rng: np.random.Generator, dt: float, dither: float, dither_hz: float) -> np.ndarray:
    """``flown`` (steps + 1, 3) with a vertical dither of ``dither`` m at ``dither_hz`` added in place;
    its phase differs per trial (one draw of ``rng``), so no window sees it at one phase only."""
    t = np.arange(len(flown)) * dt + rng.uniform(0.0, 1.0 / dither_hz)
    flown[:, 2] += dither * np.sin(2 * np.pi * dither_hz * t)
    return flown


def sinusoid(
    near: float = 1.3, far: float = 6.3, period: float = 60.0, dither: float = 0.0, dither_hz: float = 0.5
) -> Trajectory:
    @_unlabelled
    def path(surface: Surface, rng: np.random.Generator, steps: int, dt: float) -> np.ndarray:
        t = np.arange(steps + 1) * dt
        mid, amp = (near + far) / 2, (far - near) / 2
        flown = surface.position(mid + amp * np.sin(2 * np.pi * t / period))
        # the paper's flights have none; a dither is the vertical motion the temporal estimator asks for
        return _dithered(flown, rng, dt, dither, dither_hz) if dither else flown

    return path


def _move(points: list[np.ndarray], target: np.ndarray, speed: float, dt: float) -> None:
    start = points[-1]
    n = max(1, int(np.ceil(np.linalg.norm(target - start) / (speed * dt))))
    points.extend(start + (target - start) * (k / n) for k in range(1, n + 1))


def hover(
    ratios: tuple[float, ...] = (1.2, 1.5, 2.0, 3.0, 4.0, 6.0, 8.0), dwell: float = 10.0, speed: float = 0.05
) -> Trajectory:
    @_unlabelled
    def path(surface: Surface, rng: np.random.Generator, steps: int, dt: float) -> np.ndarray:
        points = [surface.position(ratios[0])]
        k = 0
        while len(points) <= steps:
            target = surface.position(ratios[k % len(ratios)])
            _move(points, target, speed, dt)
            points.extend([target] * int(round(dwell / dt)))
            k += 1
        return np.array(points[: steps + 1])

    return path


def waypoints(near: float = 1.3, far: float = 8.0, lateral: float = 0.1, speed: float = 0.05) -> Trajectory:
    @_unlabelled
    def path(surface: Surface, rng: np.random.Generator, steps: int, dt: float) -> np.ndarray:
        points = [surface.position(rng.uniform(near, far))]
        while len(points) <= steps:
            target = surface.position(rng.uniform(near, far))
            offsets = [a for a in range(3) if a != surface.axis]
            target[offsets] += rng.uniform(-lateral, lateral, 2)
            _move(points, target, speed, dt)
        return np.array(points[: steps + 1])

    return path


def manoeuvre(
    near: float = 1.3,
    far: float = 10.0,
    lateral: float = 0.3,
    speed: float = 0.2,
    pause: float = 2.0,
    dither: float = 0.01,
    dither_hz: float = 0.5,
    start: float | None = None,
) -> Trajectory:
    @_unlabelled
    def path(surface: Surface, rng: np.random.Generator, steps: int, dt: float) -> np.ndarray:
        offsets = [a for a in range(3) if a != surface.axis]
        first = rng.uniform(near, far)  # drawn either way, so start leaves the waypoints as they were
        points = [surface.position(first if start is None else start)]
        while len(points) <= steps:
            target = surface.position(rng.uniform(near, far))
            target[offsets] += rng.uniform(-lateral, lateral, 2)
            _move(points, target, rng.uniform(0.2, 1.0) * speed, dt)
            points.extend([target] * int(round(rng.uniform(0.0, pause) / dt)))
        return _dithered(np.array(points[: steps + 1]), rng, dt, dither, dither_hz)

    return path


def approach(
    near: tuple[float, float] = (1.5, 3.0),
    far: float = 12.0,
    speed: tuple[float, float] = (0.08, 0.2),
    angle: tuple[float, float] = (20.0, 90.0),
    hold: float = 2.0,
    slide: float = 6.0,
    lateral: float = 0.7,
    dither: float = 0.01,
    dither_hz: float = 0.5,
) -> Trajectory:
    if not (0 < near[0] <= near[1] < far and 0 < speed[0] <= speed[1] and 0 < angle[0] <= angle[1] <= 90):
        raise ValueError(
            "the approach needs 0 < near[0] <= near[1] < far, 0 < speed[0] <= speed[1] and 0 < angle[0] <= "
            f"angle[1] <= 90 degrees, got near {near}, far {far}, speed {speed}, angle {angle}"
        )
    if not (hold >= 0 and slide >= 0 and lateral > 0):
        raise ValueError(f"the approach needs hold >= 0, slide >= 0 and lateral > 0, got {hold}, {slide}, {lateral}")

    @_unlabelled
    def path(surface: Surface, rng: np.random.Generator, steps: int, dt: float) -> np.ndarray:
        # the horizontal axes across the surface's normal: the tasks fly level
        across = [a for a in range(3) if a != surface.axis and a != 2]
        home = surface.home.astype(float)
        points = [surface.position(far)]
        inward = True
        while len(points) <= steps:
            start = points[-1]
            depth = rng.uniform(*near) if inward else far
            target = start.copy()
            target[surface.axis] = surface.position(depth)[surface.axis]
            travel = abs(target[surface.axis] - start[surface.axis]) / math.tan(math.radians(rng.uniform(*angle)))
            heading = rng.uniform(0, 2 * np.pi)  # one across axis (a wall): only its sign counts
            unit = (
                np.array([math.cos(heading), math.sin(heading)]) if len(across) == 2 else np.sign([math.cos(heading)])
            )
            step = travel * unit
            for k, a in enumerate(across):  # turn back where the next leg would leave the box around home
                if abs(start[a] + step[k] - home[a]) > lateral:
                    step[k] = -step[k]
                target[a] = float(np.clip(start[a] + step[k], home[a] - lateral, home[a] + lateral))
            leg_speed = rng.uniform(*speed)
            _move(points, target, leg_speed, dt)
            if inward:  # slide along the surface at the leg's speed, as a field does once it pushes back
                along = target.copy()
                length = rng.uniform(0.0, slide) * leg_speed
                for k, a in enumerate(across):
                    share = unit[k] if len(across) == 2 else unit[0]
                    along[a] = float(np.clip(target[a] + share * length, home[a] - lateral, home[a] + lateral))
                _move(points, along, leg_speed, dt)
            points.extend([points[-1]] * int(round(rng.uniform(0.0, hold) / dt)))
            inward = not inward
        return _dithered(np.array(points[: steps + 1]), rng, dt, dither, dither_hz)

    return path


def free(speed: float = 0.0175, radius: float = 0.1, hold: float = 0.5) -> Trajectory:
    """Obstacle-free baseline flight around the scene's start: ``hold`` of the time hovering."""

    @_unlabelled
    def path(surface: Surface, rng: np.random.Generator, steps: int, dt: float) -> np.ndarray:
        home = surface.home.astype(float)
        points = [home]
        hover_steps = int(round(hold * steps))
        points.extend([home] * hover_steps)
        while len(points) <= steps:
            _move(points, home + rng.uniform(-radius, radius, 3), speed, dt)
        return np.array(points[: steps + 1])

    return path


def route(speed: float = 0.05) -> Trajectory:
    """The scene's labelled route; a segment without ``speed`` flies at ``speed``. After the last
    segment the vehicle holds its position (zone of the last segment)."""

    def path(surface: Surface, rng: np.random.Generator, steps: int, dt: float) -> tuple[np.ndarray, np.ndarray]:
        if not surface.route:
            raise ValueError("the scene has no 'route' (a list of {zone, to, speed} segments)")
        points, zones = [surface.home.astype(float)], [0]
        for k, segment in enumerate(surface.route):
            unknown = set(segment) - {"zone", "to", "speed"}
            if unknown or "to" not in segment or "zone" not in segment:
                raise ValueError(
                    f"config key 'scene.route[{k}]' needs zone and to (and optionally speed), got {sorted(segment)}"
                )
            target = np.asarray(segment["to"], dtype=float)
            if target.shape != (3,) or not np.all(np.isfinite(target)):
                raise ValueError(f"config key 'scene.route[{k}].to' must be 3 finite numbers")
            before = len(points)
            _move(points, target, float(segment.get("speed", speed)), dt)
            zones.extend([int(segment["zone"])] * (len(points) - before))
        while len(points) <= steps:
            points.append(points[-1])
            zones.append(zones[-1])
        return np.array(points[: steps + 1]), np.array(zones[: steps + 1], dtype=np.int16)

    return path


TRAJECTORIES: dict[str, Callable[..., Trajectory]] = {
    "sinusoid": sinusoid,
    "hover": hover,
    "waypoints": waypoints,
    "manoeuvre": manoeuvre,
    "approach": approach,
    "free": free,
    "route": route,
}


# the parameters the trajectories share that must be > 0, and their units
_POSITIVE = {
    "near": "d/R",
    "far": "d/R",
    "ratios": "d/R",
    "start": "d/R",
    "speed": "m/s",
    "period": "s",
    "dither_hz": "Hz",
}
# ... and that must be >= 0
_NON_NEGATIVE = {"dither": "m"}


def trajectory_arguments(name: str, params: Mapping[str, Any]) -> dict[str, Any]:
    """Trajectory ``name``'s parameters, its defaults filled in for those not given; ValueError for
    an unknown name or parameter."""
    if name not in TRAJECTORIES:
        raise ValueError(f"unknown trajectory {name!r}; known: {', '.join(TRAJECTORIES)}")
    try:
        bound = inspect.signature(TRAJECTORIES[name]).bind(**params)
    except TypeError as exc:
        raise ValueError(f"bad parameters for trajectory {name!r}: {exc}") from exc
    bound.apply_defaults()
    return dict(bound.arguments)


def _check_ranges(name: str, arguments: Mapping[str, Any]) -> None:
    """The ranges the trajectories' parameters share: numbers finite, the distances, speeds, periods
    and frequencies of :data:`_POSITIVE` > 0 and the dither of :data:`_NON_NEGATIVE` >= 0, each of them a
    number, near at most far (a trajectory checks its own others)."""
    for key, value in arguments.items():
        values = value if isinstance(value, (list, tuple)) else [value]
        unit = _POSITIVE.get(key) or _NON_NEGATIVE.get(key)
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
            if unit is not None and value is not None:  # None: a default such as the manoeuvre's start
                raise ValueError(f"trajectory {name!r}: {key} must be a number ({unit}), got {value!r}")
            continue
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"trajectory {name!r}: {key} must be finite, got {value!r}")
        if key in _POSITIVE and not all(v > 0 for v in values):
            raise ValueError(f"trajectory {name!r}: {key} must be > 0 ({unit}), got {value!r}")
        if key in _NON_NEGATIVE and not all(v >= 0 for v in values):
            raise ValueError(f"trajectory {name!r}: {key} must be >= 0 ({unit}), got {value!r}")
    near, far = arguments.get("near"), arguments.get("far")
    if isinstance(near, (int, float)) and isinstance(far, (int, float)) and near > far:
        raise ValueError(f"trajectory {name!r}: near must not exceed far, got {near} and {far}")


def make_trajectory(name: str, **params: Any) -> Trajectory:
    _check_ranges(name, trajectory_arguments(name, params))
    try:
        return TRAJECTORIES[name](**params)
    except TypeError as exc:  # a parameter of the wrong kind, e.g. a number where a pair is expected
        raise ValueError(f"bad parameters for trajectory {name!r}: {exc}") from exc


def far_ratio(name: str, params: Mapping[str, Any]) -> float | None:
    """The far end (d/R) of a trajectory's distances to its surface, its defaults filled in for the
    parameters not given: ``far`` of sinusoid and waypoints, the largest of hover's ``ratios``;
    None for free and route, which set no distance range."""
    arguments = trajectory_arguments(name, params)
    if "far" in arguments:
        return float(arguments["far"])
    if "ratios" in arguments:
        return float(max(arguments["ratios"]))
    return None
