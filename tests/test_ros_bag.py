"""`rover-sim odometry BAG`: ROS 2 bags written here by rosbags' own writer (MCAP and sqlite3
storage, a bare MCAP file) give the same log, and the same poses, as the run's log.csv; the
resampling's exact answers; a missing topic or joint, a gyro that stops: one line."""

from __future__ import annotations

import json
import math
import shutil

import numpy as np
import pytest

pytest.importorskip("rosbags")
from rosbags.rosbag2 import StoragePlugin, Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from conftest import rover_sim  # noqa: E402
from odometry.log import read_log  # noqa: E402
from odometry.ros_bag import BagError, BagSpec, mean_rates, read_bag, wheel_joints  # noqa: E402
from rover_sim.config import RunConfig  # noqa: E402
from rover_sim.run_files import write_run  # noqa: E402
from rover_sim.runner import simulate  # noqa: E402

TYPES = get_typestore(Stores.ROS2_HUMBLE)
EPOCH_NS = 1_700_000_000 * 10**9  # a real bag's stamps are wall-clock times
JOINTS = {"lf": "front_left_wheel", "lb": "rear_left_wheel", "rf": "front_right_wheel",
          "rb": "rear_right_wheel"}
WHEEL_ARGS = [a for name, joint in JOINTS.items() for a in ("--wheel", f"{name}={joint}")]


def write_bag(path, *, joint_t, positions, imu_t, rates, storage=StoragePlugin.MCAP):
    """A rosbag2 directory by rosbags' writer: JointState on /joint_states (``positions``: joint
    -> (N,) rad at ``joint_t`` ns) and Imu on /imu (``rates`` rad/s at ``imu_t`` ns)."""
    Header = TYPES.types["std_msgs/msg/Header"]
    Time = TYPES.types["builtin_interfaces/msg/Time"]
    JointState = TYPES.types["sensor_msgs/msg/JointState"]
    Imu = TYPES.types["sensor_msgs/msg/Imu"]
    Vector3 = TYPES.types["geometry_msgs/msg/Vector3"]
    Quaternion = TYPES.types["geometry_msgs/msg/Quaternion"]

    def header(ns):
        return Header(stamp=Time(sec=int(ns) // 10**9, nanosec=int(ns) % 10**9), frame_id="")

    names = list(positions)
    messages = []
    for i, ns in enumerate(joint_t):
        msg = JointState(header=header(ns), name=names,
                         position=np.array([positions[n][i] for n in names]),
                         velocity=np.zeros(0), effort=np.zeros(0))
        messages.append((int(ns), "/joint_states", msg))
    for ns, rate in zip(imu_t, rates, strict=True):
        msg = Imu(header=header(ns), orientation=Quaternion(x=0.0, y=0.0, z=0.0, w=1.0),
                  orientation_covariance=np.zeros(9),
                  angular_velocity=Vector3(x=0.0, y=0.0, z=float(rate)),
                  angular_velocity_covariance=np.zeros(9),
                  linear_acceleration=Vector3(x=0.0, y=0.0, z=9.81),
                  linear_acceleration_covariance=np.zeros(9))
        messages.append((int(ns), "/imu", msg))
    with Writer(path, version=9, storage_plugin=storage) as writer:
        conns = {"/joint_states": writer.add_connection("/joint_states", JointState.__msgtype__,
                                                        typestore=TYPES),
                 "/imu": writer.add_connection("/imu", Imu.__msgtype__, typestore=TYPES)}
        for ns, topic, msg in sorted(messages, key=lambda m: m[0]):
            writer.write(conns[topic], ns, TYPES.serialize_cdr(msg, msg.__msgtype__))
    return path


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A short winding run on disk and its counts per revolution."""
    result = simulate(RunConfig(path="winding", speed_mm_s=600.0, seed=3))
    out = write_run(result, tmp_path_factory.mktemp("bag") / "run")
    return out, int(result.info["config"]["encoder"]["counts_per_rev"])


def run_bag(path, run, storage=StoragePlugin.MCAP):
    """The run's log as a bag: each joint at (count + 1/2) counts, the gyro's rate per row."""
    run_dir, cpr = run
    log = read_log(run_dir / "log.csv")
    stamps = EPOCH_NS + np.round(log.t * 1e9).astype(np.int64)
    counts = dict(zip(log.left_names + log.right_names,
                      np.concatenate([log.left, log.right], axis=1).T, strict=True))
    positions = {JOINTS[w]: (c + 0.5) * 2 * math.pi / cpr for w, c in counts.items()}
    return write_bag(path, joint_t=stamps, positions=positions, imu_t=stamps,
                     rates=log.gyro_z, storage=storage)


def spec(cpr, rate=50.0, **kw):
    return BagSpec(**{"joint_states": "/joint_states", "wheels": JOINTS, "imu": "/imu",
                      "counts_per_rev": cpr, "sample_rate_hz": rate, **kw})


@pytest.mark.parametrize("storage", [StoragePlugin.MCAP, StoragePlugin.SQLITE3])
def test_a_bag_of_the_runs_data_is_its_log(run, tmp_path, storage):
    run_dir, cpr = run
    bag = read_bag(run_bag(tmp_path / "bag", run, storage), spec(cpr))
    csv = read_log(run_dir / "log.csv")
    for field in ("t", "left", "right"):
        np.testing.assert_array_equal(getattr(bag, field), getattr(csv, field))
    np.testing.assert_array_equal(bag.rate(), csv.rate())
    assert (bag.left_names, bag.right_names) == (csv.left_names, csv.right_names)


@pytest.mark.parametrize("rule", ["er2", "gyro-heading"])
def test_the_command_gives_the_same_pose_from_a_bare_mcap_file(run, tmp_path, rule):
    run_dir, cpr = run
    info = json.loads((run_dir / "run.json").read_text())
    bag = run_bag(tmp_path / "bag", run)
    bare = tmp_path / "drive.mcap"
    shutil.copy(next(bag.glob("*.mcap")), bare)
    common = ["--rule", rule, "--metres-per-count", repr(info["metres_per_count"]),
              "--track-width", "0.5", "--calibrate-track-width"]
    from_csv = rover_sim("odometry", run_dir / "log.csv", *common)
    from_bag = rover_sim("odometry", bare, *common, "--joint-states", "/joint_states",
                         *WHEEL_ARGS, "--imu", "/imu", "--counts-per-rev", str(cpr),
                         "--sample-rate", "50")
    assert from_csv.returncode == 0 and from_bag.returncode == 0, from_bag.stderr
    assert json.loads(from_bag.stdout) == json.loads(from_csv.stdout)


def test_resampling_interpolates_positions_and_averages_the_gyro(tmp_path):
    cpr = 1000
    joint_t = EPOCH_NS + np.round(np.arange(31) * 1e9 / 30).astype(np.int64)  # 30 Hz, off-grid
    counts = 100.0 * (joint_t - EPOCH_NS) * 1e-9 + 0.25  # 100 counts/s, a quarter count on
    positions = {j: counts * 2 * math.pi / cpr for j in JOINTS.values()}
    imu_t = EPOCH_NS + np.arange(0, 201) * 5_000_000  # 200 Hz: rates 1, 3, 1, 3, ...
    rates = np.where(np.arange(201) % 2 == 1, 1.0, 3.0)
    path = write_bag(tmp_path / "bag", joint_t=joint_t, positions=positions, imu_t=imu_t,
                     rates=rates)
    log = read_bag(path, spec(cpr))
    k = np.arange(51)  # the joint states end at 1.0 s, the gyro at 1.0 s
    np.testing.assert_array_equal(log.t, k / 50.0)
    np.testing.assert_array_equal(log.left, np.column_stack([2 * k, 2 * k]))
    np.testing.assert_allclose(log.rate(), 2.0, rtol=1e-12)


def test_a_span_that_ends_between_sampling_times_ends_with_a_shorter_interval(tmp_path):
    """As a simulated run's log ends where the run stopped: the last row at the span's end."""
    cpr = 1000
    stamps = EPOCH_NS + np.arange(0, 211) * 5_000_000  # 200 Hz to 1.05 s
    counts = 100.0 * (stamps - EPOCH_NS) * 1e-9 + 0.25  # 100 counts/s
    positions = {j: counts * 2 * math.pi / cpr for j in JOINTS.values()}
    path = write_bag(tmp_path / "bag", joint_t=stamps, positions=positions, imu_t=stamps,
                     rates=np.full(211, 0.5))
    log = read_bag(path, spec(cpr))
    np.testing.assert_array_equal(log.t, [*(np.arange(53) / 50.0), 1.05])
    assert log.left[-1].tolist() == [105, 105] and log.left[-2].tolist() == [104, 104]
    np.testing.assert_allclose(log.rate()[1:], 0.5, rtol=1e-12)  # over 10 ms as over 20


def test_mean_rates_are_the_time_weighted_means_of_the_held_rates():
    ms = 1_000_000
    stamps = np.array([0, 10, 20, 30, 40]) * ms
    rates = np.array([9.0, 1.0, 3.0, 5.0, 7.0])  # the first only opens the record
    np.testing.assert_array_equal(mean_rates(stamps, rates, np.array([0, 20, 40]) * ms),
                                  [0.0, 2.0, 6.0])
    np.testing.assert_allclose(mean_rates(stamps, rates, np.array([0, 15, 40]) * ms),
                               [0.0, 25 / 15, 135 / 25], rtol=1e-14)
    # aligned with the messages, each row gets its message's rate exactly
    np.testing.assert_array_equal(mean_rates(stamps, rates, stamps), [0.0, 1.0, 3.0, 5.0, 7.0])


def synthetic(tmp_path, *, imu_t=None, joints=None):
    t = EPOCH_NS + np.arange(101) * 10_000_000
    positions = {j: np.linspace(0.0, 1.0, t.size) for j in (joints or JOINTS.values())}
    imu_t = t if imu_t is None else imu_t
    return write_bag(tmp_path / "bag", joint_t=t, positions=positions, imu_t=imu_t,
                     rates=np.zeros(len(imu_t)))


@pytest.mark.parametrize("case, words", [
    ({"imu": "/gyro"}, "has no topic /gyro (its topics: /imu (sensor_msgs/msg/Imu), "
                       "/joint_states (sensor_msgs/msg/JointState))"),
    ({"imu": "/joint_states"}, "topic /joint_states is sensor_msgs/msg/JointState, not "
                               "sensor_msgs/msg/Imu"),
    ({"wheels": {**JOINTS, "rb": "rear_right"}}, "no position of joint 'rear_right'"),
])
def test_a_missing_topic_or_joint_is_named(tmp_path, case, words):
    path = synthetic(tmp_path)
    with pytest.raises(BagError) as err:
        read_bag(path, spec(1000, **case))
    assert words in str(err.value)


def test_a_gyro_that_stops_is_named(tmp_path):
    t = EPOCH_NS + np.arange(101) * 10_000_000
    stop = r"the gyro on /imu stops at stamp 1700000000.500000000 s, 0.5 s before the joint"
    with pytest.raises(BagError, match=stop):
        read_bag(synthetic(tmp_path, imu_t=t[:51]), spec(1000))
    gap = np.concatenate([t[:40], t[60:]])
    pause = r"the gyro on /imu stops at stamp 1700000000.390000000 s for 0.21 s"
    with pytest.raises(BagError, match=pause):
        read_bag(synthetic(tmp_path / "gap", imu_t=gap), spec(1000))


def test_a_position_that_is_not_a_number_is_named(tmp_path):
    t = EPOCH_NS + np.arange(101) * 10_000_000
    positions = {j: np.linspace(0.0, 1.0, t.size) for j in JOINTS.values()}
    positions["rear_left_wheel"][7] = np.nan
    path = write_bag(tmp_path / "bag", joint_t=t, positions=positions, imu_t=t,
                     rates=np.zeros(t.size))
    with pytest.raises(BagError, match=r"joint 'rear_left_wheel' on /joint_states has position "
                                       r"nan at stamp 1700000000.070000000 s"):
        read_bag(path, spec(1000))


def test_wheel_options_are_checked():
    assert list(wheel_joints(["lf=a", "lb=b", "rf=c"])) == ["lf", "lb", "rf"]
    for bad, words in ((["lf"], "NAME=JOINT"), (["xf=a"], "encoder's name"),
                       (["lf=a", "lf=b"], "twice"), (["lf=a", "rf=a"], "already")):
        with pytest.raises(BagError, match=words):
            wheel_joints(bad)
    with pytest.raises(BagError, match="no right-side wheel"):
        BagSpec("/j", {"lf": "a"}, "/imu", 1000, 50.0)


@pytest.mark.parametrize("extra, words", [
    (["--imu", "/imu"], "--imu: only with a ROS 2 bag"),
    (["--joint-states", "/joint_states"], "a ROS 2 bag needs --wheel and --imu and "
                                          "--counts-per-rev and --sample-rate"),
])
def test_the_commands_bag_options_are_one_line(run, extra, words):
    done = rover_sim("odometry", run[0] / "log.csv", "--rule", "er1", "--metres-per-count",
                     "7e-5", "--track-width", "0.4", *extra)
    assert done.returncode == 2 and words in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def test_a_bag_without_bag_options_and_a_file_that_is_no_bag_are_one_line(tmp_path):
    common = ["--rule", "er1", "--metres-per-count", "7e-5", "--track-width", "0.4"]
    path = synthetic(tmp_path)
    done = rover_sim("odometry", path, *common)
    assert done.returncode == 2 and "is a ROS 2 bag: give --joint-states" in done.stderr
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not a bag at all")
    done = rover_sim("odometry", junk, *common, "--joint-states", "/j", *WHEEL_ARGS, "--imu",
                     "/imu", "--counts-per-rev", "1000", "--sample-rate", "50")
    assert done.returncode == 2 and "cannot be read as a ROS 2 bag" in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def test_without_rosbags_the_error_says_what_to_install(tmp_path, monkeypatch):
    monkeypatch.setitem(__import__("sys").modules, "rosbags.highlevel", None)
    with pytest.raises(BagError, match=r"needs rosbags: pip install 'rover-sim\[ros\]'"):
        read_bag(synthetic(tmp_path), spec(1000))


def test_a_sample_rate_beyond_the_bags_reach_is_one_line_not_an_allocation(tmp_path):
    """The synthetic bag covers 1 s: 10^7 samples at 10 MHz is the most it is resampled to;
    --sample-rate 1e9 once allocated 10^9-row columns ("out of memory", exit 1) or thrashed."""
    from odometry.ros_bag import MAX_SAMPLES

    path = synthetic(tmp_path)
    assert MAX_SAMPLES == 10_000_000
    with pytest.raises(BagError, match=r"^a sample rate of 1e\+09 Hz over the 1 s the joint "
                                       r"states and the gyro both cover is 1e\+09 samples, more "
                                       r"than 1e\+07$"):
        read_bag(path, spec(1000, rate=1e9))
    done = rover_sim("odometry", path, "--rule", "er1", "--metres-per-count", "7e-5",
                     "--track-width", "0.4", "--joint-states", "/joint_states", *WHEEL_ARGS,
                     "--imu", "/imu", "--counts-per-rev", "1000", "--sample-rate", "1e9")
    assert done.returncode == 2, done.stderr
    assert done.stderr.splitlines() == [
        "rover-sim odometry: error: --sample-rate 1e9: a sample rate of 1e+09 Hz over the 1 s "
        "the joint states and the gyro both cover is 1e+09 samples, more than 1e+07"]
