"""The surfaces a vehicle feels, in the order every distance vector, dataset column and estimator
output uses: the surface below (ground), above (ceiling) and beside (wall)."""

SURFACES = ("ground", "ceiling", "wall")
