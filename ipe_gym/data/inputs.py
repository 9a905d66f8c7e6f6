"""Input configurations (the paper's I1..I6 and the simulation study's four) and the loader that
turns a dataset into training arrays.

The registry is YAML (``assets/inputs.yaml``, where the term grammar is described); users add or
override configurations with a YAML file of their own. :func:`load_inputs` computes the features
per trial, so no filter or pseudo-entropy window reaches across a trial boundary.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ipe_gym.asset_files import asset_root
from ipe_gym.config import load_yaml
from ipe_gym.data.collection import Dataset, read_dataset
from ipe_gym.features.baseline import GaussianBaseline
from ipe_gym.features.channels import CHANNELS
from ipe_gym.features.filters import zero_phase_lowpass
from ipe_gym.features.information import information, pseudo_entropy
from ipe_gym.physics.surfaces import SURFACES

FUNCTIONS = ("information", "entropy", "mean")
_CALL = re.compile(r"^(\w+)\((.*)\)$")


@dataclass(frozen=True)
class InputConfiguration:
    name: str
    terms: tuple[str, ...]

    def needs_baseline(self) -> bool:
        return any("information(" in t or "entropy(" in t for t in self.terms)


@dataclass(frozen=True)
class InputArrays:
    X: np.ndarray  # (samples, features) float64
    y: np.ndarray  # (samples,) m, true distance to the obstacle
    groups: np.ndarray  # (samples,) trial of each sample
    feature_names: tuple[str, ...]


def load_registry(path: str | Path | None = None) -> dict[str, Any]:
    """The shipped registry, with the configurations of ``path`` (YAML) added or overriding."""
    registry = load_yaml(asset_root() / "inputs.yaml")
    if path is not None:
        user = load_yaml(path)
        unknown = set(user) - {"alpha", "configurations"}
        if unknown:
            raise ValueError(f"unknown key(s) {', '.join(sorted(unknown))} in {path} (known: alpha, configurations)")
        registry["alpha"].update(user.get("alpha") or {})
        registry["configurations"].update(user.get("configurations") or {})
    return registry


def configuration(name: str, registry: Mapping[str, Any] | None = None) -> InputConfiguration:
    registry = registry or load_registry()
    known = registry["configurations"]
    if name not in known:
        raise ValueError(f"unknown input configuration {name!r}; known: {', '.join(known)}")
    terms = known[name]
    if not isinstance(terms, list) or not terms or not all(isinstance(t, str) for t in terms):
        raise ValueError(f"input configuration {name!r} must be a non-empty list of terms")
    return InputConfiguration(name, tuple(terms))


@dataclass(frozen=True)
class Term:
    """A parsed input term: a signal group's channels, or a function of an inner term."""

    text: str
    channels: tuple[str, ...]  # the channels of the innermost signal
    function: str | None = None  # None for the signal itself
    inner: Term | None = None


def parse_term(text: str, registry: Mapping[str, Any], obstacle: str) -> Term:
    """Parse a term of the registry's grammar (``information(alpha)``, ``mean(motor)``...)."""
    text = text.strip()
    call = _CALL.match(text)
    if call is None:
        group = registry["alpha"][obstacle] if text == "alpha" else text
        if group not in CHANNELS:
            raise ValueError(f"unknown signal {group!r} (signals: alpha, {', '.join(CHANNELS)})")
        return Term(text, CHANNELS[group])
    function, inner_text = call.groups()
    if function not in FUNCTIONS:
        raise ValueError(f"unknown function {function!r} in term {text!r} (functions: {', '.join(FUNCTIONS)})")
    inner = parse_term(inner_text, registry, obstacle)
    return Term(text, inner.channels, function, inner)


def term_baseline(term: Term, baseline: GaussianBaseline | None, vehicle: str | None) -> GaussianBaseline | None:
    """The baseline of a term's channels, for information and entropy; None for the others."""
    if term.function not in ("information", "entropy"):
        return None
    if baseline is None:
        raise ValueError(f"term {term.text!r} needs a baseline (make one with 'ipe-gym baseline')")
    return baseline.select(term.channels, vehicle)


def check_configuration(
    config: InputConfiguration,
    registry: Mapping[str, Any],
    obstacle: str,
    baseline: GaussianBaseline | None,
    vehicle: str | None,
) -> None:
    """Parse every term of ``config`` and select each information or entropy term's baseline: the
    ValueErrors :func:`load_inputs` would raise part-way through a training, raised before it."""

    def visit(term: Term) -> None:
        term_baseline(term, baseline, vehicle)
        if term.inner is not None:
            visit(term.inner)

    for text in config.terms:
        visit(parse_term(text, registry, obstacle))


def _evaluate(
    term: Term, trial: Mapping[str, np.ndarray], baseline: GaussianBaseline | None, window: int, vehicle: str | None
) -> tuple[np.ndarray, list[str]]:
    """(values (T, k), names) of one parsed term on one trial's columns."""
    if term.function is None or term.inner is None:
        return np.stack([trial[n] for n in term.channels], axis=1).astype(float), list(term.channels)
    values, names = _evaluate(term.inner, trial, baseline, window, vehicle)
    if term.function == "mean":
        return values.mean(axis=1, keepdims=True), [f"mean({term.inner.text})"]
    selected = term_baseline(term, baseline, vehicle)
    assert selected is not None  # information and entropy terms have one (term_baseline raises otherwise)
    if term.function == "information":
        return information(values, selected), [f"information({n})" for n in names]
    return pseudo_entropy(values, selected, window), [f"entropy({n})" for n in names]


def load_inputs(
    dataset: str | Path | Dataset,
    configuration_name: str,
    obstacle: str,
    baseline: GaussianBaseline | str | Path | None = None,
    window: int = 40,
    lowpass_hz: float | None = None,
    registry: Mapping[str, Any] | str | Path | None = None,
) -> InputArrays:
    """Training arrays of one input configuration for one obstacle type.

    The target ``y`` is the dataset's ``d_<obstacle>``; ``groups`` the trial of each row (split by
    it, never by sample). ``lowpass_hz`` zero-phase filters the raw channels of each trial first.
    """
    if obstacle not in SURFACES:
        raise ValueError(f"obstacle must be one of {', '.join(SURFACES)}, got {obstacle!r}")
    data = dataset if isinstance(dataset, Dataset) else read_dataset(dataset)
    if len(data) == 0:
        raise ValueError("the dataset is empty")
    registry = registry if isinstance(registry, Mapping) else load_registry(registry)
    config = configuration(configuration_name, registry)
    if isinstance(baseline, (str, Path)):
        baseline = GaussianBaseline.load(baseline)
    target = f"d_{obstacle}"
    needed = {"trial", target} | {n for names in CHANNELS.values() for n in names}
    missing = sorted(needed - set(data.columns))
    if missing:
        raise ValueError(f"the dataset lacks column(s) {', '.join(missing)}")
    terms = [parse_term(t, registry, obstacle) for t in config.terms]
    trials = data.columns["trial"]
    blocks: list[np.ndarray] = []
    names: list[str] = []
    for trial in np.unique(trials):
        rows = trials == trial
        columns = {name: data.columns[name][rows] for name in needed}
        if lowpass_hz is not None:
            for name in needed - {"trial", target}:
                columns[name] = zero_phase_lowpass(
                    columns[name], lowpass_hz, data.metadata.get("control_frequency", 20.0)
                )
        parts = [_evaluate(t, columns, baseline, window, data.metadata.get("vehicle")) for t in terms]
        blocks.append(np.concatenate([values for values, _ in parts], axis=1))
        names = [n for _, term_names in parts for n in term_names]
    X = np.concatenate(blocks, axis=0)
    order = np.concatenate([np.flatnonzero(trials == t) for t in np.unique(trials)])
    return InputArrays(X, data.columns[target][order].astype(float), trials[order], tuple(names))
