"""The robot as built (BodyConfig): each tyre's rolling radius, the chassis mass and its centre of
mass. Physics: the no-slip distance on the hard floor scales with the radius; the static wheel
loads split as the lever law says."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from rover_sim.config import WHEELS, BodyConfig, DriveTrainConfig, RunConfig, TrackConfig
from rover_sim.driver import DriverConfig
from rover_sim.episode import Episode
from rover_sim.model import wheel_plant
from rover_sim.runner import wheel_controller
from rover_sim.soil.presets import SoilConfig

# A flat track with a film of sand over the floor: the tyres roll on the floor without sinkage
# or slip (as in tests/test_simulation.py).
FLAT = dict(track=TrackConfig(footprints_per_m2=0.0, roughness_m=0.0),
            soil=SoilConfig(sand_depth_m=0.001))
G = 9.81


def held_episode(config: RunConfig, hold_s: float = 1.0):
    """The episode settled with its wheels held by the run's controller, then ``hold_s`` more."""
    episode = Episode.build(config)
    controller = wheel_controller(config, wheel_plant(episode.physics.model))
    controller.reset()
    zero = np.zeros(4)
    episode.settle(lambda angles: controller(zero, angles))
    servo = episode.wheel_servo(controller)
    for _ in range(int(hold_s * config.control_rate_hz)):
        servo(zero)
    return episode, servo


def rolled_distance_per_radian(config: RunConfig) -> float:
    """Ground distance over the mean hinge angle of 3 s at 0.3 m/s on the hard floor, m/rad."""
    episode, servo = held_episode(config, hold_s=0.0)
    physics = episode.physics
    rate = np.full(4, 0.3 / physics.geometry.wheel_radius_m)
    for _ in range(100):  # the ramp up
        servo(rate)
    x0, y0, _ = physics.pose()
    a0 = physics.wheel_angles_view.copy()
    for _ in range(200):
        servo(rate)
    x1, y1, _ = physics.pose()
    return float(np.hypot(x1 - x0, y1 - y0) / (physics.wheel_angles_view - a0).mean())


def test_the_no_slip_distance_on_the_floor_scales_with_the_tyre_radius():
    nominal = rolled_distance_per_radian(RunConfig(seed=3, **FLAT))
    bigger = rolled_distance_per_radian(RunConfig(
        seed=3, body=BodyConfig(tyre_radius_factors=dict.fromkeys(WHEELS, 1.02)), **FLAT))
    assert nominal == pytest.approx(0.111, rel=0.003)  # rolls on its own radius
    assert bigger / nominal == pytest.approx(1.02, rel=0.002)


def test_the_encoders_and_the_odometry_keep_the_nominal_radius():
    body = BodyConfig(tyre_radius_factors={"lf": 1.02, "rb": 0.985})
    physics = Episode.build(RunConfig(body=body)).physics
    geometry = physics.geometry
    assert geometry.wheel_radius_m == 0.111  # what the firmware and metres-per-count use
    assert geometry.tyre_radii_m == pytest.approx((0.11322, 0.111, 0.111, 0.109335), abs=1e-9)
    model = physics.model
    for w, r in zip(WHEELS, geometry.tyre_radii_m, strict=True):
        assert model.geom(f"wheel_{w}").size[0] == r  # the cylinder the floor and soil see
    assert wheel_plant(model).wheel_radius == 0.111
    # the saved model.xml reloads to the same tyres and nominal radius
    reloaded = mujoco.MjModel.from_xml_string(physics.to_xml())
    np.testing.assert_array_equal(reloaded.geom_size, model.geom_size)


def test_the_tyre_spread_is_the_robots_own():
    def radii(**kw):
        config = RunConfig(body=BodyConfig(tyre_radius_spread=0.01), **kw)
        return np.array(Episode.build(config).physics.geometry.tyre_radii_m)

    a, b = radii(seed=1), radii(seed=2)
    assert not np.allclose(a, b)
    assert np.all(np.abs(a / 0.111 - 1.0) <= 0.02 + 1e-6)  # clipped at 2 sigma
    np.testing.assert_array_equal(radii(seed=5, robot_seed=1), a)  # one robot across runs
    default = np.array(Episode.build(RunConfig(seed=1)).physics.geometry.tyre_radii_m)
    np.testing.assert_array_equal(default, 0.111)  # spread 0 by default: the MJCF's tyres


@pytest.mark.parametrize("bad, words", [
    ({"tyre_radius_spread": 0.05}, "tyre_radius_spread"),
    ({"tyre_radius_factors": {"lf": 1.05}}, "tyre_radius_factors"),
    ({"tyre_radius_factors": {"xx": 1.0}}, "unknown wheel"),
    # a log-contract name (an eight-wheeler's) passes the section, and the robot refuses it
    ({"tyre_radius_factors": {"lm1": 1.0}}, "the pioneer-at has no wheel 'lm1'"),
    ({"extra_friction_nm": {"rm2": 1.0}}, "the pioneer-at has no wheel 'rm2'"),
    ({"chassis_mass_kg": 50}, "chassis_mass_kg"),
    ({"chassis_mass_kg": 5}, "chassis_mass_kg"),
    ({"chassis_com_x_m": 0.2}, "chassis_com_x_m"),
])
def test_a_body_outside_the_robots_range_is_refused_in_one_line(bad, words):
    with pytest.raises(ValueError, match=words) as err:
        RunConfig().with_overrides(bad)
    assert "\n" not in str(err.value)


def wheel_loads(episode: Episode) -> np.ndarray:
    """Each wheel's normal load from the soil and the floor under it (4,), N."""
    physics = episode.physics
    model, data = physics.model, physics.data
    mujoco.mj_forward(model, data)
    loads = physics.decode(physics.snapshot_view)["soil_load"][0].copy()
    floor = model.geom("floor").id
    tyres = {model.geom(f"wheel_{w}").id: j for j, w in enumerate(WHEELS)}
    force = np.zeros(6)
    for i in range(data.ncon):
        c = data.contact[i]
        other = c.geom2 if c.geom1 == floor else c.geom1 if c.geom2 == floor else None
        if other in tyres:
            mujoco.mj_contactForce(model, data, i, force)
            loads[tyres[other]] += force[0]
    return loads


@pytest.mark.parametrize("mass, com_x", [(None, None), (30.0, 0.08), (14.0, -0.08)])
def test_static_wheel_loads_split_as_the_lever_law_says(mass, com_x):
    config = RunConfig(seed=2, body=BodyConfig(chassis_mass_kg=mass, chassis_com_x_m=com_x),
                       **FLAT)
    episode, _ = held_episode(config)
    model, data = episode.physics.model, episode.physics.data
    chassis = model.body("chassis").id
    total_mass = model.body_subtreemass[chassis]
    assert total_mass == pytest.approx((21.5 if mass is None else mass) + 4 * 1.2)
    # the robot's centre of mass along its x axis, against the axles' (chassis frame)
    frame = data.xmat[chassis].reshape(3, 3)
    com = frame.T @ (data.subtree_com[chassis] - data.xpos[chassis])
    assert com[0] == pytest.approx(0.0 if com_x is None else com_x * (mass / total_mass),
                                   abs=0.002)
    xy = episode.physics.geometry.wheel_xy
    x_front, x_rear = xy[0][0], xy[1][0]  # lf, lb
    front_share = (com[0] - x_rear) / (x_front - x_rear)
    loads = wheel_loads(episode)
    assert loads.sum() == pytest.approx(total_mass * G, rel=0.01)
    measured = (loads[0] + loads[2]) / loads.sum()  # lf + rf
    assert measured == pytest.approx(front_share, abs=0.01)


# --- The floor's breakaway (soil.floor_breakaway_ratio, soil.floor_stribeck_speed_m_s) -------

KINETIC = 0.6  # the floor's friction in the MJCF: the tyre's sliding friction on it
MUJOCO_DEFAULT_SOLIMP = (0.9, 0.95, 0.001)  # a stiff wall at touch: the tyre bounces


def floor_traction(ratio: float, v_s: float, slip: float,
                   solimp: tuple | None = None) -> tuple[float, float]:
    """(the floor's traction over its load, the tyre's sliding speed on it, m/s) on the rig: a
    Pioneer wheel under 64 N on 1 mm of sand over the floor, 100 mm/s, the slip imposed; the
    floor's impedance the scenes' (from zero at touch) unless ``solimp``."""
    from rover_sim.wheel_rig import RigConfig, run_rig

    soil = SoilConfig(sand_depth_m=0.001, floor_breakaway_ratio=ratio,
                      floor_stribeck_speed_m_s=v_s)
    out = run_rig(RigConfig(soil=soil, slip=slip, length_m=0.5, floor_solimp=solimp))
    assert out["floor_load_n"] == pytest.approx(64.0, rel=0.02)  # the floor carries the wheel
    return out["floor_traction_n"] / out["floor_load_n"], out["floor_sliding_m_s"]


def test_a_tyre_slides_on_the_floor_at_its_friction_only_where_the_contact_starts_soft():
    """Coulomb's law on the floor, mu = 0.6: with the scenes' impedance rising from zero at
    touch the sliding tyre's traction is 0.600 of its load; MuJoCo's default impedance (0.9 at
    touch) sets the hub bouncing and the mean traction falls short (0.40-0.57 measured), the
    chatter that kept a 2.5-5 ms step from converging (models/pioneer_at/README.md)."""
    soft, _ = floor_traction(1.0, 0.01, 0.2)
    stiff, sliding = floor_traction(1.0, 0.01, 0.2, solimp=MUJOCO_DEFAULT_SOLIMP)
    assert soft == pytest.approx(KINETIC, abs=0.003)
    assert sliding > 0.006 and stiff < KINETIC - 0.02


@pytest.mark.parametrize("v_s", [0.02, 0.005])
def test_the_floor_breakaway_follows_the_exponential_stribeck_law(v_s):
    """mu(v) = mu_k + (mu_s - mu_k) exp(-v / v_s): above the sliding friction at the breakaway,
    falling to it as the tyre slides faster (Olsson et al. 1998), measured as the carriage
    holds the wheel back."""
    ratio = 1.3
    measured = [floor_traction(ratio, v_s, slip) for slip in (0.1, 0.15, 0.2)]
    for mu, v in measured:
        law = KINETIC + (ratio * KINETIC - KINETIC) * math.exp(-v / v_s)
        assert mu == pytest.approx(law, abs=0.002)
    mus = [mu for mu, _ in measured]
    assert mus[0] > mus[1] > mus[2] > KINETIC  # the decay from the grip to the sliding value
    if v_s == 0.02:
        assert mus[0] > KINETIC + 0.1  # 10 mm/s: most of the static grip's excess is left
    else:
        assert mus[2] == pytest.approx(KINETIC, abs=0.002)  # 24 mm/s: sliding at mu_k


@pytest.mark.parametrize("ratio", [1.0, 1.3, 1.5])
def test_a_tyre_on_the_floor_breaks_loose_at_its_static_grip(ratio):
    """The static peak: a torque rising at 3 N m/s turns a wheel held on the floor (64 N, 1 mm
    of sand) once the floor's traction passes mu_s N (v_s 0.1 m/s, above the soft contact's
    creep of ~10 mm/s; measured 0.615 / 0.778 / 0.884 at mu_s 0.6 / 0.78 / 0.9: the ramp's
    overshoot while the rim reaches 20 mm/s against the Stribeck decay as it creeps)."""
    from rover_sim.wheel_rig import RigConfig, run_breakaway

    soil = SoilConfig(sand_depth_m=0.001, floor_breakaway_ratio=ratio,
                      floor_stribeck_speed_m_s=0.1)
    out = run_breakaway(RigConfig(soil=soil))
    assert out["floor_load_n"] == pytest.approx(64.0, rel=0.02)
    assert out["grip"] == pytest.approx(ratio * KINETIC, abs=0.02)


def test_without_a_breakaway_the_floor_is_coulomb_and_the_model_unchanged():
    for slip in (0.1, 0.2):
        mu, _ = floor_traction(1.0, 0.02, slip)
        assert mu == pytest.approx(KINETIC, abs=1e-3)
    default = Episode.build(RunConfig(seed=1)).physics.model
    explicit = Episode.build(RunConfig(seed=1).with_overrides(
        {"floor_breakaway_ratio": 1.0, "floor_stribeck_speed_m_s": 0.05})).physics.model
    for name in ("geom_friction", "geom_priority", "geom_solimp", "geom_solref"):
        np.testing.assert_array_equal(getattr(default, name), getattr(explicit, name))


def test_the_breakaway_gives_the_tyres_the_static_grip_and_keeps_the_floors_contact():
    config = RunConfig(seed=1).with_overrides({"floor_breakaway_ratio": 1.25})
    physics = Episode.build(config).physics
    model = physics.model
    floor = model.geom("floor").id
    for w in WHEELS:
        tyre = model.geom(f"wheel_{w}").id
        assert model.geom_friction[tyre, 0] == pytest.approx(0.75)  # mu_s = 1.25 x 0.6
        assert model.geom_priority[tyre] > model.geom_priority[floor]
        np.testing.assert_array_equal(model.geom_solimp[tyre], model.geom_solimp[floor])
        np.testing.assert_array_equal(model.geom_solref[tyre], model.geom_solref[floor])
    reloaded = mujoco.MjModel.from_xml_string(physics.to_xml())  # model.xml keeps the law
    np.testing.assert_array_equal(reloaded.geom_friction, model.geom_friction)
    np.testing.assert_array_equal(reloaded.geom_priority, model.geom_priority)


@pytest.mark.parametrize("bad, words", [
    ({"floor_breakaway_ratio": 2.0}, "floor_breakaway_ratio"),
    ({"floor_breakaway_ratio": 0.9}, "floor_breakaway_ratio"),
    ({"floor_stribeck_speed_m_s": 0.5}, "floor_stribeck_speed_m_s"),
    ({"soil.floor_stribeck_speed_m_s": 0.0}, "floor_stribeck_speed_m_s"),
])
def test_a_floor_law_outside_its_range_is_refused_in_one_line(bad, words):
    with pytest.raises(ValueError, match=words) as err:
        RunConfig().with_overrides(bad)
    assert "\n" not in str(err.value)


# --- The firmware's servo on the command line (item 4) ----------------------------------------

def test_the_command_line_offers_the_firmwares_servo():
    import argparse

    from cli.run import add_arguments, config_from_args
    from controllers import P2OS

    parser = argparse.ArgumentParser()
    add_arguments(parser)
    args = parser.parse_args(["--path", "straight", "--speed", "200", "--controller", "p2os",
                              "--out", "x", "--set", "trans_kp=20"])
    config = config_from_args(args)
    assert config.controller == P2OS and config.p2os.trans_kp == 20.0
    assert config.p2os.trans_acc_mm_s2 == 300.0  # TRANSACC's FLASH default (the manuals)


# --- The motors' spread (drive_train.stall_torque_spread) -------------------------------------

def motor_curves(config: RunConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each wheel's stall torque (N m), no-load speed (rad/s) and gearbox friction (N m)."""
    model = Episode.build(config).physics.model
    ids = [model.actuator(w).id for w in WHEELS]
    stall = model.actuator_gainprm[ids, 0]
    dofs = [model.jnt_dofadr[model.joint(w).id] for w in WHEELS]
    return stall, stall / -model.actuator_biasprm[ids, 2], model.dof_frictionloss[dofs]


def test_each_motor_draws_its_stall_torque_from_the_robots_seed():
    from rover_sim.episode import rng_for
    from rover_sim.soil.attach import xml_rounded

    spread = 0.05
    stall, noload, friction = motor_curves(RunConfig(seed=3, drive_train=DriveTrainConfig(
        stall_torque_spread=spread)))
    rng = rng_for(3, "drive_train")
    rng.normal(0.0, 1.0, 4)  # the gearboxes' draws come first
    expected = [xml_rounded(10.0 * (1.0 + d))
                for d in rng.normal(0.0, 1.0, 4).clip(-2.0, 2.0) * spread]
    np.testing.assert_array_equal(stall, expected)
    np.testing.assert_allclose(noload, 18.0, rtol=1e-5)  # one no-load speed: the windings differ
    nominal_stall, nominal_noload, nominal_friction = motor_curves(RunConfig(seed=3))
    np.testing.assert_array_equal(nominal_stall, 10.0)  # default 0: four motors alike
    np.testing.assert_array_equal(friction, nominal_friction)  # the gearboxes' draws unchanged
    other, _, _ = motor_curves(RunConfig(seed=9, robot_seed=3, drive_train=DriveTrainConfig(
        stall_torque_spread=spread)))
    np.testing.assert_array_equal(other, stall)  # one robot across runs


@pytest.mark.parametrize("value", [-0.01, 0.2])
def test_a_motor_spread_outside_its_range_is_refused_in_one_line(value):
    with pytest.raises(ValueError, match="stall_torque_spread") as err:
        RunConfig().with_overrides({"stall_torque_spread": value})
    assert "\n" not in str(err.value)


# --- The operator's joystick (driver.mode = "joystick") ---------------------------------------

OPERATOR_DT = 0.05  # the operator's 20 Hz (RunConfig.operator_rate_hz)


def joystick_on_a_unicycle(config: DriverConfig, seed: int, yaw0: float = 0.0,
                           path: str = "straight", speed: float = 0.2) -> tuple:
    """The joystick driving an ideal unicycle at the operator's rate; (driver, commands: rows
    of t, v, omega)."""
    from rover_sim.driver import Joystick
    from rover_sim.paths import make_path

    driver = Joystick(make_path(path), speed, config, rng=np.random.default_rng(seed))
    x = y = 0.0
    yaw, t, rows = yaw0, 0.0, []
    for k in range(100_000):
        t = k * OPERATOR_DT
        v, omega, done = driver.command(x, y, yaw, t)
        if done:
            break
        rows.append((t, v, omega))
        x += v * math.cos(yaw) * OPERATOR_DT
        y += v * math.sin(yaw) * OPERATOR_DT
        yaw += omega * OPERATOR_DT
    return driver, np.array(rows)


def test_the_joystick_moves_its_sticks_in_steps_a_reaction_time_after_it_sees_an_error():
    config = DriverConfig(mode="joystick")
    driver, rows = joystick_on_a_unicycle(config, seed=4, yaw0=0.2, path="winding")
    assert driver.state.value == "done"
    t, v, omega = rows.T
    # step-like: the throttle at 0, the creep speed or a quarter of the cruise speed's multiples,
    # the steering at whole multiples of 0.05 rad/s
    quarters = v / 0.05
    assert np.all((v == 0.0) | (v == config.creep_speed_m_s)
                  | (np.abs(quarters - np.rint(quarters)) < 1e-12))
    np.testing.assert_allclose(omega / 0.05, np.rint(omega / 0.05), atol=1e-9)
    # the sticks move only at the corrections, each a drawn reaction time after the error was
    # seen (at the first operator update from then on), and the next error is seen only after
    rng = np.random.default_rng(4)
    assert len(driver.corrections) >= 10
    ticks = []
    for seen, move, v_new, omega_new in driver.corrections:
        reaction = min(max(0.25 + 0.05 * rng.standard_normal(), 0.1), 0.5)
        assert move == pytest.approx(seen + reaction, abs=1e-12)
        tick = math.ceil((move - 1e-9) / OPERATOR_DT)
        assert rows[tick, 1] == v_new and rows[tick, 2] == omega_new
        ticks.append(tick)
    moved = np.flatnonzero(np.diff(rows[:, 1:], axis=0).any(axis=1)) + 1
    assert set(moved.tolist()) <= set(ticks)
    pairs = zip(driver.corrections[1:], driver.corrections[:-1], strict=False)
    assert all(later[0] >= earlier[1] - 1e-9 for later, earlier in pairs)


def test_the_joystick_is_seeded_and_its_dead_band_holds_the_stick():
    config = DriverConfig(mode="joystick")
    a, rows_a = joystick_on_a_unicycle(config, seed=1, yaw0=0.2)
    b, rows_b = joystick_on_a_unicycle(config, seed=1, yaw0=0.2)
    c, _ = joystick_on_a_unicycle(config, seed=2, yaw0=0.2)
    np.testing.assert_array_equal(rows_a, rows_b)
    assert [x[1] - x[0] for x in a.corrections] != [x[1] - x[0] for x in c.corrections]
    # no spread: every reaction is the mean, 0.25 s = five operator updates
    fixed, _ = joystick_on_a_unicycle(DriverConfig(mode="joystick", reaction_time_sd_s=0.0), 1)
    assert all(move - seen == pytest.approx(0.25) for seen, move, _, _ in fixed.corrections)
    # on the straight path, started on it: nothing to see beside the path, the steering stays
    # centred and every correction is the throttle's: up to the quarter step the ramp wants
    # when seen, then to the cruise speed, down the quarters as the follower brakes, the creep
    # speed for the last centimetres, and release
    still, rows = joystick_on_a_unicycle(config, seed=1)
    assert np.all(rows[:, 2] == 0.0)
    levels = [v for _, _, v, _ in still.corrections]
    assert levels == pytest.approx([0.05, 0.2, 0.15, 0.1, 0.05, 0.01, 0.0])
    assert still.settled and not still.overshot


@pytest.mark.parametrize("path", ["straight", "winding"])
def test_the_joystick_drives_the_robot_to_the_end_point(path):
    from rover_sim.runner import simulate

    result = simulate(RunConfig(path=path, seed=1, driver=DriverConfig(mode="joystick")))
    assert result.info["status"] == "stopped"
    assert result.info["end_point_distance_m"] < 0.03  # the paper: within 2 cm, by hand


@pytest.mark.parametrize("bad, words", [
    ({"driver.mode": "autopilot"}, "unknown driver mode 'autopilot'"),
    ({"reaction_time_s": 1.0}, "reaction_time_s"),
    ({"dead_band_m": 0.0}, "dead_band_m"),
    ({"speed_steps": 0}, "speed_steps"),
])
def test_a_joystick_outside_its_range_is_refused_in_one_line(bad, words):
    with pytest.raises(ValueError, match=words) as err:
        RunConfig().with_overrides(bad)
    assert "\n" not in str(err.value)


def test_a_model_saved_before_the_breakaway_still_loads_and_steps_as_it_ran():
    import re

    physics = Episode.build(RunConfig(seed=1)).physics
    text = physics.to_xml()
    old = re.sub(r'\s*<config key="floor_(breakaway_ratio|stribeck_speed_m_s)" value="[^"]*"/>',
                 "", text)
    assert "floor_breakaway_ratio" in text and "floor_breakaway_ratio" not in old
    runs = []
    for xml in (text, old):
        model = mujoco.MjModel.from_xml_string(xml)
        data = mujoco.MjData(model)
        mujoco.mj_step(model, data, 200)
        runs.append(data.qpos.copy())
    np.testing.assert_array_equal(runs[0], runs[1])


@pytest.mark.parametrize("path", ["straight", "winding"])
def test_the_joystick_previews_far_enough_ahead_to_hold_the_path_at_top_speed(path):
    """With 0.25 s of reaction, a pursuit 0.5 m ahead weaves off the path at the Pioneer's
    1.5 m/s (found held out: 27 of 28 straight runs at 1000-1500 mm/s lost); the operator's
    1 s preview holds it, and the follower's own lookahead is unchanged below it."""
    from rover_sim.driver import Driver, Joystick
    from rover_sim.paths import make_path

    held, _ = joystick_on_a_unicycle(DriverConfig(mode="joystick"), seed=4, yaw0=0.05,
                                     path=path, speed=1.5)
    assert held.state.value == "done"
    weaving, _ = joystick_on_a_unicycle(DriverConfig(mode="joystick", preview_time_s=0.0),
                                        seed=4, yaw0=0.05, path=path, speed=1.5)
    assert weaving.state.value == "lost"
    config = DriverConfig(mode="joystick")
    joystick = Joystick(make_path(path), 1.5, config, rng=np.random.default_rng(0))
    follower = Driver(make_path(path), 1.5, config)
    for v in (0.05, 0.2, 0.3, 0.6, 1.5):
        assert follower._lookahead(v) == min(max(0.3 + 0.15 * v, 0.3), 0.5)
        assert joystick._lookahead(v) == max(follower._lookahead(v), 1.0 * v)
