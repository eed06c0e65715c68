"""The scene seeds of training episodes: each episode of a run seeded ``seed`` draws its scene
from its own `numpy.random.SeedSequence` key, independent of every other episode's and disjoint
from the validation and evaluation streams built on it
(``usv_mujoco.experiments.runs.rollout``). No torch here: the evaluation and the CLI's help read
these keys without loading the learners."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class SeedKey(NamedTuple):
    """A `numpy.random.SeedSequence`'s inputs: the key one stream of scene seeds draws from."""

    entropy: tuple[int, ...]
    spawn_key: tuple[int, ...] = ()

    def seed(self) -> int:
        """The 32-bit seed this key draws (the sequence's first state word)."""
        sequence = np.random.SeedSequence(list(self.entropy), spawn_key=self.spawn_key)
        return int(sequence.generate_state(1)[0])


PLAIN_KEY_EPISODES = 24_301
"""Training episodes ``0 .. 24300`` keep the plain key ``[seed, episode]`` (every budget so far
trains at most 2400, so their scenes are the ones always trained on); later episodes take the
tagged key (`episode_key`). numpy pads entropy shorter than its pool (4 words) with zeros, so
``[seed, e]`` is the key ``[seed, e, 0]``: another stream keyed ``[seed, tag, k]`` meets it
only where ``e`` equals its tag. The streams built on this one (validation, evaluation:
``usv_mujoco.experiments.runs.rollout``) take tags of at least this bound (0x5EED = 24301 is
the smaller)."""
TRAINING_STREAM = 0x7241
"""The tag in the spawn key of a training episode at or past `PLAIN_KEY_EPISODES`."""


def episode_key(seed: int, episode: int) -> SeedKey:
    """The key of training episode ``episode`` of a run seeded ``seed``: ``[seed, episode]``
    below `PLAIN_KEY_EPISODES`, else entropy ``[seed]`` with the spawn key
    ``(TRAINING_STREAM, episode)``. numpy pads a key with a spawn key to its pool (4 words)
    before appending the spawn key, so a tagged key has at least 6 words and is no plain key
    of up to 4: no budget's training scene shares a key with a validation or evaluation
    scene."""
    if episode < PLAIN_KEY_EPISODES:
        return SeedKey((seed, episode))
    return SeedKey((seed,), (TRAINING_STREAM, episode))


def episode_seed(seed: int, episode: int) -> int:
    """Seed for episode ``episode`` of a run seeded ``seed`` (independent of all other
    episodes; `episode_key`)."""
    return episode_key(seed, episode).seed()
