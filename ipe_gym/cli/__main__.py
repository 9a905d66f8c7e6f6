"""``python -m ipe_gym.cli``: the ``ipe-gym`` command."""

import sys

from ipe_gym.cli import main

sys.exit(main())
