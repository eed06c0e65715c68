"""Sweeps: axis parsing and expansion, maneuvering physics, resume, failures, backends."""

import csv
import json
import math
import sys

import pytest

from usv_mujoco import cli
from usv_mujoco.experiments.methods import registry
from usv_mujoco.experiments.runs import training
from usv_mujoco.experiments.sweeps import Axis, SweepSpec, axis_paths, expand, jobs, run_sweep
from usv_mujoco.experiments.sweeps.plots import axis_slice
from usv_mujoco.vessel.maneuvering import maneuvering_figures
from usv_mujoco.vessel.params import VesselParams

PAPER = VesselParams.preset("paper")


def _values(points):
    return [dict(p.values) for p in points]


def _rows(path, drop=("wall_time_s",)):
    with open(path, newline="") as f:
        return [{k: v for k, v in row.items() if k not in drop} for row in csv.DictReader(f)]


def _counting(monkeypatch, fail_mass=None):
    """Count `maneuvering_figures` calls in this process; optionally fail one mass."""
    calls = []

    def figures(params):
        calls.append(params.mass)
        if params.mass == fail_mass:
            raise RuntimeError("solver blew up")
        return maneuvering_figures(params)

    monkeypatch.setattr(jobs, "maneuvering_figures", figures)
    return calls


def _sweep_args(*argv):
    return cli.build_parser().parse_args(["sweep", *argv, "--quiet"])


# -- axes and points ---------------------------------------------------------------------------
def test_axis_values_are_absolute_multipliers_resolved_against_the_base():
    assert Axis.parse("mass=0.5x,1x,2x", PAPER) == Axis("mass", (5.0, 10.0, 20.0), 10.0)
    assert Axis.parse("added_mass.sway=0,41,82.5", PAPER).values == (0.0, 41.0, 82.5)
    damping = Axis.parse("linear_damping.surge=0.5x,2x", PAPER)
    assert damping.values == (0.5 * PAPER.linear_damping[0], 2 * PAPER.linear_damping[0])
    assert Axis.parse(" current = 0, 0.1,0.3", PAPER) == Axis("current", (0.0, 0.1, 0.3), 0.0)
    assert "current" in axis_paths() and "added_mass.yaw" in axis_paths()
    assert "added_mass" not in axis_paths()


def test_grid_expansion_is_the_full_product_in_axis_order():
    axes = [Axis.parse("mass=0.5x,1x,2x", PAPER), Axis.parse("current=0,0.2", PAPER)]
    assert _values(expand(axes)) == [
        {"mass": m, "current": c} for m in (5.0, 10.0, 20.0) for c in (0.0, 0.2)
    ]


def test_one_at_a_time_varies_each_axis_alone_with_the_base_point_once():
    base_sway = PAPER.added_mass[1]
    axes = [Axis.parse("mass=0.5x,1x,2x", PAPER),
            Axis.parse(f"added_mass.sway=0,{base_sway},30", PAPER)]
    assert _values(expand(axes, one_at_a_time=True)) == [
        {"mass": 5.0, "added_mass.sway": base_sway},
        {"mass": 10.0, "added_mass.sway": base_sway},
        {"mass": 20.0, "added_mass.sway": base_sway},
        {"mass": 10.0, "added_mass.sway": 0.0},
        {"mass": 10.0, "added_mass.sway": 30.0},
    ]
    spec = SweepSpec(("mass=2x", "current=0.1,0.2"), one_at_a_time=True)
    points = spec.points()
    assert _values(points) == [{"mass": 20.0, "current": 0.0}, {"mass": 10.0, "current": 0.1},
                               {"mass": 10.0, "current": 0.2}]
    assert points[0].vessel(PAPER).mass == 20.0 and points[0].current() == (0.0, 0.0)
    assert points[2].current() == (0.2, 0.0)  # flowing east, across the route


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("hull_mass=1x", "unknown axis path 'hull_mass'"),
        ("mass=abc", "'abc' is neither a number nor a multiplier"),
        ("mass=-1x", "'-1x' must be finite and >= 0"),
        ("mass=inf", "'inf' must be finite"),
        ("mass=0", "gives an invalid vessel"),
        ("mass=1,,2", "empty value"),
        ("mass=", "empty value"),
        ("mass", "has no PATH="),
        ("mass=1x,1x", "repeats a value"),
        ("added_mass=2x", "whole triple; sweep its components one by one (added_mass.surge"),
        ("current=2x", "not multipliers"),
        ("current=-0.1", "must be finite and >= 0"),
    ],
)
def test_bad_axes_are_value_errors_listing_the_valid_paths(text, message):
    with pytest.raises(ValueError, match="valid paths") as info:
        SweepSpec((text,))
    assert message in str(info.value)
    assert "'linear_damping.sway'" in str(info.value) and "'current'" in str(info.value)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"axes": ("mass=1x", "mass=2x")}, "given more than once"),
        ({"axes": ()}, "at least one axis"),
        ({"axes": ("current=0.1",), "study": "maneuvering"}, "no current axis"),
        ({"axes": ("wind_speed=2", "wave_height=0.1"), "study": "maneuvering"},
         r"no wave axis \(\['wave_height'\]\).*\['wind_speed', 'wind_direction'\]"),
        ({"axes": ("mass=1x",), "methods": ("ensemble", "magic")}, "unknown method 'magic'"),
        ({"axes": ("mass=1x",), "study": "drift"}, "unknown study 'drift'"),
        ({"axes": ("mass=1x",), "preset": "titanic"}, "unknown vessel preset"),
        ({"axes": ("mass=1x",), "episodes": 0}, "episodes must be >= 1"),
        ({"axes": ("current=0.1",), "task": "path_planning_current"}, "random current"),
        ({"axes": ("mass=1x",), "retrain": True, "policies_dir": "p"}, "drop --policies"),
    ],
)
def test_bad_specs_are_value_errors(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SweepSpec(**kwargs)


def test_sweep_command_raises_value_error_on_bad_input(tmp_path):
    with pytest.raises(ValueError, match="unknown axis path 'foo'.*valid paths"):
        cli.sweep.run(_sweep_args("--axis", "foo=1", "--out", str(tmp_path)))
    with pytest.raises(ValueError, match="evaluates no methods"):
        cli.sweep.run(_sweep_args("--study", "maneuvering", "--axis", "mass=1x",
                                            "--methods", "random", "--out", str(tmp_path)))


def test_cli_maps_bad_axes_to_one_line_and_exit_2(tmp_path, capsys):
    assert cli.main(["sweep", "--axis", "mass=abc", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "valid paths" in err


def test_ray_backend_without_ray_says_how_to_install(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)
    spec = SweepSpec(("mass=1x",), methods=("random",), episodes=1)
    with pytest.raises(ValueError, match=r"pip install 'usv-mujoco\[ray\]'"):
        run_sweep(spec, tmp_path, backend="ray")


def test_policies_for():
    assert registry.trained_policies(["random", "astar_orca"]) == ()
    assert registry.trained_policies(["rank_voting"]) == registry.SUB_AGENTS
    assert registry.trained_policies(["per_ddqn", "ensemble"]) == (
        *registry.SUB_AGENTS, "ensemble", "per_ddqn")


def test_policy_digests_change_with_the_policy_files(tmp_path):
    (tmp_path / "per_ddqn").mkdir()
    (tmp_path / "per_ddqn" / "q_network.pt").write_bytes(b"weights")
    spec = SweepSpec(("mass=1x",), methods=("per_ddqn", "random"), policies_dir=str(tmp_path))
    first = jobs.policy_digests(spec)
    assert list(first) == ["per_ddqn"]
    (tmp_path / "per_ddqn" / "q_network.pt").write_bytes(b"retrained")
    assert jobs.policy_digests(spec) != first
    assert jobs.policy_digests(SweepSpec(("mass=1x",), study="maneuvering")) == {}


def test_axis_slice_holds_other_axes_at_base_or_averages_them():
    axes = (Axis("mass", (5.0, 10.0), 10.0), Axis("current", (0.1, 0.2), 0.0))
    rows = [{"mass": m, "current": c} for m in (5.0, 10.0) for c in (0.1, 0.2)]
    kept, averaged = axis_slice(rows, axes, axes[0])
    assert kept == rows and averaged == ["current"]  # current's base 0 is not in the grid
    kept, averaged = axis_slice(rows, axes, axes[1])
    assert kept == [r for r in rows if r["mass"] == 10.0] and averaged == []


# -- maneuvering physics -------------------------------------------------------------------------
def _figures(path, *multipliers):
    return [maneuvering_figures(PAPER.replace({path: k * PAPER.get(path)})) for k in multipliers]


def test_base_vessel_top_speed_matches_the_steady_state_formula():
    figures = maneuvering_figures(PAPER)
    assert figures.top_speed_m_s == pytest.approx(PAPER.top_speed, rel=1e-5)
    assert 0 < figures.stopping_distance_m < figures.turning_diameter_m
    assert 0 < figures.zigzag_overshoot_deg < 20


def test_more_surge_damping_lowers_top_speed_and_stopping_distance():
    low, base, high = _figures("linear_damping.surge", 0.5, 1.0, 2.0)
    assert low.top_speed_m_s > base.top_speed_m_s > high.top_speed_m_s
    assert low.stopping_distance_m > base.stopping_distance_m > high.stopping_distance_m


@pytest.mark.parametrize("path", ["yaw_inertia", "added_mass.yaw"])
def test_more_yaw_inertia_enlarges_zigzag_overshoot(path):
    low, base, high = _figures(path, 0.5, 1.0, 2.0)
    assert low.zigzag_overshoot_deg < base.zigzag_overshoot_deg < high.zigzag_overshoot_deg
    # Inertia changes the transient, not the steady turn.
    assert high.turning_diameter_m == pytest.approx(base.turning_diameter_m, rel=1e-4)


# -- running, storing, resuming --------------------------------------------------------------------
def test_maneuvering_sweep_writes_one_row_per_point(tmp_path, capsys):
    args = _sweep_args("--study", "maneuvering", "--axis", "mass=0.5x,2x", "--axis",
                       "yaw_inertia=1x", "--out", str(tmp_path), "--workers", "1")
    assert cli.sweep.run(args) == 0
    with open(tmp_path / "results.csv", newline="") as f:
        reader = csv.DictReader(f)
        rows = list(reader)
    assert reader.fieldnames == ["mass", "yaw_inertia", "top_speed_m_s", "turning_diameter_m",
                                 "stopping_distance_m", "zigzag_overshoot_deg",
                                 "drift_angle_deg", "speed_loss", "wall_time_s"]
    assert [float(r["speed_loss"]) for r in rows] == [0.0, 0.0]  # no wind axis: calm air
    assert [float(r["mass"]) for r in rows] == [5.0, 20.0]
    assert float(rows[0]["yaw_inertia"]) == PAPER.yaw_inertia
    data = json.loads((tmp_path / "results.json").read_text())
    assert [p["status"] for p in data["points"]] == ["ok", "ok"]
    assert (tmp_path / "results.png").stat().st_size > 0
    assert "2 point(s) computed" in capsys.readouterr().out


def test_resume_computes_only_the_missing_points(tmp_path, monkeypatch):
    spec = SweepSpec(("mass=0.5x,1x,2x",), study="maneuvering")
    first = run_sweep(spec, tmp_path, workers=1)
    files = sorted((tmp_path / "points").glob("*.json"))
    assert len(files) == 3 and len(first.computed) == 3
    before = _rows(tmp_path / "results.csv")
    mtimes = {f.name: f.stat().st_mtime_ns for f in files}
    files[1].unlink()  # as if the run had been killed before this point finished

    calls = _counting(monkeypatch)
    second = run_sweep(spec, tmp_path, workers=1)
    assert len(calls) == 1 and second.computed == (files[1].stem,)
    for f in (files[0], files[2]):
        assert f.stat().st_mtime_ns == mtimes[f.name]
    assert _rows(tmp_path / "results.csv") == before


def test_failing_point_is_stored_reported_and_retried(tmp_path, monkeypatch, capsys):
    argv = ("--study", "maneuvering", "--axis", "mass=0.5x,1x,2x", "--out", str(tmp_path),
            "--workers", "1")
    calls = _counting(monkeypatch, fail_mass=20.0)
    assert cli.sweep.run(_sweep_args(*argv)) == 1
    assert len(calls) == 3
    err = capsys.readouterr().err
    assert "point mass=20.0 failed: RuntimeError: solver blew up" in err
    stored = json.loads((tmp_path / "points" / "mass=20.0.json").read_text())
    assert stored["status"] == "failed" and stored["values"] == {"mass": 20.0}
    assert "solver blew up" in stored["error"]
    assert [float(r["mass"]) for r in _rows(tmp_path / "results.csv")] == [5.0, 10.0]

    calls = _counting(monkeypatch)
    assert cli.sweep.run(_sweep_args(*argv)) == 0
    assert calls == [20.0]
    assert [float(r["mass"]) for r in _rows(tmp_path / "results.csv")] == [5.0, 10.0, 20.0]


def test_points_resume_through_pieces_and_a_changed_point_is_redone_saying_so(
        tmp_path, monkeypatch, capsys):
    spec = SweepSpec(("mass=0.5x,2x",), study="maneuvering")
    run_sweep(spec, tmp_path, workers=1)
    pieces = json.loads((tmp_path / "pieces.json").read_text())
    assert sorted(pieces) == ["point/mass=20.0", "point/mass=5.0"]
    assert pieces["point/mass=5.0"]["settings"] == spec.point_spec(spec.points()[0])
    point = tmp_path / "points" / "mass=5.0.json"
    point.write_text(point.read_text().replace('"status"', '"status" ', 1))  # same data, new bytes
    calls = _counting(monkeypatch)
    assert run_sweep(spec, tmp_path, workers=1).computed == ("mass=5.0",)
    assert calls == [5.0]
    assert f"redoing piece 'point/mass=5.0': its output {point} was changed" in \
        capsys.readouterr().err


def test_points_stored_before_sweeps_kept_pieces_are_reused_and_recorded(tmp_path, monkeypatch):
    spec = SweepSpec(("mass=0.5x,2x",), study="maneuvering")
    first = run_sweep(spec, tmp_path, workers=1)
    (tmp_path / "pieces.json").unlink()
    calls = _counting(monkeypatch)
    again = run_sweep(spec, tmp_path, workers=1)
    assert calls == [] and again.computed == () and again.records == first.records
    assert sorted(json.loads((tmp_path / "pieces.json").read_text())) == [
        "point/mass=20.0", "point/mass=5.0"]


def test_a_different_sweep_in_the_same_directory_is_refused(tmp_path):
    run_sweep(SweepSpec(("mass=1x",), methods=("random",), episodes=1), tmp_path, workers=1)
    with pytest.raises(ValueError, match="different sweep.*episodes: stored 1, asked 2"):
        run_sweep(SweepSpec(("mass=1x",), methods=("random",), episodes=2), tmp_path, workers=1)


@pytest.mark.slow
def test_results_do_not_depend_on_backend_or_workers(tmp_path):
    ray = pytest.importorskip("ray")
    spec = SweepSpec(("mass=0.5x,2x", "current=0.2"), methods=("random",), episodes=2, seed=3)
    run_sweep(spec, tmp_path / "one", workers=1)
    run_sweep(spec, tmp_path / "pool", workers=2)
    run_sweep(spec, tmp_path / "ray", backend="ray", workers=2)
    assert not ray.is_initialized()  # the sweep started its local Ray, so it shut it down
    one = _rows(tmp_path / "one" / "results.csv")
    assert len(one) == 2 and one[0]["method"] == "random" and one[0]["current"] == "0.2"
    assert _rows(tmp_path / "pool" / "results.csv") == one
    assert _rows(tmp_path / "ray" / "results.csv") == one


@pytest.mark.slow
def test_retrain_trains_policies_under_the_point(tmp_path, monkeypatch):
    monkeypatch.setattr(training, "VALIDATION_EPISODES", 2)
    spec = SweepSpec(("mass=2x",), methods=("ensemble",), episodes=2, retrain=True,
                     retrain_episodes=2)
    result = run_sweep(spec, tmp_path, workers=1)
    assert not result.failed
    policies = tmp_path / "points" / "mass=20.0" / "policies"
    for method in (*registry.SUB_AGENTS, "ensemble"):
        manifest = json.loads((policies / method / "manifest.json").read_text())
        assert manifest["method"] == method and manifest["episodes"] == 2
    row = _rows(tmp_path / "results.csv", drop=())[0]
    assert row["method"] == "ensemble" and float(row["retrain_wall_time_s"]) > 0


def test_a_point_whose_physics_blows_up_is_stored_as_failed_with_the_reason(tmp_path, capsys,
                                                                          monkeypatch):
    (tmp_path / "cwd").mkdir()
    monkeypatch.chdir(tmp_path / "cwd")  # where MuJoCo logs its warning (MUJOCO_LOG.TXT)
    monkeypatch.setattr(cli.sweep, "check_points", lambda spec: None)  # a blow-up it misses
    argv = ("--study", "maneuvering", "--axis", "yaw_inertia=1e308", "--out", str(tmp_path),
            "--workers", "1")
    assert cli.sweep.run(_sweep_args(*argv)) == 1
    stored = json.loads((tmp_path / "points" / "yaw_inertia=1e+308.json").read_text())
    assert stored["status"] == "failed" and "result" not in stored
    assert stored["error"].startswith("PhysicsError: the dynamics blew up by t = ")
    assert "point yaw_inertia=1e+308 failed: PhysicsError" in capsys.readouterr().err


@pytest.mark.parametrize(("field", "value", "message"), [
    ("status", None, "field 'status' is missing (it must be 'ok' or 'failed')"),
    ("status", "done", "field 'status' must be 'ok' or 'failed', got 'done'"),
    ("result", None, "field 'result' must be a JSON object (the point's result), got None"),
    ("spec", 5, "field 'spec' must be a JSON object, got 5"),
])
def test_a_stored_point_of_the_wrong_shape_names_file_and_field(tmp_path, capsys, field, value,
                                                                message):
    argv = ["sweep", "--study", "maneuvering", "--axis", "mass=1x", "--out", str(tmp_path),
            "--workers", "1", "--quiet"]
    assert cli.main(argv) == 0
    path = tmp_path / "points" / "mass=10.0.json"
    (tmp_path / "pieces.json").unlink()  # as a sweep stored it before sweeps kept pieces
    record = json.loads(path.read_text())
    record[field] = value
    if field == "status" and value is None:
        del record[field]
    path.write_text(json.dumps(record))
    capsys.readouterr()
    assert cli.main(argv) == 2
    assert capsys.readouterr().err == f"usv-mujoco sweep: error: {path}: {message}\n"


def test_weather_axes_give_the_points_a_wind_or_a_sea_and_leave_the_vessel():
    from usv_mujoco.vessel.waves import SeaState
    from usv_mujoco.vessel.wind import WindField

    base = VesselParams.preset("paper")
    axes = [Axis.parse("wind_speed=0,4", base), Axis.parse("wave_height=0.1", base),
            Axis.parse("wave_direction=90", base)]
    points = expand(axes)
    assert [p.label for p in points] == [
        "wind_speed=0.0 wave_height=0.1 wave_direction=90.0",
        "wind_speed=4.0 wave_height=0.1 wave_direction=90.0"]
    weather = points[1].weather()
    assert weather["wind"] == WindField(4.0, 0.0, gust_components=16)
    sea = weather["waves"]
    assert isinstance(sea, SeaState) and sea.parameters[0] == 0.1
    assert sea.direction == pytest.approx(math.pi / 2) and sea.parameters[1] == pytest.approx(
        2 * math.pi / 2.83, rel=1e-3)
    assert points[1].vessel(base) == base
    for text, message in (("wind_speed=2x", "absolute values, not multipliers"),
                          ("wave_period=0", "peak period must be > 0 s"),
                          ("wind_speed=-1", "must be finite and >= 0")):
        with pytest.raises(ValueError, match=message):
            Axis.parse(text, base)


def test_a_maneuvering_sweep_in_wind_gives_each_point_its_straight_run(tmp_path, capsys):
    from usv_mujoco.experiments.sweeps.plots import maneuvering_panels
    from usv_mujoco.vessel.maneuvering import straight_run
    from usv_mujoco.vessel.wind import WindField

    argv = ("--study", "maneuvering", "--axis", "wind_speed=0,3,6", "--axis",
            "wind_direction=0,270", "--seed", "2", "--out", str(tmp_path), "--workers", "1")
    assert cli.sweep.run(_sweep_args(*argv)) == 0
    assert "drift angle deg  speed loss %" in capsys.readouterr().out
    rows = _rows(tmp_path / "results.csv")
    calm = maneuvering_figures(PAPER)
    for row in rows:
        assert float(row["top_speed_m_s"]) == calm.top_speed_m_s  # calm-water trials
        run = straight_run(PAPER, WindField(float(row["wind_speed"]),
                                            math.radians(float(row["wind_direction"])),
                                            gust_components=16), seed=2)
        assert (float(row["drift_angle_deg"]), float(row["speed_loss"])) == (
            run.drift_angle_deg, run.speed_loss)
    beam = {float(r["wind_speed"]): r for r in rows if r["wind_direction"] == "0.0"}
    assert float(beam[0.0]["speed_loss"]) == 0.0
    # a beam wind from port: the autopilot crabs into it (drift < 0), and loses speed, the
    # more the stronger the wind; a head wind (blowing south) slows it without a drift
    assert 0 > float(beam[3.0]["drift_angle_deg"]) > float(beam[6.0]["drift_angle_deg"])
    assert 0 < float(beam[3.0]["speed_loss"]) < float(beam[6.0]["speed_loss"])
    head = next(r for r in rows if r["wind_direction"] == "270.0" and r["wind_speed"] == "6.0")
    assert float(head["speed_loss"]) > 0.05 and abs(float(head["drift_angle_deg"])) < 0.5
    other_seed = SweepSpec(("wind_speed=6",), study="maneuvering", seed=3)
    assert other_seed.point_spec(other_seed.points()[0])["straight_run"]["seed"] == 3
    wind_only = SweepSpec(("wind_speed=1,2",), study="maneuvering")
    assert [c for c, _ in maneuvering_panels(wind_only)] == ["drift_angle_deg", "speed_loss"]
    both = SweepSpec(("wind_speed=1,2", "mass=1x"), study="maneuvering")
    assert len(maneuvering_panels(both)) == 6


def _strip(spec, *paths):
    """``spec`` without the fields at dotted ``paths``, as an earlier sweep stored it."""
    for path in paths:
        *parents, leaf = path.split(".")
        node = spec
        for key in parents:
            node = node[key]
        del node[leaf]
    return spec


@pytest.mark.parametrize("with_pieces", [True, False])
def test_a_point_stored_before_the_weather_fields_is_refused_naming_them(tmp_path, with_pieces):
    spec = SweepSpec(("mass=1x",), study="maneuvering")
    run_sweep(spec, tmp_path, workers=1)
    # as a sweep stored it before the vessel had windage and pontoons and before the straight
    # run: its spec and result lack them
    path = tmp_path / "points" / "mass=10.0.json"
    record = json.loads(path.read_text())
    _strip(record["spec"], "vessel.windage", "vessel.pontoons", "straight_run")
    record["result"] = record["result"]["figures"]
    path.write_text(json.dumps(record))
    pieces = json.loads((tmp_path / "pieces.json").read_text())
    if with_pieces:
        _strip(pieces["point/mass=10.0"]["settings"], "vessel.windage", "vessel.pontoons",
               "straight_run")
        (tmp_path / "pieces.json").write_text(json.dumps(pieces))
    else:
        (tmp_path / "pieces.json").unlink()
    with pytest.raises(ValueError) as info:
        run_sweep(spec, tmp_path, workers=1)
    message = str(info.value)
    assert message.startswith(f"{path} belongs to a different sweep (straight_run: stored "
                              f"nothing, asked {{'course_deg': 90.0, ")
    assert "; vessel.pontoons: stored nothing, asked {'offset': 0.1975, 'beam': 0.125}; " \
           "vessel.windage: stored nothing, asked {'frontal_area': " in message
    assert "predates these fields" in message and "mass" not in message.split("(", 1)[1]
    assert json.loads(path.read_text()) == record  # nothing was mixed in or overwritten
