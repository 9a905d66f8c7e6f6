"""The power model of Gao et al. (the paper's section VI-C): mean motor command
a_bar = a (d/R)^b + c, fitted on the training split and inverted to estimate the distance."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import curve_fit


def _power(x: np.ndarray, a: float, b: float, c: float) -> np.ndarray:
    return a * np.power(x, b) + c


@dataclass(frozen=True)
class PowerModel:
    a: float
    b: float
    c: float
    radius: float  # m
    d_min: float  # m, the fitted range: inverted estimates are clipped to it
    d_max: float

    @classmethod
    def fit(cls, distance: np.ndarray, mean_command: np.ndarray, radius: float) -> PowerModel:
        """Least-squares fit to distances (m) and mean motor commands of the training samples."""
        distance, mean_command = np.asarray(distance, float), np.asarray(mean_command, float)
        if distance.size < 3:
            raise ValueError("the power model needs at least 3 samples")
        x = distance / radius
        guess = (-(mean_command.max() - mean_command.min()), -1.0, float(mean_command.max()))
        (a, b, c), _ = curve_fit(_power, x, mean_command, p0=guess, maxfev=20000)
        return cls(float(a), float(b), float(c), radius, float(distance.min()), float(distance.max()))

    def summary(self) -> dict[str, float]:
        return {"a": self.a, "b": self.b, "c": self.c, "radius": self.radius, "d_min": self.d_min, "d_max": self.d_max}

    @classmethod
    def from_summary(cls, summary: dict) -> PowerModel:
        """The model of a :meth:`summary` (as a run's ``power_model.json`` stores it)."""
        missing = [k for k in ("a", "b", "c", "radius", "d_min", "d_max") if k not in summary]
        if missing:
            raise ValueError(f"the power-model summary lacks {', '.join(missing)}; train the run again")
        return cls(*(float(summary[k]) for k in ("a", "b", "c", "radius", "d_min", "d_max")))

    def command(self, distance: np.ndarray) -> np.ndarray:
        return _power(np.asarray(distance, float) / self.radius, self.a, self.b, self.c)

    def distance(self, mean_command: np.ndarray) -> np.ndarray:
        """The inverse: distances (m) whose modelled command is ``mean_command``, clipped to the fitted range."""
        ratio = (np.asarray(mean_command, float) - self.c) / self.a
        with np.errstate(invalid="ignore", divide="ignore"):
            x = np.power(np.maximum(ratio, 1e-12), 1.0 / self.b)
        return np.clip(x * self.radius, self.d_min, self.d_max)
