"""Features of the flight signals: Shannon information and pseudo-entropy against an obstacle-free
Gaussian baseline (paper eqs. (6)-(10)), low-pass filters (eqs. (13)-(14)), offline on arrays and
online as Gymnasium observation wrappers."""

from ipe_gym.features.baseline import GaussianBaseline, fit_baseline
from ipe_gym.features.filters import IIRLowPass, iir_alpha, iir_lowpass, zero_phase_lowpass
from ipe_gym.features.information import information, pseudo_entropy
from ipe_gym.features.wrappers import InformationObservation, LowPassObservation, PseudoEntropyObservation

__all__ = [
    "GaussianBaseline",
    "IIRLowPass",
    "InformationObservation",
    "LowPassObservation",
    "PseudoEntropyObservation",
    "fit_baseline",
    "iir_alpha",
    "iir_lowpass",
    "information",
    "pseudo_entropy",
    "zero_phase_lowpass",
]
