"""The manual's tables of the tasks, actions, observations and rewards, written from the code.

Each function returns a Markdown table read from the one place its facts live (`tasks.TASKS`,
`scenes.scene_spec`, `observations.ENTRIES`, `constants`), so no number in the manual or in a
docstring is copied by hand; ``python docs/generate.py`` writes them into the pages and
``tests/test_docs.py`` fails when a page differs from what these functions write.
"""

from __future__ import annotations

import math

import numpy as np

from usv_mujoco.suite import constants
from usv_mujoco.suite.observations import ENTRIES
from usv_mujoco.suite.scenes import SCENES, Objective, Readings, SceneSpec, scene_spec
from usv_mujoco.suite.task_table import MAX_EPISODE_STEPS, TASKS
from usv_mujoco.suite.views import spec_view
from usv_mujoco.vessel.params import VesselParams

PAPER_EQUATIONS = {"obstacle_avoidance": "(6)", "goal_approaching": "(7)",
                   "path_planning": "(8)"}
"""The paper's equation of each scene's reward."""

CONTENTS = {
    "usv_positions": "own (x, y) at t-2, t-1, t",
    "heading": "(cos psi, sin psi) of the hull",
    "body_velocity": "surge u (m/s), sway v (m/s), yaw rate r (rad/s)",
    "obstacle_positions": "per obstacle, (x, y) at t-2, t-1, t as sensed",
    "goal_offset": "goal centre minus own position at t",
    "goal_position": "goal centre (x, y) at t",
}
"""What each observation entry of `observations.ENTRIES` holds (world frame, metres)."""


def _table(header: tuple[str, ...], rows: list[tuple[str, ...]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def _number(value: float) -> str:
    return f"{value:g}"


def task_table() -> str:
    """Every task of the ``usv`` domain: its scene, what the scene holds and its tags."""
    rows = []
    for entry in TASKS.values():
        spec = SCENES[entry.scene]
        rows.append((f"`{entry.name}`", f"`{entry.scene}`",
                     "3" if spec.has_obstacles else "none", "yes" if spec.has_goal else "no",
                     PAPER_EQUATIONS[entry.scene], ", ".join(entry.tags), entry.summary))
    return _table(("task", "scene", "obstacles", "goal", "reward eq.", "tags", "what it is"),
                  rows)


def action_table() -> str:
    """The discrete actions: the course each asks the autopilot for, and for how long."""
    rows = [(str(k), f"{math.degrees(course):g}", _direction(course))
            for k, course in enumerate(constants.ACTION_COURSES_RAD)]
    caption = (f"Each action holds its course at {_number(constants.CRUISE_SPEED_M_S)} m/s for "
               f"one {_number(constants.CONTROL_TIMESTEP_S)} s control step "
               f"({round(constants.CONTROL_TIMESTEP_S / constants.PHYSICS_TIMESTEP_S)} physics "
               f"substeps of {_number(constants.PHYSICS_TIMESTEP_S)} s); an episode's "
               f"{_number(constants.TIME_LIMIT_S)} s are {MAX_EPISODE_STEPS} steps.")
    return _table(("action", "course (deg from east, counter-clockwise)", "heading for"),
                  rows) + "\n\n" + caption


def _direction(course_rad: float) -> str:
    names = {0: "east", 45: "north-east", 90: "north (the goal's side)", 135: "north-west",
             180: "west"}
    return names.get(round(math.degrees(course_rad)), "")


def _scaled_bounds(spec: SceneSpec) -> dict[str, float]:
    """Each entry's bound in the learners' scaled view: the view is linear, so an output's
    bound is the sum of what every raw element at its own bound contributes."""
    shapes = {key: ENTRIES[key][0] for key in spec.observations}
    sizes = {key: math.prod(shape) for key, shape in shapes.items()}
    raw = np.concatenate([np.full(sizes[key], ENTRIES[key][1]) for key in shapes])
    corners, start = {}, 0
    for key, shape in shapes.items():
        corners[key] = np.diag(raw)[:, start:start + sizes[key]].reshape(len(raw), *shape)
        start += sizes[key]
    scaled = np.abs(spec_view(spec).batch(corners).astype(np.float64)).sum(axis=0)
    bounds, start = {}, 0
    for key in shapes:
        bounds[key] = float(scaled[start:start + sizes[key]].max())
        start += sizes[key]
    return bounds


def observation_table(profile: str | Readings | None = None) -> str:
    """The observation entries of the scenes under ``profile``: shape, bounds (raw and in the
    learners' scaled view) and which scenes observe them, in the main scene's order."""
    specs = {name: scene_spec(name, profile) for name in SCENES}
    keys = [key for key in ENTRIES if any(key in s.observations for s in specs.values())]
    scaled = {}
    for spec in specs.values():
        scaled.update(_scaled_bounds(spec))
    rows = []
    for key in keys:
        shape, bound = ENTRIES[key]
        scenes = ", ".join(f"`{name}`" for name, s in specs.items() if key in s.observations)
        rows.append((f"`{key}`", str(shape), CONTENTS[key], f"+-{_number(bound)}",
                     f"+-{scaled[key]:.3g}", scenes))
    return _table(("key", "shape", "content", "raw bound", "scaled bound", "scenes"), rows)


def layout_table(profile: str | Readings | None = None) -> str:
    """Where each entry lies in a scene's flat observation (raw and scaled alike)."""
    specs = {name: scene_spec(name, profile) for name in SCENES}
    keys = [key for key in ENTRIES if any(key in s.observations for s in specs.values())]
    slices = {}
    for name, spec in specs.items():
        start = 0
        for key in spec.observations:
            size = math.prod(ENTRIES[key][0])
            slices[name, key] = f"{start}:{start + size}"
            start += size
        slices[name, None] = str(start)
    rows = [(f"`{key}`", str(ENTRIES[key][0]),
             *(slices.get((name, key), "-") for name in specs)) for key in keys]
    rows.append(("length", "", *(slices[name, None] for name in specs)))
    return _table(("key", "shape", *(f"`{name}`" for name in specs)), rows)


def reward_table(profile: str | Readings | None = None,
                 vessel: VesselParams | None = None) -> str:
    """Each scene's reward under ``profile`` for ``vessel`` (default: the paper preset), case
    by case; the first case that applies counts. d is the centre distance to the nearest
    obstacle, or in a goal scene's progress term the distance to the goal rectangle."""
    vessel = vessel or VesselParams.preset("paper")
    contact = vessel.hull_radius + constants.OBSTACLE_RADIUS_M
    rows = []
    for name in SCENES:
        spec = scene_spec(name, profile)
        rewards = spec.rewards
        if spec.has_obstacles:
            collision = (f"{_number(rewards.collision)} (d <= {_number(contact)} m, or "
                         f"leaving the arena)")
            near = (f"{_number(rewards.near_miss)} ({_number(contact)} < d < "
                    f"{_number(contact + constants.NEAR_MISS_MARGIN_M)} m)")
        else:
            collision, near = f"{_number(rewards.collision)} (leaving the arena)", "n/a"
        if rewards.bonus_on_passing:
            when = ("once, on first getting north of every obstacle; reaching the goal ends the "
                    "episode with the progress term")
        elif spec.objective is Objective.PASS_OBSTACLES:
            when = "north of every obstacle"
        else:
            when = "touching the goal"
        moved = "(y - y_prev)" if spec.objective is Objective.PASS_OBSTACLES else "(d_prev - d)"
        rows.append((f"`{name}` {PAPER_EQUATIONS[name]}", collision,
                     f"+{_number(rewards.success)} ({when})", near,
                     f"{_number(rewards.progress_gain)} {moved} - {_number(rewards.step_cost)}"))
    return _table(("scene (eq.)", "collision", "success", "near miss", "otherwise: progress"),
                  rows)
