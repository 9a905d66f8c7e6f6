"""The potential-field policies: eq. (15) fed by a distance source, one registered class per
source (``none``, ``pf-oracle``, ``pf-dnn``, ``pf-power``, ``pf-temporal``, ``pf-temporal-mean``;
:mod:`ipe_gym.avoidance.policies` says what each does). :class:`FieldPolicy` is also the base for a
user's own field policy (``examples/sensing_requirements.py``)."""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ipe_gym.avoidance.policies import (
    TEMPORAL_ESTIMATOR,
    UNRECORDED_DITHER,
    DistanceSource,
    Policy,
    PolicySetup,
    baseline_of,
    best_configuration,
    model_runs,
)
from ipe_gym.avoidance.potential_field import Distances, PotentialField

# the distance sources are imported where a policy is built: they load PyTorch, which the CLI's
# help (it lists the registered policies) should not wait for
from ipe_gym.components import ComponentConfig, NonNegative, Positive, register

if TYPE_CHECKING:  # for annotations only: this loads PyTorch
    from ipe_gym.avoidance.sources import TemporalSource
    from ipe_gym.learning.temporal import TemporalEstimator


class FieldPolicy(Policy):
    """The potential field of eq. (15) fed by a distance source (None: the attraction alone)."""

    def __init__(self, field: PotentialField, source: DistanceSource | None, max_speed: float):
        self.field, self.source, self.max_speed = field, source, max_speed
        self.last = Distances()

    def reset(self, observation: Mapping[str, np.ndarray], info: Mapping[str, Any]) -> None:
        if self.source is not None:
            self.source.reset()

    def act(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        self.last = Distances() if self.source is None else self.source.update(observation)
        return self.field.action(observation["goal_delta"], self.last, self.max_speed)


@register
class BlindPolicy(FieldPolicy):
    name = "none"
    summary = "the attraction alone, obstacle-blind"

    @classmethod
    def build(cls, setup: PolicySetup) -> BlindPolicy:
        return cls(setup.field(), None, setup.max_speed)


@register
class OraclePolicy(FieldPolicy):
    name = "pf-oracle"
    summary = "the potential field on the true distances (reference)"
    needs_oracle = True

    @classmethod
    def build(cls, setup: PolicySetup) -> OraclePolicy:
        from ipe_gym.avoidance.sources import OracleSource

        return cls(setup.field(), OracleSource(setup.d_max), setup.max_speed)


@register
class DNNPolicy(FieldPolicy):
    name = "pf-dnn"
    summary = "the potential field on the online DNN ensembles, one run per obstacle"
    needs_models = True

    @classmethod
    def build(cls, setup: PolicySetup) -> DNNPolicy:
        from ipe_gym.avoidance.sources import EstimatorSource
        from ipe_gym.learning.estimator import DistanceEstimator
        from ipe_gym.runs import read_json

        cfg = setup.avoidance_config()
        estimators = []
        for obstacle, run in model_runs(setup.models_folder(), setup.senses()).items():
            settings = read_json(run / "run.json", "run settings")  # a corrupt file is named
            checkpoint = run / f"{best_configuration(run)}.pt"
            # one estimator per run: each run has its own baseline flights and filter setting
            baseline = baseline_of(run, settings.get("baseline"))
            estimators.append(
                DistanceEstimator(
                    {obstacle: checkpoint},
                    baseline=baseline,
                    lowpass_hz=settings.get("lowpass_hz"),
                    control_hz=setup.control_hz,
                )
            )
        source = EstimatorSource(
            estimators,
            rate_hz=float(cfg["estimate_rate_hz"]),
            control_hz=setup.control_hz,
            wall_lowpass_hz=float(cfg["wall_side_lowpass_hz"]),
            wall_threshold=float(cfg["wall_side_threshold"]),
        )
        return cls(setup.field(), source, setup.max_speed)


@register
class PowerPolicy(FieldPolicy):
    name = "pf-power"
    summary = "the potential field on the power model (ground and ceiling; none is fitted for the wall)"
    needs_models = True

    @classmethod
    def build(cls, setup: PolicySetup) -> PowerPolicy:
        from ipe_gym.avoidance.sources import PowerModelSource

        fitted = tuple(o for o in setup.senses() if o != "wall")
        if not fitted:
            # the paper fits no power model for the wall: on a wall-only task pf-power senses nothing
            warnings.warn(
                f"pf-power has no wall model: on task {setup.task!r} it flies the attraction alone", stacklevel=3
            )
            return cls(setup.field(obstacles=()), None, setup.max_speed)
        source = PowerModelSource.from_runs(
            model_runs(setup.models_folder(), fitted),
            rate_hz=float(setup.avoidance_config()["estimate_rate_hz"]),
            control_hz=setup.control_hz,
        )
        return cls(setup.field(obstacles=fitted), source, setup.max_speed)


def trained_dither(estimator: TemporalEstimator) -> float:
    """The dither amplitude (m) of a temporal estimator's training flights, which pf-temporal asks for
    unless its ``dither`` is set: the slope of the command under that motion is how it learnt to tell
    a ground from a ceiling. A recipe without one flew UNRECORDED_DITHER."""
    return float(estimator.meta.get("recipe", {}).get("dither", UNRECORDED_DITHER))


class TemporalPolicy(FieldPolicy):
    """The field on the temporal estimator; ``pf-temporal`` on the bound, ``pf-temporal-mean`` on the mean."""

    needs_models = True
    use_bound: ClassVar[bool] = True

    class Config(ComponentConfig):
        # sigmas below the mean the field reacts to: with k = 2 the surface is nearer than the
        # distance used with about 2.3 % probability (one-sided, calibrated Gaussian). Chosen with
        # the averaged reference's estimator on the wall task's seeds 0-99: without the memory,
        # k = 0.5 / 1 / 2 / 3 gave 51 / 60 / 75 / 47 % success (3: phantom walls, time-outs); with
        # it, k = 1.5 / 2 / 2.5 gave 72 / 75 / 74 % (docs/temporal/report.md)
        k: NonNegative = 2.0
        # m, vertical dither amplitude; null: the estimator's training flights' (trained_dither)
        dither: NonNegative | None = None
        dither_hz: Positive = 0.5  # Hz
        # s a sensed surface is kept, moved with the estimated velocity (ipe_gym.avoidance.memory); 0: off.
        # 1, 5 and 10 s flew the wall task alike at 0.15 m/s (30, 28 and 28 % success, docs/temporal/report.md)
        memory: NonNegative = 1.0
        # with the memory, move each estimate by the estimator's lag, fitted on validation trials.
        # Off: with the averaged reference the wall is sensed from 4-5 R, and the shift (0.55 s of
        # the vehicle's own motion) overshoots while the field bounces it off the wall
        # (wall seeds 0-99, k = 1: 42 % with it, 56 % without)
        compensate_lag: bool = False
        # m/s, this policy's cap on the attraction (null: attraction.max_speed, 0.15, as the other
        # field policies). The estimator misses a wall more often the faster it is approached;
        # 0.10 was chosen on the wall task's seeds 0-99 and validated on every task's held-out
        # seeds (docs/temporal/report.md, "A cautious speed")
        max_speed: Positive | None = 0.10

    def __init__(
        self,
        field: PotentialField,
        source: TemporalSource,
        max_speed: float,
        settings: TemporalPolicy.Config,
        control_hz: float,
        dither: float = UNRECORDED_DITHER,
    ):
        super().__init__(field, source, max_speed)
        self.settings, self.dt = settings, 1.0 / control_hz
        self.dither = dither  # m, settings.dither resolved (build)
        self.sensing_channels = tuple(source.online.keys)
        self.step = 0

    @classmethod
    def build(cls, setup: PolicySetup) -> TemporalPolicy:
        from ipe_gym.avoidance.sources import TemporalSource
        from ipe_gym.learning.temporal import TemporalEstimator

        settings = setup.settings(cls)
        assert isinstance(settings, TemporalPolicy.Config)  # the class's own Config, validated
        path = setup.models_folder() / TEMPORAL_ESTIMATOR
        if not path.is_file():
            raise FileNotFoundError(
                f"{setup.models} holds no temporal estimator ({TEMPORAL_ESTIMATOR}): train one with 'ipe-gym models'"
            )
        estimator = TemporalEstimator.load(path)
        source = TemporalSource(
            estimator,
            k=settings.k if cls.use_bound else 0.0,
            rate_hz=float(setup.avoidance_config()["estimate_rate_hz"]),
            control_hz=setup.control_hz,
            memory=settings.memory,
            compensate_lag=settings.compensate_lag,
        )
        dither = trained_dither(estimator) if settings.dither is None else settings.dither
        field = setup.field(max_speed=settings.max_speed)
        return cls(field, source, setup.max_speed, settings, setup.control_hz, dither)

    def reset(self, observation: Mapping[str, np.ndarray], info: Mapping[str, Any]) -> None:
        super().reset(observation, info)
        self.step = 0

    def act(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        action = super().act(observation)
        w = 2 * np.pi * self.settings.dither_hz
        action[2] += self.dither * w * np.cos(w * self.step * self.dt) / self.max_speed
        self.step += 1
        return np.clip(action, -1.0, 1.0).astype(np.float32)


@register
class TemporalBoundPolicy(TemporalPolicy):
    name = "pf-temporal"
    summary = "the potential field on the temporal estimator's lower confidence bound and wall side"


@register
class TemporalMeanPolicy(TemporalPolicy):
    name = "pf-temporal-mean"
    summary = "the same field on the temporal estimator's mean (ablation of the bound)"
    use_bound = False
