"""Avoidance policies: components of kind ``policy`` in :data:`ipe_gym.components.REGISTRY`.

The benchmark, ``ipe-gym benchmark --policies`` (its choices, help and errors) and
:func:`make_policy` read the registry, so a policy is one :class:`Policy` subclass plus one
``register`` call, also from user code (``ipe-gym --plugin FILE``; ``examples/extend_policy.py``).
Every policy acts in velocity mode. This module is the policies' interface (:class:`Policy`,
:class:`PolicySetup`, :func:`make_policy`) and the layout of a models folder; the built-in ones
are registered by :mod:`ipe_gym.avoidance.field_policies` and :mod:`ipe_gym.avoidance.agent_policies`
(both imported with :mod:`ipe_gym.avoidance`):

- ``none``: the attraction alone, obstacle-blind (the paper's "obstacles removed" runs fly the
  same law; here it shows what happens when the obstacle is there).
- ``pf-oracle``: the potential field on the true distances (reference).
- ``pf-dnn``: the potential field on the online DNN ensembles.
- ``pf-temporal``: the potential field on the temporal estimator's lower confidence bound
  (mean - k sigma, ``policies.pf-temporal.k``, 2) and its wall side, with a small vertical dither
  (``dither`` m at ``dither_hz``) that lets it tell a ground from a ceiling, and a short memory of
  each sensed surface moved with the vehicle's estimated velocity, which can also take the
  estimator's fitted lag off each estimate (``memory`` s; ``compensate_lag``, off by default;
  :mod:`ipe_gym.avoidance.memory`). It approaches at ``max_speed`` (0.10 m/s), slower than the
  attraction's 0.15 m/s, since the estimator reads a slow approach better; ``pf-temporal-mean``:
  the same on the mean (the ablation).
  Both read ``<models>/temporal/estimator.pt``.
- ``pf-power``: the potential field on the power model (ground and ceiling only: on a wall-only
  task it senses nothing and flies the attraction alone, with a warning).
- ``ppo`` / ``sac``: a trained stable-baselines3 agent; ``ppo=PATH`` names its folder, plain ``ppo``
  looks in ``<agents>/ppo_<task>``. Only its ``agent.json`` and ``agent.pt`` are read, so loading
  runs no code from the files (:class:`ipe_gym.avoidance.agents.AgentPolicy`); an agent trained on
  another task's env is flown with a warning. A residual agent (``train_agent(..., residual=
  "pf-temporal")``) flies its base field policy's action plus its own correction
  (:mod:`ipe_gym.avoidance.residual`), its base rebuilt from ``agent.json``.

Trained estimators come as a models folder with one training run per obstacle, ``<models>/ground``,
``<models>/ceiling``, ``<models>/wall`` (each an ``ipe-gym train`` output, or an ``ipe-gym
reproduce`` output holding ``run/``). Each run's best configuration by median accuracy is used.

A policy's own settings, if it has any, are its ``Config`` (a pydantic model, unknown keys
forbidden), read from the ``policies.<name>`` section of the avoidance config (``--config``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Protocol

import numpy as np

from ipe_gym.avoidance.potential_field import Distances, PotentialField, load_avoidance_config
from ipe_gym.components import REGISTRY, Component, ComponentConfig, validate_config

# the classes that moved to the modules of the built-in policies, still importable from here
_MOVED = {
    **dict.fromkeys(
        ("FieldPolicy", "BlindPolicy", "OraclePolicy", "DNNPolicy", "PowerPolicy", "TemporalPolicy")
        + ("TemporalBoundPolicy", "TemporalMeanPolicy"),
        "field_policies",
    ),
    **dict.fromkeys(("SavedAgentPolicy", "PPOPolicy", "SACPolicy"), "agent_policies"),
}


def __getattr__(name: str) -> Any:
    if name in _MOVED:
        import importlib

        return getattr(importlib.import_module(f"ipe_gym.avoidance.{_MOVED[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


TEMPORAL_ESTIMATOR = Path("temporal") / "estimator.pt"  # the temporal estimator, under a models folder
# m, the 0.5 Hz vertical dither of the temporal estimator's training flights (the motion whose command
# slope tells a ground from a ceiling); pf-temporal asks for the one its estimator's recipe records.
# At most 0.015: its peak speed, 2 pi 0.5 Hz A, and the manoeuvres' 0.2 m/s must fit under the
# velocity cap of 0.25 m/s (assets/vehicles/base.yaml, max_speed). The default is that largest one
# (docs/temporal/report.md, "A larger dither and the stiffness"); recipes from before the option
# record none and flew UNRECORDED_DITHER, which a recipe therefore leaves out
TEMPORAL_DITHER, MAX_TEMPORAL_DITHER, UNRECORDED_DITHER = 0.015, 0.015, 0.01
# s, the default TemporalSettings.stiffness_s of `ipe-gym models` (the setting's own default, 0, is
# what checkpoints from before it load with): with the 1.5 cm dither, over three training seeds, it
# gained the course and the maze 9 points each (docs/temporal/report.md, "A larger dither and the stiffness")
TEMPORAL_STIFFNESS_S = 3.0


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
    if models.is_file():
        raise NotADirectoryError(f"models folder {models} is a file: give the folder 'ipe-gym models --out' wrote")
    if not models.is_dir():
        raise FileNotFoundError(f"models folder {models} does not exist")
    return {obstacle: find_run(models / obstacle) for obstacle in obstacles}


def best_configuration(run: Path) -> str:
    from ipe_gym.learning.sweep import read_scores

    scores = read_scores(run)
    return max(scores, key=lambda name: float(np.median(scores[name])))


def baseline_of(run: Path, stored: str | None) -> Path | None:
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

    def field(self, obstacles: tuple[str, ...] | None = None, max_speed: float | None = None) -> PotentialField:
        """The potential field reacting to ``obstacles`` (None: what the task senses), its attraction
        capped at ``max_speed`` m/s (None: the avoidance config's)."""
        obstacles = self.senses() if obstacles is None else obstacles
        return PotentialField(self.config, obstacles=obstacles, max_speed=max_speed)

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
    the env config's, which the benchmark adds to the env it flies. Its ``dither`` (m, default 0)
    is the vertical dither it flies on its own, so that ``ipe-gym collect --pilot`` adds none on top.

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
    dither: float = 0.0  # m, the 0.5 Hz vertical dither the policy's own actions carry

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
        raise ValueError(
            f"policy {name!r} needs trained estimators: pass --models DIR (models= from Python; one run per obstacle)"
        )
    if cls.needs_agents and agents is None and not argument:
        raise ValueError(
            f"policy {name!r} needs a trained agent: pass --agents DIR (agents= from Python) or {name}={cls.argument}"
        )
    setup = PolicySetup(
        task,
        env_info,
        None if models is None else Path(models),
        None if agents is None else Path(agents),
        argument,
        config,
    )
    sections = setup.avoidance_config()["policies"]
    unknown = sorted(set(sections) - set(policy_names()))
    if unknown:
        raise ValueError(f"unknown config key 'policies.{unknown[0]}' (known keys here: {', '.join(policy_names())})")
    for section in sections:  # every section, a policy's without settings too: a key there is a mistake
        setup.settings(REGISTRY.get("policy", section))
    return cls.build(setup)
