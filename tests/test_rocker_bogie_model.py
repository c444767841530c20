"""The six-wheel rocker-bogie rover (models/rocker_bogie/) on its own, with mujoco alone: no soil,
the scene loaded as a file, so the robot stands on the rigid floor under the (absent) sand.

Health (warning-free stepping, named elements, the layout the soil plugin and the sensor read-outs
rely on), statics (level, six equal wheel loads, the differential on a block under one wheel), the
no-slip distance law on the hard floor and the steering servos' documented time.
"""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

MODEL_DIR = Path(__file__).resolve().parents[1] / "models" / "rocker_bogie"
SCENES = sorted(MODEL_DIR.glob("scene*.xml"))
WHEELS = ("lf", "lm", "lb", "rf", "rm", "rb")
#: The run's physics step (rover_sim.config.RunConfig.timestep_s).
TIMESTEP_S = 0.001
#: README step 6: every steering servo turns a loaded wheel by 90 deg to within 1 deg in 1.5 s.
STEER_TIME_S = 1.5
STEER_TOL_RAD = math.radians(1.0)


def _compile(spec: mujoco.MjSpec) -> tuple[mujoco.MjModel, mujoco.MjData]:
    spec.option.timestep = TIMESTEP_S
    model = spec.compile()
    return model, mujoco.MjData(model)


def _scene() -> tuple[mujoco.MjModel, mujoco.MjData]:
    return _compile(mujoco.MjSpec.from_file(str(MODEL_DIR / "scene.xml")))


def _settle(model: mujoco.MjModel, data: mujoco.MjData, seconds: float = 1.5) -> None:
    """Zero commands (the drive motors brake by their back-EMF, the wheels point straight)."""
    data.ctrl[:] = 0.0
    mujoco.mj_step(model, data, round(seconds / model.opt.timestep))


def _wheel_loads(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """(6,) normal force (N) of the contacts of each tyre geom, in WHEELS order."""
    tyres = [model.geom(f"wheel_{w}").id for w in WHEELS]
    loads = np.zeros(len(WHEELS))
    force = np.zeros(6)
    for i, contact in enumerate(data.contact[: data.ncon]):
        for k, gid in enumerate(tyres):
            if gid in (contact.geom1, contact.geom2):
                mujoco.mj_contactForce(model, data, i, force)
                loads[k] += force[0]
    return loads


def _weight(model: mujoco.MjModel) -> float:
    return float(model.body_subtreemass[model.body("chassis").id]) * -float(model.opt.gravity[2])


def _roll_pitch(data: mujoco.MjData) -> tuple[float, float]:
    """The chassis' roll and pitch (rad) from chassis_quat."""
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, data.sensor("chassis_quat").data)
    rot = rot.reshape(3, 3)
    return math.atan2(rot[2, 1], rot[2, 2]), -math.asin(rot[2, 0])


# --- health -----------------------------------------------------------------------------------
@pytest.mark.parametrize("scene", SCENES, ids=lambda p: p.name)
@pytest.mark.parametrize("timestep", [None, TIMESTEP_S], ids=["own-step", "run-step"])
def test_scene_steps_with_random_controls_without_warnings(scene: Path, timestep: float | None):
    model = mujoco.MjModel.from_xml_path(str(scene))
    if timestep is not None:
        model.opt.timestep = timestep
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    lo, hi = model.actuator_ctrlrange.T
    for _ in range(round(2.0 / model.opt.timestep) // 20):
        data.ctrl[:] = rng.uniform(lo, hi)
        mujoco.mj_step(model, data, 20)
    assert not data.warning.number.any(), data.warning.number
    assert np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()


def test_every_element_is_named():
    model, _ = _scene()
    for kind, count in [
        (mujoco.mjtObj.mjOBJ_JOINT, model.njnt),
        (mujoco.mjtObj.mjOBJ_ACTUATOR, model.nu),
        (mujoco.mjtObj.mjOBJ_SENSOR, model.nsensor),
        (mujoco.mjtObj.mjOBJ_EQUALITY, model.neq),
        (mujoco.mjtObj.mjOBJ_BODY, model.nbody),
    ]:
        for i in range(1 if kind == mujoco.mjtObj.mjOBJ_BODY else 0, count):
            assert mujoco.mj_id2name(model, kind, i), (kind, i)


def test_layout_the_soil_plugin_and_read_outs_rely_on():
    model, data = _scene()
    mujoco.mj_kinematics(model, data)
    assert model.body_subtreemass[model.body("chassis").id] == pytest.approx(61.8)
    assert model.nu == 12 and [model.actuator(i).name for i in range(6)] == list(WHEELS)
    for w in WHEELS:
        body = model.body(f"wheel_{w}")
        # the soil plugin takes the wheel body's first joint as the drive hinge
        assert body.jntnum[0] == 1 and model.joint(int(body.jntadr[0])).name == w
        assert model.jnt_type[model.joint(w).id] == mujoco.mjtJoint.mjJNT_HINGE
        tyre = model.geom(f"wheel_{w}")
        assert tyre.type[0] == mujoco.mjtGeom.mjGEOM_CYLINDER and tyre.bodyid[0] == body.id
        assert (tyre.contype[0], tyre.conaffinity[0], tyre.group[0]) == (2, 0, 3)
        np.testing.assert_allclose(tyre.size[:2], [0.1, 0.06])
        assert model.geom(f"tyre_visual_{w}").group[0] == 2
        # the hub site: on the (non-rotating) steering body, at the axle
        hub = model.site(f"hub_{w}")
        assert hub.bodyid[0] == model.body(f"steer_{w}").id
        np.testing.assert_allclose(data.site(f"hub_{w}").xpos, data.body(f"wheel_{w}").xpos)
        steer = model.joint(f"steer_{w}")
        np.testing.assert_array_equal(steer.axis, [0, 0, 1])
        assert model.actuator(f"steer_{w}").trnid[0] == steer.id
    # per-wheel sensors: one block per kind, equally spaced in WHEELS order
    for prefix, dim in [("angle", 1), ("rate", 1), ("hubvel", 3), ("steer", 1)]:
        adr = [int(model.sensor(f"{prefix}_{w}").adr[0]) for w in WHEELS]
        assert np.diff(adr).tolist() == [dim] * 5, prefix
    for name in ("gyro", "chassis_pos", "chassis_quat", "clock"):
        assert model.sensor(name).id >= 0
    # the wheels' axles: x forward, y left
    xy = {w: data.body(f"wheel_{w}").xpos[:2] for w in WHEELS}
    assert xy["lf"][0] > xy["lm"][0] > xy["lb"][0] and xy["lf"][1] > 0 > xy["rf"][1]


# --- statics ----------------------------------------------------------------------------------
def test_stands_level_on_the_floor_with_six_equally_loaded_wheels():
    model, data = _scene()
    _settle(model, data)
    roll, pitch = _roll_pitch(data)
    assert abs(roll) < math.radians(0.1) and abs(pitch) < math.radians(0.1)
    loads = _wheel_loads(model, data)
    share = _weight(model) / 6
    assert loads.sum() == pytest.approx(6 * share, rel=0.01)
    np.testing.assert_allclose(loads, share, rtol=0.05)
    assert np.abs(data.qvel).max() < 1e-3


def _on_block(wheel: str, height: float) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The scene with a box of ``height`` (m) on the floor under ``wheel``, the rover dropped
    onto it from just above."""
    spec = mujoco.MjSpec.from_file(str(MODEL_DIR / "scene.xml"))
    model, data = _compile(spec.copy())
    mujoco.mj_kinematics(model, data)
    x, y, _ = data.body(f"wheel_{wheel}").xpos
    floor_top = float(model.geom("floor").pos[2])
    spec.worldbody.add_geom(name="block", type=mujoco.mjtGeom.mjGEOM_BOX,
                            size=[0.15, 0.15, height / 2], pos=[x, y, floor_top + height / 2],
                            contype=0, conaffinity=2, friction=[0.6, 0.005, 0.0001])
    chassis = spec.body("chassis")
    chassis.pos = [chassis.pos[0], chassis.pos[1], chassis.pos[2] + height + 0.005]
    return _compile(spec)


@pytest.mark.parametrize("wheel", ["lf", "lm", "rb"])
def test_differential_keeps_the_rockers_equal_and_opposite_on_a_block(wheel: str):
    model, data = _on_block(wheel, 0.08)
    _settle(model, data, 2.5)
    q_l, q_r = data.joint("rocker_l").qpos[0], data.joint("rocker_r").qpos[0]
    assert abs(q_l) > math.radians(1.5), "the block should tilt the rockers"
    assert abs(q_l + q_r) < 1e-4
    # the body pitches by the mean of the two rockers' pitches in the world
    rockers = [-math.asin(data.body(f"rocker_{s}").xmat[6]) for s in "lr"]
    _, pitch = _roll_pitch(data)
    assert pitch == pytest.approx(np.mean(rockers), abs=1e-3)
    assert abs(pitch) < max(map(abs, rockers))
    # every wheel still carries load, none more than twice its share
    loads = _wheel_loads(model, data)
    share = _weight(model) / 6
    assert loads.sum() == pytest.approx(6 * share, rel=0.01)
    assert (loads > 0.5 * share).all() and (loads < 2 * share).all(), loads
    assert not data.warning.number.any()


# --- driving ----------------------------------------------------------------------------------
def test_drives_straight_on_the_floor_and_the_no_slip_distance_law_holds():
    model, data = _scene()
    _settle(model, data, 1.0)
    drive = [model.actuator(w).id for w in WHEELS]
    qadr = [int(model.joint(w).qposadr[0]) for w in WHEELS]
    dadr = [int(model.joint(w).dofadr[0]) for w in WHEELS]
    radius = float(model.geom("wheel_lf").size[0])
    noload = float(model.actuator_gainprm[drive[0], 0] / -model.actuator_biasprm[drive[0], 2])
    rate, period = 3.0, 0.01  # rad/s (0.3 m/s), a 100 Hz wheel loop
    kp, ki = 0.5, 5.0  # per rad/s and per rad: a PI loop on each wheel's own rate
    integral = np.zeros(6)
    angle0 = data.qpos[qadr].copy()
    xy0 = data.sensor("chassis_pos").data[:2].copy()
    for _ in range(300):
        error = rate - data.qvel[dadr]
        integral += error * period
        data.ctrl[drive] = np.clip(rate / noload + kp * error + ki * integral, -1.0, 1.0)
        mujoco.mj_step(model, data, round(period / model.opt.timestep))
    distance = float(np.linalg.norm(data.sensor("chassis_pos").data[:2] - xy0))
    rolled = (data.qpos[qadr] - angle0) * radius
    assert distance > 0.8
    np.testing.assert_allclose(rolled, distance, rtol=0.01)
    np.testing.assert_allclose(data.qvel[dadr], rate, rtol=0.01)
    assert abs(data.sensor("chassis_pos").data[1] - xy0[1]) < 1e-3  # straight
    # the hub velocimeters read the ground speed along each wheel's rolling direction
    hub = np.array([data.sensor(f"hubvel_{w}").data[0] for w in WHEELS])
    np.testing.assert_allclose(hub, rate * radius, rtol=0.01)
    assert not data.warning.number.any()


# --- steering ---------------------------------------------------------------------------------
def test_steering_servos_turn_every_wheel_to_90_degrees_and_back_in_their_time():
    model, data = _scene()
    _settle(model, data, 1.0)
    steer = [model.actuator(f"steer_{w}").id for w in WHEELS]
    sensors = [int(model.sensor(f"steer_{w}").adr[0]) for w in WHEELS]
    limit = model.jnt_range[model.joint("steer_lf").id, 1]
    for target in (math.pi / 2, 0.0):
        data.ctrl[steer] = target
        peak = 0.0
        for _ in range(round(STEER_TIME_S / model.opt.timestep)):
            mujoco.mj_step(model, data)
            peak = max(peak, float(np.abs(data.sensordata[sensors]).max()))
        np.testing.assert_allclose(data.sensordata[sensors], target, atol=STEER_TOL_RAD)
        assert peak < limit
        # the hub frame turns with the steering: its x axis, in the chassis' frame (which the
        # scrubbing tyres yaw by a degree or two on the floor), is the rolling direction
        chassis = data.body("chassis").xmat.reshape(3, 3)
        heading = [(chassis.T @ data.site(f"hub_{w}").xmat.reshape(3, 3)[:, 0])[:2]
                   for w in WHEELS]
        np.testing.assert_allclose(heading, [[math.cos(target), math.sin(target)]] * 6,
                                   atol=0.02)
    assert not data.warning.number.any()
