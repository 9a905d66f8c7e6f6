"""A short memory of the sensed surfaces, carried with the vehicle's own motion.

An estimator that feels a surface only within a few rotor radii gives eq. (15) a distance that
jumps from "nothing" to a near value. The field then pushes hard, the vehicle leaves the sensed
range, the push stops and the attraction brings it back: a bounce that grows until a rotor
touches (``examples/sensing_requirements.py`` measures it with the true distances cut at a
range). Between two estimates, and after the estimator has lost the surface, the vehicle still
knows how it moved: its flight stack estimates its velocity. So each sensed surface is kept as a
plane (the distance and the unit vector toward it, world frame), moved by the estimated velocity
every step: d <- d - v . n dt. A new finite estimate replaces the plane; an answer of "nothing"
leaves it. The plane is dropped ``hold`` seconds after the last finite estimate.

An estimate that describes the distance ``lag`` seconds ago (a delayed sensor, an estimator that
smooths over its window) is moved the same way on arrival: the vehicle's estimated displacement
over the last ``lag`` seconds along the plane's normal is taken off, as a Smith predictor would.

The plane is flat and fixed, which is the obstacle near the vehicle to first order: a wall, a
floor, a ceiling. It is wrong on a ramp's slope by the slope's rise along the path, which the
next estimate corrects.
"""

from __future__ import annotations

import collections
from collections.abc import Mapping

import numpy as np

from ipe_gym.avoidance.potential_field import Distances
from ipe_gym.physics.surfaces import SURFACES

# unit vectors from the vehicle toward the horizontal surfaces (world frame)
TOWARD = {"ground": np.array([0.0, 0.0, -1.0]), "ceiling": np.array([0.0, 0.0, 1.0])}


class SurfaceMemory:
    """Each surface's last sensed plane, dead-reckoned with the estimated velocity for ``hold`` s;
    estimates arrive ``lag`` s late (one number, or one per surface; rounded to control steps of
    ``dt`` s).

    ``hold`` = 0 turns the memory off: :meth:`update` then returns the estimate as given."""

    def __init__(self, hold: float, dt: float, lag: float | Mapping[str, float] = 0.0):
        if not (np.isfinite(hold) and hold >= 0):
            raise ValueError(f"hold must be a finite number of seconds >= 0, got {hold!r}")
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a positive number of seconds, got {dt!r}")
        lags = dict(lag) if isinstance(lag, Mapping) else dict.fromkeys(SURFACES, lag)
        if sorted(lags) != sorted(SURFACES) or not all(np.isfinite(v) and v >= 0 for v in lags.values()):
            raise ValueError(f"lag must be seconds >= 0, one number or one per surface of {SURFACES}, got {lag!r}")
        self.hold, self.dt = float(hold), float(dt)
        self.lag_steps = {surface: int(round(float(lags[surface]) / dt)) for surface in SURFACES}
        self.recent: collections.deque[np.ndarray] = collections.deque(maxlen=max(self.lag_steps.values()))
        self.reset()

    def reset(self) -> None:
        self.distance = dict.fromkeys(SURFACES, np.inf)  # m
        # control steps since the last finite estimate arrived (whole steps: a sum of dt would round)
        self.age = dict.fromkeys(SURFACES, np.inf)
        self.toward = {surface: TOWARD.get(surface, np.zeros(3)).copy() for surface in SURFACES}
        self.recent.clear()  # the last lag / dt steps' displacements (m, world)

    def update(self, estimate: Distances, velocity: np.ndarray, fresh: bool) -> Distances:
        """One control step: move the planes by ``velocity`` (world, m/s) over dt, then take
        ``estimate`` where ``fresh`` (a new estimate this step) and finite."""
        if self.hold == 0:
            return estimate
        v = np.asarray(velocity, dtype=float)
        if self.recent.maxlen:
            self.recent.append(v * self.dt)
        for surface in SURFACES:
            self.age[surface] += 1
            self.distance[surface] -= float(v @ self.toward[surface]) * self.dt
            sensed = float(getattr(estimate, surface))
            if fresh and np.isfinite(sensed):
                if surface == "wall":
                    direction = np.asarray(estimate.wall_direction, dtype=float)
                    norm = float(np.linalg.norm(direction))
                    if norm > 0:  # no direction: keep the last known one
                        self.toward["wall"] = direction / norm
                n = self.lag_steps[surface]  # the displacement since the time the estimate describes
                # the last n steps, or all since the reset while fewer
                moved = sum(list(self.recent)[-n:], np.zeros(3)) if n else np.zeros(3)
                self.distance[surface] = sensed - float(moved @ self.toward[surface])
                self.age[surface] = 0  # the hold counts from the estimate's arrival
            if self.age[surface] * self.dt > self.hold + 1e-9:
                self.distance[surface] = np.inf
        d = {surface: max(self.distance[surface], 0.0) for surface in SURFACES}
        wall_direction = self.toward["wall"] if np.isfinite(d["wall"]) else np.zeros(3)
        return Distances(d["ground"], d["ceiling"], d["wall"], wall_direction.copy())
