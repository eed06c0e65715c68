"""The readings table: every setting the paper's text prints, needs a reading for, or leaves out,
beside what the ``paper`` and ``default`` profiles do.

Each row quotes the paper (with its section) and marks the setting **printed** (the text gives
it; both profiles follow it unless the row names the switch that departs), **reading** (the text
needs one: ours is stated), or **not printed** (the package chooses). The two profiles' columns
are read from the code that sets them (the registry's configs and budgets, the scenes, the
constants, the vessel preset, the shipped policies' manifests), never typed here; only the
quotes are. `readings_table` writes it for the manual (``docs/concepts/readings.md``, checked by
``docs/generate.py --check``) and the report.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

from usv_mujoco.experiments.methods import loaders, registry
from usv_mujoco.experiments.methods.switches import SWITCH_READINGS
from usv_mujoco.io import read_json
from usv_mujoco.suite import constants
from usv_mujoco.suite.core import TERMS
from usv_mujoco.suite.observations import observation_spec
from usv_mujoco.suite.scenes import scene_spec
from usv_mujoco.suite.views import scene_view
from usv_mujoco.vessel.params import VesselParams

PRINTED, READING, NOT_PRINTED = "printed", "reading", "not printed"
"""How the paper gives a setting."""
PROFILE_NAMES = ("paper", "default")
"""The table's profile columns, in order."""
SCENE_ORDER = ("obstacle_avoidance", "goal_approaching", "path_planning")
"""The paper's scenes in its order: CA's, TA's, the main scene."""
PRINTED_SIZES = (8, 3, 9)
"""The observation sizes Section 4.2.2 (2) prints for the scenes of `SCENE_ORDER`."""


@dataclasses.dataclass(frozen=True)
class Row:
    """One setting: the paper's words, how it gives it, and what a profile does."""

    setting: str
    """What is set."""
    paper: str
    """The paper's text (a quote and its section), or what it leaves out."""
    status: str
    """`PRINTED`, `READING` or `NOT_PRINTED` (with what departs, where a profile does)."""
    value: Callable[[registry.Profile], str]
    """What the profile does, read from the code."""


def _config(method: str, profile: registry.Profile):
    return registry.method(method, profile).training.config


def _number(value: float) -> str:
    return f"{value:g}"


def _schedules(profile: registry.Profile) -> str:
    def one(method: str) -> str:
        c = _config(method, profile)
        beta = f", beta 0.4 -> 1 over {c.beta_anneal_steps:,}" if c.prioritized else ""
        return f"{method}: epsilon over {c.epsilon_decay_steps:,}{beta}"
    return "; ".join(one(m) for m in (registry.MAIN_AGENT, *registry.BASELINES)) + " env steps"


def _table2(profile: registry.Profile) -> str:
    parts = []
    for method in (*registry.SUB_AGENTS, registry.MAIN_AGENT):
        c = _config(method, profile)
        parts.append(f"{method}: {_number(c.learning_rate)}, {c.batch_size}, {c.gamma}, "
                     f"{list(c.hidden_sizes)}")
    return "; ".join(parts)


def _same_for_all(field: str) -> Callable[[registry.Profile], str]:
    def value(profile: registry.Profile) -> str:
        values = {getattr(_config(m, profile), field) for m in registry.TRAINABLE}
        return ", ".join(map(str, sorted(values))) + " (every learner)"
    return value


def _loss(profile: registry.Profile) -> str:
    losses = {_config(m, profile).loss for m in registry.TRAINABLE}
    deltas = {_config(m, profile).huber_delta for m in registry.TRAINABLE}
    return ", ".join(f"Huber (delta {_number(min(deltas))})" if loss == "huber" else
                     "squared TD error" for loss in sorted(losses)) + " (every learner)"


def _budgets(profile: registry.Profile) -> str:
    return "; ".join(f"{m}: {registry.method(m, profile).training.episodes}"
                     for m in registry.TRAINABLE)


def _replay(profile: registry.Profile) -> str:
    return "; ".join(f"{m}: {'prioritised' if _config(m, profile).prioritized else 'uniform'}"
                     for m in registry.BASELINES)


def _sizes(profile: registry.Profile) -> str:
    sizes = []
    for name in SCENE_ORDER:
        view = scene_view(name, profile.scenes)
        sizes.append(str(view.size(observation_spec(view.keys))))
    return f"({', '.join(sizes)}) for CA's, TA's and the main scene"


def _beta_at_snapshot(profile: registry.Profile) -> str:
    """Beta where each shipped policy of a PER learner was snapshotted (its manifest's
    environment steps against its anneal)."""
    root = loaders.default_policies_dir(profile.name)
    parts = []
    for method in registry.TRAINABLE:
        c = _config(method, profile)
        path = root / method / "manifest.json"
        if not c.prioritized or not path.is_file():
            continue
        steps = read_json(path)["env_steps"]
        beta = min(1.0, c.per_beta_start + (1.0 - c.per_beta_start) * steps / c.beta_anneal_steps)
        parts.append(f"{method} {beta:.2f} ({steps:,} / {c.beta_anneal_steps:,})")
    return "; ".join(parts) or "no shipped policies"


def _eq7(profile: registry.Profile) -> str:
    r = scene_spec("goal_approaching", profile.scenes).rewards
    return f"{_number(r.progress_gain)} (d_prev - d) - {_number(r.step_cost)} per step"


def _precedence(profile: registry.Profile) -> str:
    return " > ".join(TERMS) + " (the first case that applies)"


def _arena(profile: registry.Profile) -> str:
    r = scene_spec("path_planning", profile.scenes).rewards
    half = _number(constants.ARENA_HALF_SIZE_M)
    return (f"[-{half}, {half}] m square; leaving it ends the episode as a collision "
            f"({_number(r.collision)} in the main scene)")


def _vessel(profile: registry.Profile) -> str:
    vessel = VesselParams.preset()
    return (f"a vessel with inertia (preset `paper`, hull radius {_number(vessel.hull_radius)} "
            f"m) that an autopilot steers to the commanded course at "
            f"{_number(constants.CRUISE_SPEED_M_S)} m/s")


def _switch(name: str) -> Callable[[registry.Profile], str]:
    def value(profile: registry.Profile) -> str:
        ours = profile.switches()[name]
        return f"`{name}={ours}`"
    return value


def _courses(profile: registry.Profile) -> str:
    degrees = ", ".join(_number(round(math.degrees(c), 6)) for c in constants.ACTION_COURSES_RAD)
    return f"{degrees} deg from +x (the forward half plane)"


def _constant(text: Callable[[], str]) -> Callable[[registry.Profile], str]:
    return lambda profile: text()


_NOT_SHIPPED = ("the shipped policies and their 8-seed records were trained without it, and "
                "following it means retraining 8 seeds of every method it bears on")
"""Why `paper` does not follow the two printed settings that are switches."""

ROWS: tuple[Row, ...] = (
    Row("Hyper-parameters (lr, batch, discount, FC)",
        "Table 2: obstacle scene 0.0005, 256, 0.99, [64, 64, 32]; goal 0.001, 256, 0.99, "
        "[32, 32, 16]; main 0.0005, 256, 0.99, [32, 32, 16] (Section 4.2.2)", PRINTED, _table2),
    Row("Training budgets (episodes)",
        "\"After 800 times of training\" (4.3); \"The training times of PER-DDQN are 2400 "
        "times\" (5.2); dueling DQN's not printed", READING + ": dueling DQN gets PER-DDQN's",
        _budgets),
    Row("The baselines' exploration and PER schedules",
        "\"other hyperparameters are consistent with the method's parameter setting in the "
        "main scene\" (5.2)", PRINTED + "; not followed by either profile: " + _NOT_SHIPPED
        + " (turn on: `--switch baseline_schedules=main`)", _schedules),
    Row("TD loss",
        "\"L_i(theta_i) = E[(y_i - Q(s, a; theta_i))^2]\" (2.2)",
        PRINTED + "; not followed by either profile: " + _NOT_SHIPPED
        + " (turn on: `--switch loss=squared`)", _loss),
    Row("Gradient clip (global norm)", "not printed", NOT_PRINTED, _same_for_all("max_grad_norm")),
    Row("Environment steps per gradient update", "not printed", NOT_PRINTED,
        _same_for_all("train_frequency")),
    Row("Gradient updates per target copy",
        "\"a target network that is frozen for a number of iterations\" (2.2)", NOT_PRINTED,
        _same_for_all("target_update_interval")),
    Row("Replay size, first update (env steps)", "not printed", NOT_PRINTED,
        lambda p: f"{_same_for_all('buffer_capacity')(p)}; "
                  f"{_same_for_all('learning_starts')(p)}"),
    Row("Beta where the shipped policy was snapshotted", "not printed (PER's beta, 3.1)",
        NOT_PRINTED, _beta_at_snapshot),
    Row("The baselines' replay", "\"PER-DDQN\", \"dueling DQN\" (5.2)",
        READING + ": dueling DQN without PER", _replay),
    Row("Vessel", "\"set its radius to 0.5 m and the maximum speed to 1 m/s\" (4.2.1)",
        READING + ": a vessel, not a point", _vessel),
    Row("Decision step", "not printed", NOT_PRINTED,
        _constant(lambda: f"{_number(constants.CONTROL_TIMESTEP_S)} s")),
    Row("Episode time limit", "not printed", NOT_PRINTED,
        _constant(lambda: f"{_number(constants.TIME_LIMIT_S)} s")),
    Row("Courses", "\"5 directions divided evenly\" (4.2.2 (1), Figure 8)", READING, _courses),
    Row("Goal's y", "\"a rectangle with a length of 5 m and a width of 1 m\", x in [-5, 5] m "
        "(4.2.1 (2)); its y not printed", READING + " (Figures 5, 7)",
        _constant(lambda: f"{_number(constants.GOAL_CENTRE_Y_M)} m")),
    Row("Obstacles' speed", "\"the maximum speed to 1 m/s\" (4.2.1 (1))",
        READING + ": they cruise at it",
        _constant(lambda: f"{_number(constants.OBSTACLE_MAX_SPEED_M_S)} m/s")),
    Row("The arena's edge", "not printed", NOT_PRINTED, _arena),
    Row("Reward precedence", "eqs. (6)-(8) list near miss, collision, +1.5, else; which applies "
        "first is not printed", READING, _precedence),
    Row("Eq. (7)'s progress term", "\"0.2 * (pre_dist) - 0.005\" (4.2.2 (3))",
        READING + ": the distance gained, as eq. (8)", _eq7),
    Row("Observation sizes", "\"8\", \"3\", \"9\" (4.2.2 (2)), which eqs. (3)-(5)'s positions "
        "at t-2, t-1, t do not give", READING + ": eqs. (3)-(5), not the sizes", _sizes),
    *(Row(f"Switch `{name}`", printed, READING if printed.startswith("reading") else PRINTED,
          _switch(name))
      for name, (_, printed) in SWITCH_READINGS.items()
      if name not in ("baseline_schedules", "loss")),
)
"""The table's rows; the switches' own rows quote `SWITCH_READINGS` (the profiles' table)."""


def readings_table() -> str:
    """The readings table as Markdown: setting, the paper, how it gives it, each profile."""
    profiles = [registry.PROFILES[name] for name in PROFILE_NAMES]
    lines = ["| setting | the paper | given | `paper` | `default` |", "|---|---|---|---|---|"]
    for row in ROWS:
        cells = [row.setting, row.paper, row.status, *(row.value(p) for p in profiles)]
        lines.append("| " + " | ".join(cell.replace("|", "\\|") for cell in cells) + " |")
    return "\n".join(lines)


def profile_table() -> str:
    """The manual's table of the switches: each one's value and reason in either profile."""
    default, paper = registry.PROFILES["default"].switches(), registry.PROFILES["paper"].switches()
    lines = ["| switch | `default` | `paper` |", "|---|---|---|"]
    for switch, (why, printed) in SWITCH_READINGS.items():
        lines.append(f"| `{switch}` | `{default[switch]}`: {why} | `{paper[switch]}`: {printed} |")
    return "\n".join(lines)
