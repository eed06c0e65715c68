"""MJCF assets: they compile, are fully named, and agree with the parameters."""

import mujoco
import numpy as np
import pytest

from usv_mujoco import VesselParams, simulate
from usv_mujoco.suite import constants
from usv_mujoco.vessel.model import asset_path, assets_dir, build_model
from usv_mujoco.vessel.thrusters import ThrusterLaw

MJCF_FILES = sorted(p.name for p in assets_dir().glob("*.xml"))


def test_assets_exist():
    assert {"usv.xml", "scene.xml", "arena.xml"} <= set(MJCF_FILES)


@pytest.mark.parametrize("name", MJCF_FILES)
def test_every_mjcf_compiles_and_names_every_element(name):
    model = mujoco.MjModel.from_xml_path(str(assets_dir() / name))
    for obj, count in [
        (mujoco.mjtObj.mjOBJ_BODY, model.nbody),
        (mujoco.mjtObj.mjOBJ_JOINT, model.njnt),
        (mujoco.mjtObj.mjOBJ_GEOM, model.ngeom),
        (mujoco.mjtObj.mjOBJ_SITE, model.nsite),
        (mujoco.mjtObj.mjOBJ_ACTUATOR, model.nu),
        (mujoco.mjtObj.mjOBJ_SENSOR, model.nsensor),
        (mujoco.mjtObj.mjOBJ_MESH, model.nmesh),
        (mujoco.mjtObj.mjOBJ_MATERIAL, model.nmat),
        (mujoco.mjtObj.mjOBJ_CAMERA, model.ncam),
        (mujoco.mjtObj.mjOBJ_LIGHT, model.nlight),
    ]:
        first = 1 if obj == mujoco.mjtObj.mjOBJ_BODY else 0  # the world body
        for i in range(first, count):
            assert mujoco.mj_id2name(model, obj, i), f"{name}: unnamed {obj.name} #{i}"
    if name != "usv.xml":  # the vessel file is included by the scenes, which carry keyframes
        assert model.nkey >= 1, "a keyframe"


def test_mjcf_inertia_is_the_paper_preset():
    model = mujoco.MjModel.from_xml_path(str(assets_dir() / "scene.xml"))
    paper = VesselParams.preset("paper")
    hull = model.body("usv").id
    assert model.body_mass[hull] == pytest.approx(paper.mass, rel=1e-6)
    assert model.body_inertia[hull][2] == pytest.approx(paper.yaw_inertia, rel=1e-6)
    assert model.body_ipos[hull] == pytest.approx((paper.cg_x, 0.0, 0.0), rel=1e-6)
    lo, hi = model.actuator_ctrlrange[0]
    assert (lo, hi) == pytest.approx(ThrusterLaw.of(paper).state_range, rel=1e-6)
    assert model.actuator_dynprm[0][0] == pytest.approx(paper.thruster_time_constant, rel=1e-6)
    assert model.actuator_gainprm[0][0] == 0.0, "the coupling applies the thrust"


def test_build_model_applies_parameters():
    otter = VesselParams.preset("otter")
    model = build_model(otter, "arena.xml")
    hull = model.body("usv").id
    assert model.body_mass[hull] == pytest.approx(otter.mass)
    assert model.body_inertia[hull][2] == pytest.approx(otter.yaw_inertia)
    assert model.geom("usv_collision").size[0] == pytest.approx(otter.hull_radius)
    port, stbd = model.site("thruster_port").pos, model.site("thruster_starboard").pos
    assert port[1] == pytest.approx(otter.thruster_lever_arm)
    assert stbd[1] == pytest.approx(-otter.thruster_lever_arm)
    assert model.actuator_dynprm[0][0] == pytest.approx(otter.thruster_time_constant)


@pytest.mark.parametrize("preset", ["paper", "otter"])
def test_random_thrust_runs_clean(preset):
    params = VesselParams.preset(preset)
    rng = np.random.default_rng(0)
    lo, hi = -1.5 * params.max_thrust_reverse, 1.5 * params.max_thrust_forward
    commands = rng.uniform(lo, hi, size=(100, 2))  # beyond the limits: saturation must hold
    traj = simulate(params, commands, duration=10.0)
    assert traj.warnings == {}
    for name in ("x", "y", "psi", "u", "v", "r"):
        assert np.all(np.isfinite(getattr(traj, name))), name
    assert np.all(traj.thrust <= params.max_thrust_forward + 1e-9)
    assert np.all(traj.thrust >= -params.max_thrust_reverse - 1e-9)


def test_physics_options_come_with_the_vessel():
    spec = mujoco.MjSpec.from_file(str(asset_path("usv.xml")))
    model = spec.compile()
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    np.testing.assert_array_equal(model.opt.gravity, 0.0)


def test_arena_sizes_agree_with_the_scene_constants():
    """The arena's MJCF repeats two sizes of `suite.constants`, its one source: they must agree."""
    model = mujoco.MjModel.from_xml_path(str(asset_path("arena.xml")))
    for body in ("obstacle_0", "obstacle_1", "obstacle_2"):
        geom = model.body_geomadr[model.body(body).id]
        assert model.geom_size[geom, 0] == pytest.approx(constants.OBSTACLE_RADIUS_M)
    goal = model.body_geomadr[model.body("goal").id]
    np.testing.assert_allclose(2 * model.geom_size[goal, :2], constants.GOAL_SIZE_M)
