"""The one loop that owns the rates: physics, controller, sensors, driver, logging.

Per control period (100 Hz by default): the driver (at its own, lower rate) reads the true pose
and commands a twist; the firmware turns it into wheel rates; the encoders quantize the simulated
wheel angles; the wheel controller (PID or CCC) sees only those counts; MuJoCo advances ``nstep``
physics steps; one copy of every sensor reading is stored. Nothing else runs in the loop: the log
rows (every ``control_steps_per_sample`` periods), the ground truth and the gyro's integration of
the body rate over each period are computed from those copies after it, vectorised — the same
arithmetic as a per-period step, without the Python cost between physics steps.

Encoder counts come only from the simulated hinge angles; slip and skid only from contact and
drive-train physics; the gyro only from MuJoCo's gyro sensor plus its documented noise model.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field

import numpy as np

from controllers import make_controller, wheel_rates_from_twist
from controllers.plant import WheelPlant
from controllers.tuning import design_ccc_gains, design_pid_gains
from odometry import effectiveness_s, from_arrays
from rover_sim.config import WHEELS, RunConfig
from rover_sim.driver import Driver, DriverConfig, DriverState
from rover_sim.paths import make_path
from rover_sim.sensors import Encoders, FibreOpticGyro
from rover_sim.simulation import Simulation, build_spec, wheel_plant

SETTLE_S = 0.5  # the robot settles onto the sand before the log's first row
# Independent random streams of a run, by role; the numbers are part of the seed contract.
STREAMS = {"track": 0, "drive_train": 1, "encoders": 2, "gyro": 3}


def rng_for(seed: int, stream: str) -> np.random.Generator:
    """The generator of one stream of a run (``SeedSequence`` children, stable by name)."""
    return np.random.default_rng(np.random.SeedSequence([seed, STREAMS[stream]]))


def _check(sim: Simulation) -> None:
    """FloatingPointError once the physics has diverged (checked about once a simulated second
    and at the end: a diverged run is recorded as failed, whenever it failed)."""
    if sim.diverged():
        raise FloatingPointError(f"physics diverged at t = {sim.time:.2f} s "
                                 f"(MuJoCo: {', '.join(sim.warnings())})")


def design_gains(config: RunConfig, plant: WheelPlant):
    """The controller's gains for the run's bandwidth, designed on the model's drive train."""
    dt = 1.0 / config.control_rate_hz
    if config.controller == "ccc":
        return design_ccc_gains(plant, dt, bandwidth=config.controller_bandwidth_rad_s,
                                alpha=config.controller_integral_ratio,
                                coupling_ratio=config.coupling_ratio)
    return design_pid_gains(plant, dt, bandwidth=config.controller_bandwidth_rad_s,
                            alpha=config.controller_integral_ratio)


@dataclass
class RunResult:
    """What one run produced. Arrays have one row per log row (the first is the start).

    log: dict of (N,) arrays, columns ``t, lf, lb, rf, rb, gyro_z`` (counts int64).
    truth: dict of (N,) arrays, ``t, x, y, yaw, angle_*, slip_*`` in the start frame.
    series: extra (N,) arrays for visualisation: commanded (``cmd_rate_*``) and actual
      (``rate_*``) wheel rates in rad/s, the true yaw rate, and the chassis pose in the world
      frame (``chassis_px, py, pz`` m; ``chassis_qw, qx, qy, qz``).
    info: run.json's content.
    """

    config: RunConfig
    log: dict[str, np.ndarray]
    truth: dict[str, np.ndarray]
    series: dict[str, np.ndarray]
    info: dict
    model_xml: str = field(repr=False, default="")


def simulate(config: RunConfig, *, progress=None, keep_sim: bool = False) -> RunResult:
    """Run one experiment; ``progress(fraction)`` is called now and then if given."""
    track_seed = config.seed if config.track_seed is None else config.track_seed
    robot_seed = config.seed if config.robot_seed is None else config.robot_seed
    spec, heightfield = build_spec(
        config, rng_for(track_seed, "track"), rng_for(robot_seed, "drive_train")
    )
    sim = Simulation(spec, config)
    geom = sim.geometry
    r = geom.wheel_radius_m
    dt_control = 1.0 / config.control_rate_hz
    every = config.control_steps_per_sample
    encoders = Encoders(config.encoder, len(WHEELS), rng_for(config.seed, "encoders"))
    gyro = FibreOpticGyro(config.gyro, dt_control, rng_for(config.seed, "gyro"))
    plant = wheel_plant(sim.model)
    controller = make_controller(config.controller, dt_control,
                                 gains=design_gains(config, plant), plant=plant)
    path = make_path(config.path)
    speed = config.speed_mm_s / 1000.0
    driver = Driver(path, speed, DriverConfig())
    cpr = config.encoder.counts_per_rev
    b_fw = config.firmware_track_width_m

    # Settle with the motors holding position.
    zero = np.zeros(len(WHEELS))
    controller.reset()
    n_settle = int(round(SETTLE_S / dt_control))
    for _ in range(n_settle):
        sim.control_step(controller(zero, encoders.angle_list(sim.wheel_angles_view)))
    x0, y0, yaw0 = sim.pose()
    c0, s0 = math.cos(yaw0), math.sin(yaw0)
    clock0 = sim.sensor_time  # the time the sensors describe (one physics step back)

    nominal = path.length_m / speed
    # The driver gives up at its own timeout; the loop's bound only guards against a driver
    # that never ends (its settle timeout included).
    max_control = int(math.ceil((driver.timeout_s + 10.0) / dt_control))
    # The loop stores raw readings only: one copy of every sensor per control period (MuJoCo's
    # sensordata, its clock included). Everything derived is computed after the loop, vectorised.
    snapshots = np.zeros((max_control + 1, sim.snapshot_size))
    operator_every = config.control_steps_per_operator
    operator_cmd = np.zeros((max_control // operator_every + 1, len(WHEELS)))
    readings_now = sim.snapshot_view  # a live view of every sensor: read, never written
    snapshots[0] = readings_now
    wall0 = time.perf_counter()
    k = 0
    done = False
    cmd_rates = zero
    check_every = max(1, int(round(1.0 / dt_control)))  # periods: one simulated second
    control_step = sim.control_step
    angles_now = sim.wheel_angles_view  # a live view: read, never written
    encoder_angles = encoders.angle_list
    while not done and k < max_control:
        if k % operator_every == 0:
            x, y, yaw = sim.pose()
            dx, dy = x - x0, y - y0
            v, omega, done = driver.command(
                c0 * dx + s0 * dy, -s0 * dx + c0 * dy, yaw - yaw0, k * dt_control
            )
            cmd_rates = wheel_rates_from_twist(v, omega, r, b_fw)
            operator_cmd[k // operator_every] = cmd_rates
        u = controller(cmd_rates, encoder_angles(angles_now))
        control_step(u)
        k += 1
        snapshots[k] = readings_now
        if k % check_every == 0:
            _check(sim)
            if progress is not None:
                progress(min(k * dt_control / nominal, 0.99))
    loop_wall = time.perf_counter() - wall0
    _check(sim)
    status = {DriverState.DONE: "stopped", DriverState.LOST: "lost"}.get(driver.state, "timeout")

    # Log rows every `every` periods; a last, partial interval ends the log where the robot
    # stopped. The gyro integrates the body rate held over each period (bit-identical to
    # stepping it in the loop); the log holds its quantized angle at each row.
    periods = np.arange(0, k + 1, every)
    if periods[-1] != k:
        periods = np.append(periods, k)
    readouts = sim.decode(snapshots[: k + 1])
    gyro_angles = np.concatenate(([gyro.angle()], gyro.simulate(readouts["gyro_z"][1:])))
    gyro_angle = gyro_angles[periods]
    readouts = {name: values[periods] for name, values in readouts.items()}
    row = len(periods)
    cmd = np.zeros((row, len(WHEELS)))
    cmd[1:] = operator_cmd[(periods[1:] - 1) // operator_every]
    angles = readouts["angles"]
    counts = encoders.counts(angles)
    pos = readouts["pos"]
    # Row 0 is the start (the snapshot the start frame was read from): its yaw is exactly 0.
    yaw = np.unwrap(readouts["yaw"] - readouts["yaw"][0])
    dx, dy = pos[:, 0] - x0, pos[:, 1] - y0
    tr = np.column_stack([readouts["clock"] - clock0, c0 * dx + s0 * dy, -s0 * dx + c0 * dy,
                          yaw, angles])
    slip = readouts["slip"]
    rates = readouts["rates"]
    true_rate = readouts["gyro_z"]
    world = np.column_stack([pos, readouts["quat"]])

    t = tr[:row, 0]
    gyro_z = np.zeros(row)
    gyro_z[1:] = np.diff(gyro_angle[:row]) / np.diff(t)
    log = {"t": t}
    for j, w in enumerate(WHEELS):
        log[w] = counts[:row, j]
    log["gyro_z"] = gyro_z
    truth = {"t": t, "x": tr[:row, 1], "y": tr[:row, 2], "yaw": tr[:row, 3]}
    for j, w in enumerate(WHEELS):
        truth[f"angle_{w}"] = tr[:row, 4 + j]
    for j, w in enumerate(WHEELS):
        truth[f"slip_{w}"] = slip[:row, j]
    series = {"true_yaw_rate": true_rate[:row]}
    for j, name in enumerate(("px", "py", "pz", "qw", "qx", "qy", "qz")):
        series[f"chassis_{name}"] = world[:row, j]
    for j, w in enumerate(WHEELS):
        series[f"cmd_rate_{w}"] = cmd[:row, j]
        series[f"rate_{w}"] = rates[:row, j]

    # The timed part ends here: the loop plus deriving its log, truth and series (the logging).
    wall = time.perf_counter() - wall0
    end = path.end_point
    final = {"x": float(truth["x"][-1]), "y": float(truth["y"][-1]),
             "yaw": float(truth["yaw"][-1])}
    info = {
        "config": config.to_dict(),
        "status": status,
        "counts_per_rev": cpr,
        "wheel_radius_m": r,
        "metres_per_count": 2.0 * math.pi * r / cpr,
        "track_width_m": geom.track_width_m,
        "wheelbase_m": geom.wheelbase_m,
        "timestep_s": config.timestep_s,
        "control_rate_hz": config.control_rate_hz,
        "sample_rate_hz": config.sample_rate_hz,
        "physics_steps": int(k * sim.nstep),
        "sim_time_s": float(t[-1]),
        "wall_time_s": wall,
        "loop_wall_time_s": loop_wall,
        "final_pose": final,
        "end_point_distance_m": math.hypot(final["x"] - end[0], final["y"] - end[1]),
        "path_length_m": path.length_m,
        "start_pose_world": {"x": x0, "y": y0, "yaw": yaw0},
        "settle_s": SETTLE_S,
        "driver": dataclasses.asdict(driver.config),
        "gearbox_friction_nm": {
            w: float(sim.model.dof_frictionloss[sim.model.jnt_dofadr[j]])
            for j, w in enumerate(WHEELS)
            for j in [int(sim.model.joint(w).id)]
        },
        "encoder_phases": [float(p) for p in encoders.phases],
        "mujoco_warnings": sim.warnings(),
    }
    encoder_log = from_arrays(t, gyro_z, counts[:row, :2], counts[:row, 2:],
                              left_names=WHEELS[:2], right_names=WHEELS[2:])
    s_left, s_right = effectiveness_s(encoder_log)
    info["effectiveness_s"] = {"left": s_left, "right": s_right}
    result = RunResult(config, log, truth, series, info, sim.to_xml())
    if progress is not None:
        progress(1.0)
    if keep_sim:
        result.sim = sim  # type: ignore[attr-defined]
        result.heightfield = heightfield  # type: ignore[attr-defined]
    return result
