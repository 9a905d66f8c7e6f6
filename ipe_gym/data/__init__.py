"""Flights and datasets: trajectory generators, parallel dataset collection to Parquet, the
registry of input configurations, the loader that turns a dataset into training arrays, and the
Minari export (``export_minari``; Minari itself is the ``minari`` extra, imported when it runs)."""

from ipe_gym.data.collection import collect, read_dataset
from ipe_gym.data.inputs import InputConfiguration, load_inputs, load_registry
from ipe_gym.data.minari_export import export_minari
from ipe_gym.data.trajectories import TRAJECTORIES, Surface, make_trajectory

__all__ = [
    "TRAJECTORIES",
    "InputConfiguration",
    "Surface",
    "collect",
    "export_minari",
    "load_inputs",
    "load_registry",
    "make_trajectory",
    "read_dataset",
]
