"""Distance estimators: the paper's small DNNs trained as batched ensembles, the accuracy of
eq. (11) with its scale and the constant predictor, the power-model baseline of Gao et al., and
the split by trial."""

from ipe_gym.learning.accuracy import (
    AccuracyScale,
    accuracy,
    accuracy_scale,
    constant_predictor,
    mean_absolute_error,
    summarize,
    summarize_errors,
)
from ipe_gym.learning.ensemble import Ensemble, TrainSettings, train_ensemble
from ipe_gym.learning.power_model import PowerModel
from ipe_gym.learning.split import split_by_trial

__all__ = [
    "AccuracyScale",
    "Ensemble",
    "PowerModel",
    "TrainSettings",
    "accuracy",
    "accuracy_scale",
    "constant_predictor",
    "mean_absolute_error",
    "split_by_trial",
    "summarize",
    "summarize_errors",
    "train_ensemble",
]
