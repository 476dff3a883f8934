"""``python -m medrob_gym`` is the ``medrob`` command."""

import sys

from medrob_gym.cli import console

sys.exit(console())
