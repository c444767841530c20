"""Apply one of Ojeda & Borenstein's odometry rules to an encoder/gyro log; print the end pose.

Log (CSV, header row): t (s, strictly increasing); gyro_z (rad/s, counter-clockwise positive,
the mean rate over the interval ending at that row; the first row's is unused); one column per
encoder named l... (left side) or r... (right side), e.g. lf,lb,rf,rb or lf,lm,lb,rf,rm,rb,
holding cumulative integer counts. The first row is the starting state; per-interval counts are
differences of consecutive rows. For steered driving (wheels of a side commanded at different
rates), optionally one share_<encoder> column per encoder (all or none), e.g. share_lf: the
wheel's commanded rate over its side's mean commanded rate during the interval ending at that
row (1 for every wheel of a skid-steer; positive, finite; the first row's is unused); the rules
and the one-pulse test then use each wheel's counts divided by its share. No other column is
allowed.

Rules, per sampling interval and per side (D = counts x --metres-per-count):
  baseline      mean of the side's encoders (Eq. 2)
  fewest        Fewest Pulses: the smallest-magnitude reading, plus --correction c (counts)
                in the direction of motion when the side's encoders disagree (Section 2.1)
  er1           Expert Rule #1: the mean if max - min <= 1 count, else fewest (Section 2.3)
  er2           Expert Rule #2: as er1, but if exactly one side passed that test the other
                side comes from the gyro, D_L = D_R - w T B or D_R = D_L + w T B (Eq. 3-4)
  gyro-heading  conventional gyro use, for comparison: er1 displacements, heading w T
Dead reckoning from (0, 0, 0), x forward, y left: D = (D_L + D_R)/2, dtheta = (D_R - D_L)/B,
x += D cos(theta + dtheta/2), y += D sin(theta + dtheta/2), theta += dtheta.

Output: one JSON object {"x": m, "y": m, "theta": rad (accumulated, not wrapped)}; with
--calibrate-track-width also "track_width_m", the effective track B fitted against the log's
own gyro (least squares in 1/B) and then used; fewest, er2 and gyro-heading use the track fitted
with er1's displacements, as the experiments do. A fit outside 0.5-4x the geometric track given
by --track-width (or, without it, outside 0.01-100 m) is refused: the encoders and the gyro then
disagree (units, sign, --metres-per-count). A log no robot writes is refused, naming its row: an
interval over 100 sampling periods, a wheel faster than 5 m/s at --metres-per-count, a yaw rate
beyond the gyro's 375 deg/s. --trajectory writes CSV t,x,y,theta after every
interval (first row the start), atomically. A read that takes more than a second reports its
progress on stderr. Bad input: one line on stderr, exit status 2; a log cut short (its last row
without a line end) is bad input.

A ROS 2 bag (an MCAP file, or a rosbag2 directory with MCAP or sqlite3 storage; needs
`pip install 'rover-sim[ros]'`) is read with --joint-states TOPIC (sensor_msgs/JointState), one
--wheel NAME=JOINT per wheel (NAME the log's encoder name, lf, lb, rf, rb, or lf, lm, lb, ...
front to back), --imu TOPIC (sensor_msgs/Imu, angular_velocity.z) and --counts-per-rev N: the
counts are floor(position * N / 2 pi) of each joint's position (rad), as the simulator's encoders
count. Both are resampled to --sample-rate HZ by their header stamps over the time both cover:
positions interpolated linearly, gyro_z the mean over each interval of the rate each Imu message
reports for the time since the one before. A missing topic or joint, a gyro that starts late
or stops early, or messages that pause: one line naming it.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from collections.abc import Callable
from typing import TextIO

import numpy as np

from checks import number
from odometry.calibration import PLAUSIBLE_TRACK_RATIO, ImplausibleTrackWidth, fit_track_width
from odometry.dead_reckoning import dead_reckon
from odometry.log import LogError, check_plausible, read_log
from odometry.rules import DEFAULT_CORRECTION, Rule, apply_rule, rule_named
from rover_sim.atomic import atomic_file, check_file_replaceable, check_writable, starts_with
from rover_sim.errors import OutputNotOursError

__all__ = ["ReadProgress", "TRACK_WIDTH_RANGE_M", "add_arguments", "main", "write_trajectory"]

#: The first line of what --trajectory writes: the only file --force may replace there.
TRAJECTORY_HEADER = b"t,x,y,theta\n"
#: What --track-width accepts, m.
TRACK_WIDTH_RANGE_M = (0.01, 100.0)
#: The largest --metres-per-count, m: a count is a fraction of a turn, not metres of it.
MAX_METRES_PER_COUNT = 1.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the ``odometry`` subcommand's arguments (values are checked in :func:`main`)."""
    parser.add_argument("log", metavar="LOG", help="encoder/gyro log (LOG.csv, see above), or "
                        "a ROS 2 bag (FILE.mcap, or a rosbag2 directory) with --joint-states")
    parser.add_argument(
        "--rule",
        metavar="{" + ",".join(Rule) + "}",
        required=True,
        help="odometry rule",
    )
    parser.add_argument(
        "--metres-per-count",
        metavar="M",
        required=True,
        help=f"wheel travel per encoder count, m (> 0, at most {MAX_METRES_PER_COUNT:g})",
    )
    parser.add_argument(
        "--track-width",
        metavar="B",
        default=None,
        help=f"(effective) track width B, m ({TRACK_WIDTH_RANGE_M[0]:g}-"
        f"{TRACK_WIDTH_RANGE_M[1]:g}); with --calibrate-track-width the geometric "
        f"track the fit is checked against ({PLAUSIBLE_TRACK_RATIO[0]:g}-"
        f"{PLAUSIBLE_TRACK_RATIO[1]:g}x)",
    )
    parser.add_argument(
        "--calibrate-track-width",
        action="store_true",
        help="fit the effective track width from this log against its gyro, then use it",
    )
    parser.add_argument(
        "--correction",
        metavar="C",
        default=str(DEFAULT_CORRECTION),
        help=f"Fewest Pulses correction c, counts, in [0, 1] (default {DEFAULT_CORRECTION})",
    )
    parser.add_argument(
        "--trajectory",
        metavar="OUT.csv",
        default=None,
        help="also write the pose after every interval (CSV t,x,y,theta); an existing file "
        "is replaced only with --force, and only if it is such a trajectory",
    )
    parser.add_argument("--force", action="store_true",
                        help="let --trajectory replace an earlier trajectory")
    bag = parser.add_argument_group("ROS 2 bags (LOG a bag; see above)")
    bag.add_argument("--joint-states", metavar="TOPIC", default=None,
                     help="the sensor_msgs/JointState topic of the wheels' angles")
    bag.add_argument("--wheel", metavar="NAME=JOINT", action="append", default=None,
                     help="one per wheel: the log's encoder name (lf, lb, rf, rb; lf, lm, lb, "
                     "... for more a side, front to back) and its joint")
    bag.add_argument("--imu", metavar="TOPIC", default=None,
                     help="the sensor_msgs/Imu topic (angular_velocity.z)")
    bag.add_argument("--counts-per-rev", metavar="N", default=None,
                     help="the wheels' encoder counts per revolution (> 0)")
    bag.add_argument("--sample-rate", metavar="HZ", default=None,
                     help="the rules' sampling rate: joint states and gyro resampled to it")


BAG_OPTIONS = ("joint_states", "wheel", "imu", "counts_per_rev", "sample_rate")


def _is_bag(path: str) -> bool:
    """A path that names a ROS 2 bag rather than a CSV log: a directory, FILE.mcap or FILE.db3."""
    return os.path.isdir(path) or path.endswith((".mcap", ".db3"))


def _read_input(args: argparse.Namespace):
    """The log: LOG.csv by the log contract, or a bag read with the bag options
    (``odometry.ros_bag``)."""
    given = [f"--{k.replace('_', '-')}" for k in BAG_OPTIONS if getattr(args, k) is not None]
    if args.joint_states is None:
        if given:
            raise ValueError(f"{given[0]}: only with a ROS 2 bag, whose --joint-states names "
                             "the wheels' topic")
        if os.path.isdir(args.log) and os.path.isfile(os.path.join(args.log, "log.csv")):
            raise ValueError(f"{args.log} is a run directory: give its log, "
                             f"{os.path.join(args.log, 'log.csv')}")
        if os.path.isdir(args.log) and not os.path.isfile(os.path.join(args.log,
                                                                       "metadata.yaml")):
            raise ValueError(f"{args.log} is a directory, neither a log (LOG.csv) nor a ROS 2 "
                             "bag (no metadata.yaml)")
        if _is_bag(args.log):
            raise ValueError(f"{args.log} is a ROS 2 bag: give --joint-states TOPIC, --wheel "
                             "NAME=JOINT per wheel, --imu TOPIC, --counts-per-rev N and "
                             "--sample-rate HZ")
        return read_log(args.log, progress=ReadProgress(args.log))
    from odometry.ros_bag import BagError, BagSpec, read_bag, wheel_joints

    missing = [f"--{k.replace('_', '-')}" for k in BAG_OPTIONS if getattr(args, k) is None]
    if missing:
        raise ValueError(f"a ROS 2 bag needs {' and '.join(missing)}")
    try:
        wheels = wheel_joints(args.wheel)
    except BagError as exc:  # the library's "wheel 'lf': ..." is the option's value
        raise ValueError(f"--{exc}") from None
    spec = BagSpec(joint_states=args.joint_states, wheels=wheels, imu=args.imu,
                   counts_per_rev=_number("--counts-per-rev", args.counts_per_rev, low=0.0,
                                          low_open=True, unit="counts"),
                   sample_rate_hz=_number("--sample-rate", args.sample_rate, low=0.0,
                                          low_open=True, unit="Hz"))
    try:
        return read_bag(args.log, spec)
    except BagError as exc:  # the rate asked for, beyond what the bag's span may be sampled to
        if str(exc).startswith("a sample rate of "):
            raise ValueError(f"--sample-rate {args.sample_rate}: {exc}") from None
        raise


def _check_trajectory(path: str, log_path: str, force: bool) -> None:
    """Refuse, before any work, a --trajectory that would lose data or cannot be written."""
    if not path.strip():
        raise ValueError("--trajectory must name a file")
    if os.path.isdir(path):
        raise ValueError(f"--trajectory {path} is a directory")
    if os.path.exists(path):
        if os.path.exists(log_path) and os.path.samefile(path, log_path):
            raise ValueError(f"--trajectory {path} is the input log")
    check_file_replaceable(path, force=force)  # never a device, a FIFO, a socket, a link
    if os.path.exists(path) and not starts_with(path, (TRAJECTORY_HEADER,)):
        raise OutputNotOursError(path, "exists and is not a trajectory (CSV t,x,y,theta)")
    check_writable(path)


def _number(option: str, value: object, **bounds) -> float:
    """An option's text as a number within ``bounds`` (``checks.number``'s), or ValueError."""
    if value is None:
        raise ValueError(f"{option} is required")
    try:
        parsed = float(value)  # type: ignore[arg-type]
    except ValueError:
        raise ValueError(f"{option}: {value!r} is not a number") from None
    number(parsed, option, **bounds)
    return parsed


def write_trajectory(path: str | os.PathLike[str], t: np.ndarray, pose: np.ndarray) -> None:
    """Write CSV ``t,x,y,theta`` ((N,) s and (N, 3) m, m, rad) atomically (``rover_sim.atomic``):
    a failure never leaves a partial file."""
    with atomic_file(path) as tmp, open(tmp, "w", newline="") as f:
        np.savetxt(f, np.column_stack([t, pose]), fmt="%.15g", delimiter=",",
                   header="t,x,y,theta", comments="")


class ReadProgress:
    """A long read's progress on ``stream``: nothing for a file under ``min_bytes`` (whatever
    the machine's load makes of its read time, a small log's only output is its result or its
    one error line), nothing during the first ``after_s`` seconds, then
    the percentage read, redrawn in place on a terminal (at most every half second) or as a new
    line at every tenth when piped, and the time taken at the end of a read that took longer.
    Called as ``progress(bytes_read, file_bytes)`` (``odometry.log.Progress``: the end is
    ``bytes_read == file_bytes``)."""

    def __init__(self, label: str, stream: TextIO | None = None, *,
                 clock: Callable[[], float] = time.monotonic, after_s: float = 1.0,
                 min_bytes: int = 10_000_000) -> None:
        self.label, self.clock, self.after_s, self.min_bytes = label, clock, after_s, min_bytes
        self.stream = stream if stream is not None else sys.stderr
        self.t0 = clock()
        self.tty = self.stream.isatty()
        self.shown = -1  # tenths reported (piped), or -1 before the first report
        self.last = -math.inf

    def __call__(self, done: int, total: int) -> None:
        now = self.clock()
        if total < self.min_bytes or (now - self.t0 < self.after_s and self.shown < 0):
            return
        tenth = 10 * done // max(total, 1)
        text = f"reading {self.label}: {100 * done // max(total, 1):3d}% of {total / 1e6:.0f} MB"
        if done >= total:
            if self.shown >= 0 or now - self.t0 >= self.after_s:
                end = f"{text} in {now - self.t0:.1f} s"
                print(f"\r{end}" if self.tty else end, file=self.stream, flush=True)
            return
        if self.tty and now - self.last >= 0.5:
            print(f"\r{text}", end="", file=self.stream, flush=True)
        elif not self.tty and tenth > self.shown:
            print(text, file=self.stream, flush=True)
        else:
            return
        self.shown, self.last = max(tenth, 0), now


def _fitted_track_width(log, rule: Rule, metres_per_count: float, correction: float,
                        geometric: float | None) -> float:
    """The effective track fitted against the log's gyro by the calibration policy
    (``odometry.calibration.fit_track_width``), refused outside a physical range."""
    try:
        width = fit_track_width(log, metres_per_count, rule, geometric_m=geometric,
                                correction=correction)
    except ImplausibleTrackWidth as exc:
        low, high = PLAUSIBLE_TRACK_RATIO
        raise ValueError(f"--calibrate-track-width: the fitted track width {exc.width_m:.4g} m "
                         f"is outside {low:g}-{high:g}x the given --track-width {geometric:g} m, "
                         f"i.e. {low * geometric:.3g}-{high * geometric:.3g} m: the log's "
                         "encoders and gyro disagree (check --metres-per-count, the gyro's units "
                         "and sign)") from None
    low, high = TRACK_WIDTH_RANGE_M
    if geometric is None and not low <= width <= high:
        raise ValueError(f"--calibrate-track-width: the fitted track width {width:.4g} m is "
                         f"outside {low:.3g}-{high:.3g} m: the log's encoders and gyro disagree "
                         "(check --metres-per-count, the gyro's units and sign)")
    return width


def main(args: argparse.Namespace) -> int:
    """Run the subcommand: print the final pose as JSON; raise ValueError on bad input."""
    if args.rule is None:
        raise ValueError("--rule is required (choose from " + ", ".join(Rule) + ")")
    if not args.log.strip():  # `rover-sim odometry "$LOG"` with LOG unset
        raise ValueError("LOG is an empty name: give the log's path")
    rule = rule_named(args.rule)
    metres_per_count = _number("--metres-per-count", args.metres_per_count, low=0.0,
                               low_open=True, unit="m")
    if metres_per_count > MAX_METRES_PER_COUNT:
        raise ValueError(f"--metres-per-count is a wheel's travel per count in m (the Pioneer "
                         f"AT: 7e-5); got {args.metres_per_count!r}")
    correction = _number("--correction", args.correction, low=0.0, high=1.0, unit="counts")
    track_width = None
    if args.track_width is not None or not args.calibrate_track_width:
        low, high = TRACK_WIDTH_RANGE_M
        track_width = _number("--track-width", args.track_width, low=low, high=high, unit="m")
    if args.trajectory is not None:
        _check_trajectory(args.trajectory, args.log, args.force)
    log = _read_input(args)
    try:
        check_plausible(log, metres_per_count)
    except LogError as exc:
        raise exc.located(args.log) from None
    result: dict[str, float] = {}
    if args.calibrate_track_width:
        track_width = _fitted_track_width(log, rule, metres_per_count, correction, track_width)
    with np.errstate(all="ignore"):  # a non-finite pose is reported below, in one line
        pose = dead_reckon(
            apply_rule(rule, log, metres_per_count, track_width, correction=correction))
    if not np.isfinite(pose).all():
        raise ValueError("the dead-reckoned pose is not finite: check --metres-per-count and "
                         "--track-width (m) against the log's counts")
    x, y, theta = (float(v) for v in pose[-1])
    result.update(x=x, y=y, theta=theta)
    if args.calibrate_track_width:
        result["track_width_m"] = track_width
    if args.trajectory is not None:
        write_trajectory(args.trajectory, log.t, pose)
    print(json.dumps(result))
    return 0
