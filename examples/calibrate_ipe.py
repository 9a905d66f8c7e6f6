"""Print the hover-command vs d/R table that shows the IPE defaults meet the paper's magnitudes
(section II, Fig. 2): about 10 % less command at d/R = 1.2 above the ground, half that under a
ceiling, a 7 % change of the near-minus-far pair difference beside a wall, under 1 % by 8R.

    python examples/calibrate_ipe.py            # same as: ipe-gym calibrate
"""

import argparse

from ipe_gym.calibration import DEFAULT_RATIOS, SURFACES, calibrate, format_table

if __name__ == "__main__":
    argparse.ArgumentParser(description=__doc__.split("\n\n")[0]).parse_args()  # --help; no stray arguments
    for surface in SURFACES:
        print(format_table(calibrate(surface, DEFAULT_RATIOS)))
        print()
