"""The single-wheel rig: one wheel on the soil model at imposed travel speed, slip and slip angle.

The standard test bench of terramechanics (Ding et al. 2011, Ishigami et al. 2007), simulated
in MuJoCo with the same soil plugin as the rover (``models/wheel_rig/scene.xml``): a carriage
travels along a bin of fresh, flat sand at constant speed; the hub on it moves freely up and
down under the load; a stiff velocity servo turns the wheel at the rate of the slip asked for
(Wong's definition: s = (omega r - v)/(omega r) when driving, (omega r - v)/v when braking, v the
wheel's forward speed). Each quantity is a steady-state mean over the second half of a pass, as
the soil sensor reports it: drawbar pull (thrust minus motion resistance, the soil's horizontal
force along the wheel's heading), the driving torque the servo supplies, the side force, and the
sinkage below the surface the wheel meets, and the load and traction of the floor under a thin
layer (``floor_load_n``: the sand's and the floor's make the load; ``floor_traction_n``: the
force the carriage holds the wheel back with, less the sand's pull). A later pass runs in the
rut the earlier ones left.

``run_breakaway`` is the static-grip experiment: the carriage held still, a torque rising on
the wheel until it breaks loose on the floor.

A fast-spinning wheel (slip near 1: omega = v / (r (1 - s))) is resolved by a shorter physics
step: the wheel turns at most ``MAX_TURN_PER_STEP_RAD`` a step. A slip that would need more than
``MAX_STEPS_PER_PASS`` steps a pass is refused, saying so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import mujoco
import numpy as np

from checks import integer, number
from rover_sim.model import MODEL_DIR as PIONEER_DIR
from rover_sim.soil.attach import SoilSite, attach_soil, decode_soil, soil_columns
from rover_sim.soil.presets import SoilConfig

RIG_XML = PIONEER_DIR.parent / "wheel_rig" / "scene.xml"
BIN = (-2.6, -0.3, 2.6, 0.3)  # the sand bin's rut grid, m (x0, y0, x1, y1)
START_X = -2.2  # the carriage's start, m: a pass runs from here along +x
SAMPLE_S = 0.01  # the soil sensor is sampled every 10 ms
#: The most the wheel may turn in one physics step, rad. Measured on the track (2 cm of sand
#: over the floor, 64 N, 100 mm/s), where a fast-spinning wheel digs to the floor and chatters
#: on it: at slip 0.99 and 0.02-0.07 rad a step the sinkage is 16-19 mm (17.9 at 0.02), at 0.1
#: rad 12.2 mm, at 0.15 rad 5.9 mm (the wheel climbing out of its rut); at 0.9 rad a step
#: (slip 0.999 at 1 ms) the sand carries 14.5 N of 64 and at 9 rad (0.9999) the wheel is thrown
#: 60 m up, every figure zero. Deep sand, without the floor, held even there.
MAX_TURN_PER_STEP_RAD = 0.05
#: A pass that would need more physics steps than this is refused (about a minute's work):
#: steps = length / (r (1 - s) MAX_TURN_PER_STEP_RAD), whatever the speed.
MAX_STEPS_PER_PASS = 2_000_000


@dataclass(frozen=True)
class RigConfig:
    """One experiment on the rig.

    Attributes:
      soil: the sand (a preset and overrides). load_n: the vertical load the sand carries,
        wheel included, N. slip: Wong's slip ratio, in (-1, 1). slip_angle_deg: the wheel's
        heading against its travel, deg (0 = straight ahead). radius_m, width_m: the wheel's
        (None = the Pioneer AT's, from its MJCF). speed_mm_s: the carriage's speed. passes: runs
        over the same sand, each in the earlier ones' rut. length_m: the length of a pass.
        timestep_s: the longest physics step (shortened for a fast-spinning wheel:
        ``physics_step``). floor_solimp: the floor contact's impedance (MuJoCo's ``solimp``
        d0, dwidth, width; None = the rig's scene's, the robots' floor: "0 0.95 0.001", the
        impedance rising from zero over the first millimetre). Measured on the rig (1 mm of
        sand, 64 N, 100 mm/s): with MuJoCo's default "0.9 0.95 0.001" a tyre sliding on the
        floor faster than about 6 mm/s sets the hub bouncing (2.7 mm/s RMS) and its mean
        traction falls to 0.40-0.57 of its load (friction 0.6); from zero it slides at 0.600
        without bouncing (tests/test_knobs.py).
    """

    soil: SoilConfig = field(default_factory=SoilConfig)
    load_n: float = 64.0
    slip: float = 0.0
    slip_angle_deg: float = 0.0
    radius_m: float | None = None
    width_m: float | None = None
    speed_mm_s: float = 100.0
    passes: int = 1
    length_m: float = 2.0
    timestep_s: float = 0.001
    floor_solimp: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        number(self.load_n, "load_n", low=5.0, high=2000.0, unit="N")
        number(self.slip, "slip", low=-1.0, high=1.0, low_open=True, high_open=True)
        number(self.slip_angle_deg, "slip_angle_deg", low=-60.0, high=60.0, unit="deg")
        for name, high in (("radius_m", 0.5), ("width_m", 0.5)):
            if getattr(self, name) is not None:
                number(getattr(self, name), name, low=0.02, high=high, unit="m")
        number(self.speed_mm_s, "speed_mm_s", low=5.0, high=2000.0, unit="mm/s")
        integer(self.passes, "passes", low=1, high=20)
        number(self.length_m, "length_m", low=0.5, high=4.0, unit="m")
        number(self.timestep_s, "timestep_s", low=1e-4, high=0.01, unit="s")
        if self.floor_solimp is not None:
            if len(self.floor_solimp) != 3:
                raise ValueError("floor_solimp must be (d0, dwidth, width), got "
                                 f"{self.floor_solimp!r}")
            d0, dwidth, width = self.floor_solimp
            number(d0, "floor_solimp d0", low=0.0, high=1.0, high_open=True)
            number(dwidth, "floor_solimp dwidth", low=0.0, high=1.0, low_open=True,
                   high_open=True)
            number(width, "floor_solimp width", low=0.0, low_open=True, unit="m")


def pioneer_wheel() -> tuple[float, float, float]:
    """The Pioneer AT wheel's radius (m), width (m) and mass (kg), from its MJCF."""
    model = mujoco.MjModel.from_xml_path(str(PIONEER_DIR / "pioneer_at.xml"))
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "wheel_lf")
    body = model.geom_bodyid[gid]
    return float(model.geom_size[gid, 0]), 2 * float(model.geom_size[gid, 1]), float(
        model.body_mass[body])


def physics_step(config: RigConfig, radius: float) -> float:
    """The rig's physics step, s: ``config.timestep_s``, or shorter so that the wheel turns at
    most ``MAX_TURN_PER_STEP_RAD`` a step. ValueError, saying why, for a slip that would take
    more than ``MAX_STEPS_PER_PASS`` steps a pass."""
    rate = abs(wheel_rate(config, radius))
    step = min(config.timestep_s, MAX_TURN_PER_STEP_RAD / rate) if rate > 0 else \
        config.timestep_s
    steps = config.length_m / (config.speed_mm_s / 1000) / step
    if steps > MAX_STEPS_PER_PASS:
        highest = 1 - config.length_m / (radius * MAX_TURN_PER_STEP_RAD * MAX_STEPS_PER_PASS)
        raise ValueError(
            f"slip {config.slip:g} spins the wheel at {rate:.4g} rad/s: resolving it (at most "
            f"{MAX_TURN_PER_STEP_RAD:g} rad a physics step, beyond which the wheel's contact "
            f"with the floor throws it off) would take {steps:.3g} steps a pass, more than "
            f"{MAX_STEPS_PER_PASS:.0e}; the rig runs slips up to {highest:.5f}, at any speed")
    return step


def build_rig(config: RigConfig) -> mujoco.MjSpec:
    """The rig's ``MjSpec``: the wheel's size, the load, the slip angle, flat sand, the soil,
    the physics step (``physics_step``)."""
    spec = mujoco.MjSpec.from_file(str(RIG_XML))
    r0, b0, wheel_mass = pioneer_wheel()
    radius = config.radius_m or r0
    width = config.width_m or b0
    spec.option.timestep = physics_step(config, radius)
    tyre = spec.geom("tyre")
    tyre.size = [radius, width / 2, 0]
    tyre.mass = wheel_mass
    hub = spec.body("hub")
    hub.pos = [0, 0, radius + 0.001]  # the wheel starts just above the sand
    yaw = math.radians(config.slip_angle_deg)
    hub.quat = [math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)]
    spec.geom("hub").mass = max(config.load_n / 9.81 - wheel_mass, 0.05)
    spec.body("carriage").pos = [START_X, 0, 0]
    hfield = spec.hfield("bin")
    hfield.userdata = [0.0] * 4  # flat: nrow = ncol = 2
    spec.geom("sand").pos = [0, 0, 0]
    if config.floor_solimp is not None:
        floor = spec.geom("floor")
        floor.solimp = [*map(float, config.floor_solimp), *list(floor.solimp)[3:]]
    attach_soil(spec, config.soil, SoilSite("sand", 0.0, BIN), wheels=["wheel"],
                tyres=["tyre"], floor_geom="floor")
    return spec


def wheel_rate(config: RigConfig, radius: float) -> float:
    """The wheel's rate for the slip asked for, rad/s (its forward speed v cos(slip angle))."""
    v = config.speed_mm_s / 1000 * math.cos(math.radians(config.slip_angle_deg))
    s = config.slip
    return v / (radius * (1 - s)) if s >= 0 else v * (1 + s) / radius


def run_rig(config: RigConfig) -> dict:
    """The experiment: each pass's steady-state means, and the last pass's at the top level
    (``slip``, ``load_n``, ``sinkage_m``, ``drawbar_pull_n``, ``driving_torque_nm``,
    ``side_force_n``, ``normal_load_n`` (the sand's), ``floor_load_n``, ``floor_traction_n``
    (the floor's force along the travel), ``floor_sliding_m_s`` (the tyre's sliding speed on
    the floor), ``physics_steps``, ``timestep_s``; ``passes`` when there are several)."""
    model = build_rig(config).compile()
    data = mujoco.MjData(model)
    columns = soil_columns(model)
    radius = float(model.geom_size[model.geom("tyre").id, 0])
    travel, heave = model.joint("travel"), model.joint("heave")
    v = config.speed_mm_s / 1000
    passes = []
    for _ in range(config.passes):
        _start_pass(model, data, travel, heave, v, wheel_rate(config, radius))
        passes.append(_one_pass(model, data, config, columns, travel))
    out = {**passes[-1]}
    if config.passes > 1:
        out["passes"] = passes
    return out


#: The breakaway experiment: the torque's ramp, N m/s, its end, N m, and the rim speed that
#: marks the wheel broken loose, m/s (the soft contact creeps at up to ~13 mm/s before).
BREAKAWAY_RAMP_NM_S = 3.0
BREAKAWAY_MAX_NM = 12.0
BREAKAWAY_RIM_SPEED_M_S = 0.02


def run_breakaway(config: RigConfig) -> dict:
    """The static grip: the carriage held still, the wheel given a torque rising at
    ``BREAKAWAY_RAMP_NM_S`` (after 0.5 s of settling) until its rim passes
    ``BREAKAWAY_RIM_SPEED_M_S``. Returns ``breakaway_torque_nm`` (the torque then, less the
    sand's), ``floor_load_n`` (the floor's mean load over the 0.2 s before) and
    ``grip`` = their ratio over the radius, the traction coefficient at which the tyre broke
    loose; ValueError if it never did (the ramp ends at ``BREAKAWAY_MAX_NM``)."""
    spec = build_rig(config)
    spin = spec.actuator("spin")  # a torque motor instead of the rate servo
    spin.gaintype, spin.biastype = mujoco.mjtGain.mjGAIN_FIXED, mujoco.mjtBias.mjBIAS_NONE
    spin.gainprm = [1.0, *list(spin.gainprm)[1:]]
    spin.biasprm = [0.0] * len(spin.biasprm)
    model = spec.compile()
    data = mujoco.MjData(model)
    columns, floor = soil_columns(model), model.geom("floor").id
    radius = float(model.geom_size[model.geom("tyre").id, 0])
    step, rate = float(model.opt.timestep), model.joint("spin").dofadr[0]
    mujoco.mj_step(model, data, round(0.5 / step))
    loads = []
    for k in range(1, round(BREAKAWAY_MAX_NM / BREAKAWAY_RAMP_NM_S / step) + 1):
        data.ctrl[spin.id] = torque = BREAKAWAY_RAMP_NM_S * step * k
        mujoco.mj_step(model, data)
        loads.append(floor_load_n(model, data, floor))
        if data.qvel[rate] * radius > BREAKAWAY_RIM_SPEED_M_S:
            floor_torque = torque + float(decode_soil(data.sensordata, columns)["torque"][0, 0])
            load = float(np.mean(loads[-round(0.2 / step):]))
            return {"breakaway_torque_nm": floor_torque, "floor_load_n": load,
                    "grip": floor_torque / (radius * load)}
    raise ValueError(f"the wheel did not break loose below {BREAKAWAY_MAX_NM:g} N m")


def _start_pass(model, data, travel, heave, v: float, rate: float) -> None:
    """Back to the start with the rut kept: the carriage at rest at x = 0 of its joint, the
    wheel just above the surface it meets, the servos set, the wheel's slip states cleared."""
    data.qpos[travel.qposadr[0]] = 0.0
    data.qpos[heave.qposadr[0]] = 0.0
    data.qvel[:] = 0.0
    data.qvel[travel.dofadr[0]] = v
    data.qvel[model.joint("spin").dofadr[0]] = rate
    data.ctrl[model.actuator("travel").id] = v
    data.ctrl[model.actuator("spin").id] = rate
    pid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_PLUGIN, "soil")
    adr = int(model.plugin_stateadr[pid])
    data.plugin_state[adr:adr + 2] = 0.0  # the wheel's relaxed slips
    data.plugin_state[adr + 2] = 1.0  # travelling forward
    data.plugin_state[adr + 5] = 0.0  # none of it backwards
    mujoco.mj_forward(model, data)


def floor_load_n(model, data, floor: int) -> float:
    """The normal force the rigid floor (geom ``floor``) carries now, N."""
    force, total = np.zeros(6), 0.0
    for i in range(data.ncon):
        if floor in (data.contact[i].geom1, data.contact[i].geom2):
            mujoco.mj_contactForce(model, data, i, force)
            total += float(force[0])
    return total


def floor_sliding_m_s(model, data, floor: int) -> float:
    """The speed at which the tyre slides on the floor now, m/s (+ the rim faster than the
    hub): the rim's speed at the contact points' mean radius (the tyre presses into the soft
    contact a little) less the carriage's; NaN without a floor contact."""
    depth = [data.contact[i].pos[2] for i in range(data.ncon)
             if floor in (data.contact[i].geom1, data.contact[i].geom2)]
    if not depth:
        return math.nan
    radius = float(data.xpos[model.body("wheel").id, 2]) - float(np.mean(depth))
    spin = float(data.qvel[model.joint("spin").dofadr[0]])
    return spin * radius - float(data.qvel[model.joint("travel").dofadr[0]])


def _mean_where_defined(values: np.ndarray) -> float:
    """The mean of the values that are not NaN; NaN if none is."""
    defined = values[~np.isnan(values)]
    return float(defined.mean()) if defined.size else math.nan


def _one_pass(model, data, config: RigConfig, columns: slice, travel) -> dict:
    step = float(model.opt.timestep)
    every = max(1, round(SAMPLE_S / step))
    steps = int(math.ceil(config.length_m / (config.speed_mm_s / 1000) / step))
    floor = model.geom("floor").id
    carriage = model.actuator("travel").id
    rows, xs, floor_loads, pulls, sliding = [], [], [], [], []
    for _ in range(0, steps, every):
        mujoco.mj_step(model, data, every)
        rows.append(data.sensordata.copy())
        xs.append(float(data.qpos[travel.qposadr[0]]))
        floor_loads.append(floor_load_n(model, data, floor))
        pulls.append(-float(data.actuator_force[carriage]))
        sliding.append(floor_sliding_m_s(model, data, floor))
    soil = {k: v[:, 0] for k, v in decode_soil(np.array(rows), columns).items()}
    if not np.isfinite(data.qpos).all():
        raise mujoco.FatalError("the rig's physics diverged")
    half = np.asarray(xs) >= 0.5 * config.length_m  # the second half of the traverse
    return {
        "slip": config.slip,
        "slip_angle_deg": config.slip_angle_deg,
        "load_n": config.load_n,
        "sinkage_m": float(np.mean(soil["sinkage"][half])),
        "drawbar_pull_n": float(np.mean(soil["fx"][half])),
        "driving_torque_nm": float(-np.mean(soil["torque"][half])),
        "side_force_n": float(np.mean(soil["fy"][half])),
        "normal_load_n": float(np.mean(soil["load"][half])),
        # sampled every SAMPLE_S from a contact that chatters where the wheel bottoms out:
        # sand and floor make the load to within about 20 %
        "floor_load_n": float(np.mean(np.asarray(floor_loads)[half])),
        # what the carriage holds back (its servo's force, as a rig's load cell reads it) less
        # the sand's pull: the floor's traction on the wheel, N (+ forward)
        "floor_traction_n": float(np.mean(np.asarray(pulls)[half]) - np.mean(soil["fx"][half])),
        "floor_sliding_m_s": _mean_where_defined(np.asarray(sliding)[half]),
        "physics_steps": len(rows) * every,
        "timestep_s": step,
    }
