"""`rover-sim run`: the files it writes, and bad input refused with one line before any work."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rover_sim.run_files import read_csv

ROOT = Path(__file__).resolve().parents[1]
FAST = ["--path", "straight", "--speed", "1500", "--seed", "2"]


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "cli", "run", *args],
                          capture_output=True, text=True, cwd=ROOT, timeout=300)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("run") / "r"
    result = _run(*FAST, "--out", str(out), "--quiet")
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["status"] == "stopped"
    return out


def test_run_directory_contents(run_dir):
    for name in ("log.csv", "truth.csv", "series.csv", "model.xml", "run.json"):
        assert (run_dir / name).is_file()
    info = json.loads((run_dir / "run.json").read_text())
    for key in ("config", "counts_per_rev", "wheel_radius_m", "metres_per_count", "track_width_m",
                "timestep_s", "physics_steps", "sim_time_s", "wall_time_s", "final_pose",
                "effectiveness_s", "driver"):
        assert key in info
    assert info["config"]["seed"] == 2
    log, truth = read_csv(run_dir / "log.csv"), read_csv(run_dir / "truth.csv")
    assert len(log["t"]) == len(truth["t"])
    np.testing.assert_array_equal(log["t"], truth["t"])


def test_every_section_is_set_by_the_same_mechanism(tmp_path):
    """Driver, drive train, track, sensors: --set reaches each, and run.json records it."""
    out = tmp_path / "r"
    result = _run(*FAST, "--out", str(out), "--quiet", "--set", "driver.lookahead_max_m=0.45",
                  "--set", "gearbox_friction_nm=0.3", "--set", "gyro.arw_deg_per_sqrt_h=0")
    assert result.returncode == 0, result.stderr
    config = json.loads((out / "run.json").read_text())["config"]
    assert config["driver"]["lookahead_max_m"] == 0.45
    assert config["drive_train"]["gearbox_friction_nm"] == 0.3
    assert config["gyro"]["arw_deg_per_sqrt_h"] == 0.0


def test_counts_in_the_files_are_floor_of_the_angles_in_the_files(run_dir):
    """Anyone can audit the encoder model from disk: counts = floor(angle CPR / 2 pi + phase)."""
    info = json.loads((run_dir / "run.json").read_text())
    log, truth = read_csv(run_dir / "log.csv"), read_csv(run_dir / "truth.csv")
    cpr = info["counts_per_rev"]
    for j, w in enumerate(("lf", "lb", "rf", "rb")):
        expected = np.floor(truth[f"angle_{w}"] * cpr / (2 * math.pi) + info["encoder_phases"][j])
        np.testing.assert_array_equal(log[w], expected.astype(np.int64))


@pytest.mark.parametrize("args,needle", [
    (["--path", "straight", "--speed", "-100"], "speed"),
    (["--path", "straight", "--speed", "0"], "speed"),
    (["--path", "circle", "--speed", "100"], "circle"),
    (["--path", "straight", "--speed", "100", "--controller", "mpc"], "mpc"),
    (["--path", "straight", "--speed", "100", "--cpr", "0"], "counts_per_rev"),
    (["--path", "straight", "--speed", "100", "--soil", "mud"], "mud"),
    (["--path", "straight", "--speed", "100", "--set", "bekker_n=true"], "bekker_n"),
    (["--path", "straight", "--speed", "100", "--set", "bekker_n=0"], "bekker_n must be"),
    (["--path", "straight", "--speed", "100", "--set", "soil.preset=mud"], "unknown soil 'mud'"),
    (["--path", "straight", "--speed", "100", "--set", "extra_friction_nm=[1]"], "extra_friction"),
    (["--path", "straight", "--speed", "100", "--set", "warp=9"], "warp"),
    (["--path", "straight", "--speed", "100", "--set", "bekker_n"], "KEY=VALUE"),
    (["--path", "straight", "--speed", "100", "--set", "controller_bandwidth_rad_s=abc"],
     "controller_bandwidth_rad_s must be a number"),
    (["--path", "straight", "--speed", "100", "--set", "cell_m=1e-5"], "cell_m"),
    (["--path", "straight", "--speed", "100", "--set", "timestep_s=1e-320"], "timestep_s"),
    (["--path", "straight", "--speed", "100", "--set", "bekker_kphi=1" + "0" * 400],
     "bekker_kphi"),
    (["--path", "straight", "--speed", "100", "--cpr", "1" + "0" * 20], "counts_per_rev"),
    (["--path", "straight", "--speed", "100", "--rerun", "log.csv"], ".rrd"),
    # a parameter given twice (an option and --set) is refused, naming both
    (["--path", "straight", "--speed", "1500", "--set", "speed_mm_s=200"], "--speed"),
    (["--path", "straight", "--set", "speed_mm_s=200", "--speed", "1500"],
     "--set speed_mm_s and --speed set the same parameter"),
    (["--path", "straight", "--speed", "100", "--cpr", "500", "--set",
      "encoder.counts_per_rev=600"], "--cpr"),
    # an option not typed is never blamed: the --set typed is
    (["--path", "straight", "--speed", "100", "--set", "encoder.counts_per_rev=99.5"],
     "error: --set encoder.counts_per_rev: counts_per_rev must be an integer"),
    (["--path", "straight", "--speed", "100", "--set", "driver.lookahead_max_m=0.1"],
     "lookahead_max_m"),
    # one parameter set twice by --set is a conflict, not the last one silently kept
    (["--path", "straight", "--speed", "100", "--set", "seed=1", "--set", "seed=2"],
     "--set seed=1 and --set seed=2 set the same parameter: give one"),
    (["--path", "straight", "--speed", "100", "--set", "bekker_n=1", "--set",
      "soil.bekker_n=1.1"], "--set bekker_n=1 and --set soil.bekker_n=1.1 set the same"),
    # a value is echoed in the words it was typed in (JSON's true, null), not Python's
    (["--path", "straight", "--speed", "100", "--set", "controller=true"],
     "unknown controller true; choose from pid, ccc, p2os"),
    (["--path", "straight", "--speed", "100", "--set", "track_seed=false"],
     "track_seed must be a number, got false"),
])
def test_bad_input_is_refused_with_one_line(tmp_path, args, needle):
    out = tmp_path / "r"
    result = _run(*args, "--out", str(out))
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], result.stderr
    assert "Traceback" not in result.stderr
    assert not out.exists()


def test_unwritable_out_is_refused_before_simulating():
    result = _run(*FAST, "--out", "/proc/rover_sim_run")
    assert result.returncode == 2 and "cannot be written" in result.stderr
    assert "%" not in result.stderr  # no progress: refused before the simulation started


def test_existing_run_is_not_overwritten(run_dir):
    before = (run_dir / "log.csv").read_bytes()
    result = _run(*FAST, "--out", str(run_dir), "--quiet")
    assert result.returncode == 2 and "--force" in result.stderr
    assert (run_dir / "log.csv").read_bytes() == before


def test_recording_inside_the_run_directory_and_missing_parents(tmp_path):
    """`--out a/b/run --rerun a/b/run/recording.rrd`: parents are made, the recording is
    written with the run's other files (as the README shows)."""
    out = tmp_path / "a" / "b" / "run"
    result = _run(*FAST, "--out", str(out), "--rerun", str(out / "recording.rrd"), "--quiet")
    assert result.returncode == 0, result.stderr
    assert (out / "recording.rrd").stat().st_size > 0 and (out / "log.csv").is_file()


def test_force_replaces_only_a_run_directory(tmp_path):
    """--force never deletes a directory that is not a rover-sim run."""
    theirs = tmp_path / "thesis"
    theirs.mkdir()
    (theirs / "thesis.tex").write_text("years of work")
    result = _run(*FAST, "--out", str(theirs), "--force", "--quiet")
    assert result.returncode == 2 and "not a rover-sim output" in result.stderr
    assert (theirs / "thesis.tex").read_text() == "years of work"


@pytest.mark.parametrize("target", ["log.csv", "run.json"])
def test_recording_never_replaces_a_file_of_the_run(run_dir, target):
    before = (run_dir / target).read_bytes()
    result = _run(*FAST, "--out", str(run_dir), "--force", "--rerun", str(run_dir / target))
    assert result.returncode == 2 and ".rrd" in result.stderr
    assert (run_dir / target).read_bytes() == before


def test_existing_recording_is_not_replaced_without_force(tmp_path):
    old = tmp_path / "old.rrd"
    old.write_bytes(b"keep")
    result = _run(*FAST, "--out", str(tmp_path / "r"), "--rerun", str(old))
    assert result.returncode == 2 and "--force" in result.stderr
    assert old.read_bytes() == b"keep" and not (tmp_path / "r").exists()


def test_diverged_physics_is_one_line_and_leaves_no_mujoco_log(tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "cli", "run", *FAST, "--out", str(tmp_path / "r"),
         "--quiet", "--set", "damping_pa_s_m=1e9",  # a soil damping a 1 ms step cannot
         "--set", "timestep_s=0.001"],  # integrate (at 5 ms the robot is stopped, 'lost')
        capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "diverged" in lines[0], result.stderr
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists() and not (tmp_path / "r").exists()


def test_force_never_replaces_the_current_directory(tmp_path, monkeypatch):
    """(What --force may replace otherwise: tests/test_data_safety.py.)"""
    from rover_sim.run_files import check_out_dir

    monkeypatch.chdir(tmp_path)
    with pytest.raises(ValueError, match="current directory"):
        check_out_dir(Path("."), force=True)


def test_recording_outside_the_run_gets_the_usual_file_mode(tmp_path):
    """Written atomically through a private temporary file, it still ends up 0666 & ~umask."""
    import os

    from rover_sim.atomic import public_file_mode

    rrd = tmp_path / "outside.rrd"
    result = _run(*FAST, "--out", str(tmp_path / "r"), "--rerun", str(rrd), "--quiet")
    assert result.returncode == 0, result.stderr
    assert rrd.stat().st_size > 0
    assert rrd.stat().st_mode & 0o777 == public_file_mode()
    mask = os.umask(0)
    os.umask(mask)
    assert public_file_mode() == 0o666 & ~mask
    assert not list(tmp_path.glob(".outside.rrd.*"))


def test_a_value_set_by_set_never_blames_an_option_not_typed(tmp_path):
    result = _run("--path", "straight", "--speed", "100", "--set", "encoder.counts_per_rev=99.5",
                  "--out", str(tmp_path / "r"))
    assert result.returncode == 2 and "--cpr" not in result.stderr


def test_progress_piped_is_whole_lines(tmp_path):
    """Piped or logged, the progress is a line per tenth of the run, no carriage returns."""
    result = subprocess.run([sys.executable, "-m", "cli", "run", *FAST, "--out",
                             str(tmp_path / "r")], capture_output=True, cwd=ROOT, timeout=300)
    assert result.returncode == 0, result.stderr
    assert b"\r" not in result.stderr
    lines = result.stderr.decode().splitlines()
    assert 2 <= len(lines) <= 11 and lines[-1] == "straight 1500 mm/s pid: 100%", lines
    percents = [int(line.rsplit(" ", 1)[1].rstrip("%")) for line in lines]
    assert percents == sorted(set(percents)) and all(p % 10 == 0 for p in percents)


def test_progress_on_a_terminal_is_one_line_redrawn():
    import io

    from cli.run import Progress

    class Terminal(io.StringIO):
        def isatty(self) -> bool:
            return True

    stream = Terminal()
    progress = Progress("winding 200 mm/s ccc", stream)
    for frac in (0.0, 0.25, 0.5, 1.0):
        progress(frac)
    progress.end()
    assert stream.getvalue() == ("\rwinding 200 mm/s ccc:   0%\rwinding 200 mm/s ccc:  25%"
                                 "\rwinding 200 mm/s ccc:  50%\rwinding 200 mm/s ccc: 100%\n")


@pytest.mark.parametrize(("command", "line"), [
    (["run", "--path", "straight", "--speed", "100", "--set", "bekker=1", "--out", "unused"],
     "rover-sim run: error: --set bekker: unknown parameter 'bekker' (did you mean "
     "'bekker_n'?)"),
    (["run", "--path", "straight", "--speed", "100", "--set", "foo=1", "--out", "unused"],
     "rover-sim run: error: --set foo: unknown parameter 'foo'"),
    (["reproduce", "--set", "frction=0.6", "--out", "unused"],
     "rover-sim reproduce: error: --set frction: unknown parameter 'frction' (did you mean "
     "'friction'?)"),
    (["wheel-rig", "--load-n", "64", "--slip", "0.1", "--set", "soil.bekker=1"],
     "rover-sim wheel-rig: error: --set soil.bekker: unknown parameter 'soil.bekker' (did you "
     "mean 'soil.bekker_n'?)"),
])
def test_an_unknown_set_key_is_named_as_the_set_that_gave_it(command, line):
    """It read "unknown parameter 'bekker'" alone: neither --set nor the name meant."""
    result = subprocess.run([sys.executable, "-m", "cli", *command], capture_output=True,
                            text=True, cwd=ROOT, timeout=300)
    assert result.returncode == 2, result.stderr
    assert result.stderr.splitlines() == [line]
    assert not (ROOT / "unused").exists()


@pytest.mark.parametrize(("robot", "words"), [
    ("models/husky_class", "robot 'models/husky_class' is a directory: give its robot file "
                           "models/husky_class/robot.toml"),
    ("nope", "unknown robot 'nope'; choose from pioneer-at, husky-class, rocker-bogie or give a "
             "robot file PATH/robot.toml"),
])
def test_a_robot_that_is_no_robot_is_named_as_the_robot_option(robot, words):
    """A robot's folder was "unknown robot 'models/husky_class'"; and run, unlike reproduce and
    sweep, did not say --robot."""
    result = _run("--path", "straight", "--speed", "100", "--robot", robot, "--out", "unused")
    assert result.returncode == 2, result.stderr
    assert result.stderr.splitlines() == [f"rover-sim run: error: --robot: {words}"]
    assert not (ROOT / "unused").exists()


def test_the_robot_help_gives_the_husky_class_model_s_mass():
    """--robot's help said 50 kg; the model's bodies weigh 56.58 kg (models/husky_class)."""
    import mujoco

    from cli import run

    model = mujoco.MjModel.from_xml_path(str(ROOT / "models" / "husky_class" / "husky_class.xml"))
    mass = float(model.body_mass.sum())
    assert mass == pytest.approx(56.582, abs=1e-9)
    help_text = next(a.help for a in _parser(run)._actions if a.dest == "robot")
    assert f"husky-class: a {round(mass)} kg four-wheel skid-steer" in help_text


def _parser(module):
    import argparse

    parser = argparse.ArgumentParser()
    module.add_arguments(parser)
    return parser


@pytest.mark.parametrize(("setting", "words"), [
    ('extra_friction_nm={"lf": -1}', "--set extra_friction_nm: extra_friction_nm['lf'] must be a "
                                     "finite number >= 0 N m, got -1"),
    ('extra_friction_nm={"zz": 0.1}', "--set extra_friction_nm: extra_friction_nm: unknown wheel "
                                      "'zz'"),
    ('body.tyre_radius_factors={"lf": 0}', "--set body.tyre_radius_factors: "
                                           "tyre_radius_factors['lf'] must be a finite number"),
])
def test_a_bad_entry_of_a_table_parameter_names_its_set(tmp_path, setting, words):
    """A table's entry (extra_friction_nm['lf']) was refused without the --set that gave it."""
    result = _run("--path", "straight", "--speed", "100", "--set", setting, "--out",
                  str(tmp_path / "r"))
    assert result.returncode == 2, result.stderr
    lines = result.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"rover-sim run: error: {words}"), lines
    assert not (tmp_path / "r").exists()
