"""Statistics for comparing estimators: the almost stochastic order (ASO) test (paper eq. (12))."""

from ipe_gym.stats.aso import CORRECTIONS, aso, aso_matrix, corrected_confidence, violation_ratio

__all__ = ["CORRECTIONS", "aso", "aso_matrix", "corrected_confidence", "violation_ratio"]
