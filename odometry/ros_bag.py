"""A real robot's ROS 2 bag as an encoder/gyro log (``rover-sim odometry BAG``).

The one module that imports the bag library, ``rosbags`` (the ``[ros]`` extra; imported only
when a bag is read). A bag is an MCAP file or a rosbag2 directory (MCAP or sqlite3 storage).

What is read:

- ``sensor_msgs/JointState`` on one topic: the ``position`` (rad) of each wheel's joint; a
  message may carry any subset of the joints.
- ``sensor_msgs/Imu`` on one topic: ``angular_velocity.z`` (rad/s, counter-clockwise positive).

Times are the messages' header stamps (integer ns). The log spans the time both topics cover,
from ``t0`` = the later of their first stamps, sampled every ``1 / sample_rate_hz`` s
(``t = k / sample_rate_hz`` s from ``t0``), and ends with a shorter last interval at the
end of that span where it ends between two sampling times (as a simulated run's log ends where
the run stopped):

- each joint's position is interpolated linearly between its messages at the sampling times and
  turned into counts as the simulator's encoders do (``rover_sim.sensors.Encoders``, phase 0):
  ``floor(angle * N / (2 pi))``, N counts per revolution;
- each Imu message's rate is taken as the rate over the time since the previous message (the
  first message only opens the gyro's record), and a row's ``gyro_z`` is the mean of that
  piecewise-constant rate over the interval ending at the row, as the log contract says
  (``odometry.log``). A message at every sampling time gives back its rate exactly.

A topic that is missing, a joint that is missing, a gyro that starts more than a sampling
period after the joint states or stops more than one before they end, or messages that pause
for more than ``STOP_GAP`` of their median intervals and more than a sampling period: one
:class:`BagError` naming it.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from odometry.log import EncoderLog, LogError, from_columns

__all__ = ["BagError", "BagSpec", "JOINT_STATE", "IMU", "STOP_GAP", "mean_rates",
           "read_bag", "resample", "wheel_joints"]

JOINT_STATE = "sensor_msgs/msg/JointState"
IMU = "sensor_msgs/msg/Imu"
#: A topic whose messages pause for more than this many median intervals (and more than a
#: sampling period) has stopped.
STOP_GAP = 10.0
#: The most samples a bag is resampled to: 10^7 (28 h at 100 Hz), some hundreds of MB of
#: columns; a rate beyond it (a period given for a rate, mHz for Hz) is refused, not allocated.
MAX_SAMPLES = 10_000_000
#: 2 pi as the simulator's encoders write it (``rover_sim.sensors``).
_TWO_PI = 2.0 * math.pi
_ENCODER_NAME = re.compile(r"[lr][a-z0-9]*")


class BagError(ValueError):
    """A bag, or bag options, that cannot give a log; the message names what is wrong."""


@dataclass(frozen=True)
class BagSpec:
    """What to read from a bag.

    Attributes:
        joint_states: the ``sensor_msgs/JointState`` topic.
        wheels: encoder name (the log contract's: lf, lb, rf, rb; lf, lm, lb, ... for more a
            side, front to back) -> the wheel's joint name, in order.
        imu: the ``sensor_msgs/Imu`` topic.
        counts_per_rev: N, the encoder's counts per wheel revolution (> 0).
        sample_rate_hz: the rules' sampling rate, Hz (> 0).
    """

    joint_states: str
    wheels: Mapping[str, str]
    imu: str
    counts_per_rev: float
    sample_rate_hz: float

    def __post_init__(self) -> None:
        for side in "lr":
            if not any(name[0] == side for name in self.wheels):
                raise BagError(f"no {'left' if side == 'l' else 'right'}-side wheel: name the "
                               f"joint of {side}f (and of every wheel of that side)")
        for key in ("counts_per_rev", "sample_rate_hz"):
            value = getattr(self, key)
            if not (math.isfinite(value) and value > 0):
                raise BagError(f"{key} must be a positive number, got {value!r}")


def wheel_joints(specs: Sequence[str]) -> dict[str, str]:
    """``--wheel NAME=JOINT`` values as {NAME: JOINT}, in the given order; NAME is an encoder's
    name of the log contract (l... or r..., lower-case letters and digits), each NAME and JOINT
    once (BagError otherwise)."""
    out: dict[str, str] = {}
    for spec in specs:
        name, sep, joint = spec.partition("=")
        name, joint = name.strip(), joint.strip()
        if not sep or not joint:
            raise BagError(f"wheel {spec!r}: expected NAME=JOINT, e.g. lf=front_left_wheel")
        if not _ENCODER_NAME.fullmatch(name):
            raise BagError(f"wheel {spec!r}: NAME is an encoder's name, l... (left) or r... "
                           "(right) front to back, e.g. lf, lb, rf, rb")
        if name in out:
            raise BagError(f"wheel {name} is given twice")
        if joint in out.values():
            raise BagError(f"wheel {spec!r}: joint {joint!r} is already another wheel's")
        out[name] = joint
    return out


def _stamp_ns(msg) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _series(stamps: list[int], values: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """(stamps int64 ns, values float64) sorted by stamp, a repeated stamp kept once."""
    t = np.asarray(stamps, dtype=np.int64)
    order = np.argsort(t, kind="stable")
    t, v = t[order], np.asarray(values, dtype=np.float64)[order]
    keep = np.concatenate([[True], np.diff(t) > 0]) if t.size else np.zeros(0, bool)
    return t[keep], v[keep]


def _reader(path: Path):
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise BagError("reading a ROS 2 bag needs rosbags: pip install 'rover-sim[ros]' (or "
                       "pip install rosbags)") from None
    if not path.exists():
        raise BagError(f"{path}: no such file or directory")
    if path.suffix == ".bag":
        raise BagError(f"{path}: a ROS 1 bag; convert it (rosbags-convert) to a ROS 2 bag")
    return AnyReader([path], default_typestore=get_typestore(Stores.ROS2_HUMBLE))


def _read_messages(path: Path, spec: BagSpec) -> tuple[dict, tuple[np.ndarray, np.ndarray]]:
    """Each wheel joint's (stamps, positions) and the Imu's (stamps, rates) from the bag."""
    joints = {joint: ([], []) for joint in spec.wheels.values()}
    imu: tuple[list[int], list[float]] = ([], [])
    seen: set[str] = set()
    try:
        with _reader(path) as reader:
            types = {c.topic: c.msgtype for c in reader.connections}
            for topic, msgtype in ((spec.joint_states, JOINT_STATE), (spec.imu, IMU)):
                if topic not in types:
                    listed = ", ".join(f"{k} ({v})" for k, v in sorted(types.items()))
                    raise BagError(f"{path} has no topic {topic} (its topics: "
                                   f"{listed or 'none'})")
                if types[topic] != msgtype:
                    raise BagError(f"{path}: topic {topic} is {types[topic]}, not {msgtype}")
            wanted = [c for c in reader.connections if c.topic in (spec.joint_states, spec.imu)]
            for conn, _, raw in reader.messages(connections=wanted):
                msg = reader.deserialize(raw, conn.msgtype)
                if conn.topic == spec.imu:
                    imu[0].append(_stamp_ns(msg))
                    imu[1].append(float(msg.angular_velocity.z))
                    continue
                seen.update(msg.name)
                for name, position in zip(msg.name, msg.position, strict=False):
                    if name in joints:
                        joints[name][0].append(_stamp_ns(msg))
                        joints[name][1].append(float(position))
    except BagError:
        raise
    except Exception as exc:  # rosbags' own errors: not a bag, a damaged one
        text = " ".join(str(exc).split()) or type(exc).__name__
        raise BagError(f"{path} cannot be read as a ROS 2 bag ({text})") from None
    for name, (stamps, _) in joints.items():
        if not stamps:
            known = ", ".join(sorted(seen)) or "none"
            raise BagError(f"{path}: topic {spec.joint_states} has no position of joint "
                           f"{name!r} (its joints: {known})")
    if len(imu[0]) < 2:
        raise BagError(f"{path}: topic {spec.imu} has {len(imu[0])} message(s); a gyro needs "
                       "two or more")
    return ({j: _series(*v) for j, v in joints.items()}, _series(*imu))


def _stamp(ns: int | np.integer) -> str:
    """A header stamp as seconds with every nanosecond digit."""
    ns = int(ns)
    return f"stamp {ns // 10**9}.{ns % 10**9:09d} s"


def _check_gaps(what: str, stamps: np.ndarray, period_ns: float) -> None:
    """BagError if ``what``'s messages pause for more than ``STOP_GAP`` median intervals and
    more than a sampling period."""
    gaps = np.diff(stamps)
    if gaps.size:
        typical = float(np.median(gaps))
        long = np.flatnonzero(gaps > max(STOP_GAP * typical, period_ns))
        if long.size:
            i = int(long[0])
            raise BagError(f"{what} stops at {_stamp(stamps[i])} for "
                           f"{gaps[i] * 1e-9:.6g} s (its messages come every "
                           f"{typical * 1e-9:.6g} s)")


def _check_gyro_spans_joints(spec: BagSpec, gyro: np.ndarray, first: int, last: int,
                             period_ns: float) -> None:
    """BagError if the gyro starts more than a sampling period after the joint states start
    (``first``, ns) or stops more than one before they end (``last``)."""
    if int(gyro[0]) - first > period_ns:
        raise BagError(f"the gyro on {spec.imu} starts at {_stamp(gyro[0])}, "
                       f"{(int(gyro[0]) - first) * 1e-9:.6g} s after the joint states on "
                       f"{spec.joint_states}")
    if last - int(gyro[-1]) > period_ns:
        raise BagError(f"the gyro on {spec.imu} stops at {_stamp(gyro[-1])}, "
                       f"{(last - int(gyro[-1])) * 1e-9:.6g} s before the joint states on "
                       f"{spec.joint_states} end (at {_stamp(last)})")


def mean_rates(stamps: np.ndarray, rates: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Mean of a piecewise-constant rate over each interval (times[k-1], times[k]].

    Args:
        stamps: (J,) int64 ns, increasing; ``rates[j]`` holds on (stamps[j-1], stamps[j]].
        rates: (J,) rad/s.
        times: (K,) int64 ns, increasing, within [stamps[0], stamps[-1]].
    Returns:
        (K,) rad/s; the first is 0 (the log's first row is the start). An interval within one
        message's span gets that message's rate exactly.
    """
    s = (stamps - stamps[0]).astype(np.float64) * 1e-9
    x = (times - stamps[0]).astype(np.float64) * 1e-9
    angle = np.concatenate([[0.0], np.cumsum(rates[1:] * np.diff(s))])  # at each stamp, rad
    j = np.clip(np.searchsorted(s, x, side="left"), 1, len(s) - 1)  # segment holding x-
    at = angle[j - 1] + rates[j] * (x - s[j - 1])
    out = np.zeros(len(times))
    one = j[1:] == np.clip(np.searchsorted(s, x[:-1], side="right"), 1, len(s) - 1)
    out[1:] = np.where(one, rates[j[1:]], np.diff(at) / np.diff(x))
    return out


def resample(joints: Mapping[str, tuple[np.ndarray, np.ndarray]],
             imu: tuple[np.ndarray, np.ndarray], spec: BagSpec) -> dict[str, np.ndarray]:
    """The log's columns (``t``, the encoders in ``spec.wheels``' order, ``gyro_z``) from each
    joint's and the gyro's (stamps ns, values) (module doc)."""
    period_ns = 1e9 / spec.sample_rate_hz
    series = {f"joint {j!r} on {spec.joint_states}": s[0] for j, s in joints.items()}
    first = max(int(s[0]) for s in series.values())
    last = min(int(s[-1]) for s in series.values())
    series[f"the gyro on {spec.imu}"] = imu[0]
    for what, stamps in series.items():
        _check_gaps(what, stamps, period_ns)
    _check_gyro_spans_joints(spec, imu[0], first, last, period_ns)
    start, end = max(first, int(imu[0][0])), min(last, int(imu[0][-1]))
    n = int(math.floor((end - start) / period_ns)) + 1 if end >= start else 0
    if n < 2:
        raise BagError(f"the joint states on {spec.joint_states} and the gyro on {spec.imu} "
                       f"overlap for less than one sampling period ({period_ns * 1e-9:g} s)")
    if n > MAX_SAMPLES:
        raise BagError(f"a sample rate of {spec.sample_rate_hz:g} Hz over the "
                       f"{(end - start) * 1e-9:.6g} s the joint states and the gyro both cover "
                       f"is {n:.3g} samples, more than {MAX_SAMPLES:.0e}")
    k = np.arange(n)
    times = start + np.round(k * period_ns).astype(np.int64)
    t = k / spec.sample_rate_hz
    if end > times[-1]:  # the span's end, between two sampling times: a shorter last interval
        times, t = np.append(times, end), np.append(t, (end - start) / 1e9)
    columns: dict[str, np.ndarray] = {"t": t}
    for name, joint in spec.wheels.items():
        stamps, position = joints[joint]
        bad = ~np.isfinite(position)
        if bad.any():
            raise BagError(f"joint {joint!r} on {spec.joint_states} has position "
                           f"{float(position[bad][0])!r} at {_stamp(stamps[bad][0])}")
        angle = np.interp((times - start).astype(np.float64),
                          (stamps - start).astype(np.float64), position)
        columns[name] = np.floor(angle * float(spec.counts_per_rev) / _TWO_PI).astype(np.int64)
    columns["gyro_z"] = mean_rates(imu[0], imu[1], times)
    return columns


def read_bag(path: str | Path, spec: BagSpec) -> EncoderLog:
    """A bag's wheel joints and gyro as a validated log (module doc; BagError or LogError
    naming what is wrong)."""
    path = Path(path)
    joints, imu = _read_messages(path, spec)
    columns = resample(joints, imu, spec)
    try:
        return from_columns(columns)
    except LogError as exc:
        raise exc.located(str(path)) from None


# --------------------------------------------------------------------------------------------------
# A run out as a bag
# --------------------------------------------------------------------------------------------------

#: The magic bytes every MCAP file starts with.
MCAP_MAGIC = b"\x89MCAP0\r\n"
#: The frames of the written bag (REP 105): the start frame and the robot.
ODOM_FRAME, BASE_FRAME = "odom", "base_link"


def _pose_msgs(types, pose: Sequence[float]):
    """(geometry_msgs Pose, Transform) of a planar pose x, y, yaw (m, m, rad)."""
    x, y, yaw = (float(v) for v in pose)
    q = types["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2),
                                              w=math.cos(yaw / 2))
    point = types["geometry_msgs/msg/Point"](x=x, y=y, z=0.0)
    vector = types["geometry_msgs/msg/Vector3"](x=x, y=y, z=0.0)
    return types["geometry_msgs/msg/Pose"](position=point, orientation=q), \
        types["geometry_msgs/msg/Transform"](translation=vector, rotation=q)


def _row_messages(types, t_ns: int, row: dict) -> list[tuple[str, object]]:
    """One log row's messages: (topic, message)."""
    T = types
    stamp = T["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9)

    def header(frame: str):
        return T["std_msgs/msg/Header"](stamp=stamp, frame_id=frame)

    zero = T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
    unknown = np.zeros(9)
    unknown[0] = -1.0  # REP 145: an element -1 means "not provided"
    out = [("/joint_states", T["sensor_msgs/msg/JointState"](
               header=header(BASE_FRAME), name=list(row["names"]), position=row["angles"],
               velocity=np.zeros(0), effort=np.zeros(0))),
           ("/imu", T["sensor_msgs/msg/Imu"](
               header=header(BASE_FRAME),
               orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
               orientation_covariance=unknown,
               angular_velocity=T["geometry_msgs/msg/Vector3"](x=0.0, y=0.0,
                                                               z=float(row["gyro_z"])),
               angular_velocity_covariance=np.zeros(9), linear_acceleration=zero,
               linear_acceleration_covariance=unknown))]
    twist = T["geometry_msgs/msg/TwistWithCovariance"](
        twist=T["geometry_msgs/msg/Twist"](linear=zero, angular=zero), covariance=np.zeros(36))
    for name, pose in row["poses"].items():
        p, transform = _pose_msgs(T, pose)
        out.append((f"/odometry/{name}", T["nav_msgs/msg/Odometry"](
            header=header(ODOM_FRAME), child_frame_id=BASE_FRAME if name == "truth"
            else f"{BASE_FRAME}_{name}",
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=p, covariance=np.zeros(36)),
            twist=twist)))
        if name == "truth":
            out.append(("/tf", T["tf2_msgs/msg/TFMessage"](transforms=[
                T["geometry_msgs/msg/TransformStamped"](header=header(ODOM_FRAME),
                                                        child_frame_id=BASE_FRAME,
                                                        transform=transform)])))
    return out


def write_mcap(path: str | Path, *, t: np.ndarray, wheels: Mapping[str, np.ndarray],
               counts_per_rev: float, gyro_z: np.ndarray, poses: Mapping[str, np.ndarray],
               metadata: Mapping[str, str]) -> None:
    """Write one MCAP file at ``path`` (replacing a file there; rosbags' writer, ROS 2 Humble
    message types: what robot_localization and Foxglove read).

    Args:
        t: (N,) s from the start; every message's header stamp and log time.
        wheels: encoder name -> (N,) cumulative counts; ``/joint_states`` carries each as a
            joint of that name at the middle of its count, (count + 1/2) * 2 pi / N rad, so that
            ``floor(angle * N / 2 pi)`` (:func:`resample`) gives the count back.
        counts_per_rev: N.
        gyro_z: (N,) rad/s, ``/imu``'s angular_velocity.z (the log contract's, row by row).
        poses: name -> (N, 3) x, y, yaw in the start frame: ``/odometry/<name>`` (frame
            ``odom``; "truth" also as ``/tf`` odom -> base_link); a ``-`` in a name becomes ``_``.
        metadata: strings stored in the bag's metadata (rosbag2's custom_data, in the MCAP's
            ``rosbag2`` metadata record). Chunks are zstd-compressed.
    """
    try:
        from rosbags.rosbag2 import CompressionFormat, CompressionMode, StoragePlugin, Writer
        from rosbags.typesys import Stores, get_typestore
    except ImportError:
        raise BagError("writing a ROS 2 bag needs rosbags: pip install 'rover-sim[ros]' (or "
                       "pip install rosbags)") from None
    import shutil
    import tempfile

    path = Path(path)
    types = get_typestore(Stores.ROS2_HUMBLE)
    names = list(wheels)
    angles = (np.column_stack([wheels[w] for w in names]) + 0.5) * (_TWO_PI / counts_per_rev)
    poses = {name.replace("-", "_"): np.asarray(p) for name, p in poses.items()}
    with tempfile.TemporaryDirectory(prefix=".bag.", dir=path.resolve().parent) as tmp:
        try:
            writer = Writer(Path(tmp) / "bag", version=9, storage_plugin=StoragePlugin.MCAP)
            writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)  # MCAP chunks
            with writer:
                for key, value in metadata.items():
                    writer.set_custom_data(key, value)
                conns: dict[str, object] = {}
                for i, t_s in enumerate(np.asarray(t, dtype=np.float64).tolist()):
                    t_ns = int(round(t_s * 1e9))
                    row = {"names": names, "angles": angles[i], "gyro_z": gyro_z[i],
                           "poses": {name: p[i] for name, p in poses.items()}}
                    for topic, msg in _row_messages(types.types, t_ns, row):
                        if topic not in conns:
                            conns[topic] = writer.add_connection(topic, msg.__msgtype__,
                                                                 typestore=types)
                        writer.write(conns[topic], t_ns, types.serialize_cdr(msg, msg.__msgtype__))
        except Exception as exc:  # rosbags' own errors: one line, nothing left behind
            raise BagError(f"{path}: cannot write the bag ({exc})") from None
        written = next((Path(tmp) / "bag").glob("*.mcap"), None)
        if written is None:
            raise BagError(f"{path}: rosbags wrote no MCAP file")
        shutil.move(written, path)
