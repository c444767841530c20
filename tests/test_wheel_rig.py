"""The single-wheel rig near full slip: a fast-spinning wheel is resolved by a shorter physics
step (at most ``MAX_TURN_PER_STEP_RAD`` a step) and stays in its sand; a slip beyond what the
rig can resolve is refused in one line that says why (issue 18 item 9: ``--slip 0.9999`` once
reported zero sinkage, load and torque, the wheel thrown off the sand)."""

from __future__ import annotations

import pytest

from conftest import rover_sim
from rover_sim.soil.presets import SoilConfig
from rover_sim.wheel_rig import (
    MAX_STEPS_PER_PASS,
    MAX_TURN_PER_STEP_RAD,
    RigConfig,
    physics_step,
    pioneer_wheel,
    run_rig,
    wheel_rate,
)

RADIUS = pioneer_wheel()[0]


@pytest.mark.parametrize("slip", [-0.9, -0.2, 0.0, 0.2, 0.5, 0.9])
def test_a_wheel_that_turns_slowly_keeps_the_configured_step(slip):
    config = RigConfig(slip=slip)
    assert abs(wheel_rate(config, RADIUS)) * config.timestep_s <= MAX_TURN_PER_STEP_RAD
    assert physics_step(config, RADIUS) == config.timestep_s


@pytest.mark.parametrize("slip, speed", [(0.99, 100.0), (0.999, 100.0), (0.999, 1500.0),
                                         (0.9998, 100.0)])
def test_a_fast_wheel_turns_at_most_the_bound_a_step(slip, speed):
    config = RigConfig(slip=slip, speed_mm_s=speed)
    rate = wheel_rate(config, RADIUS)
    assert rate == pytest.approx(speed / 1000 / (RADIUS * (1 - slip)), rel=1e-12)
    assert physics_step(config, RADIUS) == MAX_TURN_PER_STEP_RAD / rate


@pytest.mark.parametrize("slip", [0.9999, 0.99999, 0.999999])
def test_a_slip_beyond_the_rig_s_reach_is_refused_saying_why(slip):
    steps = RigConfig().length_m / (RADIUS * (1 - slip) * MAX_TURN_PER_STEP_RAD)
    assert steps > MAX_STEPS_PER_PASS
    with pytest.raises(ValueError, match=r"steps a pass, more than 2e\+06; the rig runs slips "
                                         r"up to 0\.9998\d, at any speed"):
        physics_step(RigConfig(slip=slip), RADIUS)


def test_the_command_refuses_it_in_one_line_before_any_run():
    out = rover_sim("wheel-rig", "--load-n", "64", "--slip", "0.1,0.9999", "--out", "unused")
    lines = out.stderr.strip().splitlines()
    assert out.returncode == 2 and len(lines) == 1, out.stderr
    assert "slip 0.9999 spins the wheel at 9009 rad/s" in lines[0] and "slip +0.100" not in \
        out.stderr


def test_at_slip_0_999_the_wheel_stays_in_the_track_s_sand():
    """The issue's case at 0.999 (the sand carried 14.5 N of 64): on the track's 2 cm layer the
    spinning wheel digs to the floor, as at slip 0.9, and the sand still carries its share."""
    soil = SoilConfig(preset="track")
    fast = run_rig(RigConfig(soil=soil, load_n=64.0, slip=0.999))
    slower = run_rig(RigConfig(soil=soil, load_n=64.0, slip=0.9))
    assert fast["timestep_s"] < 1e-4 and slower["timestep_s"] == 0.001
    print({k: round(fast[k], 4) for k in ("sinkage_m", "normal_load_n", "floor_load_n")})
    assert 0.01 < fast["sinkage_m"] <= 0.0201  # in the 2 cm layer, not above it
    assert fast["sinkage_m"] == pytest.approx(slower["sinkage_m"], rel=0.25)
    assert fast["normal_load_n"] == pytest.approx(slower["normal_load_n"], rel=0.25)
    assert fast["drawbar_pull_n"] > 0.5 * slower["drawbar_pull_n"] > 0
    assert fast["floor_load_n"] > 0.2 * 64.0


def test_the_rig_takes_friction_in_the_user_s_word_too():
    import argparse
    import math

    from cli.wheel_rig import soil_from_args

    soil = soil_from_args(argparse.Namespace(soil="lete-sand", set=["friction=0.6"]))
    assert soil.preset == "lete-sand" and soil.friction_angle_deg == math.degrees(math.atan(0.6))
    with pytest.raises(ValueError, match=r"^--set friction: friction must be"):
        soil_from_args(argparse.Namespace(soil="track", set=["friction=2"]))
    with pytest.raises(ValueError, match="set the same parameter"):
        soil_from_args(argparse.Namespace(soil="track", set=["friction=0.6",
                                                             "friction_angle_deg=30"]))


def test_out_with_one_slip_is_refused_not_ignored(tmp_path):
    """--out holds a list's curves; with one slip it was silently ignored (exit 0, no files)."""
    out = tmp_path / "rig"
    done = rover_sim("wheel-rig", "--load-n", "64", "--slip", "0.2", "--out", out)
    assert done.returncode == 2, done.stderr
    assert done.stderr.splitlines() == [
        f"rover-sim wheel-rig: error: --out {out}: only with a list of slips (--slip "
        "0,0.1,0.2), whose curves it holds; one slip's result is printed"]
    assert not out.exists()


def test_a_list_without_out_is_one_line_before_any_notice():
    """The missing --out is said alone, not after a fast slip's step notice."""
    done = rover_sim("wheel-rig", "--load-n", "64", "--slip", "0.1,0.999")
    assert done.returncode == 2, done.stderr
    assert done.stderr.splitlines() == [
        "rover-sim wheel-rig: error: a list of slips writes curves: give --out DIR"]


@pytest.mark.parametrize(("args", "line"), [
    (["--load-n", "0", "--slip", "0.1"],
     "--load-n: load_n must be a finite number in [5, 2000] N, got 0.0"),
    (["--load-n", "64", "--slip", "0.1,1.5"],
     "--slip: slip must be a finite number in (-1, 1), got 1.5"),
    (["--load-n", "64", "--slip", "0.1", "--slip-angle-deg", "95"],
     "--slip-angle-deg: slip_angle_deg must be a finite number in [-60, 60] deg, got 95.0"),
    (["--load-n", "64", "--slip", "0.1", "--passes", "0"],
     "--passes: passes must be an integer in [1, 20], got 0"),
])
def test_a_bad_rig_value_names_the_option_typed(args, line):
    """Each refusal names the option (--load-n) beside the parameter, as `rover-sim run` does."""
    done = rover_sim("wheel-rig", *args, "--json")
    assert done.returncode == 2, done.stderr
    assert done.stderr.splitlines() == [f"rover-sim wheel-rig: error: {line}"]
