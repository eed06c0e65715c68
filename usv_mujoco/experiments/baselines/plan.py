"""What the baselines job runs: the learners, the tasks and their budgets, the search, the
seeds, the validation and evaluation scenes. Plain data, no torch: the CLI's help reads it.

Each learner's settings are its library's defaults but for what a budget of 10^5 environment
steps needs (`BASE_HYPERPARAMETERS`, every change named there); the search varies the learning
rate alone (`SEARCH_FACTORS`: the same three candidates, the same budget, for every learner),
on the main scene's validation scenes with a seed of its own (`SEARCH_SEED`), and its choice
serves every task.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from pathlib import Path

from usv_mujoco.vessel.model import assets_dir

ALGORITHMS = ("ppo", "a2c", "dqn", "cleanrl_dqn")
"""SB3's PPO, A2C and DQN, and CleanRL's DQN (`agents.cleanrl_dqn`)."""
LABELS = {"ppo": "SB3 PPO", "a2c": "SB3 A2C", "dqn": "SB3 DQN", "cleanrl_dqn": "CleanRL DQN"}
"""Each learner's name in tables and figures."""

TASKS = ("obstacle_avoidance", "goal_approaching", "path_planning")
"""The training tasks (their ``Scaled`` Gymnasium ids, `usv_mujoco.envs.registration`)."""
VARIANTS: Mapping[str, tuple[str, ...]] = {
    "obstacle_avoidance": ("obstacle_avoidance",),
    "goal_approaching": ("goal_approaching",),
    "path_planning": ("path_planning", "path_planning_current", "path_planning_noisy"),
}
"""The tasks each training task's policies are evaluated on (the main scene's also on the
current and noisy variants, as the paper's methods are)."""

BASE_HYPERPARAMETERS: Mapping[str, Mapping[str, object]] = {
    # n_steps 128 (SB3: 2048): 2048 steps of the 16 environments per update, so that 10^5
    # steps make 49 updates instead of 3.
    "ppo": {"learning_rate": 3e-4, "n_steps": 128},
    "a2c": {"learning_rate": 7e-4},
    # buffer_size 10^5 (SB3: 10^6): CleanRL's size, a third of the largest budget.
    "dqn": {"learning_rate": 1e-4, "buffer_size": 100_000},
    "cleanrl_dqn": {"learning_rate": 5e-4},
}
"""Each learner's settings besides its library's defaults (CleanRL's: `Hyperparameters`)."""
SEARCH_FACTORS = (0.3, 1.0, 3.0)
"""The search's candidates: the base learning rate times each factor."""
SEARCH_SEED = 100
"""The search's training seed (and its validation scenes'), apart from the final seeds."""
SEARCH_TASK = "path_planning"
"""The task the search trains and validates on (its choice serves every task)."""


@dataclasses.dataclass(frozen=True)
class Plan:
    """One run of the baselines job."""

    budgets: Mapping[str, int] = dataclasses.field(default_factory=lambda: {
        "obstacle_avoidance": 150_000, "goal_approaching": 50_000, "path_planning": 300_000})
    """Environment steps of each training task's final runs: where the learning curves of
    shorter runs (50k, 50k, 100k) flattened (goal approaching) or had not yet (the others; the
    main scene's CleanRL DQN flattens from about 250k, a 300k diagnostic run)."""
    search_steps: int = 100_000
    """Environment steps of each search run (on `SEARCH_TASK`): a third of its final budget,
    the same for every learner, so that the search costs a fraction of the table."""
    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    """The final runs' training seeds."""
    num_envs: int = 16
    """Environments of the training batch (`usv_mujoco.envs.sb3.BatchVecEnv`)."""
    checkpoints: int = 10
    """Validation checks per run, evenly spaced over its budget (the learning curve)."""
    validation_episodes: int = 100
    """Validation episodes per check (the run's own validation scenes)."""
    evaluation_episodes: int = 1000
    """Evaluation episodes per variant: the paper's methods' scenes."""
    evaluation_seed: int = 0
    """The evaluation's seed (the paper's methods': 0)."""
    search: bool = True
    """Run the search first (False: the base settings serve, a quick check)."""

    def __post_init__(self) -> None:
        unknown = sorted(set(self.budgets) - set(TASKS))
        if unknown or set(self.budgets) != set(TASKS):
            raise ValueError(f"budgets must name every training task {list(TASKS)} once, got "
                             f"{sorted(self.budgets)}")
        bad = {task: steps for task, steps in self.budgets.items()
               if isinstance(steps, bool) or not isinstance(steps, int)
               or steps < self.num_envs * self.checkpoints}
        steps = self.search_steps
        if (isinstance(steps, bool) or not isinstance(steps, int)
                or steps < self.num_envs * self.checkpoints):
            bad["search_steps"] = steps
        if bad:
            raise ValueError(f"each budget must be an integer >= num_envs x checkpoints "
                             f"({self.num_envs * self.checkpoints}), got {bad}")
        for name in ("num_envs", "checkpoints", "validation_episodes", "evaluation_episodes"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if not self.seeds or len(set(self.seeds)) != len(self.seeds) or SEARCH_SEED in self.seeds:
            raise ValueError(f"seeds must be distinct and exclude the search's seed "
                             f"{SEARCH_SEED}, got {list(self.seeds)}")

    def to_json(self) -> dict[str, object]:
        """The plan as JSON data (a record's settings)."""
        data = dataclasses.asdict(self)
        return {**data, "budgets": dict(self.budgets), "seeds": list(self.seeds)}


def check_algorithm(algorithm: str) -> str:
    """``algorithm`` if it is one of `ALGORITHMS`; else ValueError naming them."""
    if algorithm not in ALGORITHMS:
        raise ValueError(f"unknown algorithm {algorithm!r}; valid: {list(ALGORITHMS)}")
    return algorithm


def check_task(task: str) -> str:
    """``task`` if it is one of `TASKS`; else ValueError naming them."""
    if task not in TASKS:
        raise ValueError(f"unknown training task {task!r}; valid: {list(TASKS)}")
    return task


def candidates(algorithm: str) -> dict[str, dict[str, object]]:
    """The search's candidate settings of ``algorithm``, by name (``lr x0.3`` ...)."""
    base = BASE_HYPERPARAMETERS[check_algorithm(algorithm)]
    return {f"lr x{factor:g}": {**base, "learning_rate": float(
        f"{float(base['learning_rate']) * factor:.3g}")} for factor in SEARCH_FACTORS}


def shipped_records() -> Path:
    """The shipped records' folder (``assets/baselines`` of the source tree, or the installed
    package's copy)."""
    return assets_dir() / "baselines"
