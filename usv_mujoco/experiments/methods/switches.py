"""The switches and levers a profile sets: the values each takes, and why each profile sets it so.

A switch is one reading of the paper's text (the scenes' `Readings`, the dueling baseline's
target, what the ensemble's main agent observes), or a setting the paper prints that neither
named profile follows (the baselines' schedules, the squared loss: `LATER_SWITCHES`); a lever
(`Levers`) is a setting of the ensemble the paper prints none for. `registry.Profile` holds one
value of each.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

from agents.config import LOSSES
from usv_mujoco.suite.scenes import (
    AVOIDANCE_STARTS,
    MAIN_REWARDS,
    OBSERVATION_READINGS,
    Readings,
)

Setting = str | bool | int | None
"""The value of a switch or lever."""


@dataclasses.dataclass(frozen=True)
class Levers:
    """Settings of the ensemble that stay within the paper's method, where it prints none: what
    `reproduce --levers` tries (`LEVER_VALUES`), choosing by validation success. Both profiles
    keep these defaults; a profile's record lists only the levers moved from them, so a record
    written before a lever existed reads as its default."""

    min_control_steps: int = 1
    """Control steps (0.2 s each) a sub-agent the main agent chooses keeps control at least;
    1: the main agent re-chooses at every step (the paper gives no decision interval)."""
    sub_agent_episodes: int | None = None
    """Training episodes of each sub-agent (None: the paper's budget, the registry's)."""

    def moved(self) -> dict[str, Setting]:
        """The levers not at their defaults, with their values."""
        return {name: value for name, value in dataclasses.asdict(self).items()
                if value != getattr(DEFAULT_LEVERS, name)}


DEFAULT_LEVERS = Levers()
"""Both named profiles' levers."""
LEVER_VALUES: dict[str, tuple[Setting, ...]] = {
    "min_control_steps": (1, 3, 5),
    "sub_agent_episodes": (None, 1600),
}
"""Every lever and the values `reproduce --levers` tries (the default first)."""


SCENE_SWITCHES = tuple(f.name for f in dataclasses.fields(Readings))
"""The switches the scenes' `Readings` hold."""
SWITCH_VALUES: dict[str, tuple[Setting, ...]] = {
    "main_reward": MAIN_REWARDS,
    "avoidance_start": AVOIDANCE_STARTS,
    "observations": OBSERVATION_READINGS,
    "dueling_double": (True, False),
    "sees_proposals": (True, False),
    "baseline_schedules": ("own", "main"),
    "loss": LOSSES,
}
"""Every switch and the values it takes."""
LATER_SWITCHES: dict[str, Setting] = {"baseline_schedules": "own", "loss": "huber"}
"""Switches added after policies were first shipped, with the value every earlier policy was
trained with: a record lists one only where it is moved from that value, and a record without
one reads as that value (`recorded`, `complete`)."""
SETTING_VALUES = {**SWITCH_VALUES, **LEVER_VALUES}
"""Every switch and lever, with the values it takes."""
SWITCH_READINGS: dict[str, tuple[str, str]] = {
    "main_reward": (
        "+1.5 on reaching the goal: the printed case pays for being north of the three ships "
        "on every step, which a learner collects by loitering there instead of finishing",
        "reading: +1.5 once, on the step the vessel first gets north of all three ships (eq. "
        "(8) has no goal term; reaching the goal ends the episode with the progress term)"),
    "avoidance_start": (
        "y = -8 m, the main scene's start line, so the sub-agent trains where it is used",
        "printed: start y drawn from [-8, -4] m (Section 4.1, scene (1))"),
    "observations": (
        "positions plus heading, body velocity and the goal's offset; obstacles relative to "
        "the vessel: a vessel with inertia needs its motion, and relative positions let a "
        "small network learn avoidance in a few hundred episodes",
        "printed: positions only, eqs. (3)-(5) (own and obstacles' at t-2, t-1, t, the goal's "
        "at t), in the world frame"),
    "dueling_double": (
        "the double-DQN target, like every DQN here, so the baselines differ only in the "
        "network and the replay",
        "printed: \"dueling DQN\", the plain DQN target"),
    "sees_proposals": (
        "the main agent also observes each sub-agent's greedy action (our addition): it can "
        "tell when they agree",
        "printed: the main agent observes the state of eq. (5) only"),
    "baseline_schedules": (
        "the single-objective baselines explore over 20k steps and anneal PER's beta over 200k, "
        "scaled to their 3x budget",
        "printed, not followed: Section 5.2 gives the baselines \"other hyperparameters ... "
        "consistent with the method's parameter setting in the main scene\", which `main` "
        "does (the main agent's 10k / 75k); no shipped policy was trained so (the readings "
        "table says why)"),
    "loss": (
        "the Huber loss (delta 1) on the TD error, with the gradient clipped to norm 10",
        "printed, not followed: Section 2.2 writes the squared TD error, which `squared` "
        "minimises; no shipped policy was trained so (the readings table says why)"),
}
"""Per switch: what the default profile does and why, and what the paper profile does (printed
text, or the reading where the text is not explicit)."""


def recorded(switches: Mapping[str, Setting]) -> dict[str, Setting]:
    """``switches`` as a record lists them: a `LATER_SWITCHES` one only where it is moved."""
    return {name: value for name, value in switches.items()
            if name not in LATER_SWITCHES or value != LATER_SWITCHES[name]}


def complete(switches: Mapping[str, Setting]) -> dict[str, Setting]:
    """A record's ``switches`` with each `LATER_SWITCHES` one it does not list at that value."""
    return {**LATER_SWITCHES, **switches}


@dataclasses.dataclass(frozen=True)
class ProfileRecord:
    """A profile as manifests and results record it (`registry.Profile.summary`)."""

    name: str
    """The profile's name."""
    switches: dict[str, Setting]
    """Every switch, with its value (a `LATER_SWITCHES` one only where moved: `complete`)."""
    levers: dict[str, Setting] = dataclasses.field(default_factory=dict)
    """The levers moved from their defaults (a lever not listed is at its default)."""

    def to_json(self) -> dict[str, object]:
        """The record as JSON data: the levers only where some moved."""
        return {"name": self.name, "switches": dict(self.switches),
                **({"levers": dict(self.levers)} if self.levers else {})}

    @classmethod
    def from_json(cls, data: Mapping) -> ProfileRecord:
        """The record `to_json` wrote."""
        return cls(data["name"], dict(data["switches"]), dict(data.get("levers", {})))
