"""Low-pass filters of recorded and live signals.

- Offline: zero-phase forward-backward filtering (paper section V, its ref. [24]) with a Butterworth
  low-pass of ``order`` (SciPy ``butter`` + ``filtfilt``); the default is order 2 at 2 Hz for the
  20 Hz control-rate data, which keeps the IPE trends (periods of seconds) and removes most of the
  wake noise.
- Online: the causal first-order IIR filter of eq. (13), y[k] = alpha u[k] + (1 - alpha) y[k-1],
  whose alpha follows from the cutoff by eq. (14): f_c = alpha f_s / ((1 - alpha) 2 pi), i.e.
  alpha = 2 pi f_c / (f_s + 2 pi f_c). :class:`IIRLowPass` runs it one sample at a time (the
  feature wrapper, the online estimator and the avoidance sources all use it); :func:`iir_lowpass`
  runs it over a recorded array.
"""

from __future__ import annotations

from typing import overload

import numpy as np
from scipy import signal


def check_cutoff(cutoff_hz: float, sample_hz: float) -> None:
    """ValueError unless a low-pass cutoff lies in (0, the Nyquist rate of ``sample_hz``)."""
    if not 0 < cutoff_hz < sample_hz / 2:
        raise ValueError(f"cutoff must be in (0, {sample_hz / 2:g}) Hz (the Nyquist rate), got {cutoff_hz}")


def zero_phase_lowpass(
    values: np.ndarray, cutoff_hz: float = 2.0, sample_hz: float = 20.0, order: int = 2
) -> np.ndarray:
    """Zero-phase Butterworth low-pass of ``values`` along axis 0 (time)."""
    check_cutoff(cutoff_hz, sample_hz)
    values = np.asarray(values, dtype=float)
    b, a = signal.butter(order, cutoff_hz, fs=sample_hz)
    pad = 3 * max(len(a), len(b))
    if values.shape[0] <= pad:
        raise ValueError(f"zero-phase filtering needs more than {pad} samples, got {values.shape[0]}")
    return signal.filtfilt(b, a, values, axis=0)


def iir_alpha(cutoff_hz: float, sample_hz: float = 20.0) -> float:
    """alpha of eq. (13) for a cutoff, by eq. (14)."""
    if cutoff_hz <= 0 or sample_hz <= 0:
        raise ValueError("cutoff and sample rate must be > 0")
    w = 2.0 * np.pi * cutoff_hz
    return float(w / (sample_hz + w))


class IIRLowPass:
    """Eq. (13), one sample at a time: ``y[k] = alpha u[k] + (1 - alpha) y[k-1]``.

    A sample is a number or an array (channels filtered independently); the arithmetic is done in
    the types given, so the caller decides the precision. Before the first sample the state is
    ``initial`` as set by :meth:`reset`; with none, the first output is the first sample itself.
    """

    def __init__(self, alpha: float):
        if not 0 < alpha <= 1:
            raise ValueError(f"alpha must be in (0, 1], got {alpha}")
        self.alpha = alpha
        self.reset()

    @classmethod
    def at_cutoff(cls, cutoff_hz: float, sample_hz: float = 20.0) -> IIRLowPass:
        """The filter of a cutoff, alpha by eq. (14)."""
        return cls(iir_alpha(cutoff_hz, sample_hz))

    def reset(self, initial: float | np.ndarray | None = None) -> None:
        """Forget the past; ``initial`` is y[-1] (None: start at the first sample)."""
        self.value = initial

    @overload
    def __call__(self, sample: float) -> float: ...
    @overload
    def __call__(self, sample: np.ndarray) -> np.ndarray: ...

    def __call__(self, sample: float | np.ndarray) -> float | np.ndarray:
        """Filter one sample; returns y[k] (also kept as ``value``)."""
        if self.value is None:
            self.value = sample
        else:
            self.value = self.alpha * sample + (1.0 - self.alpha) * self.value
        return self.value


def iir_lowpass(values: np.ndarray, alpha: float) -> np.ndarray:
    """Eq. (13) along axis 0, starting as if y[-1] = u[0] (no start-up transient)."""
    if not 0 < alpha <= 1:
        raise ValueError(f"alpha must be in (0, 1], got {alpha}")
    values = np.asarray(values, dtype=float)
    if len(values) == 0:
        return values.copy()
    # lfilter's state for y[k] = alpha u[k] + (1 - alpha) y[k-1] is (1 - alpha) y[k-1]
    out, _ = signal.lfilter([alpha], [1.0, alpha - 1.0], values, axis=0, zi=(1.0 - alpha) * values[:1])
    return out
