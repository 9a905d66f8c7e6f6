"""Where the potential field's distances come from; every source has ``reset()`` and
``update(observation) -> Distances``, called once per env step.

- :class:`OracleSource`: the true distances and wall direction (an ``oracle=True`` env), reference only.
- :class:`EstimatorSource`: the online DNN ensembles (:class:`ipe_gym.learning.estimator.DistanceEstimator`).
- :class:`PowerModelSource`: Gao et al.'s power model inverted on the mean motor command (ground
  and ceiling; the paper fits none for the wall).

The estimating sources refresh their output at ``estimate_rate_hz`` (12.5 Hz, as the paper's
avoidance ran) and hold it in between; their filters still see every 20 Hz sample.

Wall side. The wall DNN gives a distance, not a direction. In our in-wall model the rotors nearest
the wall need the most command (the wall tilts the thrust toward itself and the attitude loop
answers with the near side), so of the four side-pair means of eq. (5) the pair facing the wall is
the highest: the larger of ``|tau_14 - tau_23|`` (front minus back, body x) and ``|tau_34 - tau_12|``
(left minus right, body y) picks the axis, its sign the side, after eq. (13)'s low-pass. The EKF
yaw turns that body direction into the world frame. A difference at or below
``wall_side_threshold`` gives no direction, hence no wall push: the wall DNNs, trained on 2R-8R,
never answer "no wall", and this gate keeps their far-field answers from pushing the vehicle about.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ipe_gym.avoidance.memory import SurfaceMemory
from ipe_gym.avoidance.potential_field import Distances
from ipe_gym.features.filters import IIRLowPass
from ipe_gym.flight.rotations import heading_to_world
from ipe_gym.learning.power_model import PowerModel
from ipe_gym.physics.surfaces import SURFACES

if TYPE_CHECKING:  # annotations only: these load PyTorch
    from ipe_gym.learning.estimator import DistanceEstimator
    from ipe_gym.learning.temporal import TemporalEstimator
    from ipe_gym.learning.temporal_estimate import TemporalEstimate


class RefreshSchedule:
    """True on the steps at which a ``rate_hz`` output refreshes, given ``control_hz`` steps."""

    def __init__(self, rate_hz: float, control_hz: float):
        self.period, self.dt = 1.0 / rate_hz, 1.0 / control_hz

    def reset(self) -> None:
        self.time, self.next = 0.0, 0.0

    def __call__(self) -> bool:
        due = self.time >= self.next - 1e-9
        if due:
            self.next += self.period
        self.time += self.dt
        return due


class OracleSource:
    """True distances from an ``oracle=True`` env; a distance at the env's cap counts as none."""

    needs_oracle = True

    def __init__(self, d_max: float):
        self.d_max = d_max

    def reset(self) -> None:
        pass

    def update(self, observation: Mapping[str, np.ndarray]) -> Distances:
        if "true_distance" not in observation:
            raise ValueError("the oracle source needs an env made with oracle=True")
        d = np.where(observation["true_distance"] >= self.d_max - 1e-6, np.inf, observation["true_distance"])
        return Distances(float(d[0]), float(d[1]), float(d[2]), np.asarray(observation["wall_direction"], dtype=float))


class WallSide:
    """The world-frame direction toward the wall from the side-pair commands (see module docstring)."""

    def __init__(self, lowpass_hz: float, control_hz: float, threshold: float = 0.0):
        self.filter = IIRLowPass.at_cutoff(lowpass_hz, control_hz)
        self.threshold = threshold
        self.reset()

    def reset(self) -> None:
        self.filter.reset()

    def update(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        right, left, front, back = np.asarray(observation["motor_pairs"], dtype=float)
        filtered = self.filter(np.array([front - back, left - right]))
        axis = int(np.argmax(np.abs(filtered)))
        if abs(filtered[axis]) <= self.threshold:
            return np.zeros(3)  # no side stands out of the noise: no direction, so no wall push
        body = np.zeros(2)
        body[axis] = np.sign(filtered[axis])
        yaw = float(observation["attitude"][2])
        return np.array([*heading_to_world(body[0], body[1], yaw), 0.0])


class EstimatorSource:
    """DNN estimates (median of each ensemble's members) held at ``rate_hz``.

    Args:
        estimators: :class:`ipe_gym.learning.estimator.DistanceEstimator` objects (or one), each with
            ensembles for some obstacles.
        rate_hz, control_hz: refresh rate of the output and the env's step rate.
        wall_lowpass_hz: cutoff of the side-pair filter that gives the wall's side.
    """

    needs_oracle = False

    def __init__(
        self,
        estimators: DistanceEstimator | Sequence[DistanceEstimator],
        rate_hz: float = 12.5,
        control_hz: float = 20.0,
        wall_lowpass_hz: float = 2.0,
        wall_threshold: float = 0.0,
    ):
        self.estimators = list(estimators) if isinstance(estimators, Sequence) else [estimators]
        self.schedule = RefreshSchedule(rate_hz, control_hz)
        self.wall_side = WallSide(wall_lowpass_hz, control_hz, wall_threshold)
        self.reset()

    def reset(self) -> None:
        for estimator in self.estimators:
            estimator.reset()
        self.schedule.reset()
        self.wall_side.reset()
        self.held = Distances()

    def update(self, observation: Mapping[str, np.ndarray]) -> Distances:
        estimates: dict[str, tuple[float, float]] = {}
        for estimator in self.estimators:  # every step: the causal filters need each sample
            estimates.update(estimator.update(observation))
        direction = self.wall_side.update(observation)
        if self.schedule():
            d = {name: value for name, (value, _) in estimates.items()}
            self.held = Distances(d.get("ground", np.inf), d.get("ceiling", np.inf), d.get("wall", np.inf), direction)
        return self.held


class PowerModelSource:
    """Distances from power models (obstacle -> :class:`~ipe_gym.learning.power_model.PowerModel`) on
    the low-passed mean command.

    An estimate at the top of a model's fitted range counts as none (the inverse clips there)."""

    needs_oracle = False

    def __init__(
        self, models: Mapping[str, PowerModel], rate_hz: float = 12.5, control_hz: float = 20.0, lowpass_hz: float = 2.0
    ):
        self.models = dict(models)
        self.filter = IIRLowPass.at_cutoff(lowpass_hz, control_hz)
        self.schedule = RefreshSchedule(rate_hz, control_hz)
        self.reset()

    @classmethod
    def from_runs(cls, runs: Mapping[str, str | Path], **kwargs: Any) -> PowerModelSource:
        """Power models of training runs (``<run>/power_model.json``), obstacle -> run folder."""
        models = {}
        for obstacle, run in runs.items():
            from ipe_gym.runs import read_json

            summary = read_json(Path(run) / "power_model.json", "power model")  # a corrupt file is named
            if summary.get("fitted"):
                models[obstacle] = PowerModel.from_summary(summary)
        if not models:
            raise ValueError("none of the runs has a fitted power model (the wall has none)")
        return cls(models, **kwargs)

    def reset(self) -> None:
        self.schedule.reset()
        self.filter.reset()
        self.held = Distances()

    def update(self, observation: Mapping[str, np.ndarray]) -> Distances:
        filtered = self.filter(float(np.mean(observation["motor"])))
        if self.schedule():
            d = {}
            for obstacle, model in self.models.items():
                estimate = float(model.distance(np.array([filtered]))[0])
                d[obstacle] = np.inf if estimate >= model.d_max - 1e-9 else estimate
            self.held = Distances(d.get("ground", np.inf), d.get("ceiling", np.inf), np.inf)
        return self.held


class TemporalSource:
    """The temporal estimator (:class:`ipe_gym.learning.temporal.TemporalEstimator`) in the loop.

    Its window takes every 20 Hz observation; the network is evaluated at ``rate_hz`` and held in
    between. The field gets, per surface, the lower confidence bound: k sigmas below the mean in
    log distance, d_cap exp(mu - k sigma) (``k`` = 0: the median); a bound at or beyond the
    estimator's cap means nothing is sensed. The wall's side
    comes from the estimator (heading frame), turned into the world frame with the EKF's yaw.
    With ``memory`` > 0 s, each sensed surface is kept that long and moved with the estimated
    velocity, and (``compensate_lag``) each estimate is moved by the estimator's fitted lag
    (:class:`ipe_gym.avoidance.memory.SurfaceMemory`); the env must observe ``velocity``.
    """

    needs_oracle = False

    def __init__(
        self,
        estimator: TemporalEstimator,
        k: float = 1.0,
        rate_hz: float = 12.5,
        control_hz: float = 20.0,
        memory: float = 0.0,
        compensate_lag: bool = True,
    ):
        from ipe_gym.learning.temporal_online import OnlineTemporal

        if not (np.isfinite(k) and k >= 0):
            raise ValueError(f"k must be a finite number >= 0, got {k!r}")
        self.online, self.k = OnlineTemporal(estimator), float(k)
        self.schedule = RefreshSchedule(rate_hz, control_hz)
        fitted = estimator.lag if compensate_lag and estimator.lag is not None else np.zeros(3)
        lag = dict(zip(SURFACES, fitted.tolist(), strict=True))
        self.memory = SurfaceMemory(memory, 1.0 / control_hz, lag)
        self.reset()

    def reset(self) -> None:
        self.online.reset()
        self.schedule.reset()
        self.memory.reset()
        self.held = Distances()
        self.last: TemporalEstimate | None = None  # the last estimate (for logging and tests)

    def update(self, observation: Mapping[str, np.ndarray]) -> Distances:
        self.online.push(observation)
        fresh = self.schedule()
        if fresh:
            estimate = self.last = self.online.estimate()
            cap = self.online.estimator.d_cap
            bound = estimate.bound(-self.k)[0]
            d = np.where(bound >= cap - 1e-9, np.inf, bound)
            forward, left = estimate.wall_side[0]
            yaw = float(observation["attitude"][2])
            direction = np.array([*heading_to_world(forward, left, yaw), 0.0])
            self.held = Distances(float(d[0]), float(d[1]), float(d[2]), direction)
        if self.memory.hold == 0:
            return self.held
        if "velocity" not in observation:
            raise ValueError("the temporal source's memory needs the 'velocity' channel, which a goal task observes")
        return self.memory.update(self.held, observation["velocity"], fresh)
