"""Flights and datasets: trajectory generators, parallel dataset collection to Parquet, the
registry of input configurations and the loader that turns a dataset into training arrays."""

from ipe_gym.data.collection import collect, read_dataset
from ipe_gym.data.inputs import InputConfiguration, load_inputs, load_registry
from ipe_gym.data.trajectories import TRAJECTORIES, Surface, make_trajectory

__all__ = ["TRAJECTORIES", "InputConfiguration", "Surface", "collect", "load_inputs", "load_registry",
           "make_trajectory", "read_dataset"]
