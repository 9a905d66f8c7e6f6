"""The surfaces a vehicle feels, in the order every distance vector, dataset column and estimator
output uses: the surface below (ground), above (ceiling) and beside (wall)."""

from typing import Literal

SURFACES = ("ground", "ceiling", "wall")
Surface = Literal[SURFACES]  # the type of a config value naming one of them
