"""Frozen, self-validating configuration of a run: the one home of every sweepable parameter.

The robot's nominal physical parameters live in the MJCF (``models/pioneer_at/``, derived in its
README). ``DriveTrainConfig`` holds optional overrides of them (``None`` = the model's value), so a
sweep can vary gearbox friction without a second copy of the default. The track, the sensors and
the rates have their home here. Units are SI; the command line speaks mm/s as the paper does.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

from controllers import controller_names
from rover_sim.sensors import EncoderConfig, GyroConfig

PATH_NAMES = ("straight", "winding")
#: The controllers' registry (``controllers.make_controller``), PID first as the paper's baseline.
CONTROLLER_NAMES = tuple(sorted(controller_names(), key=lambda name: name != "pid"))
WHEELS = ("lf", "lb", "rf", "rb")
#: Heightfield size limit (4 M cells: 12 m x 2 m at 6 mm), against memory exhaustion.
MAX_HEIGHTFIELD_CELLS = 4e6


def _positive(obj: Any, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, int | float) and not isinstance(value, bool)
                and math.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be a positive number, got {value!r}")


def _non_negative(obj: Any, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, int | float) and not isinstance(value, bool)
                and math.isfinite(value) and value >= 0):
            raise ValueError(f"{name} must be a non-negative number, got {value!r}")


@dataclass(frozen=True)
class TrackConfig:
    """The indoor sand track (paper, Section 3 and Figure 5). Sources in the model README.

    Attributes:
      length_m, width_m: 12 m x 2 m (paper).
      start_margin_m: sand behind the Start Point; the 10 m path ends 1 m before the far end.
      cell_m: heightfield grid spacing. The cost of a physics step grows with the resolution
        under the wheels; 5 cm resolves 11 cm-wide footprints.
      friction: sliding friction coefficient of tyre on sand. Dry quartz sand has an internal
        friction angle of 28-35 deg (tan = 0.53-0.70, Wong, Theory of Ground Vehicles); a rubber
        tyre on loose sand slides at or below that. The paper calls it "a low traction surface".
        0.55 from calibration (models/pioneer_at/README.md); 0.4-0.7 is the plausible range.
      rolling_resistance: coefficient of rolling resistance c_rr (resisting force / normal load)
        from compaction of the sand ahead of each wheel; 0.04-0.3 for tyres on sand (Wong;
        Gillespie, Fundamentals of Vehicle Dynamics). Applied as a horizontal force at each hub
        opposing its motion, proportional to that wheel's contact normal force, so the drive must
        supply thrust through the (slipping) contact, as in terramechanics.
      softness_timeconst_s: MuJoCo contact solref time constant; larger = softer sand, more sinkage.
      sinkage_m: solimp transition width: the depth over which the contact stiffens from
        ``impedance_min`` to 0.95 (sand compacts under the tyre: a pressure-sinkage curve).
      impedance_min: solimp d0, the contact's impedance at first touch; low = soft loose sand.
        With 0.9 / 5 mm the wheels rest 0.1 mm deep (a hard floor); with 0.1 / 20 mm 5.5 mm deep
        and with 0.05 / 30 mm 8 mm deep (a tyre in loose sand sinks 5-15 mm).
      friction_stiffness: MuJoCo's impratio, the ratio of the frictional to the normal contact
        impedance: higher = less creep of a gripping tyre (its slip before it slides).
      footprints_per_m2, footprint_depth_m, footprint_length_m, footprint_width_m: the footstep
        depressions of Figure 5 (adult shoe print ~28 x 11 cm, 1-3 cm deep in loose sand).
      roughness_m, roughness_length_m: RMS height and correlation length of small irregularities
        from prior traverses.
    """

    length_m: float = 12.0
    width_m: float = 2.0
    start_margin_m: float = 1.0
    cell_m: float = 0.05
    friction: float = 0.55
    rolling_resistance: float = 0.06
    softness_timeconst_s: float = 0.02
    sinkage_m: float = 0.01
    impedance_min: float = 0.3
    friction_stiffness: float = 10.0
    footprints_per_m2: float = 1.5
    footprint_depth_m: float = 0.02
    footprint_length_m: float = 0.28
    footprint_width_m: float = 0.11
    roughness_m: float = 0.003
    roughness_length_m: float = 0.08

    def __post_init__(self) -> None:
        _positive(self, "length_m", "width_m", "cell_m", "friction", "softness_timeconst_s",
                  "sinkage_m", "impedance_min", "friction_stiffness", "footprint_length_m",
                  "footprint_width_m", "roughness_length_m")
        _non_negative(self, "start_margin_m", "rolling_resistance", "footprints_per_m2",
                      "footprint_depth_m", "roughness_m")
        if self.start_margin_m + 10.0 > self.length_m:
            raise ValueError("length_m must leave room for the 10 m path after start_margin_m")
        if not self.impedance_min < 0.95:
            raise ValueError(f"impedance_min must be below 0.95, got {self.impedance_min}")
        if not 0.005 <= self.cell_m <= 0.5:
            raise ValueError(f"cell_m must be within 0.005-0.5 m, got {self.cell_m}")
        cells = (self.length_m / self.cell_m) * (self.width_m / self.cell_m)
        if cells > MAX_HEIGHTFIELD_CELLS:
            raise ValueError(f"the heightfield would have {cells:.3g} cells (at most "
                             f"{MAX_HEIGHTFIELD_CELLS:.0e}): raise cell_m or shrink the track")
        if self.footprints_per_m2 > 100.0:
            raise ValueError("footprints_per_m2 must be at most 100 (they would cover the track "
                             f"several times over), got {self.footprints_per_m2}")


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
      extra_friction_nm: extra dry friction on single wheels, e.g. {"lb": 1.5} (a worn gearbox).
    """

    gearbox_friction_nm: float | None = None
    gearbox_friction_spread: float = 0.25
    gearbox_damping_nms: float | None = None
    rotor_inertia_kgm2: float | None = None
    stall_torque_nm: float | None = None
    noload_speed_rad_s: float | None = None
    current_limit_nm: float | None = None
    extra_friction_nm: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("gearbox_friction_nm", "gearbox_damping_nms"):
            if getattr(self, name) is not None:
                _non_negative(self, name)
        for name in ("rotor_inertia_kgm2", "stall_torque_nm", "noload_speed_rad_s",
                     "current_limit_nm"):
            if getattr(self, name) is not None:
                _positive(self, name)
        _non_negative(self, "gearbox_friction_spread")
        if self.gearbox_friction_spread >= 0.5:
            raise ValueError("gearbox_friction_spread must be below 0.5")
        if not isinstance(self.extra_friction_nm, dict):
            raise ValueError("extra_friction_nm must be a table of wheel -> N m, e.g. "
                             f'{{"lb": 1.5}}, got {self.extra_friction_nm!r}')
        for wheel, value in self.extra_friction_nm.items():
            if wheel not in WHEELS:
                raise ValueError(
                    f"extra_friction_nm: unknown wheel {wheel!r}, choose from {WHEELS}"
                )
            if not (isinstance(value, int | float) and not isinstance(value, bool)
                    and math.isfinite(value) and value >= 0):
                raise ValueError(f"extra_friction_nm[{wheel!r}] must be >= 0, got {value!r}")


@dataclass(frozen=True)
class RunConfig:
    """Everything one run depends on. ``seed`` feeds every random draw of the run.

    Attributes:
      path: "straight" or "winding" (paper, Section 3, Figure 6).
      speed_mm_s: commanded speed, 50-1500 mm/s (Table I).
      controller: "pid" (per-wheel, the paper's conventional controller) or "ccc".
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
      robot_seed: seeds the robot's own spread (gearbox friction per wheel) alone; None = the
        run's seed. Fixing it keeps one robot across runs, as the paper used one Pioneer.
      firmware_track_width_m: the track width the robot's firmware uses to turn a commanded
        twist (v, yaw rate) into wheel speeds. Skid-steer firmware is calibrated for turning:
        the geometric 0.394 m divided by the steering efficiency 0.7 (Mandow et al. 2007).
      timestep_s: physics step. control_rate_hz: wheel controller and gyro output rate (must be
        an integer divisor of the physics rate). sample_rate_hz: odometry sampling rate of the
        log (an integer divisor of the control rate). The paper does not print it; its Section 2.1
        example of "35 pulses" in an interval at 0.07 mm per pulse and a few hundred mm/s implies
        50-100 Hz; 50 Hz (the Pioneer's own cycle is 100 ms, but the paper's onboard computer
        sampled the added encoders itself).
        operator_rate_hz: how often the driver (the paper's radio-control operator) updates its
        commands (an integer divisor of the control rate); 20 Hz, faster than a human's
        visual-motor loop and as fast as hobby radio links refresh.
    """

    path: str = "straight"
    speed_mm_s: float = 200.0
    controller: str = "pid"
    seed: int = 0
    track_seed: int | None = None
    robot_seed: int | None = None
    controller_bandwidth_rad_s: float = 10.0
    controller_integral_ratio: float = 0.5
    coupling_ratio: float = 0.5
    firmware_track_width_m: float = 0.56
    timestep_s: float = 0.005
    control_rate_hz: float = 100.0
    sample_rate_hz: float = 50.0
    operator_rate_hz: float = 20.0
    track: TrackConfig = field(default_factory=TrackConfig)
    drive_train: DriveTrainConfig = field(default_factory=DriveTrainConfig)
    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    gyro: GyroConfig = field(default_factory=GyroConfig)

    def __post_init__(self) -> None:
        if self.path not in PATH_NAMES:
            raise ValueError(f"unknown path {self.path!r}; choose from {', '.join(PATH_NAMES)}")
        if self.controller not in CONTROLLER_NAMES:
            raise ValueError(
                f"unknown controller {self.controller!r}; choose from {', '.join(CONTROLLER_NAMES)}"
            )
        _positive(self, "speed_mm_s", "timestep_s", "control_rate_hz", "sample_rate_hz",
                  "operator_rate_hz")
        if not 1e-4 <= self.timestep_s <= 0.02:
            raise ValueError(f"timestep_s must be within 0.0001-0.02 s, got {self.timestep_s!r}")
        if not 50.0 <= self.speed_mm_s <= 1500.0:
            raise ValueError(f"speed_mm_s must be within 50-1500 mm/s, got {self.speed_mm_s:g}")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or self.seed < 0:
            raise ValueError(f"seed must be a non-negative integer, got {self.seed!r}")
        for name in ("track_seed", "robot_seed"):
            value = getattr(self, name)
            if value is not None and (
                not isinstance(value, int) or isinstance(value, bool) or value < 0
            ):
                raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
        if not 2.0 <= self.controller_bandwidth_rad_s <= 12.0:
            raise ValueError("controller_bandwidth_rad_s must be within 2-12 rad/s (stability "
                             f"margin at 100 Hz), got {self.controller_bandwidth_rad_s!r}")
        _positive(self, "firmware_track_width_m", "controller_bandwidth_rad_s", "coupling_ratio",
                  "controller_integral_ratio")
        _ = self.physics_steps_per_control, self.control_steps_per_sample  # validates ratios
        _ = self.control_steps_per_operator

    @property
    def physics_steps_per_control(self) -> int:
        return _integer_ratio(1.0 / self.timestep_s, self.control_rate_hz, "control_rate_hz",
                              "the physics rate 1/timestep_s")

    @property
    def control_steps_per_sample(self) -> int:
        return _integer_ratio(self.control_rate_hz, self.sample_rate_hz, "sample_rate_hz",
                              "control_rate_hz")

    @property
    def control_steps_per_operator(self) -> int:
        return _integer_ratio(self.control_rate_hz, self.operator_rate_hz, "operator_rate_hz",
                              "control_rate_hz")

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RunConfig:
        data = dict(data)
        nested = {"track": TrackConfig, "drive_train": DriveTrainConfig,
                  "encoder": EncoderConfig, "gyro": GyroConfig}
        for key, sub in nested.items():
            if key in data and isinstance(data[key], dict):
                data[key] = _build(sub, data[key], key)
        return _build(cls, data, "run")

    def with_overrides(self, overrides: dict[str, Any]) -> RunConfig:
        """A copy with flat overrides: top-level fields, or a unique field of a nested config
        (``friction`` -> ``track.friction``), or dotted (``gyro.arw_deg_per_sqrt_h``)."""
        data = self.to_dict()
        for key, value in overrides.items():
            section, name = _locate(key)
            if section is None:
                data[name] = value
            else:
                data[section][name] = value
        return RunConfig.from_dict(data)


_SECTIONS = {"track": TrackConfig, "drive_train": DriveTrainConfig, "encoder": EncoderConfig,
             "gyro": GyroConfig}


def parameter_names() -> list[str]:
    """Every flat key that ``with_overrides`` (and a sweep spec) accepts."""
    names = [f.name for f in dataclasses.fields(RunConfig) if f.name not in _SECTIONS]
    for section, cls in _SECTIONS.items():
        names += [f.name for f in dataclasses.fields(cls)]
        names += [f"{section}.{f.name}" for f in dataclasses.fields(cls)]
    return names


def _locate(key: str) -> tuple[str | None, str]:
    if "." in key:
        section, name = key.split(".", 1)
        fields = _SECTIONS.get(section)
        if fields is not None and name in {f.name for f in dataclasses.fields(fields)}:
            return section, name
        raise ValueError(f"unknown parameter {key!r}")
    top = {f.name for f in dataclasses.fields(RunConfig)} - set(_SECTIONS)
    if key in top:
        return None, key
    hits = [s for s, cls in _SECTIONS.items() if key in {f.name for f in dataclasses.fields(cls)}]
    if len(hits) == 1:
        return hits[0], key
    if len(hits) > 1:
        raise ValueError(f"parameter {key!r} is ambiguous; write one of "
                         + ", ".join(f"{h}.{key}" for h in hits))
    raise ValueError(f"unknown parameter {key!r}")


def _build(cls: type, data: dict[str, Any], where: str):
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
            raise ValueError(f"{key} must be a number, got {value!r}")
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
