"""The surfaces a vehicle feels, in the order every distance vector, dataset column and estimator
output uses: the surface below (ground), above (ceiling) and beside (wall)."""

from typing import Literal, get_args

Surface = Literal["ground", "ceiling", "wall"]  # the type of a config value naming one of them
#: The surfaces in the order of every distance vector, dataset column and estimator output.
SURFACES: tuple[str, ...] = get_args(Surface)
