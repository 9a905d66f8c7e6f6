"""Avoidance policies: components of kind ``policy`` in :data:`ipe_gym.components.REGISTRY`.

The benchmark, ``ipe-gym benchmark --policies`` (its choices, help and errors) and
:func:`make_policy` read the registry, so a policy is one :class:`Policy` subclass plus one
``register`` call, also from user code (``ipe-gym --plugin FILE``; ``examples/extend_policy.py``).
Every policy acts in velocity mode. The built-in ones:

- ``none``: the attraction alone, obstacle-blind (the paper's "obstacles removed" runs fly the
  same law; here it shows what happens when the obstacle is there).
- ``pf-oracle``: the potential field on the true distances (reference).
- ``pf-dnn``: the potential field on the online DNN ensembles.
- ``pf-temporal``: the potential field on the temporal estimator's lower confidence bound
  (mean - k sigma, ``policies.pf-temporal.k``) and its wall side, with a small vertical dither
  (``dither`` m at ``dither_hz``) that lets it tell a ground from a ceiling, and a short memory of
  each sensed surface moved with the vehicle's estimated velocity, which also takes the
  estimator's fitted lag off each estimate (``memory`` s, ``compensate_lag``;
  :mod:`ipe_gym.avoidance.memory`); ``pf-temporal-mean``: the same on the mean (the ablation).
  Both read ``<models>/temporal/estimator.pt``.
- ``pf-power``: the potential field on the power model (ground and ceiling only: on a wall-only
  task it senses nothing and flies the attraction alone, with a warning).
- ``ppo`` / ``sac``: a trained stable-baselines3 agent; ``ppo=PATH`` names its folder, plain ``ppo``
  looks in ``<agents>/ppo_<task>``. Only its ``agent.json`` and ``agent.pt`` are read, so loading
  runs no code from the files (:class:`ipe_gym.avoidance.agents.AgentPolicy`); an agent trained on
  another task's env is flown with a warning.

Trained estimators come as a models folder with one training run per obstacle, ``<models>/ground``,
``<models>/ceiling``, ``<models>/wall`` (each an ``ipe-gym train`` output, or an ``ipe-gym
reproduce`` output holding ``run/``). Each run's best configuration by median accuracy is used.

A policy's own settings, if it has any, are its ``Config`` (a pydantic model, unknown keys
forbidden), read from the ``policies.<name>`` section of the avoidance config (``--config``).
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Protocol

import numpy as np

from ipe_gym.avoidance.potential_field import Distances, PotentialField, load_avoidance_config

# the distance sources are imported where a policy is built: they load PyTorch, which the CLI's
# help (it lists the registered policies) should not wait for
from ipe_gym.components import REGISTRY, Component, ComponentConfig, NonNegative, Positive, register, validate_config

if TYPE_CHECKING:  # for annotations only: these load PyTorch
    from ipe_gym.avoidance.agents import AgentPolicy
    from ipe_gym.avoidance.sources import TemporalSource


def find_run(path: str | Path) -> Path:
    """The training-run folder at ``path`` (or at ``path/run``, as ``ipe-gym reproduce`` writes it)."""
    path = Path(path)
    for candidate in (path, path / "run"):
        if (candidate / "run.json").is_file():
            return candidate
    raise FileNotFoundError(f"{path} holds no training run (run.json): train one with 'ipe-gym train'")


def model_runs(models: str | Path, obstacles: tuple[str, ...]) -> dict[str, Path]:
    """obstacle -> training run under the models folder; FileNotFoundError names what is missing."""
    models = Path(models)
    if not models.is_dir():
        raise FileNotFoundError(f"models folder {models} does not exist")
    return {obstacle: find_run(models / obstacle) for obstacle in obstacles}


def best_configuration(run: Path) -> str:
    from ipe_gym.learning.sweep import read_scores

    scores = read_scores(run)
    return max(scores, key=lambda name: float(np.median(scores[name])))


def _baseline_of(run: Path, stored: str | None) -> Path | None:
    """A run's baseline file: as stored, else the ``baseline.json`` beside the run (the layout of
    ``ipe-gym reproduce`` and of the demo), so a moved models folder keeps working."""
    if stored is None:
        return None
    for candidate in (Path(stored), run.parent / "baseline.json", run / "baseline.json"):
        if candidate.is_file():
            return candidate
    raise FileNotFoundError(f"the baseline {stored} of run {run} does not exist")


@dataclass(frozen=True)
class PolicySetup:
    """What a policy is built from: the benchmark task, its env, and what the user passed.

    ``env_info`` holds the task env's ``max_speed`` (m/s), ``control_hz`` and ``d_max`` (m);
    ``argument`` is the VALUE of a ``NAME=VALUE`` spec ("" without one); ``config`` overrides
    ``assets/avoidance.yaml`` (mapping or YAML path).
    """

    task: str
    env_info: Mapping[str, float]
    models: Path | None = None
    agents: Path | None = None
    argument: str = ""
    config: Any = None

    @property
    def max_speed(self) -> float:
        return float(self.env_info["max_speed"])

    @property
    def control_hz(self) -> float:
        return float(self.env_info["control_hz"])

    @property
    def d_max(self) -> float:
        return float(self.env_info["d_max"])

    def avoidance_config(self) -> dict[str, Any]:
        """``assets/avoidance.yaml`` with the user's overrides, validated."""
        return load_avoidance_config(self.config)

    def senses(self) -> tuple[str, ...]:
        """The distances the task's field uses (``senses`` of the avoidance config)."""
        senses = self.avoidance_config()["senses"]
        if self.task not in senses:
            raise ValueError(f"unknown task {self.task!r}; known: {', '.join(senses)}")
        return tuple(senses[self.task])

    def field(self, obstacles: tuple[str, ...] | None = None) -> PotentialField:
        """The potential field reacting to ``obstacles`` (None: what the task senses)."""
        return PotentialField(self.config, obstacles=self.senses() if obstacles is None else obstacles)

    def settings(self, policy: type[Policy]) -> ComponentConfig:
        """``policy``'s ``Config`` from the ``policies.<name>`` section of the avoidance config."""
        return validate_config(
            policy.Config, self.avoidance_config()["policies"].get(policy.name), f"policies.{policy.name}"
        )

    def models_folder(self) -> Path:
        """``models``; make_policy refuses a policy that needs models without one."""
        if self.models is None:
            raise ValueError(f"task {self.task!r}: this policy needs a models folder")
        return self.models

    def agents_folder(self) -> Path:
        """``agents``; make_policy refuses a policy that needs agents without one."""
        if self.agents is None:
            raise ValueError(f"task {self.task!r}: this policy needs an agents folder")
        return self.agents


class DistanceSource(Protocol):
    """What a field policy reads distances from (the classes of :mod:`ipe_gym.avoidance.sources`)."""

    def reset(self) -> None: ...

    def update(self, observation: Mapping[str, np.ndarray]) -> Distances: ...


class Policy(Component):
    """Base of the avoidance policies; one registered subclass per policy.

    The class says what the policy needs, and :func:`make_policy` checks it before building:

    - ``needs_oracle``: the env is made with ``oracle=True`` (an instance may decide it: a saved
      agent needs it when it was trained on oracle observations);
    - ``needs_models``: a models folder (``--models``); ``needs_agents``: an agents folder
      (``--agents``) unless the spec's argument names the agent;
    - ``argument``: what ``NAME=VALUE`` takes, e.g. ``"PATH"`` (None: no argument);
    - ``summary``: one line for the help text.

    An instance's ``sensing_channels`` (default none) are the sensing channels it reads beyond
    the env config's, which the benchmark adds to the env it flies.

    ``build(setup)`` makes an instance ready to fly ``setup.task``. An instance has ``label`` (its
    name in tables and files; the registry name unless set), ``reset(observation, info)`` at each
    episode start and ``act(observation) -> action`` (velocity mode, shape (3,), in [-1, 1]).
    """

    kind: ClassVar[str] = "policy"
    summary: ClassVar[str] = ""
    needs_oracle: bool = False  # a class default an instance may override
    needs_models: ClassVar[bool] = False
    needs_agents: ClassVar[bool] = False
    argument: ClassVar[str | None] = None
    sensing_channels: tuple[str, ...] = ()

    @classmethod
    def build(cls, setup: PolicySetup) -> Policy:
        """An instance for ``setup``; the default calls the class with no arguments."""
        return cls()

    @classmethod
    def validate_component(cls) -> None:
        """Called by ``register``: a policy must say how it acts."""
        if cls.act is Policy.act:
            raise ValueError(f"policy '{cls.name}' must define act(observation)")

    @property
    def label(self) -> str:
        return str(self.__dict__.get("_label") or getattr(type(self), "name", type(self).__name__))

    @label.setter
    def label(self, value: str) -> None:
        self.__dict__["_label"] = value

    def reset(self, observation: Mapping[str, np.ndarray], info: Mapping[str, Any]) -> None:
        """Start of an episode (default: nothing to forget)."""

    def act(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        raise NotImplementedError


def policy_names() -> tuple[str, ...]:
    """Names of the registered policies, built-ins first."""
    return REGISTRY.names("policy")


def known_specs() -> str:
    """The registered policies as a spec may name them: ``none, ..., sac (or ppo=PATH, sac=PATH)``."""
    takes = [f"{name}={cls.argument}" for name, cls in REGISTRY.items("policy") if cls.argument]
    return ", ".join(policy_names()) + (f" (or {', '.join(takes)})" if takes else "")


def make_policy(
    spec: str,
    task: str,
    env_info: Mapping[str, float],
    models: str | Path | None = None,
    agents: str | Path | None = None,
    config: Any = None,
) -> Policy:
    """A policy from its spec, ``NAME`` or ``NAME=VALUE`` (see module docstring).

    Args:
        spec: a registered name (``none``, ``pf-oracle``, ...), or ``ppo=PATH``/``sac=PATH``.
        task: the benchmark task (``ground``, ``ceiling``, ``wall``, ``course``, ``maze``): which
            distances the field senses (``senses`` in ``assets/avoidance.yaml``).
        env_info: ``max_speed`` (m/s), ``control_hz`` and ``d_max`` (m) of the task env.
        models: the models folder for ``pf-dnn`` and ``pf-power``; agents: the agents folder.
        config: overrides of ``assets/avoidance.yaml``.
    """
    name, has_argument, argument = spec.partition("=")
    if name not in policy_names():
        raise ValueError(f"unknown policy {spec!r}; known: {known_specs()}")
    cls = REGISTRY.get("policy", name)
    if has_argument and cls.argument is None:
        raise ValueError(f"policy {name!r} takes no argument, got {spec!r}")
    if has_argument and not argument:
        raise ValueError(f"policy {name!r}: put the {cls.argument} after '=', got {spec!r}")
    if cls.needs_models and models is None:
        raise ValueError(f"policy {name!r} needs trained estimators: pass models=DIR (one run per obstacle)")
    if cls.needs_agents and agents is None and not argument:
        raise ValueError(f"policy {name!r} needs a trained agent: pass agents=DIR or {name}={cls.argument}")
    setup = PolicySetup(
        task,
        env_info,
        None if models is None else Path(models),
        None if agents is None else Path(agents),
        argument,
        config,
    )
    unknown = sorted(set(setup.avoidance_config()["policies"]) - set(policy_names()))
    if unknown:
        raise ValueError(f"unknown config key 'policies.{unknown[0]}' (known keys here: {', '.join(policy_names())})")
    return cls.build(setup)


# ---- the built-in policies -------------------------------------------------------------------------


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
            baseline = _baseline_of(run, settings.get("baseline"))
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


TEMPORAL_ESTIMATOR = Path("temporal") / "estimator.pt"  # under a models folder


class TemporalPolicy(FieldPolicy):
    """The field on the temporal estimator; ``pf-temporal`` on the bound, ``pf-temporal-mean`` on the mean."""

    needs_models = True
    use_bound: ClassVar[bool] = True

    class Config(ComponentConfig):
        # sigmas below the mean the field reacts to: with k = 1 the surface is nearer than the
        # distance used with about 16 % probability (one-sided, calibrated Gaussian)
        k: NonNegative = 1.0
        dither: NonNegative = 0.01  # m, vertical dither amplitude (the dataset's flights use the same)
        dither_hz: Positive = 0.5  # Hz
        # s a sensed surface is kept, moved with the estimated velocity (ipe_gym.avoidance.memory); 0: off.
        # 1, 5 and 10 s fly the wall task alike (30, 28 and 28 % success, docs/temporal/report.md)
        memory: NonNegative = 1.0
        # with the memory, move each estimate by the estimator's lag, fitted on validation trials
        compensate_lag: bool = True

    def __init__(
        self,
        field: PotentialField,
        source: TemporalSource,
        max_speed: float,
        settings: TemporalPolicy.Config,
        control_hz: float,
    ):
        super().__init__(field, source, max_speed)
        self.settings, self.dt = settings, 1.0 / control_hz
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
        return cls(setup.field(), source, setup.max_speed, settings, setup.control_hz)

    def reset(self, observation: Mapping[str, np.ndarray], info: Mapping[str, Any]) -> None:
        super().reset(observation, info)
        self.step = 0

    def act(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        action = super().act(observation)
        w = 2 * np.pi * self.settings.dither_hz
        action[2] += self.settings.dither * w * np.cos(w * self.step * self.dt) / self.max_speed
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


class SavedAgentPolicy(Policy):
    """A trained stable-baselines3 agent of algorithm ``name``, loaded by
    :class:`ipe_gym.avoidance.agents.AgentPolicy` (which runs no code from the agent's files)."""

    needs_agents = True
    argument = "PATH"

    def __init__(self, agent: AgentPolicy):
        self.agent = agent
        self.needs_oracle = agent.needs_oracle  # as the agent was trained

    @classmethod
    def build(cls, setup: PolicySetup) -> SavedAgentPolicy:
        from ipe_gym.avoidance.agents import AgentPolicy

        if setup.argument:
            policy = cls(AgentPolicy(setup.argument, task=setup.task))
            # named by its folder, so several agents of one algorithm tell apart in a table
            policy.label = f"{cls.name}:{Path(setup.argument).name}"
            return policy
        return cls(AgentPolicy(setup.agents_folder() / f"{cls.name}_{setup.task}", task=setup.task))

    def reset(self, observation: Mapping[str, np.ndarray], info: Mapping[str, Any]) -> None:
        self.agent.reset(observation, info)

    def act(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        return self.agent.act(observation)


@register
class PPOPolicy(SavedAgentPolicy):
    name = "ppo"
    summary = "a trained PPO agent: <agents>/ppo_<task>, or ppo=PATH"


@register
class SACPolicy(SavedAgentPolicy):
    name = "sac"
    summary = "a trained SAC agent: <agents>/sac_<task>, or sac=PATH"
