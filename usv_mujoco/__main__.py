"""``python -m usv_mujoco``: the ``usv-mujoco`` command, for where the console script is not
on PATH (a venv not activated, ``python -m`` habits)."""

import sys

from usv_mujoco.cli import main

sys.exit(main())
