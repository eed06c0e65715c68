"""The scene seed streams (`agents.seeds.episode_key`, `rollout.validation_key`,
`rollout.evaluation_key`): disjoint keys for every budget up to 10^6 episodes, the historical
scenes of the budgets trained so far unchanged."""

import numpy as np
import pytest

from agents.seeds import PLAIN_KEY_EPISODES, SeedKey, episode_key, episode_seed
from usv_mujoco.experiments.runs.rollout import (
    EVALUATION_STREAM,
    VALIDATION_STREAM,
    evaluation_key,
    evaluation_seed,
    validation_key,
    validation_seed,
)

POOL = 4
"""numpy's `SeedSequence` pool size (its default, which the streams use)."""
BUDGET = 10**6
"""Episodes per stream the disjointness is checked for."""


def _words(key: SeedKey) -> tuple[int, ...]:
    """The words numpy mixes for ``key``: a key with a spawn key has its entropy padded with
    zeros to the pool, then the spawn key; a plain key shorter than the pool mixes as if padded
    with zeros (`test_the_word_model_is_numpys`). Every value here fits one 32-bit word."""
    assert all(0 <= w < 2**32 for w in (*key.entropy, *key.spawn_key))
    entropy = key.entropy + (0,) * (POOL - len(key.entropy))
    return entropy + key.spawn_key


def _state(words: tuple[int, ...]) -> tuple[int, ...]:
    return tuple(np.random.SeedSequence(list(words)).generate_state(4))


def _sample_keys() -> list[SeedKey]:
    around = [0, 1, 2399, PLAIN_KEY_EPISODES - 1, PLAIN_KEY_EPISODES, VALIDATION_STREAM,
              EVALUATION_STREAM, BUDGET - 1]
    return [key(seed, k) for key in (episode_key, validation_key, evaluation_key)
            for seed in (0, 7, 2**32 - 1) for k in around]


def test_the_word_model_is_numpys():
    """What `_words` says numpy mixes is what numpy mixes: the same state from the key as
    numpy reads it and from its words as plain entropy (4 words or more: numpy pads nothing);
    and the padding that made the old streams meet (``[s, 24301]`` is ``[s, 0x5EED, 0]``)."""
    for key in _sample_keys():
        sequence = np.random.SeedSequence(list(key.entropy), spawn_key=key.spawn_key)
        assert tuple(sequence.generate_state(4)) == _state(_words(key)), key
        assert key.seed() == int(sequence.generate_state(1)[0])
    assert _state((0, VALIDATION_STREAM)) == _state((0, VALIDATION_STREAM, 0))


WIDTH = 7
"""Words of a row of `_rows`: a key's length, then its words (at most 6 here), zero-filled."""


def _rows(keys: list[SeedKey]) -> np.ndarray:
    """Each key's words as one fixed-size row (its length in front, so a key and the same key
    with a zero appended differ), sorted and unique."""
    words = [_words(key) for key in keys]
    array = np.zeros((len(words), WIDTH), dtype=np.uint32)
    for length in {len(w) for w in words}:
        rows = [i for i, w in enumerate(words) if len(w) == length]
        array[rows, 0] = length
        array[rows, 1:length + 1] = np.asarray([words[i] for i in rows], dtype=np.uint32)
    return np.unique(array.view(f"V{4 * WIDTH}").ravel())


@pytest.mark.slow  # 4 million keys: about 10 s on an idle core
def test_no_two_streams_share_a_key_up_to_a_million_episodes():
    """Training, validation and evaluation keys of a seed (seed 0: the shipped evaluation's;
    a key's first word is its seed, so keys of different seeds never meet) are disjoint for
    every budget up to 10^6 episodes each, while the old plain training keys meet validation
    and evaluation episode 0 at training episodes 24301 and 59297."""
    streams = {name: _rows([key(0, k) for k in range(BUDGET)])
               for name, key in (("training", episode_key), ("validation", validation_key),
                                 ("evaluation", evaluation_key))}
    assert all(len(rows) == BUDGET for rows in streams.values())
    names = list(streams)
    for i, first in enumerate(names):
        for second in names[i + 1:]:
            assert not len(np.intersect1d(streams[first], streams[second])), (first, second)
    old = _rows([SeedKey((0, k)) for k in range(BUDGET)])
    for name, met in (("validation", validation_key(0, 0)), ("evaluation", evaluation_key(0, 0))):
        assert np.array_equal(np.intersect1d(old, streams[name]), _rows([met]))
    assert all(_words(key(seed, k))[0] == seed for key in (episode_key, validation_key,
                                                          evaluation_key)
               for seed in (1, 7, 2**32 - 1) for k in (0, PLAIN_KEY_EPISODES, BUDGET - 1))


def test_the_scenes_trained_validated_and_evaluated_so_far_are_unchanged():
    """Every budget used (2400 training episodes, 100 validation, 1000 evaluation) keeps the
    keys it always had, so retraining remakes the shipped policies; the tags lie past the plain
    training keys; and those budgets' 32-bit scene seeds of training seeds 0-7 and evaluation
    seed 0 are all different."""
    assert min(VALIDATION_STREAM, EVALUATION_STREAM) >= PLAIN_KEY_EPISODES > 2400

    def old(*words: int) -> int:
        return int(np.random.SeedSequence(list(words)).generate_state(1)[0])

    for seed in (0, 7):
        assert [episode_seed(seed, k) for k in (0, 2399, PLAIN_KEY_EPISODES - 1)] == [
            old(seed, k) for k in (0, 2399, PLAIN_KEY_EPISODES - 1)]
        assert [validation_seed(seed, k) for k in range(100)] == [
            old(seed, VALIDATION_STREAM, k) for k in range(100)]
    assert [evaluation_seed(0, k) for k in range(1000)] == [
        old(0, EVALUATION_STREAM, k) for k in range(1000)]
    assert episode_seed(0, PLAIN_KEY_EPISODES) != old(0, PLAIN_KEY_EPISODES)
    drawn = [*(episode_seed(s, k) for s in range(8) for k in range(2400)),
             *(validation_seed(s, k) for s in range(8) for k in range(100)),
             *(evaluation_seed(0, k) for k in range(1000))]
    assert len(set(drawn)) == len(drawn)
