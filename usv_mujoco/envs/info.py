"""The ``info`` of the Gymnasium environments: flat numbers, the same keys on every step.

| key                   | type  | meaning                                                        |
|-----------------------|-------|----------------------------------------------------------------|
| is_success            | bool  | the scene's success (goal reached without collision; OA: above |
|                       |       | every obstacle without collision); True only on the step that  |
|                       |       | ends a successful episode                                      |
| collided              | bool  | an obstacle (or the arena's edge) was touched this episode     |
| left_arena            | bool  | the vessel left the arena                                      |
| goal_reached          | bool  | the vessel touched the goal rectangle                          |
| obstacles_passed      | bool  | the vessel got above every obstacle before any collision       |
| steps                 | int   | control steps taken in this episode                            |
| time_s                | float | episode time (s)                                               |
| path_length_m         | float | distance travelled over ground (m)                             |
| time_to_goal_s        | float | when the goal was reached (s); inf until then (the suite's NaN:|
|                       |       | NaN != NaN would make equal episodes' infos differ)            |
| min_clearance_m       | float | least hull-obstacle surface distance (m); inf without obstacles|
| reward_collision, ... | float | the step's reward by case (collision, success, near_miss,      |
|                       |       | progress); 0.0 for the cases that did not apply                |

``reset`` gives the same keys (the new episode's values, rewards 0). A vector environment gives
Gymnasium's vector form: each key an array (N,) and ``_key`` its mask, all True.
"""

from __future__ import annotations

import itertools

import numpy as np

from usv_mujoco.suite.core import TERMS, SceneCore

REWARD_KEYS = tuple(f"reward_{term}" for term in TERMS)
"""The reward breakdown's keys, in `usv_mujoco.suite.core.TERMS` order."""


def info_arrays(core: SceneCore) -> dict[str, np.ndarray]:
    """Every environment's info entries, arrays (E,) of bool, int64 or float64."""
    spec, flags = core.spec, core.flags
    info = {"is_success": spec.success(flags["obstacles_passed"], flags["goal_reached"],
                                       flags["collided"])}
    info.update((name, values.copy()) for name, values in flags.items())
    info["time_to_goal_s"][np.isnan(info["time_to_goal_s"])] = np.inf
    info.update(zip(REWARD_KEYS, core.terms.T.copy(), strict=True))
    return info


def single_info(core: SceneCore) -> dict[str, bool | int | float]:
    """The info of a one-environment core, as plain Python values."""
    return {key: values[0].item() for key, values in info_arrays(core).items()}


def vector_info(core: SceneCore) -> dict[str, np.ndarray]:
    """A batch's info in Gymnasium's vector form: each key an array (N,), ``_key`` its mask."""
    info = info_arrays(core)
    every = np.ones(core.envs, dtype=bool)
    return dict(itertools.chain.from_iterable(
        ((key, values), (f"_{key}", every.copy())) for key, values in info.items()))
