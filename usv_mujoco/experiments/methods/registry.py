"""The method registry: the one list of the paper's methods and the package's baselines.

Every entry point reads it: the CLI's choices, `evaluate`, `reproduce` (and its tables), sweeps
and the paper-figures columns. Adding a method is one `Method` entry here plus its agent code;
`usv_mujoco.experiments.methods.loaders` holds the loaders the entries name.

| method             | trains in            | learner                          | paper budget |
|--------------------|----------------------|----------------------------------|--------------|
| obstacle_avoidance | obstacle_avoidance   | PER-DDQN sub-agent "CA"          | 800          |
| goal_approaching   | goal_approaching     | PER-DDQN sub-agent "TA"          | 800          |
| ensemble           | path_planning        | PER-DDQN main agent over CA, TA  | 800          |
|                    |                      | (sees their proposals, our add.) |              |
| per_ddqn           | path_planning        | single-objective PER-DDQN        | 2400         |
| dueling_dqn        | path_planning        | dueling double DQN (uniform      | 2400         |
|                    |                      | replay)                          |              |
| linear_voting      | (uses CA and TA)     | min-max normalised Q sum         | -            |
| rank_voting        | (uses CA and TA)     | Borda rank sum                   | -            |
| astar_orca         | (no learning)        | A* + ORCA planner                | -            |
| random             | (no learning)        | uniform random course            | -            |
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

from agents.config import DQNConfig
from usv_mujoco.experiments.methods import loaders
from usv_mujoco.experiments.methods.switches import (
    DEFAULT_LEVERS,
    LEVER_VALUES,
    SCENE_SWITCHES,
    SETTING_VALUES,
    SWITCH_VALUES,
    Levers,
    ProfileRecord,
    Setting,
    recorded,
)
from usv_mujoco.suite.scenes import READINGS, Readings, named, scene_spec
from usv_mujoco.vessel.params import VesselParams


@dataclasses.dataclass(frozen=True)
class TrainingSpec:
    """How one trainable method is trained."""

    task: str
    """Suite task it trains in."""
    config: DQNConfig
    """Hyper-parameters (the paper's Table 2 where it gives them)."""
    episodes: int
    """The paper's training budget (episodes)."""


@dataclasses.dataclass(frozen=True)
class PaperFigures:
    """A method's row in the paper's Tables 3 and 4 (100 random episodes each)."""

    success_rate: float
    goal_rate: float
    avoidance_rate: float
    path_length_m: float
    rows: tuple[tuple[int, int], ...]
    """(table, row) of each of its rows: Table 3 (ensemble methods), Table 4 (path-planning
    methods); rows counted from 0 in the paper's order."""


@dataclasses.dataclass(frozen=True)
class Method:
    """One method: what it reads, how it is built and trained, and what the paper reports."""

    name: str
    """Registry key and CLI name."""
    summary: str
    """One line for help texts and reports."""
    load: loaders.Loader
    """Builds the policy (``reset()``, ``act(observation)``) from saved policies."""
    scene: str | None
    """The scene whose observation keys it reads (None: it reads none)."""
    training: TrainingSpec | None = None
    """How it is trained; None for methods that are not."""
    uses: tuple[str, ...] = ()
    """Other trained methods whose policies it loads (the ensemble's sub-agents)."""
    action_mode: str = "discrete"
    """The suite task's action mode it acts in: course indices, or a course in radians."""
    choice_names: tuple[str, ...] = ()
    """Names of the sub-agents it chooses between; its policy then has ``choose(obs)``."""
    sees_proposals: bool = False
    """A method with sub-agents: its main agent also observes each sub-agent's greedy action."""
    paper: PaperFigures | None = None
    """Its row in the paper's tables, if the paper evaluates it."""
    readings: Readings = READINGS["default"]
    """The scenes' readings it is trained and evaluated under (its profile's, `Profile.apply`)."""
    min_control_steps: int = 1
    """A method with sub-agents: control steps a chosen sub-agent keeps control at least
    (`agents.ensemble.ControlHold`; its profile's lever, `Levers`)."""

    @property
    def observation_keys(self) -> tuple[str, ...]:
        """Observation keys it reads; a task must provide them all."""
        return () if self.scene is None else scene_spec(self.scene, self.readings).observations

    @property
    def trained_policies(self) -> tuple[str, ...]:
        """The trained policies it needs: those it uses, then its own."""
        return (*self.uses, *((self.name,) if self.training else ()))


_TUNED = {"train_frequency": 4, "target_update_interval": 250}
"""Beyond Table 2, tuned here on the obstacle scene: one gradient update per 4 environment
steps and a target copy every 250 updates. With an update every step the greedy validation
success peaked at 0.8 and then collapsed to 0.14-0.34; with these it climbs to 0.94-1.0."""

# The paper's Table 2, per scene; everything not listed there keeps the DQNConfig default.
_OBSTACLE_SCENE = DQNConfig(learning_rate=5e-4, hidden_sizes=(64, 64, 32), batch_size=256)
_GOAL_SCENE = DQNConfig(learning_rate=1e-3, hidden_sizes=(32, 32, 16), batch_size=256)
_MAIN_SCENE = DQNConfig(learning_rate=5e-4, hidden_sizes=(32, 32, 16), batch_size=256)


def _config(base: DQNConfig, **changes: Any) -> DQNConfig:
    return dataclasses.replace(base, **_TUNED, **changes)


SUB_AGENTS = ("obstacle_avoidance", "goal_approaching")
"""The ensemble's sub-agents, in its action order."""
SUB_AGENT_NAMES = ("CA", "TA")
"""The paper's names of the sub-agents: collision avoidance, target approach."""

_METHODS = (
    Method(
        "obstacle_avoidance", "PER-DDQN collision-avoidance sub-agent (CA)",
        loaders.greedy_q, "obstacle_avoidance",
        TrainingSpec("obstacle_avoidance", _config(_OBSTACLE_SCENE, beta_anneal_steps=40_000),
                     800),
    ),
    Method(
        "goal_approaching", "PER-DDQN target-approach sub-agent (TA)",
        loaders.greedy_q, "goal_approaching",
        TrainingSpec("goal_approaching", _config(_GOAL_SCENE, beta_anneal_steps=45_000), 800),
    ),
    Method(
        "ensemble", "the paper's method: a PER-DDQN main agent choosing CA or TA",
        loaders.ensemble, "path_planning",
        TrainingSpec("path_planning", _config(_MAIN_SCENE, beta_anneal_steps=75_000), 800),
        uses=SUB_AGENTS, choice_names=SUB_AGENT_NAMES, sees_proposals=True,
        paper=PaperFigures(0.93, 0.96, 0.97, 17.96, rows=((3, 2), (4, 3))),
    ),
    Method(
        "linear_voting", "min-max normalised sum of CA's and TA's Q values",
        loaders.voting("linear"), "path_planning", uses=SUB_AGENTS,
        paper=PaperFigures(0.57, 0.63, 0.94, 16.98, rows=((3, 1),)),
    ),
    Method(
        "rank_voting", "Borda count of CA's and TA's Q values",
        loaders.voting("rank"), "path_planning", uses=SUB_AGENTS,
        paper=PaperFigures(0.52, 0.55, 0.91, 17.68, rows=((3, 0),)),
    ),
    Method(
        "per_ddqn", "single-objective PER-DDQN on the main scene",
        loaders.greedy_q, "path_planning",
        TrainingSpec("path_planning", _config(_MAIN_SCENE, epsilon_decay_steps=20_000,
                                              beta_anneal_steps=200_000), 2400),
        paper=PaperFigures(0.80, 0.98, 0.81, 18.57, rows=((4, 2),)),
    ),
    Method(
        "dueling_dqn", "single-objective dueling double DQN (uniform replay) on the main scene",
        loaders.greedy_q, "path_planning",
        TrainingSpec("path_planning", _config(_MAIN_SCENE, epsilon_decay_steps=20_000,
                                              beta_anneal_steps=200_000, dueling=True,
                                              prioritized=False), 2400),
        paper=PaperFigures(0.82, 0.97, 0.85, 18.32, rows=((4, 1),)),
    ),
    Method(
        "astar_orca", "A* path to the goal, ORCA against the observed obstacles",
        loaders.astar_orca, "path_planning", action_mode="course",
        paper=PaperFigures(0.42, 1.00, 0.42, 16.43, rows=((4, 0),)),
    ),
    Method("random", "uniformly random course, a floor for every other method",
           loaders.random_course, None),
)
"""The single-objective baselines get the paper's 3x budget and, scaled to it, a slower epsilon
decay and beta anneal (the paper keeps the main scene's: the ``baseline_schedules`` switch); the
dueling baseline is a dueling network with uniform replay (no PER) and, like every DQN here,
the double-DQN target (``double=True``; the paper says "dueling DQN"). The importance-sampling
exponent anneals over ``beta_anneal_steps`` environment steps, and a policy is the snapshot that
validated best, often before it ends, so beta need not reach 1 within a budget: the readings
table (`readings.readings_table`) gives it at each shipped policy's snapshot."""

BASELINES = ("per_ddqn", "dueling_dqn")
"""The single-objective baselines, whose exploration and PER schedules the
``baseline_schedules`` switch sets."""
MAIN_AGENT = "ensemble"
"""The method whose schedules are the main scene's (``baseline_schedules="main"``)."""

METHODS: dict[str, Method] = {m.name: m for m in _METHODS}
"""Every method, by name, in training order (a method's `uses` come before it)."""
TRAINABLE = tuple(name for name, m in METHODS.items() if m.training is not None)
"""Methods that are trained, in training order."""
PAPER_METHODS = tuple(name for name, m in METHODS.items() if m.paper is not None)
"""The methods of the paper's Tables 3 and 4: what `evaluate` and `reproduce` run by default."""


def paper_table(number: int) -> tuple[str, ...]:
    """The methods of the paper's Table 3 or 4, in the paper's row order."""
    rows = sorted((row, name) for name in PAPER_METHODS
                  for table, row in METHODS[name].paper.rows if table == number)
    if not rows:
        raise ValueError(f"the paper has no Table {number} of methods; valid tables: 3, 4")
    return tuple(name for _, name in rows)


def method(name: str, under: str | Profile | None = None) -> Method:
    """The method called ``name`` under profile ``under`` (default: the default profile, the
    entries of `METHODS`); unknown names list the valid ones."""
    try:
        entry = METHODS[name]
    except KeyError:
        raise ValueError(f"unknown method {name!r}; valid methods: {list(METHODS)}") from None
    return entry if under is None else profile(under).apply(entry)


@dataclasses.dataclass(frozen=True)
class Profile:
    """One reading of the paper's text wherever it needs one: the scenes' switches (`Readings`)
    and the methods', and the ensemble's `Levers`. `PROFILES` names the two the package ships;
    `with_switch` makes the one-switch (or one-lever) variants the ablations train."""

    name: str
    """Its name: ``default``, ``paper``, or a variant's ``<profile> with <switch>=<value>``."""
    scenes: Readings
    """The scenes' readings (main reward, obstacle-scene start, observations)."""
    dueling_double: bool
    """The dueling baseline uses the double-DQN target; False: the plain DQN target."""
    sees_proposals: bool
    """The ensemble's main agent also observes each sub-agent's greedy action; False: the
    state of eq. (5) only."""
    levers: Levers = DEFAULT_LEVERS
    """The ensemble's levers (both named profiles: the defaults)."""
    baseline_schedules: str = "own"
    """The single-objective baselines' epsilon decay and beta anneal: ``own`` (scaled to their
    3x budget, the registry's), or ``main``: the main agent's, as Section 5.2 prints."""
    loss: str = "huber"
    """Every learner's TD loss (`agents.config.DQNConfig.loss`): ``huber``, or ``squared`` as
    Section 2.2 prints."""

    def switches(self) -> dict[str, Setting]:
        """Every switch by name, with its value."""
        return {**dataclasses.asdict(self.scenes), "dueling_double": self.dueling_double,
                "sees_proposals": self.sees_proposals,
                "baseline_schedules": self.baseline_schedules, "loss": self.loss}

    def settings(self) -> dict[str, Setting]:
        """Every switch and lever by name, with its value."""
        return {**self.switches(), **dataclasses.asdict(self.levers)}

    def summary(self) -> ProfileRecord:
        """The profile as results record it: its name, switches, and the levers it moved."""
        return ProfileRecord(self.name, recorded(self.switches()), self.levers.moved())

    def record(self) -> dict[str, object]:
        """The profile as a manifest records it (`ProfileRecord.to_json`)."""
        return self.summary().to_json()

    def with_switch(self, switch: str, value: Setting) -> Profile:
        """This profile with one switch (or lever) set to ``value``."""
        if switch not in SETTING_VALUES:
            raise ValueError(f"unknown switch {switch!r}; valid switches: {list(SWITCH_VALUES)}, "
                             f"levers: {list(LEVER_VALUES)}")
        values = SETTING_VALUES[switch]
        if not any(value == v and type(value) is type(v) for v in values):
            raise ValueError(f"{switch} takes {list(values)}, got {value!r}")
        name = f"{self.name} with {switch}={value}"
        if switch in SCENE_SWITCHES:
            return dataclasses.replace(self, name=name,
                                       scenes=dataclasses.replace(self.scenes, **{switch: value}))
        if switch in LEVER_VALUES:
            return dataclasses.replace(self, name=name,
                                       levers=dataclasses.replace(self.levers, **{switch: value}))
        return dataclasses.replace(self, name=name, **{switch: value})

    def apply(self, entry: Method) -> Method:
        """The registry entry ``entry`` under this profile."""
        if entry.training is not None and entry.uses:
            entry = dataclasses.replace(entry, sees_proposals=self.sees_proposals,
                                        min_control_steps=self.levers.min_control_steps)
        training = entry.training
        if training is not None:
            config = dataclasses.replace(training.config, loss=self.loss)
            if config.dueling:
                config = dataclasses.replace(config, double=self.dueling_double)
            if entry.name in BASELINES and self.baseline_schedules == "main":
                main = METHODS[MAIN_AGENT].training.config
                config = dataclasses.replace(config, epsilon_decay_steps=main.epsilon_decay_steps,
                                             beta_anneal_steps=main.beta_anneal_steps)
            training = dataclasses.replace(training, config=config)
        if training is not None and entry.name in SUB_AGENTS and self.levers.sub_agent_episodes:
            training = dataclasses.replace(training, episodes=self.levers.sub_agent_episodes)
        return dataclasses.replace(entry, training=training, readings=self.scenes)

    def bearing_on(self, name: str) -> tuple[str, ...]:
        """The switches and levers that change how method ``name`` is trained (its config and
        budget, what its main agent sees and how long a choice holds, its training scene):
        those its saved policy must agree on."""
        def trained(profile: Profile) -> tuple:
            entry = profile.apply(METHODS[name])
            if entry.training is None:
                return ()
            return (entry.training, entry.sees_proposals, entry.min_control_steps,
                    scene_spec(entry.training.task, entry.readings))

        own = trained(self)
        return tuple(switch for switch, values in SETTING_VALUES.items()
                     if any(trained(self.with_switch(switch, v)) != own for v in values))


PROFILES: dict[str, Profile] = {
    "default": Profile("default", READINGS["default"], dueling_double=True, sees_proposals=True),
    "paper": Profile("paper", READINGS["paper"], dueling_double=False, sees_proposals=False),
}
"""The package's choices, and the paper's text as printed (its reading where it needs one)."""


def profile(value: str | Profile | None) -> Profile:
    """``value`` as a `Profile`: a profile's name, a `Profile`, or None (the default)."""
    return named(value, PROFILES, Profile)


def check_methods(names: Sequence[str], valid: Iterable[str] | None = None) -> tuple[str, ...]:
    """``names`` as a tuple, if each is a known (or ``valid``) method and none repeats."""
    allowed = list(METHODS if valid is None else valid)
    names = tuple(names)
    if not names:
        raise ValueError(f"give at least one method; valid methods: {allowed}")
    for name in names:
        if name not in allowed:
            raise ValueError(f"unknown method {name!r}; valid methods: {allowed}")
    repeated = sorted({n for n in names if names.count(n) > 1})
    if repeated:
        raise ValueError(f"methods must be distinct, got {list(names)} (repeated: {repeated})")
    return names


def trained_policies(names: Iterable[str]) -> tuple[str, ...]:
    """The trained policies the methods ``names`` need, in training order."""
    needed = {p for name in names for p in method(name).trained_policies}
    return tuple(name for name in TRAINABLE if name in needed)


def load_policy(
    name: str,
    policies_dir: str | os.PathLike[str] | None = None,
    seed: int = 0,
    vessel: VesselParams | None = None,
    policy_vessel: VesselParams | None = None,
    under: str | Profile | None = None,
    allow_other_profile: bool = False,
) -> Any:
    """The policy of method ``name`` (``reset()``, ``act(observation)``), built by its loader.

    ``policies_dir`` holds the saved policies (default: the ones shipped for the profile
    ``under``, `loaders.SHIPPED_DIRS`); ``vessel`` (default:
    the paper preset) is the vessel the policy drives, and sizes the A* + ORCA planner's hull;
    ``policy_vessel`` (default: ``vessel``) the one its networks must have been trained on: a
    robustness study drives a policy trained on one vessel on another, and says so. ``under``
    is the profile it is evaluated under (default: the default profile): a policy trained
    under another one is refused unless ``allow_other_profile``.
    """
    chosen = profile(under)
    entry = method(name, chosen)
    vessel = vessel or VesselParams.preset()
    context = load_context(policies_dir, seed, vessel, policy_vessel or vessel, chosen,
                           allow_other_profile)
    return entry.load(entry, context)


def load_context(policies_dir: str | os.PathLike[str] | None, seed: int, vessel: VesselParams,
                 policy_vessel: VesselParams, under: Profile,
                 allow_other_profile: bool = False) -> loaders.LoadContext:
    """What a loader may use to build a policy evaluated under profile ``under`` (the
    registry's entries under it; a manifest without a profile read as the default's)."""
    return loaders.LoadContext(
        policies_dir=(Path(policies_dir) if policies_dir
                      else loaders.default_policies_dir(under.name)),
        seed=seed,
        vessel=vessel,
        methods={n: under.apply(m) for n, m in METHODS.items()},
        policy_vessel=policy_vessel,
        profile=under,
        unrecorded_profile=PROFILES["default"],
        profiles=tuple(PROFILES.values()),
        allow_other_profile=allow_other_profile,
    )
