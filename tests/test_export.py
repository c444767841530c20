"""`rover-sim export`: a run's TUM trajectories read by evo's own API give the plot's end-point
errors; its MCAP bag read back by rosbags holds the run's messages, metadata and log; the start
frame; --force replaces only an earlier export."""

from __future__ import annotations

import json
import math
import struct
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags")
from rosbags.highlevel import AnyReader  # noqa: E402
from ruamel.yaml import YAML  # noqa: E402

from conftest import rover_sim  # noqa: E402
from experiments.evaluation import evaluate, own_calibration  # noqa: E402
from experiments.export import run_trajectories, start_frame, tum_lines  # noqa: E402
from odometry import Rule  # noqa: E402
from odometry.log import read_log  # noqa: E402
from odometry.ros_bag import BagSpec, read_bag  # noqa: E402
from rover_sim.config import RunConfig  # noqa: E402
from rover_sim.run_files import read_run, write_run  # noqa: E402
from rover_sim.runner import simulate  # noqa: E402


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A short winding run (it turns, so the track widths are fitted on its own log)."""
    result = simulate(RunConfig(path="winding", speed_mm_s=600.0, seed=3))
    return write_run(result, tmp_path_factory.mktemp("export") / "run")


@pytest.fixture(scope="module")
def tum_dir(run_dir):
    out = run_dir.parent / "tum"
    done = rover_sim("export", run_dir, "--format", "tum", "--out", out)
    assert done.returncode == 0, done.stderr
    return out


def evo_api():
    """evo's metrics and file_interface (the test extra installs evo); only its tests skip
    without it."""
    pytest.importorskip("evo")
    from evo.core import metrics
    from evo.tools import file_interface

    return metrics, file_interface


def test_evo_reads_every_file_and_its_end_point_error_is_the_plots(run_dir, tum_dir):
    metrics, file_interface = evo_api()
    files = read_run(run_dir)
    calibration, _ = own_calibration(files["log"], files["info"])
    report = evaluate(files["log"], files["truth"], files["info"], calibration)
    truth = file_interface.read_tum_trajectory_file(str(tum_dir / "truth.tum"))
    assert truth.num_poses == len(files["log"]["t"])
    for rule in Rule:
        est = file_interface.read_tum_trajectory_file(str(tum_dir / f"{rule}.tum"))
        ape = metrics.APE(metrics.PoseRelation.translation_part)
        ape.process_data((truth, est))
        assert 1000 * ape.error[-1] == pytest.approx(report[rule]["error_mm"], rel=1e-9), rule
        assert ape.error[0] == 0.0  # one start frame: both start at the origin


def test_the_truth_file_holds_the_runs_poses(run_dir, tum_dir):
    _, file_interface = evo_api()
    truth = read_run(run_dir)["truth"]
    traj = file_interface.read_tum_trajectory_file(str(tum_dir / "truth.tum"))
    np.testing.assert_allclose(traj.timestamps, truth["t"], rtol=0, atol=1e-12)
    np.testing.assert_allclose(traj.positions_xyz[:, :2],
                               np.column_stack([truth["x"], truth["y"]]), atol=1e-12)
    w, qz = traj.orientations_quat_wxyz[:, 0], traj.orientations_quat_wxyz[:, 3]
    np.testing.assert_allclose(2 * np.arctan2(qz, w), np.asarray(truth["yaw"]), atol=1e-12)


def test_start_frame_is_relative_to_the_first_pose():
    # facing +y at (1, 2): a step to (1, 3) is one metre forward; yaw counts from the start
    out = start_frame([1.0, 1.0, 0.0], [2.0, 3.0, 2.0], [math.pi / 2, math.pi / 2, math.pi])
    np.testing.assert_allclose(out, [[0, 0, 0], [1, 0, 0], [0, 1, math.pi / 2]], atol=1e-15)


def test_tum_lines_are_timestamp_position_and_unit_quaternion():
    text = tum_lines(np.array([0.0, 0.5]), np.array([[0.0, 0.0, 0.0], [1.0, -2.0, math.pi]]))
    lines = text.splitlines()
    assert lines[0] == "# timestamp x y z qx qy qz qw"
    values = [float(v) for v in lines[2].split()]
    assert values[:7] == [0.5, 1.0, -2.0, 0.0, 0.0, 0.0, 1.0]
    assert abs(values[7]) < 1e-16  # cos(pi/2)


def test_force_replaces_only_an_earlier_export(run_dir, tmp_path):
    out = tmp_path / "tum"
    assert rover_sim("export", run_dir, "--format", "tum", "--out", out).returncode == 0
    again = rover_sim("export", run_dir, "--format", "tum", "--out", out)
    assert again.returncode == 2 and "--force" in again.stderr
    assert rover_sim("export", run_dir, "--format", "tum", "--out", out,
                     "--force").returncode == 0
    (out / "notes.md").write_text("mine")
    kept = rover_sim("export", run_dir, "--format", "tum", "--out", out, "--force")
    assert kept.returncode == 2 and "notes.md" in kept.stderr
    assert (out / "notes.md").read_text() == "mine"
    into_run = rover_sim("export", run_dir, "--format", "tum", "--out", run_dir, "--force")
    assert into_run.returncode == 2 and (run_dir / "run.json").is_file()


@pytest.mark.parametrize("args, words", [
    (["--format", "tum", "--out", "x"], "not a run directory"),
    (["--format", "csv", "--out", "x"], "invalid choice"),
])
def test_bad_input_is_one_line(tmp_path, args, words):
    done = rover_sim("export", tmp_path, *args)
    assert done.returncode == 2
    assert words in done.stderr and len(done.stderr.strip().splitlines()) == 1


@pytest.fixture(scope="module")
def mcap(run_dir):
    out = run_dir.parent / "run.mcap"
    done = rover_sim("export", run_dir, "--format", "mcap", "--out", out)
    assert done.returncode == 0, done.stderr
    return out


def bag_messages(path: Path) -> dict[str, list]:
    """topic -> its messages (deserialized by rosbags), and "types": topic -> message type."""
    out: dict[str, list] = {}
    with AnyReader([path]) as reader:
        out["types"] = {c.topic: c.msgtype for c in reader.connections}
        for conn, _, raw in reader.messages():
            out.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    return out


def test_the_bag_holds_the_runs_messages(run_dir, mcap):
    files = read_run(run_dir)
    n = len(files["log"]["t"])
    msgs = bag_messages(mcap)
    odometry = {f"/odometry/{r.replace('-', '_')}": "nav_msgs/msg/Odometry"
                for r in ["truth", *Rule]}
    assert msgs["types"] == {"/joint_states": "sensor_msgs/msg/JointState",
                             "/imu": "sensor_msgs/msg/Imu", "/tf": "tf2_msgs/msg/TFMessage",
                             **odometry}
    assert all(len(msgs[topic]) == n for topic in msgs["types"])
    paths = run_trajectories(files)
    for name, pose in paths.items():
        last = msgs[f"/odometry/{name.replace('-', '_')}"][-1].pose.pose
        assert (last.position.x, last.position.y) == pytest.approx(tuple(pose[-1, :2]),
                                                                   abs=1e-12)
        assert 2 * math.atan2(last.orientation.z, last.orientation.w) == pytest.approx(
            pose[-1, 2], abs=1e-12)
    tf = msgs["/tf"][-1].transforms[0]
    assert (tf.header.frame_id, tf.child_frame_id) == ("odom", "base_link")
    assert tf.transform.translation.x == pytest.approx(files["truth"]["x"][-1], abs=1e-12)
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in msgs["/imu"]]
    np.testing.assert_allclose(stamps, files["log"]["t"], atol=1e-9)
    np.testing.assert_array_equal([m.angular_velocity.z for m in msgs["/imu"]],
                                  files["log"]["gyro_z"])


def test_the_bag_reads_back_as_the_runs_log(run_dir, mcap):
    info = json.loads((run_dir / "run.json").read_text())
    cpr = info["config"]["encoder"]["counts_per_rev"]
    spec = BagSpec("/joint_states", {w: w for w in ("lf", "lb", "rf", "rb")}, "/imu", cpr, 50.0)
    bag, csv = read_bag(mcap, spec), read_log(run_dir / "log.csv")
    for field in ("t", "left", "right", "gyro_z"):
        np.testing.assert_array_equal(getattr(bag, field)[1:], getattr(csv, field)[1:])
    np.testing.assert_array_equal(bag.left[0], csv.left[0])


def rosbag2_metadata(path: Path) -> dict:
    """The YAML of the MCAP's ``rosbag2`` metadata record (key ``serialized_metadata``)."""
    data = path.read_bytes()
    key = b"serialized_metadata"
    at = data.index(struct.pack("<I", len(key)) + key) + 4 + len(key)
    (size,) = struct.unpack_from("<I", data, at)
    return YAML(typ="safe").load(data[at + 4:at + 4 + size].decode())


def test_the_runs_parameters_are_the_bags_metadata(run_dir, mcap):
    custom = rosbag2_metadata(mcap)["custom_data"]
    assert json.loads(custom["rover_sim.run"]) == json.loads((run_dir / "run.json").read_text())
    assert set(json.loads(custom["rover_sim.calibration"])) == {"track_widths",
                                                                "distance_scale", "fitted"}


def test_mcap_force_replaces_only_an_mcap_file(run_dir, mcap, tmp_path):
    again = rover_sim("export", run_dir, "--format", "mcap", "--out", mcap)
    assert again.returncode == 2 and "--force" in again.stderr
    notes = tmp_path / "notes.mcap"
    notes.write_text("mine")
    kept = rover_sim("export", run_dir, "--format", "mcap", "--out", notes, "--force")
    assert kept.returncode == 2 and "not an MCAP bag" in kept.stderr
    assert notes.read_text() == "mine"
    wrong = rover_sim("export", run_dir, "--format", "mcap", "--out", tmp_path / "x.bag")
    assert wrong.returncode == 2 and "FILE.mcap" in wrong.stderr


def test_a_bag_or_recording_saved_into_the_run_keeps_it_replaceable(tmp_path):
    """`export RUN --format mcap --out RUN/run.mcap` and `view RUN --save RUN/mine.rrd` are
    recorded in the run's manifest, as plot.png and reproduce --export's run.mcap are: `run
    --force` refused the run as holding "mine.rrd, which rover-sim did not write"."""
    from rover_sim.atomic import not_ours

    run = tmp_path / "run"
    fast = ["run", "--path", "straight", "--speed", "1500", "--out", run, "--quiet"]
    assert rover_sim(*fast).returncode == 0
    for command in (["export", run, "--format", "mcap", "--out", run / "run.mcap"],
                    ["export", run, "--format", "mcap", "--out", run / "run.mcap", "--force"],
                    ["view", run, "--save", run / "mine.rrd"]):
        done = rover_sim(*command)
        assert done.returncode == 0, done.stderr
    assert not_ours(run, "run.json") is None
    done = rover_sim(*fast, "--force")
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in run.iterdir()) == ["log.csv", "manifest.json", "model.xml",
                                                     "run.json", "series.csv", "truth.csv"]
