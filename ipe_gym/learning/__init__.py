"""Distance estimators: the paper's small DNNs trained as batched ensembles, the accuracy of
eq. (11), the power-model baseline of Gao et al., and the split by trial."""

from ipe_gym.learning.accuracy import accuracy, summarize
from ipe_gym.learning.ensemble import Ensemble, TrainSettings, train_ensemble
from ipe_gym.learning.power_model import PowerModel
from ipe_gym.learning.split import split_by_trial

__all__ = ["Ensemble", "PowerModel", "TrainSettings", "accuracy", "split_by_trial", "summarize", "train_ensemble"]
