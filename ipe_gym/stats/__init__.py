"""Statistics for comparing estimators: the almost stochastic order (ASO) test (paper eq. (12))."""

from ipe_gym.stats.aso import aso, aso_matrix, violation_ratio

__all__ = ["aso", "aso_matrix", "violation_ratio"]
