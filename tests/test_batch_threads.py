"""A batch on T threads: the same bits for every T, one clear error for a bad T."""

from __future__ import annotations

import copy
import gc
import os
import pickle
import re
import threading

import numpy as np
import pytest

from usv_mujoco import suite
from usv_mujoco.suite import handoff
from usv_mujoco.suite.batch import available_cores, split
from usv_mujoco.vessel.weather import GUST

TASKS = [task for _, task in suite.ALL_TASKS]
SEEDS = [7, 19, 3, 44, 12]


def _play(batch, steps: int = 90, action_seed: int = 1) -> list:
    """Everything a batch returns under random actions, some steps on a subset of its
    environments, and its scene state at the end."""
    rng = np.random.default_rng(action_seed)
    seen = [batch.reset()]
    for k in range(steps):
        ids = np.array([0, 3, 4]) if k % 4 == 3 else None
        actions = rng.integers(0, 5, batch.num_envs if ids is None else len(ids))
        seen.append(batch.step(actions, env_ids=ids))
    return [*seen, batch.core.state.tobytes(), batch.core.observations.tobytes()]


def _assert_same(a: list, b: list) -> None:
    for x, y in zip(a[:-2], b[:-2], strict=True):
        for field in ("step_type", "reward", "discount"):
            np.testing.assert_array_equal(getattr(x, field), getattr(y, field))
        for key, value in x.observation.items():
            np.testing.assert_array_equal(value, y.observation[key], err_msg=key)
    assert a[-2:] == b[-2:]


@pytest.mark.parametrize("task", TASKS)
def test_every_task_gives_the_same_bits_on_one_two_and_three_threads(task):
    runs = {t: _play(suite.load_batch("usv", task, len(SEEDS), seeds=SEEDS, threads=t,
                                      task_kwargs={"time_limit": 6.0}))
            for t in (1, 2, 3)}
    ends = sum(int((step.step_type == 2).sum()) for step in runs[1][:-2])
    assert ends >= len(SEEDS)  # episode ends and restarts are part of what is compared
    _assert_same(runs[1], runs[2])
    _assert_same(runs[1], runs[3])


def test_a_handed_parts_new_episodes_begin_once_its_step_is_done_and_keep_the_bits():
    """A sub-batch on a crew thread draws its restarts while it steps and begins them after
    (on one thread they begin before the step): the same bits."""
    one = suite.load_batch("usv", "path_planning", len(SEEDS), seeds=SEEDS, threads=1,
                           task_kwargs={"time_limit": 6.0})
    two = suite.load_batch("usv", "path_planning", len(SEEDS), seeds=SEEDS, threads=2,
                           task_kwargs={"time_limit": 6.0})
    scene, crew = two.core, two._threads()
    step, begin, start, finish = scene.step, scene._begin, crew.start, crew.finish
    handed, begun_after = [None], []  # part 1's hand-over in this step: None, "out", "back"

    def logged_step(*args):
        handed[0] = None
        return step(*args)

    def logged_start(part, *args):
        handed[0] = "out"
        return start(part, *args)

    def logged_finish(part):
        handed[0] = "back"
        return finish(part)

    def logged_begin(k, part, drawn):
        assert k == 0 or handed[0] != "out"  # never while part 1 steps
        if k == 1:
            begun_after.append(handed[0] == "back")
        return begin(k, part, drawn)

    scene.step, scene._begin = logged_step, logged_begin
    crew.start, crew.finish = logged_start, logged_finish
    _assert_same(_play(one), _play(two))
    assert any(begun_after)  # part 1's restarts were begun after its step, in the same call


def test_a_split_batch_matches_the_batches_of_its_parts():
    whole = suite.load_batch("usv", "path_planning", 5, seeds=SEEDS, threads=2)
    head = suite.load_batch("usv", "path_planning", 3, seeds=SEEDS[:3], threads=1)
    tail = suite.load_batch("usv", "path_planning", 2, seeds=SEEDS[3:], threads=1)
    rng = np.random.default_rng(4)
    for step in range(40):
        actions = rng.integers(0, 5, 5)
        run = [b.step(a) if step else b.reset() for b, a in
               ((whole, actions), (head, actions[:3]), (tail, actions[3:]))]
        for key, value in run[0].observation.items():
            np.testing.assert_array_equal(value, np.concatenate(
                [run[1].observation[key], run[2].observation[key]]))
        np.testing.assert_array_equal(run[0].reward, np.concatenate([run[1].reward,
                                                                     run[2].reward]))


def test_the_sub_batches_hold_consecutive_environments():
    batch = suite.load_batch("usv", "path_planning", 5, seeds=0, threads=3)
    assert batch.threads == 3
    assert [physics.envs for physics in batch.physics] == split(5, 3) == [2, 2, 1]


def test_by_default_a_batch_runs_on_the_cores_it_may_use_at_most_one_per_environment():
    assert suite.load_batch("usv", "goal_approaching", 1, seeds=0).threads == 1
    batch = suite.load_batch("usv", "goal_approaching", 64, seeds=0)
    assert batch.threads == min(available_cores(), 64)


@pytest.mark.parametrize("threads", [0, -1, 4, 1.5, 2.0, True, "2", [2]])
def test_a_bad_thread_count_is_refused_naming_it(threads):
    message = f"threads must be None or an integer in [1, num_envs=3], got {threads!r}"
    with pytest.raises(ValueError, match=re.escape(message)):
        suite.load_batch("usv", "path_planning", 3, seeds=0, threads=threads)


@pytest.mark.parametrize("twin", [pickle.loads, copy.deepcopy])
def test_a_threaded_batch_copies_into_a_twin_that_goes_on_alike(twin):
    batch = suite.load_batch("usv", "path_planning_noisy", 4, seeds=2, threads=2)
    batch.reset()
    for action in range(12):
        batch.step(np.full(4, action % 5))
    other = twin(pickle.dumps(batch) if twin is pickle.loads else batch)
    batch.close()  # a closed batch starts its threads anew
    for action in range(30):
        a, b = batch.step(np.full(4, action % 5)), other.step(np.full(4, action % 5))
        np.testing.assert_array_equal(a.reward, b.reward)
        for key, value in a.observation.items():
            np.testing.assert_array_equal(value, b.observation[key])


def _crew_threads() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if t.name.startswith("usv-batch-")]


def test_a_batch_without_posix_threads_steps_its_sub_batches_in_turn(monkeypatch):
    expected = _play(suite.load_batch("usv", "path_planning", len(SEEDS), seeds=SEEDS,
                                      threads=1, task_kwargs={"time_limit": 6.0}))
    monkeypatch.setattr(handoff, "AVAILABLE", False)
    batch = suite.load_batch("usv", "path_planning", len(SEEDS), seeds=SEEDS, threads=3,
                             task_kwargs={"time_limit": 6.0})
    _assert_same(expected, _play(batch))
    assert batch._crew is None


def test_the_crew_threads_end_with_close_and_with_the_batch():
    before = len(_crew_threads())
    batch = suite.load_batch("usv", "path_planning", 6, seeds=0, threads=3)
    batch.reset()
    batch.step(np.zeros(6, np.int64))
    assert len(_crew_threads()) == before + 2
    batch.close()
    assert len(_crew_threads()) == before
    batch.step(np.zeros(6, np.int64))  # anew after close
    assert len(_crew_threads()) == before + 2
    del batch
    gc.collect()
    assert len(_crew_threads()) == before


def test_an_error_between_hand_over_and_collection_leaves_no_step_in_flight(monkeypatch):
    batch = suite.load_batch("usv", "path_planning_noisy", 4, seeds=5, threads=2)
    batch.reset()
    batch.step(np.zeros(4, np.int64))
    draw = batch.core.sensor.draw_noise

    def fail_on_the_calling_threads_part(randoms, active=None, rows=None):
        if rows is not None and rows.start == 0:
            raise RuntimeError("noise failed")
        return draw(randoms, active, rows)

    monkeypatch.setattr(batch.core.sensor, "draw_noise", fail_on_the_calling_threads_part)
    with pytest.raises(RuntimeError, match="noise failed"):
        batch.step(np.zeros(4, np.int64))
    monkeypatch.setattr(batch.core.sensor, "draw_noise", draw)
    worker = batch._crew._workers[1]
    assert worker.done.count[0] == 0 and worker.go.count[0] == 0
    for _ in range(5):
        batch.step(np.ones(4, np.int64))


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs os.fork")
def test_a_forked_process_steps_a_threaded_batch_on_threads_of_its_own():
    batch = suite.load_batch("usv", "path_planning", 4, seeds=9, threads=2)
    batch.reset()
    batch.step(np.zeros(4, np.int64))
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: its parent's crew threads are gone
        try:
            rewards = [batch.step(np.full(4, a % 5)).reward for a in range(20)]
            os.write(write, np.concatenate(rewards).tobytes())
        finally:
            os._exit(0)
    os.close(write)
    with os.fdopen(read, "rb") as pipe:
        child = np.frombuffer(pipe.read(), dtype=float)
    os.waitpid(pid, 0)
    parent = np.concatenate([batch.step(np.full(4, a % 5)).reward for a in range(20)])
    np.testing.assert_array_equal(child, parent)


def test_held_arguments_last_until_a_new_weather_widens_its_rows():
    batch = suite.load_batch("usv", "path_planning_wind", 2, seeds=[1, 2], threads=1)
    batch.reset()
    batch.step(np.zeros(2, np.int64))
    core, (part,) = batch.core, batch._parts
    held = core._held_arguments(0, part)
    gusts = part.physics.weather.gusts.shape[1]
    part.physics.set_weather([1], [((1.0, 0.5), np.zeros(gusts, GUST), None)])
    assert core._held_arguments(0, part) is held  # the same arrays, written in place
    part.physics.set_weather([1], [((1.0, 0.5), np.zeros(gusts + 1, GUST), None)])
    assert core._held_arguments(0, part) is not held


@pytest.mark.skipif(not handoff.AVAILABLE, reason="needs POSIX threads")
def test_a_semaphore_counts_its_posts_and_wakes_a_sleeping_waiter():
    semaphore = handoff.new_semaphore()
    handoff.post(semaphore)
    handoff.post(semaphore)
    handoff.wait(semaphore)
    handoff.wait(semaphore)  # two posts: two waits return at once
    assert semaphore.count[0] == 0
    woken = threading.Event()

    def waiter():
        handoff.wait(semaphore)  # polls, then sleeps until the post
        woken.set()

    thread = threading.Thread(target=waiter)
    thread.start()
    assert not woken.wait(0.05)
    handoff.post(semaphore)
    thread.join(5)
    assert woken.is_set() and semaphore.count[0] == 0
