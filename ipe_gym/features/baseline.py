"""The obstacle-free Gaussian baseline p(beta) = N(mu, sigma) of each channel (paper eq. (7)),
with the provenance of the flights it was fitted on."""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ipe_gym.atomic import write_bytes


@dataclass(frozen=True)
class GaussianBaseline:
    """Per-channel mean and standard deviation, and where they came from.

    vehicle: the vehicle the flights used; channels: channel names, in order; mean, std: (k,).
    provenance: env id, seeds, trajectory, duration, config fingerprint, package version...
    """

    vehicle: str
    channels: tuple[str, ...]
    mean: np.ndarray
    std: np.ndarray
    provenance: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        mean, std = np.asarray(self.mean, dtype=float), np.asarray(self.std, dtype=float)
        if mean.shape != (len(self.channels),) or std.shape != mean.shape:
            raise ValueError("baseline mean and std need one value per channel")
        if not np.all(np.isfinite(mean)) or not np.all(np.isfinite(std)) or np.any(std <= 0):
            raise ValueError("baseline mean must be finite and std finite and > 0 for every channel")
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "std", std)
        object.__setattr__(self, "channels", tuple(self.channels))

    def select(self, channels: Sequence[str], vehicle: str | None = None) -> GaussianBaseline:
        """The baseline of ``channels`` (in that order); ValueError for another vehicle or a channel
        the baseline does not have."""
        if vehicle is not None and vehicle != self.vehicle:
            raise ValueError(f"this baseline was fitted on vehicle {self.vehicle!r}, not {vehicle!r}")
        missing = [c for c in channels if c not in self.channels]
        if missing:
            raise ValueError(f"the baseline has no channel {', '.join(missing)} (it has {', '.join(self.channels)})")
        index = [self.channels.index(c) for c in channels]
        return GaussianBaseline(self.vehicle, tuple(channels), self.mean[index], self.std[index], self.provenance)

    def save(self, path: str | Path) -> Path:
        """Write JSON atomically (a temporary file renamed into place)."""
        path = Path(path)
        payload = {
            "format": "ipe-gym baseline 1",
            "vehicle": self.vehicle,
            "channels": list(self.channels),
            "mean": self.mean.tolist(),
            "std": self.std.tolist(),
            "provenance": dict(self.provenance),
        }
        write_bytes(path, json.dumps(payload, indent=2).encode())
        return path

    @classmethod
    def load(cls, path: str | Path) -> GaussianBaseline:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"baseline file {path} does not exist (make one with 'ipe-gym baseline')")
        try:
            payload = json.loads(path.read_text())
        except (ValueError, UnicodeDecodeError) as exc:  # a dataset or a text file given by mistake
            raise ValueError(f"{path} is not an ipe-gym baseline file (not JSON: {exc})") from None
        if not isinstance(payload, dict) or payload.get("format") != "ipe-gym baseline 1":
            raise ValueError(f"{path} is not an ipe-gym baseline file")
        try:
            return cls(
                str(payload["vehicle"]),
                tuple(payload["channels"]),
                np.array(payload["mean"], dtype=float),
                np.array(payload["std"], dtype=float),
                dict(payload.get("provenance", {})),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"{path} is a damaged ipe-gym baseline file ({type(exc).__name__}: {exc})") from None


def fit_baseline(
    values: np.ndarray, channels: Sequence[str], vehicle: str, provenance: Mapping[str, Any] | None = None
) -> GaussianBaseline:
    """Fit N(mu, sigma) per channel to obstacle-free samples ``values`` (n_samples, k)."""
    values = np.asarray(values, dtype=float)
    if values.ndim != 2 or values.shape[1] != len(channels) or values.shape[0] < 2:
        raise ValueError(f"fit_baseline needs (n >= 2, {len(channels)}) samples, got {values.shape}")
    return GaussianBaseline(
        vehicle,
        tuple(channels),
        values.mean(axis=0),
        values.std(axis=0, ddof=1),
        dict(provenance or {}, samples=int(values.shape[0])),
    )
