"""The array namespace of plain Python floats, so one implementation serves one and N vessels.

The per-substep formulas of the vessel (`hydrodynamics`, `thrusters`, `coupling`, `autopilot`)
use only arithmetic, ``abs`` and the functions of a namespace ``xp``: `FLOATS` for one vessel
in plain floats (fast in pure Python), ``numpy`` for a batch of N vessels in arrays of shape
(N,). They test no value with ``if``, so a batch gives the N single results (to the last bit
where numpy's and libm's functions agree).
"""

from __future__ import annotations

import math
import types

FLOATS = types.SimpleNamespace(
    cos=math.cos,
    sin=math.sin,
    hypot=math.hypot,
    arctan2=math.atan2,
    ceil=math.ceil,
    minimum=min,
    maximum=max,
    copysign=math.copysign,
    where=lambda condition, if_true, if_false: if_true if condition else if_false,
    logical_or=lambda a, b: bool(a or b),
)
"""``numpy``'s functions the vessel uses, for plain Python floats."""
