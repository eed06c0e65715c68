"""usv_mujoco.world.orca: RVO2's own vectors, batches of crowds, and a few properties."""

from __future__ import annotations

import json
import re
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from usv_mujoco.world import orca

REFERENCE = Path(__file__).resolve().parent / "data" / "rvo2_reference_vectors.json"
"""RVO2's own vectors, kept in the repository (provenance: tests/data/README.md)."""
ONE_STEP_TOL = 1e-4
MULTI_STEP_TOL = 1e-3


@lru_cache(maxsize=1)
def _load_reference() -> list[dict[str, Any]]:
    with REFERENCE.open() as f:
        return json.load(f)["scenarios"]


def _kind(name: str) -> str:
    return re.sub(r"_\d+$", "", name)


def _scenario_params() -> list[Any]:
    return [pytest.param(sc, id=sc["name"]) for sc in _load_reference()]


def _step(positions, velocities, radii, max_speeds, pref_velocities, time_step, time_horizon,
          neighbor_dist, max_neighbors, responsibilities=None, agents=None, check=True):
    """`orca.step` of the arguments RVO2 names, as its records."""
    return orca.step(
        orca.Crowds(positions, velocities, radii, max_speeds, pref_velocities),
        orca.OrcaSettings(time_step, time_horizon, neighbor_dist, max_neighbors,
                          responsibilities), agents, check=check)


def single(pos, vel, radii, vmax, pref, *args, **kwargs):
    """One crowd through the batched step: a batch of one."""
    new_vel, new_pos = _step(np.asarray(pos, float)[None], np.asarray(vel, float)[None],
                                 radii, vmax, np.asarray(pref, float)[None], *args, **kwargs)
    return new_vel[0], new_pos[0]


def _agent_arrays(scenario: dict[str, Any]) -> dict[str, np.ndarray]:
    agents = scenario["agents"]
    return {
        key: np.array([a[key] for a in agents], dtype=float)
        for key in ("position", "velocity", "radius", "max_speed", "pref_velocity")
    }


def test_reference_file_covers_all_kinds() -> None:
    scenarios = _load_reference()
    kinds = {_kind(sc["name"]) for sc in scenarios}
    assert len(scenarios) == 426
    assert {
        "random",
        "head_on_swap",
        "head_on_offset",
        "crossing",
        "circle8_swap",
        "dense_crowd_infeasible",
        "overlap_pair",
        "paper_traffic",
    } <= kinds


@pytest.mark.parametrize("scenario", _scenario_params())
def test_matches_rvo2_reference(scenario: dict[str, Any]) -> None:
    a = _agent_arrays(scenario)
    pos, vel = a["position"], a["velocity"]
    tol = ONE_STEP_TOL if scenario["steps"] == 1 else MULTI_STEP_TOL
    for k, expected in enumerate(scenario["expected"]):
        vel, pos = single(
            pos,
            vel,
            a["radius"],
            a["max_speed"],
            a["pref_velocity"],
            scenario["time_step"],
            scenario["time_horizon"],
            scenario["neighbor_dist"],
            scenario["max_neighbors"],
        )
        exp_vel = np.array([e["velocity"] for e in expected])
        exp_pos = np.array([e["position"] for e in expected])
        err_v = np.abs(vel - exp_vel).max()
        err_p = np.abs(pos - exp_pos).max()
        assert err_v <= tol and err_p <= tol, (
            f"{scenario['name']} step {k + 1}/{scenario['steps']}: |dv|={err_v:.3g}, "
            f"|dp|={err_p:.3g} > {tol}\nvelocities {vel.tolist()}\nexpected   {exp_vel.tolist()}"
        )


# --------------------------------------------------------------------------------------------
# Properties
# --------------------------------------------------------------------------------------------


def test_head_on_swap_stays_symmetric_and_collision_free() -> None:
    pos = np.array([[-5.0, 0.0], [5.0, 0.0]])
    vel = np.zeros((2, 2))
    radii = np.array([0.5, 0.5])
    vmax = np.array([1.0, 1.0])
    pref = np.array([[1.0, 0.0], [-1.0, 0.0]])
    for _ in range(80):
        vel, pos = single(pos, vel, radii, vmax, pref, 0.1, 2.0, 15.0, 10)
        np.testing.assert_allclose(vel[0], -vel[1], atol=1e-12)
        np.testing.assert_allclose(pos[0], -pos[1], atol=1e-12)
        assert np.linalg.norm(pos[0] - pos[1]) >= 1.0 - 1e-9


@pytest.mark.parametrize("pref", [(0.3, -0.4), (3.0, 4.0), (0.0, 0.0)])
def test_lone_agent_moves_at_clipped_pref_velocity(pref: tuple[float, float]) -> None:
    pref_v = np.array([pref])
    vel, pos = single([[1.0, 2.0]], [[0.0, -1.0]], [0.5], [1.0], pref_v, 0.25, 2.0, 15.0, 10)
    speed = np.linalg.norm(pref_v)
    expected = pref_v if speed <= 1.0 else pref_v / speed
    np.testing.assert_allclose(vel, expected, atol=1e-15)
    np.testing.assert_allclose(pos, np.array([[1.0, 2.0]]) + expected * 0.25, atol=1e-15)


@pytest.mark.parametrize(("ndist", "k"), [(1.0, 10), (15.0, 0)])
def test_agents_out_of_range_or_without_neighbours_ignore_each_other(ndist: float, k: int) -> None:
    pos = np.array([[0.0, 0.0], [3.0, 0.0]])
    pref = np.array([[1.0, 0.0], [-1.0, 0.0]])
    vel, _ = single(pos, pref, [0.5, 0.5], [1.0, 1.0], pref, 0.1, 5.0, ndist, k)
    np.testing.assert_array_equal(vel, pref)


def test_per_agent_time_horizon_equals_scalar_and_inputs_untouched() -> None:
    rng = np.random.default_rng(0)
    pos, vel, pref = rng.normal(size=(3, 4, 2)) * 2.0
    radii, vmax = np.full(4, 0.4), np.full(4, 1.5)
    before = [x.copy() for x in (pos, vel, pref)]
    out_scalar = single(pos, vel, radii, vmax, pref, 0.1, 3.0, 10.0, 3)
    out_array = single(pos, vel, radii, vmax, pref, 0.1, np.full(4, 3.0), 10.0, 3)
    for x, y in zip(out_scalar, out_array, strict=True):
        np.testing.assert_array_equal(x, y)
    for x, y in zip(before, (pos, vel, pref), strict=True):
        np.testing.assert_array_equal(x, y)


def test_coincident_identical_agents_separate_without_nan() -> None:
    pos = np.zeros((2, 2))
    vel = np.zeros((2, 2))
    new_vel, new_pos = single(pos, vel, [0.5, 0.5], [1.0, 1.0], vel, 0.1, 2.0, 15.0, 10)
    assert np.isfinite(new_vel).all()
    assert np.linalg.norm(new_pos[0] - new_pos[1]) > 0.0


def _good_args() -> dict[str, Any]:
    return {
        "positions": np.array([[[0.0, 0.0], [3.0, 0.0]]]),
        "velocities": np.zeros((1, 2, 2)),
        "radii": np.array([0.5, 0.5]),
        "max_speeds": np.array([1.0, 1.0]),
        "pref_velocities": np.array([[[1.0, 0.0], [-1.0, 0.0]]]),
        "time_step": 0.1,
        "time_horizon": 2.0,
        "neighbor_dist": 15.0,
        "max_neighbors": 10,
    }


@pytest.mark.parametrize(
    ("arg", "bad"),
    [
        ("positions", np.zeros((1, 2, 3))),
        ("positions", np.zeros((2, 2))),
        ("positions", np.array([[[0.0, np.nan], [3.0, 0.0]]])),
        ("velocities", np.zeros((1, 3, 2))),
        ("velocities", np.array([[[np.inf, 0.0], [0.0, 0.0]]])),
        ("pref_velocities", np.zeros((2,))),
        ("responsibilities", np.array([0.5, 1.5])),
        ("agents", (0, 2)),
        ("radii", np.array([0.5, -0.1])),
        ("radii", np.array([0.5])),
        ("max_speeds", np.array([1.0, -1.0])),
        ("max_speeds", np.array([1.0, np.nan])),
        ("time_step", 0.0),
        ("time_step", float("inf")),
        ("time_horizon", -1.0),
        ("time_horizon", np.array([1.0, 0.0])),
        ("time_horizon", np.array([1.0, 1.0, 1.0])),
        ("neighbor_dist", -1.0),
        ("neighbor_dist", float("nan")),
        ("max_neighbors", -1),
        ("max_neighbors", 2.5),
        ("max_neighbors", "3"),
    ],
)
def test_invalid_inputs_raise_value_error_naming_argument(arg: str, bad: Any) -> None:
    kwargs = _good_args()
    kwargs[arg] = bad
    with pytest.raises(ValueError, match=arg):
        _step(**kwargs)


def test_valid_arguments_pass_validation() -> None:
    vel, pos = _step(**_good_args())
    assert vel.shape == pos.shape == (1, 2, 2)


def test_unchecked_fast_path_matches_the_checked_one():
    rng = np.random.default_rng(3)
    args = (
        rng.uniform(-5, 5, (6, 4, 2)), rng.uniform(-1, 1, (6, 4, 2)), np.full(4, 0.5),
        np.full(4, 1.0), rng.uniform(-1, 1, (6, 4, 2)), 0.2, 2.0, 6.0, 3,
    )
    checked = _step(*args)
    unchecked = _step(*args, check=False)
    for a, b in zip(checked, unchecked, strict=True):
        np.testing.assert_array_equal(a, b)


# --------------------------------------------------------------------------------------------
# Batches
# --------------------------------------------------------------------------------------------


def test_one_step_scenarios_stacked_into_batches_match_rvo2() -> None:
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for sc in _load_reference():
        if sc["steps"] == 1:
            key = (len(sc["agents"]), sc["time_step"], sc["neighbor_dist"], sc["max_neighbors"])
            groups.setdefault(key, []).append(sc)
    assert sum(len(g) for g in groups.values()) >= 400
    for (_, dt, ndist, k), group in groups.items():
        arrays = [_agent_arrays(sc) for sc in group]
        stack = {key: np.stack([a[key] for a in arrays]) for key in arrays[0]}
        horizons = np.stack([np.broadcast_to(sc["time_horizon"], len(sc["agents"]))
                             for sc in group])
        vel, pos = _step(stack["position"], stack["velocity"], stack["radius"],
                             stack["max_speed"], stack["pref_velocity"], dt, horizons, ndist, k)
        expected = np.array([[e["velocity"] for e in sc["expected"][0]] for sc in group])
        assert np.abs(vel - expected).max() <= ONE_STEP_TOL


@pytest.mark.parametrize("agents", [None, (0,), (2, 1)])
def test_a_crowd_does_not_depend_on_the_rest_of_its_batch(agents) -> None:
    rng = np.random.default_rng(5)
    b, n = 48, 4
    pos = rng.uniform(-3, 3, (b, n, 2))
    pos[7] = pos[7, :1]  # coincident agents
    vel, pref = rng.uniform(-1, 1, (2, b, n, 2))
    radii, vmax = rng.uniform(0.3, 0.8, (b, n)), rng.uniform(0.5, 1.5, (b, n))
    resp = rng.uniform(0.2, 1.0, (b, n))
    args = (0.2, 2.0, 5.0, 3)
    whole = _step(pos, vel, radii, vmax, pref, *args, responsibilities=resp, agents=agents)
    order = rng.permutation(b)
    shuffled = _step(pos[order], vel[order], radii[order], vmax[order], pref[order], *args,
                         responsibilities=resp[order], agents=agents)
    for i in range(b):
        alone = _step(pos[i:i + 1], vel[i:i + 1], radii[i:i + 1], vmax[i:i + 1],
                          pref[i:i + 1], *args, responsibilities=resp[i:i + 1], agents=agents)
        for w, a in zip(whole, alone, strict=True):
            np.testing.assert_array_equal(w[i], a[0])
    for w, s in zip(whole, shuffled, strict=True):
        np.testing.assert_array_equal(w[order], s)
