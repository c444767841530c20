"""The paper's experiment as a scripted task: the operator drives the robot along a path.

``simulate(config)`` reads as four steps, one function each:

1. ``settle``: the episode is built (``rover_sim.episode``) and settles with the wheels held.
2. ``drive``: the one loop that owns the rates. Per control period (100 Hz by default) the driver
   (at its own, lower rate) reads the true pose and commands a twist; the firmware turns it into
   wheel rates; the encoders quantize the simulated wheel angles; the wheel controller (PID,
   CCC or the firmware's servo) sees only those counts; MuJoCo advances ``nstep`` physics steps
   (in servo cycles: ``Episode.wheel_servo``); one copy of every sensor reading is stored.
   Nothing else runs in the loop. With ``RunConfig.firmware = "compiled"`` the encoders and the
   wheel controller run inside ``mj_step`` (``rover_sim.firmware``), and the plugin copies the
   sensor readings of each control period into the loop's record (the same readings, the same
   bytes in the log); the operator and the loop run in C as well
   (``rover_sim.firmware.operator``: one call a simulated second, the same decisions bit for
   bit; an Ackermann run only where numpy's angle functions are the C library's, else its
   operator decides in Python, one ``mj_step`` call per decision).
3. ``derive``: the log rows (every ``control_steps_per_sample`` periods), the ground truth and the
   gyro's integration of the body rate over each period, from those copies, vectorised: the same
   arithmetic as a per-period step, without the Python cost between physics steps.
4. ``describe``: ``run.json``'s record of the run.

Encoder counts come only from the simulated hinge angles; slip and skid only from contact and
drive-train physics; the gyro only from MuJoCo's gyro sensor plus its documented noise model.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np

from controllers import (
    ControllerName,
    make_controller,
    wheel_rates_from_twist,
)
from controllers.base import AckermannKinematics, side_rates_from_twist
from controllers.p2os import P2OS
from controllers.plant import WheelPlant
from controllers.tuning import design_ccc_gains, design_pid_gains
from odometry import effectiveness_s, from_columns
from rover_sim.config import RunConfig
from rover_sim.driver import Driver, DriverState, make_driver
from rover_sim.episode import SETTLE_S, Episode, StartFrame, rng_for, servo_period_s
from rover_sim.firmware import FirmwareMode
from rover_sim.firmware.attach import Firmware
from rover_sim.firmware.operator import CompiledOperator, numpy_angles_are_libm
from rover_sim.model import gearbox_friction_nm, wheel_plant
from rover_sim.paths import make_path
from rover_sim.robots import Steering
from rover_sim.soil.attach import SENSOR_COLUMNS

CHECK_EVERY_S = 1.0  # simulated time between divergence checks (and progress reports)


class RunStatus(StrEnum):
    """How a run ended (``run.json``'s ``status``; ``FAILED`` is a sweep's record of a run that
    could not finish: diverged physics, a MuJoCo warning, a failed calibration)."""

    STOPPED = "stopped"  # at the End Point
    LOST = "lost"  # left the path
    TIMEOUT = "timeout"  # took longer than the driver's timeout
    FAILED = "failed"


_STATUS_OF = {DriverState.DONE: RunStatus.STOPPED, DriverState.LOST: RunStatus.LOST}


@dataclass
class RunResult:
    """What one run produced. Arrays have one row per log row (the first is the start).

    log: dict of (N,) arrays, columns ``t, lf, lb, rf, rb, gyro_z`` (counts int64).
    truth: dict of (N,) arrays, ``t, x, y, yaw, angle_*, slip_*`` in the start frame.
    series: extra (N,) arrays for visualisation: commanded (``cmd_rate_*``) and actual
      (``rate_*``) wheel rates in rad/s, the true yaw rate, the chassis pose in the world
      frame (``chassis_px, py, pz`` m; ``chassis_qw, qx, qy, qz``), and the soil's view of each
      wheel ``soil_<name>_<wheel>`` (``rover_sim.soil.attach.SENSOR_COLUMNS``: normal load,
      longitudinal and lateral force N, torque N m, sinkage m, slip ratio, slip angle rad).
    info: run.json's content.
    episode: the episode that ran (model, data, heightfield), when ``simulate(keep=True)``.
    """

    config: RunConfig
    log: dict[str, np.ndarray]
    truth: dict[str, np.ndarray]
    series: dict[str, np.ndarray]
    info: dict
    model_xml: str = field(repr=False, default="")
    episode: Episode | None = field(repr=False, default=None)


@dataclass
class Drive:
    """What the loop recorded: ``k`` control periods, ``snapshots`` (k + 1, nsensordata) rows of
    MuJoCo's sensordata (row 0 at the start), the operator's wheel-rate commands at its own rate,
    the driver (its final state) and the loop's wall time, s."""

    k: int
    snapshots: np.ndarray
    operator_cmd: np.ndarray
    driver: Driver
    loop_wall_s: float


def design_gains(config: RunConfig, plant: WheelPlant):
    """The controller's gains for the run's bandwidth, designed on the model's drive train (the
    firmware's servo, "p2os", has its FLASH parameters instead: ``config.p2os``)."""
    dt = 1.0 / config.control_rate_hz
    if config.controller == P2OS:
        return config.p2os
    if config.controller == ControllerName.CCC:
        return design_ccc_gains(plant, dt, bandwidth=config.controller_bandwidth_rad_s,
                                alpha=config.controller_integral_ratio,
                                coupling_ratio=config.coupling_ratio)
    return design_pid_gains(plant, dt, bandwidth=config.controller_bandwidth_rad_s,
                            alpha=config.controller_integral_ratio)


def wheel_controller(config: RunConfig, plant: WheelPlant):
    """The run's wheel controller, at its own period: the control period, or the firmware
    servo's (``p2os.servo_period_s``; ``Episode.wheel_servo`` runs it that often)."""
    extra = {"counts_per_rev": config.encoder.counts_per_rev} if config.controller == P2OS else {}
    dt = servo_period_s(config)
    return make_controller(config.controller, dt, gains=design_gains(config, plant), plant=plant,
                           n_wheels=len(config.wheels), **extra)


def simulate(config: RunConfig, *, progress: Callable[[float], None] | None = None,
             keep: bool = False) -> RunResult:
    """Run one experiment; ``progress(fraction)`` is called about once a simulated second;
    ``keep`` keeps the episode (model, data, heightfield) in the result."""
    episode = Episode.build(config)
    plant = wheel_plant(episode.physics.model)
    if config.firmware == FirmwareMode.COMPILED:
        controller = episode.install_firmware(design_gains(config, plant), plant)
        start = episode.settle(None)
    else:
        controller = wheel_controller(config, plant)
        controller.reset()
        zero = np.zeros(len(config.wheels))
        start = episode.settle(lambda angles: controller(zero, angles))
    wall0 = time.perf_counter()
    drive = run_loop(episode, controller, start, progress)
    log, truth, series = derive(episode, start, drive)
    wall = time.perf_counter() - wall0  # the timed part: the loop and deriving its files
    info = describe(episode, start, drive, log, truth, wall)
    stalls = getattr(controller, "stalls", None) if config.controller == P2OS else None
    if stalls is not None:  # the firmware servo's stall monitor (controllers.p2os)
        info["servo_stalls"] = dict(zip(config.wheels, stalls.tolist(), strict=True))
    if progress is not None:
        progress(1.0)
    return RunResult(config, log, truth, series, info, episode.physics.to_xml(),
                     episode if keep else None)


class _Loop:
    """What both loops share: the driver, the twist-to-wheel-rate kinematics, the records, the
    bounds."""

    def __init__(self, episode: Episode, start: StartFrame):
        config, physics = episode.config, episode.physics
        self.dt = dt = 1.0 / config.control_rate_hz
        path = make_path(config.path)
        speed = config.speed_mm_s / 1000.0
        self.driver = make_driver(path, speed, config.driver,
                                  rng=rng_for(episode.seed, "operator"))
        self.wheel_rates = wheel_commands(episode)
        n = len(physics.wheels)
        # The driver gives up at its own timeout; the loop's bound only guards against a driver
        # that never ends (its settle timeout included).
        self.max_control = int(math.ceil((self.driver.timeout_s + 10.0) / dt))
        self.snapshots = np.zeros((self.max_control + 1, physics.snapshot_size))
        self.operator_every = config.control_steps_per_operator
        self.operator_cmd = np.zeros((self.max_control // self.operator_every + 1, n))
        self.snapshots[0] = physics.snapshot_view
        self.check_every = max(1, int(round(CHECK_EVERY_S / dt)))
        self.nominal = path.length_m / speed
        self.physics, self.relative = physics, start.relative

    def decide(self, k: int) -> tuple[np.ndarray, bool]:
        """The operator's decision at control period k: (wheel rates, done). The rates are this
        decision's row of ``operator_cmd`` (written in place; no later decision writes it)."""
        v, omega, done = self.driver.command(*self.relative(*self.physics.pose()), k * self.dt)
        cmd_rates = self.operator_cmd[k // self.operator_every]
        self.wheel_rates(v, omega, cmd_rates)
        return cmd_rates, done

    def check(self, k: int, progress: Callable[[float], None] | None) -> None:
        self.physics.check_divergence()
        if progress is not None:
            progress(min(k * self.dt / self.nominal, 0.99))

    def drive(self, k: int, wall0: float) -> Drive:
        loop_wall = time.perf_counter() - wall0
        self.physics.check_divergence()
        return Drive(k, self.snapshots[: k + 1], self.operator_cmd, self.driver, loop_wall)


def run_loop(episode: Episode, controller, start: StartFrame,
             progress: Callable[[float], None] | None) -> Drive:
    """The closed loop from the start frame until the driver is done (see the module doc);
    ``controller`` is the numpy controller, or the installed firmware (``run_loop_compiled``)."""
    if isinstance(controller, Firmware):
        return run_loop_compiled(episode, controller, start, progress)
    loop = _Loop(episode, start)
    snapshots, operator_every, check_every = loop.snapshots, loop.operator_every, loop.check_every
    readings_now = episode.physics.snapshot_view  # a live view of every sensor: never written
    servo = episode.wheel_servo(controller)
    cmd_rates = np.zeros(len(episode.physics.wheels))
    wall0 = time.perf_counter()
    k, done = 0, False
    while not done and k < loop.max_control:
        if k % operator_every == 0:
            cmd_rates, done = loop.decide(k)
        servo(cmd_rates)
        k += 1
        snapshots[k] = readings_now
        if k % check_every == 0:
            loop.check(k, progress)
    return loop.drive(k, wall0)


def run_loop_compiled(episode: Episode, firmware: Firmware, start: StartFrame,
                      progress: Callable[[float], None] | None) -> Drive:
    """``run_loop`` with the wheel servo inside ``mj_step`` (``rover_sim.firmware``), the plugin
    copying each period's snapshot into the record; the operator and the loop in C too
    (``rover_sim.firmware.operator``: one call a divergence check), or, where
    ``compiled_operator`` says no, deciding in Python: one ``mj_step`` call per operator
    decision (a single period after the driver is done, as the per-period loop runs)."""
    loop = _Loop(episode, start)
    if not compiled_operator(episode):
        return _decide_in_python(episode, firmware, loop, progress)
    physics = episode.physics
    if episode.config.steering == Steering.ACKERMANN:
        kinematics = {"wheel_radius": physics.geometry.wheel_radius_m,
                      "wheel_xy": physics.geometry.wheel_xy, "steer": physics.steer_ctrl}
    else:
        r, b_fw, per_side = skid_kinematics(episode)
        kinematics = {"wheel_radius": r, "track": b_fw, "per_side": per_side}
    operator = CompiledOperator(loop.driver, physics, start, firmware.command,
                                loop.operator_cmd, dt=loop.dt,
                                operator_every=loop.operator_every,
                                check_every=loop.check_every, max_control=loop.max_control,
                                **kinematics)
    check_every = loop.check_every
    wall0 = time.perf_counter()
    k, done = 0, False
    with firmware.recording(loop.snapshots[1:]):
        while not done and k < loop.max_control:
            reached, done = operator.drive(k)
            if reached // check_every > k // check_every:
                loop.check(reached // check_every * check_every, progress)
            k = reached
    operator.finish()
    return loop.drive(k, wall0)


def compiled_operator(episode: Episode) -> bool:
    """Whether a compiled-firmware run's operator runs in C: skid steering, and Ackermann
    steering where numpy's arctan2, cos and sin (controllers.AckermannKinematics') give the C
    library's bits (``numpy_angles_are_libm``), so that either loop gives the same bytes."""
    return (episode.config.steering != Steering.ACKERMANN
            or numpy_angles_are_libm(len(episode.physics.wheels)))


def _decide_in_python(episode: Episode, firmware: Firmware, loop: _Loop,
                      progress: Callable[[float], None] | None) -> Drive:
    physics, operator_every, check_every = episode.physics, loop.operator_every, loop.check_every
    wall0 = time.perf_counter()
    k, done = 0, False
    with firmware.recording(loop.snapshots[1:]):
        while not done and k < loop.max_control:
            firmware.command[:], done = loop.decide(k)
            periods = 1 if done else min(operator_every, loop.max_control - k)
            physics.advance(periods * physics.nstep)
            if (k + periods) // check_every > k // check_every:
                loop.check((k + periods) // check_every * check_every, progress)
            k += periods
    return loop.drive(k, wall0)


def skid_kinematics(episode: Episode) -> tuple[float, float, int]:
    """A skid-steered run's wheel radius and firmware track, m, and its wheels a side
    (``RunConfig.firmware_track``)."""
    physics = episode.physics
    r = physics.geometry.wheel_radius_m
    b_fw = episode.config.firmware_track(physics.geometry.track_width_m)
    wheel_rates_from_twist(0.0, 0.0, r, b_fw, physics.robot.per_side)  # checks r and B_fw once
    return r, b_fw, physics.robot.per_side


def wheel_commands(episode: Episode) -> Callable[[float, float, np.ndarray], None]:
    """The robot's firmware: ``wheel_rates(v, omega, rates)`` writes the wheel rates (rad/s) of a
    commanded twist (v m/s, omega rad/s) into ``rates`` (n,).

    Skid steering: the sides at v -+ omega B_fw / 2 (``RunConfig.firmware_track``;
    ``controllers.wheel_rates_from_twist``'s arithmetic); a robot with steered wheels holds them
    straight. Ackermann steering: every wheel steered about one instantaneous centre and turned
    at its distance to it (``controllers.ackermann_from_twist``'s arithmetic); the steering
    servos are commanded as the rates are."""
    config, physics = episode.config, episode.physics
    r = physics.geometry.wheel_radius_m
    per_side = physics.robot.per_side
    if config.steering == Steering.ACKERMANN:
        kinematics, steer = AckermannKinematics(physics.geometry.wheel_xy, r), physics.steer
        angles = kinematics.angles

        def ackermann(v: float, omega: float, rates: np.ndarray) -> None:
            kinematics(v, omega, rates)
            steer(angles)

        return ackermann
    if physics.robot.steered:
        physics.steer(np.zeros(len(physics.wheels)))
    r, b_fw, per_side = skid_kinematics(episode)
    left_wheels, right_wheels = range(per_side), range(per_side, 2 * per_side)

    def skid(v: float, omega: float, rates: np.ndarray) -> None:
        left, right = side_rates_from_twist(v, omega, r, b_fw)
        for j in left_wheels:
            rates[j] = left
        for j in right_wheels:
            rates[j] = right

    def four_wheels(v: float, omega: float, rates: np.ndarray) -> None:  # skid, unrolled
        left, right = side_rates_from_twist(v, omega, r, b_fw)
        rates[0] = rates[1] = left
        rates[2] = rates[3] = right

    return four_wheels if per_side == 2 else skid


def log_rows(k: int, every: int) -> np.ndarray:
    """Control periods of the log's rows: every ``every`` periods from 0, and a last, partial
    interval ending where the robot stopped (period ``k``)."""
    periods = np.arange(0, k + 1, every)
    return periods if periods[-1] == k else np.append(periods, k)


def derive(episode: Episode, start: StartFrame,
           drive: Drive) -> tuple[dict[str, np.ndarray], ...]:
    """The log, truth and series of a run from the loop's snapshots (see ``RunResult``)."""
    config, physics = episode.config, episode.physics
    periods = log_rows(drive.k, config.control_steps_per_sample)
    readouts = physics.decode(drive.snapshots)
    # The gyro integrates the body rate held over each period (bit-identical to stepping it in
    # the loop); the log holds its quantized angle at each row.
    gyro = episode.gyro
    gyro_angle = np.concatenate(([gyro.angle()], gyro.simulate(readouts["gyro_z"][1:])))[periods]
    readouts = {name: values[periods] for name, values in readouts.items()}
    every = config.control_steps_per_operator
    wheels = physics.wheels
    cmd = np.zeros((len(periods), len(wheels)))
    cmd[1:] = drive.operator_cmd[(periods[1:] - 1) // every]
    counts = episode.encoders.counts(readouts["angles"])
    pos = readouts["pos"]
    t = readouts["clock"] - start.clock
    gyro_z = np.zeros(len(periods))
    gyro_z[1:] = np.diff(gyro_angle) / np.diff(t)
    log = {"t": t, **{w: counts[:, j] for j, w in enumerate(wheels)}, "gyro_z": gyro_z}
    if config.steering == Steering.ACKERMANN:
        log.update(commanded_shares(cmd, wheels, physics.robot.per_side))
    x, y = start.relative_xy(pos[:, 0], pos[:, 1])
    # Row 0 is the start (the snapshot the start frame was read from): its yaw is exactly 0.
    yaw = np.unwrap(readouts["yaw"] - readouts["yaw"][0])
    truth = {"t": t, "x": x, "y": y, "yaw": yaw}
    truth.update({f"angle_{w}": readouts["angles"][:, j] for j, w in enumerate(wheels)})
    truth.update({f"slip_{w}": readouts["slip"][:, j] for j, w in enumerate(wheels)})
    if "steer" in readouts:
        truth.update({f"steer_{w}": readouts["steer"][:, j] for j, w in enumerate(wheels)})
    world = np.column_stack([pos, readouts["quat"]])
    series = {"true_yaw_rate": readouts["gyro_z"]}
    for j, name in enumerate(("px", "py", "pz", "qw", "qx", "qy", "qz")):
        series[f"chassis_{name}"] = world[:, j]
    for j, w in enumerate(wheels):
        series[f"cmd_rate_{w}"] = cmd[:, j]
        series[f"rate_{w}"] = readouts["rates"][:, j]
    for name in SENSOR_COLUMNS:  # the soil's view of each wheel
        for j, w in enumerate(wheels):
            series[f"soil_{name}_{w}"] = readouts[f"soil_{name}"][:, j]
    return log, truth, series


#: Below this side-mean commanded rate (rad/s) a wheel's share is taken as 1 (standing).
SHARE_MIN_RATE = 1e-3


def commanded_shares(cmd: np.ndarray, wheels: tuple[str, ...], per_side: int
                     ) -> dict[str, np.ndarray]:
    """Each wheel's commanded share of its side over each interval (the log's ``share_<w>``
    columns): its commanded rate over the side's mean commanded rate; 1 where the side stands.
    Row 0 (the start) is 1."""
    out = {}
    for side in range(2):
        cols = slice(side * per_side, (side + 1) * per_side)
        mean = cmd[:, cols].mean(axis=1, keepdims=True)
        standing = np.abs(mean) < SHARE_MIN_RATE
        share = np.where(standing, 1.0, cmd[:, cols] / np.where(standing, 1.0, mean))
        share[0] = 1.0
        out.update({f"share_{w}": share[:, j] for j, w in enumerate(wheels[cols])})
    return out


def describe(episode: Episode, start: StartFrame, drive: Drive, log: dict[str, np.ndarray],
             truth: dict[str, np.ndarray], wall_s: float) -> dict:
    """run.json: every parameter, the sensor constants, timing, the end and the paper's S."""
    config, physics, driver = episode.config, episode.physics, drive.driver
    r, cpr = physics.geometry.wheel_radius_m, config.encoder.counts_per_rev
    end = driver.path.end_point
    final = {"x": float(truth["x"][-1]), "y": float(truth["y"][-1]),
             "yaw": float(truth["yaw"][-1])}
    # The one conversion (odometry.from_columns): share_ columns kept, so that a steered run's
    # S is the one its log.csv gives, as Figure 7 and the sweeps compute it.
    s_left, s_right = effectiveness_s(from_columns(log))
    return {
        "config": config.to_dict(),
        "status": str(_STATUS_OF.get(driver.state, RunStatus.TIMEOUT)),
        "counts_per_rev": cpr,
        "wheel_radius_m": r,
        "metres_per_count": 2.0 * math.pi * r / cpr,
        "track_width_m": physics.geometry.track_width_m,
        "firmware_track_width_m": config.firmware_track(physics.geometry.track_width_m),
        "wheelbase_m": physics.geometry.wheelbase_m,
        "timestep_s": config.timestep_s,
        "control_rate_hz": config.control_rate_hz,
        "sample_rate_hz": config.sample_rate_hz,
        "physics_steps": int(drive.k * physics.nstep),
        "sim_time_s": float(log["t"][-1]),
        "wall_time_s": wall_s,
        "loop_wall_time_s": drive.loop_wall_s,
        "final_pose": final,
        "end_point_distance_m": math.hypot(final["x"] - end[0], final["y"] - end[1]),
        "path_length_m": driver.path.length_m,
        "start_pose_world": {"x": start.x, "y": start.y, "yaw": start.yaw},
        "settle_s": SETTLE_S,
        "driver": dataclasses.asdict(config.driver),
        "gearbox_friction_nm": gearbox_friction_nm(physics.model, physics.robot),
        "wheels": list(physics.wheels),
        "encoder_phases": [float(p) for p in episode.encoders.phases],
        "mujoco_warnings": physics.warnings(),
        "soil": config.soil.describe(),
        "effectiveness_s": {"left": s_left, "right": s_right},
    }
