"""The physics testbed: model health, no-slip odometry, encoder and log contracts, determinism."""

from __future__ import annotations

import json
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from conftest import QUIET_GYRO, floor_load_n
from rover_sim.config import WHEELS, RunConfig, TrackConfig
from rover_sim.episode import Episode, rng_for
from rover_sim.model import MODEL_DIR, SCENE_XML, build_spec, wheel_plant
from rover_sim.physics import Physics, slip_ratio
from rover_sim.run_files import read_csv, write_run
from rover_sim.runner import simulate
from rover_sim.soil.presets import SoilConfig

SCENES = sorted(MODEL_DIR.glob("scene*.xml"))


@pytest.mark.parametrize("scene", SCENES, ids=lambda p: p.name)
def test_scene_steps_with_random_controls_without_warnings(scene: Path):
    model = mujoco.MjModel.from_xml_path(str(scene))
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    lo, hi = model.actuator_ctrlrange.T
    for _ in range(1500):
        data.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(model, data)
    assert not data.warning.number.any(), data.warning.number
    assert np.isfinite(data.qpos).all()


def test_every_element_is_named():
    model = mujoco.MjModel.from_xml_path(str(MODEL_DIR / "scene.xml"))
    for kind, count in [
        (mujoco.mjtObj.mjOBJ_JOINT, model.njnt),
        (mujoco.mjtObj.mjOBJ_ACTUATOR, model.nu),
        (mujoco.mjtObj.mjOBJ_SENSOR, model.nsensor),
        (mujoco.mjtObj.mjOBJ_BODY, model.nbody),
    ]:
        for i in range(1 if kind == mujoco.mjtObj.mjOBJ_BODY else 0, count):
            assert mujoco.mj_id2name(model, kind, i), (kind, i)


def test_track_scene_steps_with_random_controls_without_warnings():
    physics = Episode.build(RunConfig(), seed=3).physics
    rng = np.random.default_rng(1)
    for _ in range(300):
        physics.control_step(rng.uniform(-1.0, 1.0, 4))
    assert physics.warnings() == []
    physics.check_divergence()


def test_saved_model_reloads_equal():
    sim = Episode.build(RunConfig()).physics
    reloaded = mujoco.MjModel.from_xml_string(sim.to_xml())
    np.testing.assert_array_equal(reloaded.hfield_data, sim.model.hfield_data)
    np.testing.assert_array_equal(reloaded.hfield_size, sim.model.hfield_size)
    np.testing.assert_array_equal(reloaded.geom_pos, sim.model.geom_pos)
    np.testing.assert_array_equal(reloaded.dof_frictionloss, sim.model.dof_frictionloss)
    np.testing.assert_array_equal(reloaded.actuator_gainprm, sim.model.actuator_gainprm)
    assert reloaded.opt.timestep == sim.model.opt.timestep


@pytest.mark.parametrize("robot", ["pioneer-at", "rocker-bogie", "husky-class"])
def test_saved_model_is_mujocos_own_text_after_a_run(robot):
    """``Physics.to_xml`` (MuJoCo's writer through a file) is ``MjSpec.to_xml``'s text (which
    compiles the spec again first), after stepping and steering too: the spec compiled at the
    build is still the model run."""
    physics = Episode.build(RunConfig(robot=robot), seed=2).physics
    for _ in range(20):
        physics.control_step(np.full(len(physics.wheels), 0.5))
    assert physics.to_xml() == physics.spec.to_xml()


# A flat track with a film of sand over the floor: the tyres roll on the floor (friction 0.6), no
# sinkage (a sunk wheel rolls on a smaller radius) and no slip, so the encoder distance must
# equal the travelled distance.
FLAT = TrackConfig(footprints_per_m2=0.0, roughness_m=0.0)
FILM = SoilConfig(sand_depth_m=0.001)


@pytest.fixture(scope="module")
def flat_run():
    config = RunConfig(path="straight", speed_mm_s=500.0, seed=4, track=FLAT, soil=FILM)
    return simulate(config)


def test_no_slip_encoder_distance_matches_travelled_distance(flat_run):
    """On a high-friction flat floor wheels roll without slip: s = r * angle (within 0.5 %)."""
    log, truth, info = flat_run.log, flat_run.truth, flat_run.info
    mpc = info["metres_per_count"]
    counts = np.stack([log[w] for w in WHEELS], axis=1)
    encoder_distance = (counts[-1] - counts[0]).mean() * mpc
    travelled = np.hypot(np.diff(truth["x"]), np.diff(truth["y"])).sum()
    assert travelled > 9.9
    assert abs(encoder_distance / travelled - 1.0) < 0.005


def test_logged_counts_are_floor_of_logged_angles(flat_run):
    log, truth, info = flat_run.log, flat_run.truth, flat_run.info
    cpr = info["counts_per_rev"]
    for j, w in enumerate(WHEELS):
        phase = info["encoder_phases"][j]
        expected = np.floor(truth[f"angle_{w}"] * cpr / (2 * math.pi) + phase).astype(np.int64)
        np.testing.assert_array_equal(log[w], expected)


def test_first_row_is_the_start_and_rows_are_one_sampling_interval_apart(flat_run):
    truth, info = flat_run.truth, flat_run.info
    assert (truth["t"][0], truth["x"][0], truth["y"][0], truth["yaw"][0]) == (0.0, 0.0, 0.0, 0.0)
    interval = 1.0 / info["sample_rate_hz"]
    np.testing.assert_allclose(np.diff(truth["t"])[:-1], interval, rtol=1e-9)
    assert 0.0 < np.diff(truth["t"])[-1] <= interval + 1e-9  # a last, partial interval


def test_run_reports_its_counts_and_timing(flat_run):
    info = flat_run.info
    assert info["status"] == "stopped"
    assert abs(info["final_pose"]["x"] - 10.0) < 0.02
    steps_per_control = round(1.0 / (info["timestep_s"] * info["control_rate_hz"]))
    assert info["physics_steps"] % steps_per_control == 0
    assert info["physics_steps"] * info["timestep_s"] <= info["sim_time_s"] + 1e-9
    assert info["metres_per_count"] == pytest.approx(2 * math.pi * 0.111 / 9963)


def test_same_seed_gives_byte_identical_log(tmp_path):
    config = RunConfig(path="straight", speed_mm_s=1500.0, seed=11)
    a = write_run(simulate(config), tmp_path / "a")
    b = write_run(simulate(config), tmp_path / "b")
    assert (a / "log.csv").read_bytes() == (b / "log.csv").read_bytes()
    c = write_run(simulate(RunConfig(path="straight", speed_mm_s=1500.0, seed=12)), tmp_path / "c")
    assert (a / "log.csv").read_bytes() != (c / "log.csv").read_bytes()
    log = read_csv(a / "log.csv")
    info = json.loads((a / "run.json").read_text())
    assert info["status"] == "stopped"
    assert info["end_point_distance_m"] < 0.02  # the operator stops within 2 cm (Section 3)
    assert list(log) == ["t", "lf", "lb", "rf", "rb", "gyro_z"]
    assert np.all(np.diff(log["t"]) > 0)


def test_gearbox_friction_lets_a_slow_wheel_skid():
    """Dry gearbox friction: with the motor off, a wheel dragged along skids (fewer pulses)."""
    config = RunConfig(path="straight", speed_mm_s=100.0, seed=2,
                       track=TrackConfig(footprints_per_m2=0.0, roughness_m=0.0))
    spec, _, ruts = build_spec(config, rng_for(0, "track"), rng_for(0, "drive_train"))
    for w in WHEELS:
        spec.joint(w).frictionloss = 5.0  # gearbox seized: more than traction can overcome
    sim = Physics(spec, config, ruts)
    for _ in range(50):
        sim.control_step(np.zeros(4))
    # Push the chassis forward; the seized wheels slide rather than roll.
    chassis = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_BODY, "chassis")
    sim.data.xfrc_applied[chassis, 0] = 400.0
    x0 = sim.pose()[0]
    angle0 = sim.wheel_angles_view.copy()
    for _ in range(50):
        sim.control_step(np.zeros(4))
    travelled = sim.pose()[0] - x0
    rolled = (sim.wheel_angles_view - angle0).mean() * sim.geometry.wheel_radius_m
    assert travelled > 0.05
    assert rolled < 0.5 * travelled


@pytest.fixture(scope="module")
def driven_sim():
    """A rover driven with slightly uneven motor commands over the default sand for 1 s."""
    physics = Episode.build(RunConfig(), seed=5).physics
    for _ in range(100):
        physics.control_step(np.array([0.5, 0.4, 0.6, 0.5]))
    return physics


def test_decoded_snapshot_equals_mujocos_state(driven_sim):
    """``decode`` of a snapshot, against the same quantities computed independently from
    MuJoCo's state (after mj_forward, so that the sensors describe the current state)."""
    sim = driven_sim
    m, d = sim.model, sim.data
    mujoco.mj_forward(m, d)
    out = {k: v[0] for k, v in sim.decode(sim.snapshot_view.copy()).items()}
    hinge = [m.joint(w) for w in WHEELS]
    np.testing.assert_allclose(out["angles"], [d.qpos[j.qposadr[0]] for j in hinge], atol=1e-12)
    np.testing.assert_allclose(out["rates"], [d.qvel[j.dofadr[0]] for j in hinge], atol=1e-12)
    imu = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, "imu")
    np.testing.assert_allclose(out["pos"], d.site_xpos[imu], atol=1e-12)
    assert out["gyro_z"] == pytest.approx(d.qvel[5], abs=1e-12)  # free joint: body-frame rate
    chassis = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "chassis")
    rot = d.xmat[chassis].reshape(3, 3)
    assert out["yaw"] == pytest.approx(math.atan2(rot[1, 0], rot[0, 0]), abs=1e-9)
    velocity = np.zeros(6)
    for j, w in enumerate(WHEELS):
        hub = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"hub_{w}")
        mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_SITE, hub, velocity, 1)
        assert out["hub_x"][j] == pytest.approx(velocity[3], abs=1e-9)
    r = sim.geometry.wheel_radius_m
    np.testing.assert_allclose(out["slip"], slip_ratio(out["rates"] * r, out["hub_x"]))
    assert out["clock"] == pytest.approx(d.time, abs=1e-12)
    # the soil and the floor under it carry the rover: their loads are the rover's weight,
    # within the vertical acceleration of a rover driving over uneven sand
    weight = m.body_subtreemass[m.body("chassis").id] * 9.81
    assert out["soil_load"].sum() + floor_load_n(m, d) == pytest.approx(weight, rel=0.25)
    assert out["soil_load"].sum() > 0.3 * weight


def test_sensors_describe_the_state_one_physics_step_back():
    physics = Episode.build(RunConfig(), seed=5).physics
    physics.control_step(np.array([0.5, 0.4, 0.6, 0.5]))
    assert physics.sensor_time == pytest.approx(physics.time - physics.model.opt.timestep,
                                                abs=1e-12)


def test_slip_ratio_signs_and_limits():
    rim = np.array([1.0, 0.5, 1.0, 0.0, 0.0])
    hub = np.array([1.0, 1.0, 0.5, 1.0, 0.0])
    np.testing.assert_array_equal(slip_ratio(rim, hub), [0.0, -0.5, 0.5, -1.0, 0.0])


@pytest.fixture(scope="module")
def quiet_gyro_winding():
    """A winding run whose gyro has no noise terms (only the angle quantum)."""
    return simulate(RunConfig(path="winding", speed_mm_s=1000.0, seed=2, gyro=QUIET_GYRO),
                    keep=True)


def test_logged_gyro_integrates_to_the_true_heading(quiet_gyro_winding):
    """A noise-free gyro's logged mean rates sum to the true yaw (within the chassis tilt on
    rough sand and the hold of the body rate over each 10 ms period: 15 mrad over a run that
    swings its heading by more than a radian)."""
    r = quiet_gyro_winding
    t, gyro_z, yaw = r.log["t"], r.log["gyro_z"], r.truth["yaw"]
    heading = np.concatenate([[0.0], np.cumsum(gyro_z[1:] * np.diff(t))])
    assert np.ptp(yaw) > 1.0
    assert np.abs(heading - yaw).max() < 0.015


def test_logged_angles_are_the_hinges_as_integrated_by_mujoco(quiet_gyro_winding):
    """The last logged angles, read independently from the hinge state at the end: MuJoCo's
    sensors describe the state one step back, and qpos advanced by timestep * qvel since."""
    r = quiet_gyro_winding
    m, d = r.episode.physics.model, r.episode.physics.data
    for w in WHEELS:
        joint = m.joint(w)
        before = d.qpos[joint.qposadr[0]] - m.opt.timestep * d.qvel[joint.dofadr[0]]
        assert r.truth[f"angle_{w}"][-1] == pytest.approx(before, abs=1e-9)
    assert abs(r.truth["angle_lf"][-1]) > 50.0  # the wheels turned many times


def test_controllers_nominal_plant_stays_near_the_model():
    """``controllers`` cannot read the MJCF, so WheelPlant's stand-alone defaults are a second
    copy of the drive train; the runner designs on the model's. Keep the copy within 25 %."""
    from dataclasses import fields

    from controllers.plant import WheelPlant

    model_plant = wheel_plant(mujoco.MjModel.from_xml_path(str(SCENE_XML)))
    for f in fields(WheelPlant):
        nominal, modelled = getattr(WheelPlant(), f.name), getattr(model_plant, f.name)
        assert nominal == pytest.approx(modelled, rel=0.25), f.name
