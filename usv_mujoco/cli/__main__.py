"""``python -m usv_mujoco.cli``: the ``usv-mujoco`` command, as ``python -m usv_mujoco``."""

import sys

from usv_mujoco.cli import main

sys.exit(main())
