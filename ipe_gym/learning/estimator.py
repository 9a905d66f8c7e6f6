"""Online distance estimation from env observations with trained ensembles.

:class:`DistanceEstimator` holds one ensemble per obstacle (ground, ceiling, wall; from
``ipe-gym train`` checkpoints). Each step it low-passes the raw signals causally with eq. (13)
(the paper's real-time filter; recorded training data are filtered forward-backward instead), then
evaluates each ensemble's input terms causally: information is stateless, pseudo-entropy keeps a
running window sum, means average channels. The estimate is the members' median, and the
interquartile range of the members is its uncertainty. One update per env step gives 20 Hz,
above the 12.5 Hz the paper's avoidance ran at.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from ipe_gym.data.inputs import Term, load_registry, parse_term, term_baseline
from ipe_gym.features.baseline import GaussianBaseline
from ipe_gym.features.channels import ALL_CHANNELS, CHANNELS
from ipe_gym.features.filters import IIRLowPass
from ipe_gym.features.information import information
from ipe_gym.learning.ensemble import Ensemble
from ipe_gym.learning.sweep import parse_configuration


class _OnlineTerm:
    """A parsed input term (:func:`ipe_gym.data.inputs.parse_term`), evaluated one sample at a time."""

    def __init__(self, term: Term, baseline: GaussianBaseline | None, window: int, vehicle: str | None):
        self.term, self.window = term, window
        self.inner = None if term.inner is None else _OnlineTerm(term.inner, baseline, window, vehicle)
        self.baseline = term_baseline(term, baseline, vehicle)
        self.reset()

    def reset(self) -> None:
        if self.inner is not None:
            self.inner.reset()
        self.terms: deque = deque()
        self.total: np.ndarray | None = None

    def __call__(self, channels: Mapping[str, float]) -> np.ndarray:
        if self.inner is None:
            return np.array([channels[n] for n in self.term.channels], dtype=float)
        values = self.inner(channels)
        if self.term.function == "mean":
            return np.array([values.mean()])
        assert self.baseline is not None  # information and entropy terms have one (term_baseline)
        info = information(values[None], self.baseline)[0]
        if self.term.function == "information":
            return info
        term = np.exp(-info) * info  # entropy: a running sum over the window
        self.terms.append(term)
        self.total = term.copy() if self.total is None else self.total + term
        if len(self.terms) > self.window + 1:
            self.total = self.total - self.terms.popleft()
        return self.total.copy()


class DistanceEstimator:
    """Estimates the distance to each obstacle it has an ensemble for.

    Args:
        checkpoints: obstacle -> checkpoint path (``<run>/<config>.pt`` from ``ipe-gym train``).
        baseline: the Gaussian baseline (or its JSON path) for information and entropy terms.
        lowpass_hz: cutoff of eq. (13)'s causal filter on the raw signals; None for none.
        control_hz: the env's step rate.
    """

    def __init__(
        self,
        checkpoints: Mapping[str, str | Path],
        baseline: GaussianBaseline | str | Path | None = None,
        lowpass_hz: float | None = 2.0,
        control_hz: float = 20.0,
        vehicle: str | None = None,
        registry: Mapping[str, Any] | str | Path | None = None,
    ):
        if isinstance(baseline, (str, Path)):
            baseline = GaussianBaseline.load(baseline)
        registry = registry if isinstance(registry, Mapping) else load_registry(registry)
        self.filter = IIRLowPass.at_cutoff(lowpass_hz, control_hz) if lowpass_hz else None
        self.models: dict[str, tuple[Ensemble, list[_OnlineTerm]]] = {}
        for obstacle, path in checkpoints.items():
            ensemble, meta = Ensemble.load(path)
            if meta.get("obstacle", obstacle) != obstacle:
                raise ValueError(f"{path} estimates the {meta['obstacle']} distance, not the {obstacle} distance")
            base, window = parse_configuration(meta["configuration"], 40)
            terms = registry["configurations"].get(base)
            if terms is None:
                raise ValueError(f"{path}: unknown input configuration {base!r}")
            vehicle_name = vehicle or (baseline.vehicle if baseline else None)
            self.models[obstacle] = (
                ensemble,
                [_OnlineTerm(parse_term(t, registry, obstacle), baseline, window, vehicle_name) for t in terms],
            )
        self.reset()

    def reset(self) -> None:
        """Forget the filter and window state (call at every env reset)."""
        if self.filter is not None:
            self.filter.reset()
        for _, terms in self.models.values():
            for term in terms:
                term.reset()

    def update(self, observation: Mapping[str, np.ndarray]) -> dict[str, tuple[float, float]]:
        """One env observation -> {obstacle: (estimated distance m, members' IQR m)}."""
        raw = np.concatenate([np.asarray(observation[key], dtype=float) for key in CHANNELS])
        values = raw if self.filter is None else self.filter(raw)
        channels = dict(zip(ALL_CHANNELS, values.tolist(), strict=True))
        estimates = {}
        for obstacle, (ensemble, terms) in self.models.items():
            features = np.concatenate([term(channels) for term in terms])[None]
            members = ensemble.predict(features)[:, 0]
            q25, median, q75 = np.percentile(members, [25, 50, 75])
            estimates[obstacle] = (float(median), float(q75 - q25))
        return estimates
