"""Avoidance policies by name, for the benchmark and the examples.

Every policy has ``name``, ``needs_oracle`` (the env must be made with ``oracle=True``),
``reset(observation, info)`` and ``act(observation) -> action`` (velocity mode).

- ``none``: the attraction alone, obstacle-blind (the paper's "obstacles removed" runs fly the
  same law; here it shows what happens when the obstacle is there).
- ``pf-oracle``: the potential field on the true distances (reference).
- ``pf-dnn``: the potential field on the online DNN ensembles.
- ``pf-power``: the potential field on the power model (ground and ceiling only: on a wall-only
  task it senses nothing and flies the attraction alone, with a warning).
- ``ppo`` / ``sac``: a trained stable-baselines3 agent; ``ppo=PATH`` names its folder, plain ``ppo``
  looks in ``<agents>/ppo_<task>``. Only its ``agent.json`` and ``agent.pt`` are read, so loading
  runs no code from the files (:class:`ipe_gym.avoidance.rl.AgentPolicy`); an agent trained on
  another task's env is flown with a warning.

Trained estimators come as a models folder with one training run per obstacle, ``<models>/ground``,
``<models>/ceiling``, ``<models>/wall`` (each an ``ipe-gym train`` output, or an ``ipe-gym
reproduce`` output holding ``run/``). Each run's best configuration by median accuracy is used.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ipe_gym.avoidance.potential_field import (
    Distances,
    PotentialField,
    load_avoidance_config,
)
from ipe_gym.avoidance.sources import EstimatorSource, OracleSource, PowerModelSource

POLICY_NAMES = ("none", "pf-oracle", "pf-dnn", "pf-power", "ppo", "sac")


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


class FieldPolicy:
    """The potential field fed by a distance source (None: attraction only)."""

    def __init__(self, name: str, field: PotentialField, source, env_max_speed: float):
        self.name, self.field, self.source = name, field, source
        self.max_speed = env_max_speed
        self.needs_oracle = bool(getattr(source, "needs_oracle", False))
        self.last = Distances()

    def reset(self, observation, info) -> None:
        if self.source is not None:
            self.source.reset()

    def act(self, observation: Mapping[str, np.ndarray]) -> np.ndarray:
        self.last = Distances() if self.source is None else self.source.update(observation)
        return self.field.action(observation["goal_delta"], self.last, self.max_speed)


def make_policy(spec: str, task: str, env_info: Mapping[str, float], models: str | Path | None = None,
                agents: str | Path | None = None, config: Any = None):
    """A policy from its name (see module docstring).

    Args:
        spec: ``none``, ``pf-oracle``, ``pf-dnn``, ``pf-power``, ``ppo``, ``sac`` or ``ppo=PATH``/``sac=PATH``.
        task: the benchmark task (``ground``, ``ceiling``, ``wall``, ``course``, ``maze``): which
            distances the field senses (``senses`` in ``assets/avoidance.yaml``).
        env_info: ``max_speed`` (m/s), ``control_hz`` and ``d_max`` (m) of the task env.
        models: the models folder for ``pf-dnn`` and ``pf-power``; agents: the agents folder.
        config: overrides of ``assets/avoidance.yaml``.
    """
    name, _, path = spec.partition("=")
    if name not in POLICY_NAMES:
        raise ValueError(f"unknown policy {spec!r}; known: {', '.join(POLICY_NAMES)} (ppo=PATH for a saved agent)")
    if name in ("ppo", "sac"):
        from ipe_gym.avoidance.rl import AgentPolicy

        if path:  # named by its folder, so several agents of one algorithm tell apart in a table
            return AgentPolicy(path, name=f"{name}:{Path(path).name}", task=task)
        if agents is None:
            raise ValueError(f"policy {name!r} needs a trained agent: pass agents=DIR or {name}=PATH")
        return AgentPolicy(Path(agents) / f"{name}_{task}", name=name, task=task)
    cfg = load_avoidance_config(config)
    if task not in cfg["senses"]:
        raise ValueError(f"unknown task {task!r}; known: {', '.join(cfg['senses'])}")
    senses = tuple(cfg["senses"][task])
    field = PotentialField(config, obstacles=senses)
    rate, control_hz = float(cfg["estimate_rate_hz"]), float(env_info["control_hz"])
    if name == "none":
        return FieldPolicy(name, field, None, env_info["max_speed"])
    if name == "pf-oracle":
        return FieldPolicy(name, field, OracleSource(env_info["d_max"]), env_info["max_speed"])
    if models is None:
        raise ValueError(f"policy {name!r} needs trained estimators: pass models=DIR (one run per obstacle)")
    if name == "pf-power":
        fitted = tuple(o for o in senses if o != "wall")
        if not fitted:
            # the paper fits no power model for the wall: on a wall-only task pf-power senses nothing
            warnings.warn(f"pf-power has no wall model: on task {task!r} it flies the attraction alone", stacklevel=2)
            return FieldPolicy(name, PotentialField(config, obstacles=()), None, env_info["max_speed"])
        source = PowerModelSource.from_runs(model_runs(models, fitted), rate_hz=rate, control_hz=control_hz)
        return FieldPolicy(name, PotentialField(config, obstacles=fitted), source, env_info["max_speed"])
    from ipe_gym.learning.estimator import DistanceEstimator

    estimators = []
    for obstacle, run in model_runs(models, senses).items():
        from ipe_gym.runs import read_json

        settings = read_json(run / "run.json", "run settings")  # a corrupt file is named
        checkpoint = run / f"{best_configuration(run)}.pt"
        # one estimator per run: each run has its own baseline flights and filter setting
        estimators.append(DistanceEstimator({obstacle: checkpoint}, baseline=_baseline_of(run, settings.get("baseline")),
                                            lowpass_hz=settings.get("lowpass_hz"), control_hz=control_hz))
    source = EstimatorSource(estimators, rate_hz=rate, control_hz=control_hz,
                             wall_lowpass_hz=float(cfg["wall_side_lowpass_hz"]),
                             wall_threshold=float(cfg["wall_side_threshold"]))
    return FieldPolicy(name, field, source, env_info["max_speed"])
