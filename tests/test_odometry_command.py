"""`rover-sim odometry` through the project's entry point, in a subprocess."""

from __future__ import annotations

import io
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cli.odometry import ReadProgress, write_trajectory

REPO = Path(__file__).resolve().parent.parent

# One-side slip (the right-rear wheel) corrected by the gyro, then a turn seen by both sides.
# M = 1 mm, B = 0.4 m, T = 0.1 s.
# interval 1: L (10, 10), R (10, 18), gyro 0   -> er2: both 10 mm, straight.
# interval 2: L (10, 10), R (10, 12), gyro 0.1 -> er2: D_R = 10 + 0.1 * 0.1 * 400 = 14 mm,
#             dtheta = 4 / 400 = 0.01 rad, D = 12 mm at heading 0.005 rad.
LOG = """t,lf,lb,rf,rb,gyro_z
0.0,0,0,0,0,0.0
0.1,10,10,10,18,0.0
0.2,20,20,20,30,0.1
"""


def odometry(*args, cwd=REPO):
    return subprocess.run(
        [sys.executable, "-m", "cli", "odometry", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=cwd,
    )


@pytest.fixture
def log_path(tmp_path):
    path = tmp_path / "log.csv"
    path.write_text(LOG)
    return path


def test_prints_the_final_pose_and_writes_the_trajectory(log_path, tmp_path):
    out_csv = tmp_path / "traj.csv"
    out = odometry(
        log_path,
        "--rule",
        "er2",
        "--metres-per-count",
        "0.001",
        "--track-width",
        "0.4",
        "--trajectory",
        out_csv,
    )
    assert out.returncode == 0, out.stderr
    pose = json.loads(out.stdout)
    assert set(pose) == {"x", "y", "theta"}
    assert pose["x"] == pytest.approx(0.010 + 0.012 * math.cos(0.005), rel=1e-12)
    assert pose["y"] == pytest.approx(0.012 * math.sin(0.005), rel=1e-12)
    assert pose["theta"] == pytest.approx(0.01, rel=1e-12)
    lines = out_csv.read_text().splitlines()
    assert lines[0] == "t,x,y,theta"
    rows = np.loadtxt(out_csv, delimiter=",", skiprows=1)
    np.testing.assert_allclose(rows[:, 0], [0.0, 0.1, 0.2])
    np.testing.assert_allclose(rows[0, 1:], 0.0)
    np.testing.assert_allclose(rows[1, 1:], [0.010, 0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(rows[-1, 1:], [pose["x"], pose["y"], pose["theta"]], rtol=1e-14)
    assert not list(tmp_path.glob(".trajectory-*"))  # no temporary file left behind
    mask = os.umask(0)
    os.umask(mask)
    assert out_csv.stat().st_mode & 0o777 == 0o666 & ~mask  # not mkstemp's private 0600


def test_calibrated_track_width_is_reported(tmp_path):
    # Baseline's (D_R - D_L) = (4, 1) mm against gyro yaw changes (0, 0.3) rad:
    # 1/B = (4e-3 * 0 + 1e-3 * 0.3) / (16e-6 + 1e-6) -> B = 0.017 / 0.3 m.
    path = tmp_path / "turning.csv"
    path.write_text(LOG.replace("30,0.1", "30,3.0"))
    out = odometry(
        path, "--rule", "baseline", "--metres-per-count", "0.001", "--calibrate-track-width"
    )
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert result["track_width_m"] == pytest.approx(0.017 / 0.3, rel=1e-12)
    assert result["theta"] == pytest.approx(0.005 * 0.3 / 0.017, rel=1e-12)


def test_calibration_refuses_a_log_that_barely_turns(log_path):
    """A heading swing of 0.6 deg cannot give a track width (noise would fit metres)."""
    out = odometry(
        log_path, "--rule", "baseline", "--metres-per-count", "0.001", "--calibrate-track-width"
    )
    assert out.returncode == 2 and "turns too little" in out.stderr


BAD_LOGS = {
    "missing column": (LOG.replace("t,lf", "time,lf"), "unknown column 'time'"),
    "extra column": ("t,lf,lb,rf,rb,xf,gyro_z\n0,0,0,0,0,0,0\n", "unknown column 'xf'"),
    "no right side": ("t,lf,lb,gyro_z\n0,0,0,0\n", "no right-side encoder"),
    "non-integer count": (LOG.replace("10,18", "10,18.5"), "row 2 (line 3), column 'rb'"),
    "t not increasing": (LOG.replace("0.2,", "0.1,"), "row 3 (line 4), column 't'"),
    "NaN gyro": (LOG.replace("0.1\n", "nan\n"), "row 3 (line 4), column 'gyro_z'"),
    "empty file": ("", "empty file"),
}


@pytest.mark.parametrize("case", list(BAD_LOGS))
def test_bad_logs_fail_with_one_line(tmp_path, case):
    text, fragment = BAD_LOGS[case]
    path = tmp_path / "bad.csv"
    path.write_text(text)
    out_csv = tmp_path / "traj.csv"
    out = odometry(
        path,
        "--rule",
        "er1",
        "--metres-per-count",
        "0.001",
        "--track-width",
        "0.4",
        "--trajectory",
        out_csv,
    )
    assert out.returncode != 0
    assert "Traceback" not in out.stderr
    assert len(out.stderr.splitlines()) == 1, out.stderr
    assert fragment in out.stderr
    assert out.stdout == ""
    assert not out_csv.exists()


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["--rule", "er3", "--metres-per-count", "0.001", "--track-width", "0.4"], "er3"),
        (["--metres-per-count", "0.001", "--track-width", "0.4"], "required: --rule"),
        (["--rule", "er2", "--metres-per-count", "0", "--track-width", "0.4"], "> 0"),
        (["--rule", "er2", "--metres-per-count", "-0.001", "--track-width", "0.4"], "> 0"),
        (["--rule", "er2", "--metres-per-count", "abc", "--track-width", "0.4"], "not a number"),
        (["--rule", "er2", "--metres-per-count", "0.001", "--track-width", "0"], "--track-width"),
        (["--rule", "er2", "--metres-per-count", "0.001", "--track-width", "-0.4"],
         "in [0.01, 100]"),
        (["--rule", "er2", "--metres-per-count", "0.001"], "--track-width is required"),
        (
            [
                "--rule",
                "er2",
                "--metres-per-count",
                "0.001",
                "--track-width",
                "0.4",
                "--correction",
                "2",
            ],
            "correction",
        ),
    ],
)
def test_bad_parameters_fail_with_one_line(log_path, args, fragment):
    out = odometry(log_path, *args)
    assert out.returncode != 0
    assert "Traceback" not in out.stderr
    assert len(out.stderr.splitlines()) == 1, out.stderr
    assert fragment in out.stderr


def test_missing_log_file_fails_with_one_line(tmp_path):
    out = odometry(
        tmp_path / "nope.csv",
        "--rule",
        "er1",
        "--metres-per-count",
        "0.001",
        "--track-width",
        "0.4",
    )
    assert out.returncode == 2
    assert len(out.stderr.splitlines()) == 1 and "Traceback" not in out.stderr


def test_help_describes_the_log_contract_and_rules():
    out = odometry("--help")
    assert out.returncode == 0
    for word in ("gyro_z", "cumulative", "baseline", "er2", "Eq. 3-4", "metres-per-count"):
        assert word in out.stdout


def test_trajectory_write_is_atomic(tmp_path):
    path = tmp_path / "traj.csv"
    path.write_text("old\n")
    with pytest.raises(ValueError):  # t and pose of different lengths
        write_trajectory(path, np.zeros(3), np.zeros((2, 3)))
    assert path.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["traj.csv"]


def test_odometry_never_imports_mujoco(log_path):
    """The command runs on a machine without the simulator's heavy parts: it imports neither
    MuJoCo nor the simulator's model code (only the stdlib atomic writer of rover_sim)."""
    code = ("import sys; from cli.main import main; "
            f"main(['odometry', {str(log_path)!r}, '--rule', 'er2', '--metres-per-count', "
            "'0.001', '--track-width', '0.4']); "
            "print([m for m in ('mujoco', 'rover_sim.model', 'rover_sim.physics') "
            "if m in sys.modules])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO)
    assert out.stdout.splitlines()[-1] == "[]", out.stderr


BASE = ["--rule", "er2", "--metres-per-count", "0.001", "--track-width", "0.4"]


def test_a_directory_that_is_no_bag_is_named_for_what_it_is(tmp_path):
    """A run directory (rover-sim run --out DIR) or any other directory without a rosbag2
    metadata.yaml was once called "a ROS 2 bag: give --joint-states TOPIC, ..."."""
    run = tmp_path / "run"
    run.mkdir()
    (run / "log.csv").write_text(LOG)
    other = tmp_path / "notes"
    other.mkdir()
    for path, words in ((run, f"is a run directory: give its log, {run / 'log.csv'}"),
                        (other, "is a directory, neither a log (LOG.csv) nor a ROS 2 bag (no "
                                "metadata.yaml)")):
        out = odometry(path, *BASE)
        assert out.returncode == 2, out.stderr
        assert out.stderr.splitlines() == [f"rover-sim odometry: error: {path} {words}"]


def test_trajectory_never_replaces_the_log_or_an_existing_file(log_path, tmp_path):
    same = odometry(log_path, *BASE, "--trajectory", log_path)
    assert same.returncode == 2 and "is the input log" in same.stderr
    assert log_path.read_text() == LOG
    other = tmp_path / "mine.csv"
    other.write_text("keep")
    refused = odometry(log_path, *BASE, "--trajectory", other)
    assert refused.returncode == 2 and "--force" in refused.stderr
    assert other.read_text() == "keep"
    # --force replaces an earlier trajectory only, as plot's --force a PNG only: "keep" (or
    # another run's log.csv, typed by mistake) was replaced
    forced = odometry(log_path, *BASE, "--trajectory", other, "--force")
    assert forced.returncode == 2, forced.stderr
    assert forced.stderr.splitlines() == [
        f"rover-sim odometry: error: --trajectory {other} exists and is not a trajectory (CSV "
        "t,x,y,theta); not replaced, even with --force"]
    assert other.read_text() == "keep"
    earlier = tmp_path / "traj.csv"
    assert odometry(log_path, *BASE, "--trajectory", earlier).returncode == 0
    earlier.write_text(earlier.read_text().replace("0,0,0,0", "9,9,9,9", 1))
    replaced = odometry(log_path, *BASE, "--trajectory", earlier, "--force")
    assert replaced.returncode == 0, replaced.stderr
    assert earlier.read_text().splitlines()[:2] == ["t,x,y,theta", "0,0,0,0"]


@pytest.mark.parametrize("args,needle", [
    (["--rule", "er1", "--metres-per-count", "1e308", "--track-width", "0.4"],
     "--metres-per-count"),
    (["--rule", "er1", "--metres-per-count", "0.001", "--track-width", "1e-320"],
     "--track-width"),
    (["--rule", "er1", "--metres-per-count", "0.001", "--track-width", "0.4", "--correction", "2"],
     "--correction"),
])
def test_out_of_range_options_are_one_line(log_path, args, needle):
    out = odometry(log_path, *args)
    assert out.returncode == 2 and out.stdout == ""
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], out.stderr


def test_a_byte_order_mark_is_not_part_of_the_first_column(tmp_path):
    path = tmp_path / "exported.csv"
    path.write_bytes(b"\xef\xbb\xbf" + LOG.encode())
    plain = tmp_path / "plain.csv"
    plain.write_text(LOG)
    a, b = odometry(path, *BASE), odometry(plain, *BASE)
    assert a.returncode == 0, a.stderr
    assert json.loads(a.stdout) == json.loads(b.stdout)


def test_usage_shows_the_required_options_as_required():
    usage = " ".join(odometry("--help").stdout.split("\n\n")[0].split())
    assert "--rule {baseline,fewest,er1,er2,gyro-heading}" in usage
    assert "--metres-per-count M" in usage
    assert "[--rule" not in usage and "[--metres-per-count" not in usage
    assert "[--track-width B]" in usage  # required only without --calibrate-track-width


def test_missing_log_is_named_without_errno(tmp_path):
    out = odometry(tmp_path / "nope.csv", *BASE)
    assert out.returncode == 2
    assert out.stderr == f"rover-sim odometry: error: {tmp_path / 'nope.csv'}: no such file\n"


# Baseline's D_R - D_L = 1 m per interval (1000 counts at 1 mm) against gyro yaw changes of
# 0.15 rad: 1/B = 0.15 1/m, B = 6.67 m. The heading swings 0.3 rad, enough to fit. Intervals of
# 100 s keep even 0.1 m per count's 1000 counts a plausible wheel speed (1 m/s).
WIDE = """t,lf,lb,rf,rb,gyro_z
0.0,0,0,0,0,0.0
100.0,0,0,1000,1000,0.0015
200.0,0,0,2000,2000,0.0015
"""


@pytest.mark.parametrize("args, message", [
    (["--track-width", "0.4"], "the fitted track width 6.667 m is outside 0.5-4x the given "
                               "--track-width 0.4 m, i.e. 0.2-1.6 m"),
    (["--metres-per-count", "0.1"], "the fitted track width 666.7 m is outside 0.01-100 m"),
])
def test_an_unphysical_calibration_is_refused_in_one_line(tmp_path, args, message):
    path = tmp_path / "wide.csv"
    path.write_text(WIDE)
    options = {"--metres-per-count": "0.001", **dict(zip(args[::2], args[1::2], strict=True))}
    out = odometry(path, "--rule", "baseline", "--calibrate-track-width",
                   *[x for kv in options.items() for x in kv])
    assert out.returncode == 2 and out.stdout == ""
    assert out.stderr.count("\n") == 1 and message in out.stderr, out.stderr
    assert "encoders and gyro disagree" in out.stderr


def test_a_calibration_within_range_of_the_given_track_is_used(tmp_path):
    path = tmp_path / "wide.csv"
    path.write_text(WIDE)
    out = odometry(path, "--rule", "baseline", "--metres-per-count", "0.001",
                   "--calibrate-track-width", "--track-width", "2.0")
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    assert result["track_width_m"] == pytest.approx(1 / 0.15, rel=1e-12)
    assert result["theta"] == pytest.approx(0.3, rel=1e-12)


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


class FakeTerminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_read_progress_is_silent_for_a_short_read():
    stream, clock = io.StringIO(), FakeClock()
    progress = ReadProgress("log.csv", stream, clock=clock, min_bytes=0)
    clock.now += 0.9
    progress(50, 100)
    progress(100, 100)
    assert stream.getvalue() == ""


def test_read_progress_is_silent_for_a_small_file_however_long_its_read():
    stream, clock = io.StringIO(), FakeClock()
    progress = ReadProgress("log.csv", stream, clock=clock, min_bytes=1000)
    clock.now += 5.0
    progress(500, 999)
    progress(999, 999)
    assert stream.getvalue() == ""
    progress = ReadProgress("log.csv", stream, clock=clock, min_bytes=1000)
    clock.now += 5.0
    progress(1000, 1000)
    assert stream.getvalue() == "reading log.csv: 100% of 0 MB in 5.0 s\n"


def test_read_progress_reports_a_long_read_even_at_its_end_only():
    stream, clock = io.StringIO(), FakeClock()
    progress = ReadProgress("log.csv", stream, clock=clock, min_bytes=0)
    clock.now += 1.25
    progress(100, 100)
    assert stream.getvalue() == "reading log.csv: 100% of 0 MB in 1.2 s\n"


def test_read_progress_piped_prints_a_line_per_tenth_and_the_time():
    stream, clock = io.StringIO(), FakeClock()
    progress = ReadProgress("log.csv", stream, clock=clock, min_bytes=0)
    for done in (5_000_000, 20_000_000, 21_000_000, 24_000_000, 150_000_000):
        clock.now += 1.0
        progress(done, 200_000_000)
    clock.now += 0.5
    progress(200_000_000, 200_000_000)
    assert stream.getvalue().splitlines() == [
        "reading log.csv:   2% of 200 MB", "reading log.csv:  10% of 200 MB",
        "reading log.csv:  75% of 200 MB", "reading log.csv: 100% of 200 MB in 5.5 s"]


def test_read_progress_on_a_terminal_redraws_one_line():
    stream, clock = FakeTerminal(), FakeClock()
    progress = ReadProgress("log.csv", stream, clock=clock, min_bytes=0)
    clock.now += 1.0
    progress(50, 100)
    clock.now += 0.1
    progress(60, 100)  # within half a second: not redrawn
    clock.now += 0.5
    progress(70, 100)
    progress(100, 100)
    assert stream.getvalue() == ("\rreading log.csv:  50% of 0 MB\rreading log.csv:  70% of 0 MB"
                                 "\rreading log.csv: 100% of 0 MB in 1.6 s\n")


def test_a_long_read_reports_progress_on_stderr(tmp_path, monkeypatch, capsys):
    import odometry.log_file
    from cli import odometry as command
    from cli.main import main as cli

    monkeypatch.setattr(odometry.log_file, "_BLOCK_BYTES", 64)
    monkeypatch.setattr(odometry.log_file, "_CHUNK_ROWS", 2)
    monkeypatch.setattr(command, "ReadProgress",
                        lambda label: ReadProgress(label, sys.stderr, after_s=0.0,
                                                     min_bytes=0))
    path = tmp_path / "log.csv"
    path.write_text(LOG + "".join(f"{0.2 + i / 10:.1f},{i},{i},{i},{i},0\n" for i in range(1, 9)))
    assert cli(["odometry", str(path), *BASE]) == 0
    out = capsys.readouterr()
    assert set(json.loads(out.out)) == {"x", "y", "theta"}
    lines = out.err.splitlines()
    assert lines and lines[-1].startswith(f"reading {path}: 100% of 0 MB in ")
    assert all(line.startswith(f"reading {path}: ") for line in lines)


def test_a_steered_log_is_read_with_its_shares(tmp_path):
    """Three wheels a side commanded at 0.8, 1.0 and 1.2 of the side's rate: with the shares,
    every wheel's count over its share agrees, Expert Rule #1 takes the mean, and the robot
    went 2 x 100 counts straight ahead."""
    log = tmp_path / "steered.csv"
    log.write_text(
        "t,lf,lm,lb,rf,rm,rb,gyro_z,share_lf,share_lm,share_lb,share_rf,share_rm,share_rb\n"
        "0.0,0,0,0,0,0,0,0.0,1,1,1,1,1,1\n"
        "0.2,80,100,120,120,100,80,0.0,0.8,1.0,1.2,1.2,1.0,0.8\n"
        "0.4,160,200,240,240,200,160,0.0,0.8,1.0,1.2,1.2,1.0,0.8\n")
    out = odometry(str(log), "--rule", "er1", "--metres-per-count", "0.001",
                    "--track-width", "0.8")
    assert out.returncode == 0, out.stderr
    pose = json.loads(out.stdout)
    assert pose["x"] == pytest.approx(0.2, abs=1e-12) and pose["y"] == pytest.approx(0.0)


def test_the_help_states_the_ranges_the_options_take(log_path):
    """--track-width's help said "> 0" while 0.01-100 m is what it takes; --metres-per-count's
    "> 0" while at most 1 m is."""
    import argparse

    from cli import odometry as command

    parser = argparse.ArgumentParser()
    command.add_arguments(parser)
    helps = {a.dest: a.help for a in parser._actions}
    assert "m (0.01-100)" in helps["track_width"]
    assert "m (> 0, at most 1)" in helps["metres_per_count"]
    for mpc, width, refused in (("0.001", "0.01", None), ("0.001", "100", None),
                                ("0.001", "0.0099", "--track-width"),
                                ("0.001", "100.1", "--track-width"),
                                ("1", "0.4", None),  # refused by the log's plausibility only
                                ("1.001", "0.4", "--metres-per-count")):
        out = odometry(log_path, "--rule", "er1", "--metres-per-count", mpc, "--track-width",
                       width)
        said = out.stderr.startswith(f"rover-sim odometry: error: {refused}") if refused else \
            not out.stderr.startswith(("rover-sim odometry: error: --track-width",
                                       "rover-sim odometry: error: --metres-per-count"))
        assert said, (mpc, width, out.stderr)
