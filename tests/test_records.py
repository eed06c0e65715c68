"""Result records: every one round-trips through its JSON, and the shipped files load."""

import json

import pytest

from usv_mujoco.experiments.methods import registry
from usv_mujoco.experiments.methods.loaders import default_policies_dir
from usv_mujoco.experiments.methods.switches import ProfileRecord
from usv_mujoco.experiments.paper import records as paper
from usv_mujoco.experiments.runs import records as runs
from usv_mujoco.experiments.runs.evaluation import summarise
from usv_mujoco.experiments.runs.pieces import Piece
from usv_mujoco.experiments.statistics import PairedDifference, SeedSummary, seed_summary
from usv_mujoco.experiments.sweeps import records as sweeps
from usv_mujoco.io import dumps
from usv_mujoco.vessel.maneuvering import ManeuveringFigures, StraightRun

EPISODES = [runs.EpisodeResult(0, True, True, False, 16.5, 20.0, 1.2, 100),
            runs.EpisodeResult(1, False, True, True, 17.5, 22.0, -0.1, 110),
            runs.EpisodeResult(2, False, False, False, 9.0, float("nan"), float("inf"), 300)]
METRICS = summarise(EPISODES)
SUMMARY = seed_summary({"0": 0.9, "1": 0.8, "2": None})
PROFILE = registry.PROFILES["default"].with_switch("min_control_steps", 3).summary()
ROW = paper.AblationRow(("0", "1"), *(SUMMARY,) * 5, validation_success=SUMMARY,
                        move=paper.Move("min_control_steps", 3, True, 0.5))
COMPARISON = runs.Comparison("ensemble", "per_ddqn", 0.1, 0.03, runs.ScenePaired(
    12, 3, PairedDifference(0.01, (0.0, 0.02), 0.04, 999.0),
    PairedDifference(0.01, (-0.03, 0.05), 0.6, 7.5)))

def _records():
    """One of every result record, with the JSON reader that reads it back."""
    robustness = sweeps.Robustness({"random": sweeps.MethodAtPoint(
        METRICS, (16.0, 18.0), None, (0.1, 1.2), 2.5)}, 3.0, "/tmp/policies")
    seeds = paper.SeedsRecord(
        profile=PROFILE, training_seeds=(0, 1), evaluation=runs.Scenes(3, 0),
        across_seeds={"ensemble": SUMMARY}, per_seed={"0": {"ensemble": METRICS}},
        ensemble_against={"per_ddqn": COMPARISON},
        selection={"ensemble": runs.Selection("validation_success", 1, {"0": 0.5, "1": 0.75})},
        training={"0/ensemble": runs.TrainedSeed(0, 4, 0.5, 2, 0.25, 1.5)},
        ablations={"ensemble (default profile)": paper.AblationRow(("0", "1"), *(SUMMARY,) * 5),
                   "default with min_control_steps=3": ROW},
        levers_chosen={"min_control_steps": 3, "sub_agent_episodes": None},
        chosen_levers_against={"v": {"per_ddqn": runs.Comparison("v", "per_ddqn", -0.2, 1.0)}},
        switching=paper.Switching(3, {"CA": 1, "TA": 0}, 1, {"CA": 0.25, "TA": 0.75}),
        outcomes={"0": {"ensemble": "101"}})
    figures = sweeps.Maneuvering(ManeuveringFigures(1.5, 4.0, 3.0, None),
                                 StraightRun(-2.5, 1.75, 0.125))
    return [
        (EPISODES[0], runs.EpisodeResult.from_json),
        (METRICS, runs.Metrics.from_json),
        (runs.Evaluation("path_planning", 0, 3, PROFILE, {"random": METRICS},
                         {"random": (1, 0, 0)}), runs.Evaluation.from_json),
        (COMPARISON, lambda d: runs.Comparison.from_json(d, "ensemble", "per_ddqn")),
        (runs.TrainJob({"0": runs.TrainedSeed(0, 4, 0.5, None, 0.25, 1.5)}, 2.0),
         runs.TrainJob.from_json),
        (runs.Selection("validation_success", 1, {"0": 0.5}), runs.Selection.from_json),
        (SUMMARY, SeedSummary.from_json),
        (PROFILE, ProfileRecord.from_json),
        (Piece({"episodes": 3}, 1.5, {"seeds": {}}, {"out.json": "ab"}), Piece.from_json),
        (seeds, paper.SeedsRecord.from_json),
        (ROW, paper.AblationRow.from_json),
        (paper.AblationJob(("ensemble",), {"0": paper.ValidatedSeed(0, 0.5, 1.0)}, 1.0),
         paper.AblationJob.from_json),
        (sweeps.SweepPoint("mass=5.0", (("mass", 5.0),), {"study": "robustness"},
                           sweeps.Outcome("ok", 4.0, robustness)), sweeps.SweepPoint.from_json),
        (sweeps.SweepPoint("mass=5.0", (("mass", 5.0),), {"study": "maneuvering"},
                           sweeps.Outcome("ok", 4.0, figures)), sweeps.SweepPoint.from_json),
        (sweeps.SweepPoint("mass=5.0", (("mass", 5.0),), {"study": "maneuvering"},
                           sweeps.Outcome("failed", None, error="E: x", traceback="tb")),
         sweeps.SweepPoint.from_json),
    ]


@pytest.mark.parametrize(("record", "from_json"), _records(),
                         ids=lambda r: type(r).__name__ if hasattr(r, "to_json") else "")
def test_every_record_round_trips_through_its_json_file_text(record, from_json):
    text = dumps(record.to_json())
    assert from_json(json.loads(text)) == record
    assert dumps(from_json(json.loads(text)).to_json()) == text


@pytest.mark.parametrize("name", ["seeds.json", "seeds_paper.json", "seeds_replicate.json"])
def test_the_shipped_seed_records_load_and_write_back_what_they_hold(name):
    """A shipped record reads and writes back as it is, and its tests and intervals are what
    the package makes of its own data: the per-seed success (and, where kept, the per-scene
    outcomes)."""
    from usv_mujoco.experiments.runs.seeds import paired_tests

    data = json.loads((default_policies_dir() / name).read_text())
    record = paper.SeedsRecord.from_json(data)
    assert record.profile.name == data["profile"]["name"]
    assert json.loads(dumps(record.to_json())) == data
    success = {s: {m: x.success_rate for m, x in methods.items()}
               for s, methods in record.per_seed.items()}
    assert record.ensemble_against == paired_tests(success, record.outcomes, paper.REFERENCE,
                                                   list(record.across_seeds))
    assert all(row == seed_summary(row.by_seed) for row in record.across_seeds.values())
    assert all(sorted(seeds) == list(map(str, record.training_seeds))
               for seeds in (record.per_seed, record.outcomes) if seeds)


@pytest.mark.parametrize("profile", ["default", "paper"])
def test_the_shipped_selection_and_each_manifests_selection_load(profile):
    policies = default_policies_dir(profile)
    selection = json.loads((policies / "selection.json").read_text())
    for method, data in selection.items():
        record = runs.Selection.from_json(data)
        assert record.to_json() == data
        manifest = json.loads((policies / method / "manifest.json").read_text())
        assert runs.Selection.from_json(manifest["selection"]) == record
