"""Frozen, self-validating configuration of a run: the one home of every sweepable parameter.

The robot's nominal physical parameters live in the MJCF (``models/pioneer_at/``, derived in its
README). ``DriveTrainConfig`` holds optional overrides of them (``None`` = the model's value), so a
sweep can vary gearbox friction without a second copy of the default. The track, the sensors and
the rates have their home here. Units are SI; the command line speaks mm/s as the paper does.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from typing import Any

from checks import check_fields, integer, number
from controllers import ControllerName
from controllers.p2os import P2OS, P2OSGains
from rover_sim.driver import DriverConfig
from rover_sim.firmware import FirmwareMode
from rover_sim.paths import PathName
from rover_sim.robots import BUILT_IN, PIONEER_AT, Steering, robot, robot_key
from rover_sim.sensors import EncoderConfig, GyroConfig
from rover_sim.soil.presets import PARAMETERS as SOIL_PARAMETERS
from rover_sim.soil.presets import SoilConfig

#: The Pioneer AT's wheels, the default robot's (``RunConfig.wheels`` gives a run's).
WHEELS = robot(PIONEER_AT).wheels
#: Every wheel name of every built-in robot (a robot file's own are checked by ``RunConfig``).
ALL_WHEELS = tuple(dict.fromkeys(w for name in BUILT_IN for w in robot(name).wheels))


def _check_wheel_name(wheel: object, what: str) -> None:
    """A wheel named as the log contract names one (``lf``, ``rb``, ``lm1``, ...): which robot
    has it is checked by ``RunConfig`` (a robot file may name wheels no built-in robot has)."""
    if not (isinstance(wheel, str) and len(wheel) > 1 and wheel[0] in "lr"
            and not wheel.startswith("share_")):
        raise ValueError(f"{what}: unknown wheel {wheel!r}, a wheel is named l... or r... "
                         f"(the built-in robots': {', '.join(ALL_WHEELS)})")
#: Heightfield size limit (4 M cells: 12 m x 2 m at 6 mm), against memory exhaustion.
MAX_HEIGHTFIELD_CELLS = 4e6


@dataclass(frozen=True)
class TrackConfig:
    """The indoor sand track (paper, Section 3 and Figure 5). Sources in the model README.

    Attributes:
      length_m, width_m: 12 m x 2 m (paper).
      start_margin_m: sand behind the Start Point; the 10 m path ends 1 m before the far end.
      cell_m: heightfield grid spacing; 5 cm resolves 11 cm-wide footprints (the soil reads the
        surface bilinearly on its own, finer rut grid: ``SoilConfig.rut_cell_m``).
      footprints_per_m2, footprint_depth_m, footprint_length_m, footprint_width_m: the footstep
        depressions of Figure 5 (adult shoe print ~28 x 11 cm, 1-3 cm deep in loose sand).
      roughness_m, roughness_length_m: RMS height and correlation length of small irregularities
        from prior traverses (1.5 mm: calibrated on seeds 1-3, models/pioneer_at/README.md).
    """

    length_m: float = 12.0
    width_m: float = 2.0
    start_margin_m: float = 1.0
    cell_m: float = 0.05
    footprints_per_m2: float = 1.5
    footprint_depth_m: float = 0.02
    footprint_length_m: float = 0.28
    footprint_width_m: float = 0.11
    roughness_m: float = 0.0015
    roughness_length_m: float = 0.08

    def __post_init__(self) -> None:
        check_fields(self, positive=("length_m", "width_m", "cell_m", "footprint_length_m",
                                     "footprint_width_m", "roughness_length_m"),
                     non_negative=("start_margin_m", "footprints_per_m2", "footprint_depth_m",
                                   "roughness_m"))
        if self.start_margin_m + 10.0 > self.length_m:
            raise ValueError("length_m must leave room for the 10 m path after start_margin_m")
        number(self.cell_m, "cell_m", low=0.005, high=0.5, unit="m")
        cells = (self.length_m / self.cell_m) * (self.width_m / self.cell_m)
        if cells > MAX_HEIGHTFIELD_CELLS:
            raise ValueError(f"the heightfield would have {cells:.3g} cells (at most "
                             f"{MAX_HEIGHTFIELD_CELLS:.0e}): raise cell_m or shrink the track")
        number(self.footprints_per_m2, "footprints_per_m2", low=0.0, high=100.0)


#: The motors' stall-torque spread accepted (relative standard deviation; DriveTrainConfig).
STALL_TORQUE_SPREAD_MAX = 0.1


@dataclass(frozen=True)
class DriveTrainConfig:
    """Overrides of the per-wheel drive train in the MJCF ``wheel`` class (None = model value).

    Attributes (at the wheel shaft):
      gearbox_friction_nm: dry (Coulomb) friction of gearbox and bearings, N m (joint frictionloss).
      gearbox_friction_spread: relative standard deviation of that friction between the four
        gearboxes (manufacturing spread; drawn per wheel from the run's seed, clipped to +-2 sigma).
      gearbox_damping_nms: viscous friction, N m s/rad.
      rotor_inertia_kgm2: motor rotor inertia reflected through the gearbox, kg m^2 (armature).
      stall_torque_nm: motor torque at full voltage and zero speed, N m.
      noload_speed_rad_s: wheel speed at full voltage and no load, rad/s.
      current_limit_nm: torque limit from the motor driver's current limit, N m.
      stall_torque_spread: relative standard deviation of the stall torque between the four
        motors at one no-load speed (their winding resistances differ: copper's rises 0.39 %/K,
        so a winding 10-25 K warmer than its neighbour's gives 4-10 % less torque; no tolerance
        of the Pittman GM9236-class motors is published), drawn per wheel from the robot's seed
        after the gearbox spread, clipped to +-2 sigma; 0-0.1 (``STALL_TORQUE_SPREAD_MAX``),
        default 0 (four alike).
      extra_friction_nm: extra dry friction on single wheels, e.g. {"lb": 1.5} (a worn gearbox).
    """

    gearbox_friction_nm: float | None = None
    gearbox_friction_spread: float = 0.25
    gearbox_damping_nms: float | None = None
    rotor_inertia_kgm2: float | None = None
    stall_torque_nm: float | None = None
    noload_speed_rad_s: float | None = None
    current_limit_nm: float | None = None
    stall_torque_spread: float = 0.0
    extra_friction_nm: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        check_fields(self, optional=True, non_negative=("gearbox_friction_nm",
                                                        "gearbox_damping_nms"),
                     positive=("rotor_inertia_kgm2", "stall_torque_nm", "noload_speed_rad_s",
                               "current_limit_nm"))
        number(self.gearbox_friction_spread, "gearbox_friction_spread", low=0.0, high=0.5,
               high_open=True)
        number(self.stall_torque_spread, "stall_torque_spread", low=0.0,
               high=STALL_TORQUE_SPREAD_MAX)
        if not isinstance(self.extra_friction_nm, dict):
            raise ValueError("extra_friction_nm must be a table of wheel -> N m, e.g. "
                             f'{{"lb": 1.5}}, got {self.extra_friction_nm!r}')
        for wheel, value in self.extra_friction_nm.items():
            _check_wheel_name(wheel, "extra_friction_nm")
            number(value, f"extra_friction_nm[{wheel!r}]", low=0.0, unit="N m")


#: Chassis mass accepted, kg: the P3-AT's 12 kg body (vendor figure, shared/reference) up to the
#: model's 21.5 kg with three batteries plus the rated 12 kg payload.
CHASSIS_MASS_KG = (12.0, 33.5)
#: Chassis centre of mass's forward offset accepted, m: 12 kg of payload at either end of the
#: 0.5 m deck on the 21.5 kg body moves it 12 x 0.25 / 33.5 = 0.09 m.
CHASSIS_COM_X_M = 0.09
#: Tyre rolling-radius spread accepted: pneumatic tyres at their rated 23 psi differ by a percent
#: or two (the P3-AT manual has users re-tune TicksMM after inflating; shared/reference).
TYRE_RADIUS_SPREAD_MAX = 0.01  # relative standard deviation; draws are clipped to +-2 sigma
TYRE_RADIUS_FACTOR = (0.98, 1.02)


@dataclass(frozen=True)
class BodyConfig:
    """The robot's body and tyres as built (None / 0 = the MJCF's; models/pioneer_at/README.md).

    Attributes:
      chassis_mass_kg: the chassis body's mass, kg (the MJCF: 21.5 kg with three batteries);
        12-33.5 kg (``CHASSIS_MASS_KG``).
      chassis_com_x_m: the chassis's centre of mass, m forward of the chassis origin (midway
        between the axles; the MJCF: 0, the box's centre): the front/rear split of the load;
        within +-0.09 m (``CHASSIS_COM_X_M``).
      tyre_radius_spread: relative standard deviation of the tyres' effective rolling radii,
        drawn per wheel from the robot's seed (``robot_seed``), clipped to +-2 sigma; 0-0.01.
      tyre_radius_factors: explicit factors on single tyres' radii, e.g. {"lb": 1.01} (applied
        on top of the spread); each 0.98-1.02.
    The encoders count the hinge angle and the odometry and firmware keep the nominal radius:
    the experimenter does not know each tyre's.
    """

    chassis_mass_kg: float | None = None
    chassis_com_x_m: float | None = None
    tyre_radius_spread: float = 0.0
    tyre_radius_factors: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.chassis_mass_kg is not None:
            number(self.chassis_mass_kg, "chassis_mass_kg", low=CHASSIS_MASS_KG[0],
                   high=CHASSIS_MASS_KG[1], unit="kg")
        if self.chassis_com_x_m is not None:
            number(self.chassis_com_x_m, "chassis_com_x_m", low=-CHASSIS_COM_X_M,
                   high=CHASSIS_COM_X_M, unit="m")
        number(self.tyre_radius_spread, "tyre_radius_spread", low=0.0,
               high=TYRE_RADIUS_SPREAD_MAX)
        if not isinstance(self.tyre_radius_factors, dict):
            raise ValueError("tyre_radius_factors must be a table of wheel -> factor, e.g. "
                             f'{{"lb": 1.01}}, got {self.tyre_radius_factors!r}')
        for wheel, value in self.tyre_radius_factors.items():
            _check_wheel_name(wheel, "tyre_radius_factors")
            number(value, f"tyre_radius_factors[{wheel!r}]", low=TYRE_RADIUS_FACTOR[0],
                   high=TYRE_RADIUS_FACTOR[1])


@dataclass(frozen=True)
class RunConfig:
    """Everything one run depends on. ``seed`` feeds every random draw of the run.

    Attributes:
      robot: a built-in robot's name (``rover_sim.robots.RobotName``): "pioneer-at" (the
        paper's), "rocker-bogie" (a FIDO-class six-wheeler), or the path of a robot file
        (``PATH/robot.toml``, held as its absolute path).
      steering: a ``Steering``: "skid" (wheels straight, turning by the sides' speed
        difference; the only one for the Pioneer) or "ackermann" (robots with steered wheels:
        every wheel about one instantaneous centre of rotation).
      path: a ``PathName``, "straight" or "winding" (paper, Section 3, Figure 6).
      speed_mm_s: commanded speed, 50-1500 mm/s (Table I).
      controller: a ``ControllerName``, "pid" (per-wheel, the paper's conventional controller)
        or "ccc", or "p2os", the Pioneer's own firmware servo (``controllers.p2os``, its
        parameters in the ``p2os`` section; its period must be a whole number of physics steps
        and divide the control period).
      firmware: where the wheel servo runs (a ``FirmwareMode``): "compiled" (the default),
        the ``rover_sim.firmware`` MuJoCo plugin inside ``mj_step`` (the controller's arithmetic
        in C, the encoders quantized at the servo rate, Python left with the operator's
        decisions; a run's files are byte for byte the numpy controller's), or "python", the
        numpy controller of ``controllers/`` between ``mj_step`` calls (the reference). The
        ``RoverEnv`` environment drives the motors with its user's controller either way.
      seed: seeds the encoder phases, gyro noise, gearbox spread and (unless track_seed is
        set) the track surface.
      track_seed: seeds the track surface alone; None = the run's seed. Fixing it keeps one
        track (the paper's sand bed) across runs that differ only in sensor noise.
      controller_bandwidth_rad_s: natural frequency of each wheel's closed position loop, rad/s;
        the PID and CCC gains are designed for it on the model's drive train
        (``controllers.tuning``). At 100 Hz a free-spinning wheel keeps a gain margin of 3.0 at
        8 rad/s, 2.1 at 10 and 1.6 at 12 (CCC's coupled modes 2.5, 1.65, 1.2); 2-12 accepted.
      controller_integral_ratio: the wheel loop's real (integral) pole as a fraction of its
        bandwidth (alpha of ``controllers.tuning.place_pid_gains``): smaller = less integral action.
      coupling_ratio: CCC coupling loops' bandwidth as a fraction of the wheel loop's.
      robot_seed: seeds the robot's own spread (gearbox friction, stall torque and tyre radius
        per wheel) alone; None = the run's seed. Fixing it keeps one robot across runs, as the
        paper used one Pioneer.
      firmware_track_width_m: the track width the robot's firmware uses to turn a commanded
        twist (v, yaw rate) into wheel speeds; None = the robot's geometric track divided by its
        steering efficiency (``Robot.steering_efficiency``; skid-steer firmware is calibrated for
        turning, Mandow et al. 2007), or the robot's own figure (the Pioneer's firmware: 0.56 m,
        0.394 / 0.7 rounded).
      timestep_s: physics step (the MJCF carries none: this is its one home); 5 ms, the largest
        at which the paper's statistics stay within their seed-to-seed spread at 0.5 ms
        (benchmarks/convergence.py, models/pioneer_at/README.md). control_rate_hz:
        wheel controller and gyro output rate (must be an integer divisor of the physics rate).
        sample_rate_hz: odometry sampling rate of the log (an integer divisor of the control
        rate). The paper does not print it; its Section 2.1 example of "35 pulses" in an interval
        at 0.07 mm per pulse and a few hundred mm/s implies 50-100 Hz; 50 Hz (the Pioneer's own
        cycle is 100 ms, but the paper's onboard computer sampled the added encoders itself).
        operator_rate_hz: how often the driver (the paper's radio-control operator) updates its
        commands (an integer divisor of the control rate); 20 Hz, faster than a human's
        visual-motor loop and as fast as hobby radio links refresh.
      track, soil, drive_train, body, encoder, gyro, driver, p2os: the sections, each a frozen
        config of its own (``soil``: a preset and overrides, ``rover_sim.soil.presets``;
        ``p2os``: the firmware servo's FLASH parameters, used when controller = "p2os").
    """

    robot: str = PIONEER_AT
    steering: str = Steering.SKID
    path: str = PathName.STRAIGHT
    speed_mm_s: float = 200.0
    controller: str = ControllerName.PID
    firmware: str = FirmwareMode.COMPILED
    seed: int = 0
    track_seed: int | None = None
    robot_seed: int | None = None
    controller_bandwidth_rad_s: float = 10.0
    controller_integral_ratio: float = 0.5
    coupling_ratio: float = 0.5
    firmware_track_width_m: float | None = None
    timestep_s: float = 0.005
    control_rate_hz: float = 100.0
    sample_rate_hz: float = 50.0
    operator_rate_hz: float = 20.0
    track: TrackConfig = field(default_factory=TrackConfig)
    soil: SoilConfig = field(default_factory=SoilConfig)
    drive_train: DriveTrainConfig = field(default_factory=DriveTrainConfig)
    body: BodyConfig = field(default_factory=BodyConfig)
    encoder: EncoderConfig = field(default_factory=lambda: EncoderConfig(counts_per_rev=None))
    gyro: GyroConfig = field(default_factory=GyroConfig)
    driver: DriverConfig = field(default_factory=DriverConfig)
    p2os: P2OSGains = field(default_factory=P2OSGains)

    def __post_init__(self) -> None:
        object.__setattr__(self, "robot", robot_key(self.robot))
        # the encoders' resolution: the robot file's unless given (with_overrides keeps which)
        object.__setattr__(self, "_robot_counts", self.encoder.counts_per_rev is None)
        if self._robot_counts:
            object.__setattr__(self, "encoder", dataclasses.replace(
                self.encoder, counts_per_rev=robot(self.robot).counts_per_rev))
        object.__setattr__(self, "steering", _member(Steering, self.steering, "steering"))
        if self.steering != Steering.SKID and not robot(self.robot).steered:
            raise ValueError(f"steering {str(self.steering)!r} needs steered wheels; the "
                             f"{self.robot} is skid-steered only (steering = skid)")
        for wheel in self.drive_train.extra_friction_nm:
            if wheel not in self.wheels:
                raise ValueError(f"extra_friction_nm: the {self.robot} has no wheel {wheel!r}; "
                                 f"its wheels are {', '.join(self.wheels)}")
        object.__setattr__(self, "path", _member(PathName, self.path, "path"))
        object.__setattr__(self, "controller", _controller(self.controller))
        object.__setattr__(self, "firmware", _member(FirmwareMode, self.firmware, "firmware"))
        for wheel in self.body.tyre_radius_factors:
            if wheel not in self.wheels:
                raise ValueError(f"tyre_radius_factors: the {self.robot} has no wheel {wheel!r}; "
                                 f"its wheels are {', '.join(self.wheels)}")
        number(self.speed_mm_s, "speed_mm_s", low=50.0, high=1500.0, unit="mm/s")
        number(self.timestep_s, "timestep_s", low=1e-4, high=0.02, unit="s")
        check_fields(self, positive=("control_rate_hz", "sample_rate_hz", "operator_rate_hz",
                                     "coupling_ratio", "controller_integral_ratio"))
        if self.firmware_track_width_m is not None:
            number(self.firmware_track_width_m, "firmware_track_width_m", low=0.0, low_open=True,
                   unit="m")
        integer(self.seed, "seed", low=0)
        for name in ("track_seed", "robot_seed"):
            if getattr(self, name) is not None:
                integer(getattr(self, name), name, low=0)
        number(self.controller_bandwidth_rad_s, "controller_bandwidth_rad_s", low=2.0,
               high=12.0, unit="rad/s (stability margin at 100 Hz)")
        _ = self.physics_steps_per_control, self.control_steps_per_sample  # validates ratios
        _ = self.control_steps_per_operator
        _ = self.servo_cycles_per_control

    @property
    def wheels(self) -> tuple[str, ...]:
        """The run's robot's driven wheels, left then right (the order of every array)."""
        return robot(self.robot).wheels

    def firmware_track(self, geometric_track_m: float) -> float:
        """The track width (m) the firmware turns a twist into wheel rates with (see
        ``firmware_track_width_m``), given the model's geometric track."""
        if self.firmware_track_width_m is not None:
            return self.firmware_track_width_m
        return robot(self.robot).firmware_track(geometric_track_m)

    @property
    def physics_steps_per_control(self) -> int:
        return _integer_ratio(1.0 / self.timestep_s, self.control_rate_hz, "control_rate_hz",
                              "the physics rate 1/timestep_s")

    @property
    def servo_cycles_per_control(self) -> int:
        """Wheel-servo cycles per control period: 1, or for the firmware's servo ("p2os") the
        control period over ``p2os.servo_period_s`` (each a whole number of physics steps)."""
        if self.controller != P2OS:
            return 1
        period = self.p2os.servo_period_s
        steps = period / self.timestep_s
        if abs(steps - round(steps)) > 1e-9 * steps or round(steps) < 1:
            raise ValueError(f"servo_period_s ({period:g} s) must be a whole number of physics "
                             f"steps (timestep_s {self.timestep_s:g} s)")
        return _integer_ratio(1.0 / period, self.control_rate_hz, "control_rate_hz",
                              "the servo rate 1/p2os.servo_period_s")

    @property
    def control_steps_per_sample(self) -> int:
        return _integer_ratio(self.control_rate_hz, self.sample_rate_hz, "sample_rate_hz",
                              "control_rate_hz")

    @property
    def control_steps_per_operator(self) -> int:
        return _integer_ratio(self.control_rate_hz, self.operator_rate_hz, "operator_rate_hz",
                              "control_rate_hz")

    def to_dict(self) -> dict[str, Any]:
        """Plain data (enums as their strings), as run.json and sweep records hold it."""
        return json.loads(json.dumps(dataclasses.asdict(self)))

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RunConfig:
        data = dict(data)
        for key, sub in SECTIONS.items():
            if key in data and isinstance(data[key], dict):
                data[key] = _build(sub, data[key], key)
        return _build(cls, data, "run")

    def with_overrides(self, overrides: dict[str, Any]) -> RunConfig:
        """A copy with flat overrides: top-level fields, or a unique field of a section
        (``gearbox_friction_nm`` -> ``drive_train.gearbox_friction_nm``), or dotted
        (``gyro.arw_deg_per_sqrt_h``), or an alias (``friction``: ``ALIASES``). Two keys of
        one parameter (``bekker_n`` and ``soil.bekker_n``) are refused."""
        data = self.to_dict()
        if self._robot_counts:  # the robot's own resolution follows a change of robot
            data["encoder"]["counts_per_rev"] = None
        given: dict[str, str] = {}
        for key in overrides:
            canonical = canonical_name(key)
            if canonical in given:
                raise ValueError(f"{given[canonical]} and {key} set the same parameter: give one")
            given[canonical] = key
        for key, value in overrides.items():
            section, name = locate(key)
            if section is None:
                data[name] = value
            else:
                data[section][name] = value
        return RunConfig.from_dict(data)


#: The sections of a RunConfig, each a frozen config with its own fields.
SECTIONS = {"track": TrackConfig, "soil": SoilConfig, "drive_train": DriveTrainConfig,
            "body": BodyConfig, "encoder": EncoderConfig, "gyro": GyroConfig,
            "driver": DriverConfig, "p2os": P2OSGains}


@dataclass(frozen=True)
class Alias:
    """A parameter given in the user's words, stored in its home field: ``section``.``home``
    gets ``to_home(value)``; ``check(value)`` refuses a bad value naming the alias."""

    section: str
    home: str
    to_home: Any
    check: Any
    meaning: str


_PHI_LOW, _PHI_HIGH = SOIL_PARAMETERS["friction_angle_deg"][1:3]


def _check_friction(mu: Any) -> float:
    return number(mu, "friction", low=math.tan(math.radians(_PHI_LOW)),
                  high=math.tan(math.radians(_PHI_HIGH)), high_open=True,
                  unit="(the sand's friction coefficient, tan(friction_angle_deg))")


#: Words users sweep in that are no field of their own. ``friction``: the sand's friction
#: coefficient mu = tan(phi), phi the soil's internal friction angle (Mohr-Coulomb's shear
#: strength tau_max = c + sigma tan(phi), which the soil model's Janosi-Hanamoto shear
#: reaches): ``friction=0.6`` is ``soil.friction_angle_deg = atan(0.6) = 30.96 deg``, and run.json
#: records that angle. (Rubber on sand has no Coulomb friction of its own here: the wheel's
#: grip is the soil's shear.) Sweeps and ``--set`` accept ``friction`` and ``soil.friction``.
ALIASES = {"friction": Alias("soil", "friction_angle_deg",
                             lambda mu: math.degrees(math.atan(mu)), _check_friction,
                             "the sand's friction coefficient mu = tan(friction_angle_deg)")}


def section_from_dict(section: str, data: dict[str, Any]):
    """One section's config from its plain data, checked as ``RunConfig.from_dict`` checks it
    (the checks across sections are RunConfig's own)."""
    return _build(SECTIONS[section], dict(data), section)


def _controller(value: Any):
    """A run's controller: a ``ControllerName`` (the paper's two) or the firmware's "p2os"."""
    if value == P2OS:
        return P2OS
    try:
        return ControllerName(value)
    except ValueError:
        raise ValueError(f"unknown controller {shown(value)}; choose from "
                         f"{', '.join([*map(str, ControllerName), P2OS])}") from None


def _member(enum: type, value: Any, name: str):
    try:
        return enum(value)
    except ValueError:
        raise ValueError(f"unknown {name} {shown(value)}; choose from "
                         f"{', '.join(str(m) for m in enum)}") from None


def shown(value: Any) -> str:
    """A value as the user wrote it: a string quoted, anything else in the JSON (and TOML) words
    that ``--set`` and a sweep spec read (``true``, ``null``, ``1.5``), not Python's ``True``."""
    if isinstance(value, str):
        return repr(value)
    try:
        return json.dumps(value, sort_keys=True)
    except (TypeError, ValueError):
        return repr(value)


def parameter_names() -> list[str]:
    """Every flat key that ``with_overrides`` (and ``--set`` and a sweep spec) accepts."""
    names = [f.name for f in dataclasses.fields(RunConfig) if f.name not in SECTIONS]
    for section, cls in SECTIONS.items():
        names += [f.name for f in dataclasses.fields(cls)]
        names += [f"{section}.{f.name}" for f in dataclasses.fields(cls)]
    for alias, where in ALIASES.items():
        names += [alias, f"{where.section}.{alias}"]
    return names


def canonical_name(key: str) -> str:
    """The dotted name of the field a parameter key sets (``roughness_m`` ->
    ``track.roughness_m``; an alias, its home: ``friction`` -> ``soil.friction_angle_deg``)."""
    section, name = locate(key)
    if name in ALIASES and section == ALIASES[name].section:
        name = ALIASES[name].home
    return name if section is None else f"{section}.{name}"


def locate(key: str) -> tuple[str | None, str]:
    """(section or None for a top-level field, field name) of a parameter key."""
    if "." in key:
        section, name = key.split(".", 1)
        fields = SECTIONS.get(section)
        if fields is not None and name in {f.name for f in dataclasses.fields(fields)}:
            return section, name
        if name in ALIASES and ALIASES[name].section == section:
            return section, name
        raise ValueError(f"unknown parameter {key!r}")
    if key in ALIASES:
        return ALIASES[key].section, key
    top = {f.name for f in dataclasses.fields(RunConfig)} - set(SECTIONS)
    if key in top:
        return None, key
    hits = [s for s, cls in SECTIONS.items() if key in {f.name for f in dataclasses.fields(cls)}]
    if len(hits) == 1:
        return hits[0], key
    if len(hits) > 1:
        raise ValueError(f"parameter {key!r} is ambiguous; write one of "
                         + ", ".join(f"{h}.{key}" for h in hits))
    raise ValueError(f"unknown parameter {key!r}")


def parse_value(text: str) -> Any:
    """A --set value: JSON when it parses (numbers, true/false, null, {...}), else a string."""
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def parse_set_options(items: list[str], option: str = "--set") -> dict[str, Any]:
    """``KEY=VALUE`` items (``--set``, repeatable) as overrides; ValueError naming a bad one,
    or two that set one parameter (``seed=1`` and ``seed=2``, ``bekker_n`` and
    ``soil.bekker_n``): the last is not silently kept."""
    overrides: dict[str, Any] = {}
    given: dict[str, str] = {}  # canonical name -> the item that set it
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise ValueError(f"{option} {item!r}: expected KEY=VALUE")
        canonical = canonical_name(key)  # an unknown key is named here
        if canonical in given:
            raise ValueError(f"{option} {given[canonical]} and {option} {item} set the same "
                             "parameter: give one")
        given[canonical] = item
        overrides[key] = parse_value(value)
    return overrides


def field_kind(key: str) -> str:
    """The annotation of a parameter's dataclass field, as a string (``"float | None"``; an
    alias's, its home's)."""
    section, name = locate(key)
    if name in ALIASES:
        name = ALIASES[name].home
    cls = RunConfig if section is None else SECTIONS[section]
    return next(str(f.type) for f in dataclasses.fields(cls) if f.name == name)


def _build(cls: type, data: dict[str, Any], where: str):
    for alias, to in ALIASES.items():  # the user's word, into its home field
        if SECTIONS.get(to.section) is cls and alias in data:
            value = data.pop(alias)
            if value is not None:
                data[to.home] = to.to_home(to.check(value))
    known = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(f"{where}: unknown parameter(s) {', '.join(unknown)}")
    types = {f.name: str(f.type) for f in dataclasses.fields(cls)}
    for key, value in data.items():
        kind = types[key]
        if kind.startswith("dict") or not ("float" in kind or "int" in kind):
            continue
        if value is None and "None" in kind:
            continue
        if not isinstance(value, int | float) or isinstance(value, bool):
            raise ValueError(f"{key} must be a number, got {shown(value)}")
        if "float" in kind and isinstance(value, int):  # 100 and 100.0 are the same speed
            try:
                data[key] = float(value)
            except OverflowError:
                raise ValueError(f"{key} is too large, got {value!r}") from None
    try:
        return cls(**data)
    except (TypeError, AttributeError, OverflowError) as exc:  # wrong types reaching checks
        raise ValueError(f"{where}: {exc}") from None


def _integer_ratio(fast: float, slow: float, name: str, what: str) -> int:
    ratio = fast / slow
    n = round(ratio)
    if n < 1 or abs(ratio - n) > 1e-9 * ratio:
        raise ValueError(f"{name} ({slow:g} Hz) must divide {what} ({fast:g} Hz) a whole number of "
                         "times")
    return int(n)
