"""A hierarchical agent: a main DQN whose actions are "follow sub-agent k".

At every step the main agent looks at its own view of the observation and picks one of several
frozen sub-agents (each trained for one objective); the executed action is that sub-agent's
greedy action on *its* view. `EnsembleAgent.choose` returns the pair, so callers can see
which sub-agent acted. The main agent learns from transitions
``(main_obs, k, reward, next_main_obs)``; the sub-agents stay frozen.

One ensemble serves every use: acting from saved policies (one network per sub-agent and for
the main agent), training several seeds' main agents (`inputs` and `held`, a group's
``GroupActor``) and validating them (``act_batch(observations, members)``) over stacked
networks, network k of each stack member k's (`StackedEnsemble` builds that one).

A minimum time in control (`ControlHold`) keeps a sub-agent the main agent switches to in
control for a few steps; batched callers then say which environment (slot) each row is and
when a slot starts an episode (`agents.policy.SlotPolicy`).

Training K seeds' main agents together with ``agents.training.train_group``, the ensemble
over their stacked networks as the group's actor::

    train_group(envs, main_agents, members, Schedule(episodes), actor=ensemble)
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from agents.networks import FORWARD_ROWS, StackedQNetworks
from agents.policy import QFunction, View

Scorer = QFunction | StackedQNetworks
"""A sub-agent or main agent: one Q-function (``q_values(rows)``) or stacked networks, one per
group member (``q_values(rows, members, block_rows)``)."""


def _scores(q: Scorer, rows: np.ndarray, members: np.ndarray | None,
            block_rows: int) -> np.ndarray:
    """``q``'s values (N, A) of ``rows`` (N, D): one Q-function's own (``members`` None), or
    row i by network ``members[i]`` of a stack, in blocks of ``block_rows`` rows."""
    return q.q_values(rows) if members is None else q.q_values(rows, members, block_rows)


class EnsembleAgent:
    """Main DQN selecting which frozen sub-agent to follow at each step.

    ``main`` is a learner or saved Q-function (`choose` explores through its ``act``), stacked
    main networks (acting for group members, ``members=``), or None: a group's training actor,
    whose learners choose. With ``sees_proposals`` the main agent observes, beside its own
    view, each sub-agent's greedy action on this observation (one-hot): what following it
    would do now. Every sub-agent then scores every observation; the main agent's input is
    `main_input`. With ``min_control_steps`` > 1 a chosen sub-agent keeps control that many
    steps at least (`ControlHold`, per slot: an environment of a batch, or in training a
    member's; one slot for `choose`, reset by `reset`).
    """

    def __init__(
        self,
        main: Any,
        sub_agents: Sequence[Scorer],
        sub_views: Sequence[View],
        main_view: View,
        sees_proposals: bool = False,
        min_control_steps: int = 1,
    ) -> None:
        n_actions = getattr(main, "n_actions", len(sub_agents))
        if not len(sub_agents) == len(sub_views) == n_actions:
            raise ValueError(
                f"need one view per sub-agent and main.n_actions == number of sub-agents; got "
                f"{len(sub_agents)} sub-agents, {len(sub_views)} views, "
                f"main.n_actions={n_actions}"
            )
        self.main = main
        self.sub_agents = list(sub_agents)
        self.sub_views = list(sub_views)
        self.main_view = main_view
        self.sees_proposals = sees_proposals
        self.hold = ControlHold(min_control_steps)

    def proposal_size(self, n_actions: int) -> int:
        """Entries `main_input` adds to the main view for sub-agents of ``n_actions`` actions."""
        return proposal_size(len(self.sub_agents), n_actions, self.sees_proposals)

    def _proposals(self, observations: Any, members: np.ndarray | None = None,
                   block_rows: int = FORWARD_ROWS) -> tuple[np.ndarray, int]:
        """Each row's sub-agents' greedy actions (N, n_subs), and their number of actions."""
        q = [_scores(agent, view.batch(observations), members, block_rows)
             for agent, view in zip(self.sub_agents, self.sub_views, strict=True)]
        return np.stack([np.argmax(values, axis=1) for values in q], axis=1), q[0].shape[1]

    def _main_inputs(self, observations: Any, members: np.ndarray | None = None,
                     block_rows: int = FORWARD_ROWS) -> tuple[np.ndarray, np.ndarray]:
        """The main agent's inputs (N, D) of a batch and the sub-agents' proposals (N, n_subs)."""
        proposals, n_actions = self._proposals(observations, members, block_rows)
        return main_inputs(self.main_view, observations, proposals, n_actions,
                           self.sees_proposals), proposals

    def main_input(self, observation: Any) -> np.ndarray:
        """What the main agent observes of one observation (its learner's flat input)."""
        return self.main_inputs(_one(observation))[0]

    def main_inputs(self, observations: Any) -> np.ndarray:
        """`main_input` of a batch of observations (E, D)."""
        return self._main_inputs(observations)[0]

    def choose(self, observation: Any, explore: bool = False) -> tuple[int, int]:
        """``(action, k)``: sub-agent k in control (the main agent's choice, or the one its
        `ControlHold` keeps) and k's greedy action. `choose` and `reset` play slot 0: batched
        calls on the same object (``choose_batch(slots=...)``) must not use it meanwhile."""
        inputs, proposals = self._main_inputs(_one(observation))
        wanted = self.main.act(inputs[0], explore=explore)
        k = int(self.hold.apply(np.array([wanted]), _ONE_SLOT)[0])
        return int(proposals[0, k]), k

    def choose_batch(self, observations: Any, slots: np.ndarray | None = None,
                     members: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """`choose` (greedy) of a batch: actions (E,) and chosen sub-agents (E,). Row i is
        `choose` of observation i, played in environment ``slots[i]`` (needed, and its
        `ControlHold` applied, with ``min_control_steps`` > 1) by group member ``members[i]``
        (stacked networks; in blocks of `FORWARD_ROWS` rows, whatever the rows)."""
        if self.main is None:
            raise ValueError("acting needs the main networks (main=...)")
        inputs, proposals = self._main_inputs(observations, members)
        wanted = np.argmax(_scores(self.main, inputs, members, FORWARD_ROWS), axis=1)
        k = self.hold.apply(wanted, slots)
        return proposals[np.arange(len(k)), k], k

    def act(self, observation: Any) -> int:
        """The greedy main agent's choice, executed: the chosen sub-agent's greedy action."""
        return self.choose(observation)[0]

    def act_batch(self, observations: Any, members: np.ndarray | None = None,
                  slots: np.ndarray | None = None) -> np.ndarray:
        """`act` of a batch of observations: actions (E,) (``members``, ``slots``: as
        `choose_batch`)."""
        return self.choose_batch(observations, slots, members)[0]

    def inputs(self, observations: Any, members: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A group's training step (`agents.training.GroupActor`): each row's main input
        (N, D) and its sub-agents' greedy actions (N, n_subs), the environment action each
        choice stands for, for one row per member (blocks of one row)."""
        return self._main_inputs(observations, members, block_rows=1)

    def held(self, choices: np.ndarray, members: np.ndarray) -> np.ndarray:
        """The choices executed in training for the learners' ``choices`` of members
        ``members`` (each in its own environment): what the learners are credited with."""
        return self.hold.apply(choices, members)

    def start_slots(self, slots: np.ndarray) -> None:
        """Environments (training: members) ``slots`` of a batch start episodes: their next
        choice is free."""
        self.hold.start(slots)

    def reset(self) -> None:
        """A new episode of `choose`: its first choice is free."""
        self.hold.start(_ONE_SLOT)


class StackedEnsemble(EnsembleAgent):
    """`EnsembleAgent` of several group members, each over its own frozen sub-agents:
    ``sub_agents[j]`` stacks sub-agent j of every member and ``main`` (None for a training
    actor) the main networks, network k member k's."""

    def __init__(self, sub_agents: Sequence[StackedQNetworks], sub_views: Sequence[View],
                 main_view: View, sees_proposals: bool,
                 main: StackedQNetworks | None = None, min_control_steps: int = 1) -> None:
        super().__init__(main, sub_agents, sub_views, main_view, sees_proposals,
                         min_control_steps)


_ONE_SLOT = np.zeros(1, dtype=np.int64)
"""The slot of `EnsembleAgent.choose`'s single environment."""


class ControlHold:
    """A minimum time in control: a sub-agent the main agent switches to (or starts with)
    keeps control for at least ``min_steps`` control steps, kept per slot (an environment of
    a batch). With ``min_steps`` = 1 every choice is executed as made."""

    def __init__(self, min_steps: int) -> None:
        if isinstance(min_steps, bool) or not isinstance(min_steps, int) or min_steps < 1:
            raise ValueError(f"min_control_steps must be an integer >= 1, got {min_steps!r}")
        self.min_steps = min_steps
        self._held = np.zeros(0, dtype=np.int64)  # -1: the slot's next choice is free
        self._steps = np.zeros(0, dtype=np.int64)  # steps the held sub-agent has been in control

    def start(self, slots: np.ndarray) -> None:
        """Slots ``slots`` start episodes: their next choice is free (nothing to keep with
        ``min_steps`` = 1)."""
        if self.min_steps == 1:
            return
        slots = np.asarray(slots, dtype=np.int64)
        self._grow(slots)
        self._held[slots] = -1

    def apply(self, wanted: np.ndarray, slots: np.ndarray | None) -> np.ndarray:
        """The executed choices (N,) for the main agent's ``wanted`` choices (N,) of slots
        ``slots`` (N,): a slot's held sub-agent while it has been in control fewer than
        ``min_steps`` steps, else the wanted one. With ``min_steps`` = 1 that is ``wanted``
        itself, whatever the slots (None: unknown, which only ``min_steps`` = 1 allows)."""
        if self.min_steps == 1:
            return wanted
        if slots is None:
            raise ValueError(f"a minimum time in control of {self.min_steps} steps needs the "
                             f"environment (slot) of every row: pass slots")
        slots = np.asarray(slots, dtype=np.int64)
        self._grow(slots)
        held, steps = self._held[slots], self._steps[slots]
        executed = np.where((held >= 0) & (steps < self.min_steps), held, wanted)
        self._steps[slots] = np.where(executed == held, steps + 1, 1)
        self._held[slots] = executed
        return executed

    def _grow(self, slots: np.ndarray) -> None:
        size = int(slots.max()) + 1 if len(slots) else 0
        if size > len(self._held):
            extra = size - len(self._held)
            self._held = np.concatenate([self._held, np.full(extra, -1, dtype=np.int64)])
            self._steps = np.concatenate([self._steps, np.zeros(extra, dtype=np.int64)])


def proposal_size(n_subs: int, n_actions: int, sees_proposals: bool) -> int:
    """Entries the proposals of ``n_subs`` sub-agents of ``n_actions`` actions add to a main
    agent's input (one-hot each; none unless it ``sees_proposals``)."""
    return n_subs * n_actions if sees_proposals else 0


def main_inputs(main_view: View, observations: Any, proposals: np.ndarray, n_actions: int,
                sees_proposals: bool) -> np.ndarray:
    """The main agent's inputs (E, D) of a batch: its view, then (``sees_proposals``) each
    sub-agent's proposal (E, n_subs) one-hot over ``n_actions``."""
    rows = main_view.batch(observations)
    if not sees_proposals:
        return rows
    onehot = np.eye(n_actions, dtype=np.float32)[proposals].reshape(len(rows), -1)
    return np.concatenate([rows, onehot], axis=1)


def _one(observation: Any) -> Any:
    """One observation as a batch of one (entries of a mapping, or an array's rows)."""
    if isinstance(observation, Mapping):
        return {key: np.asarray(value)[None] for key, value in observation.items()}
    return np.asarray(observation)[None]
