"""The six-wheel rocker-bogie rover through the whole testbed: runs, files, the rules with
commanded shares, the environment and the reproduction (models/rocker_bogie's own tests check
the model on a hard floor)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import odometry
from conftest import rover_sim as _cli
from experiments.evaluation import encoder_log, run_statistics
from rover_sim.config import RunConfig
from rover_sim.runner import simulate

SIX = ("lf", "lm", "lb", "rf", "rm", "rb")


@pytest.fixture(scope="module")
def ackermann():
    return simulate(RunConfig(robot="rocker-bogie", steering="ackermann", path="winding",
                              speed_mm_s=400.0, seed=5))


@pytest.fixture(scope="module")
def skid():
    return simulate(RunConfig(robot="rocker-bogie", path="winding", speed_mm_s=400.0, seed=5))


def test_both_steering_modes_reach_the_end_point(ackermann, skid):
    for result in (ackermann, skid):
        assert result.info["status"] == "stopped" and not result.info["mujoco_warnings"]
        assert result.info["end_point_distance_m"] < 0.1
        assert tuple(result.info["wheels"]) == SIX
        assert [k for k in result.log if k in SIX] == list(SIX)


def test_skid_steering_holds_the_wheels_straight_and_ackermann_steers_them(ackermann, skid):
    # held at zero by their servos against the scrub of the skid turns: within a degree
    assert max(np.abs(skid.truth[f"steer_{w}"]).max() for w in SIX) < 0.02
    front, middle = (np.abs(ackermann.truth[f"steer_{w}"]).max() for w in ("lf", "lm"))
    assert front > 0.3 and middle < 0.05  # front wheels turn into the curve, the middle stays


def test_ackermann_logs_carry_the_commanded_shares(ackermann, tmp_path):
    from rover_sim.run_files import write_run

    run = write_run(ackermann, tmp_path / "run")
    log = odometry.read_log(run / "log.csv")
    assert log.left_names == SIX[:3] and log.left_shares is not None
    np.testing.assert_allclose(log.left_shares[1:].mean(axis=1), 1.0, atol=1e-9)  # of the mean
    # the outer front wheel of a turn is commanded faster than its side's middle wheel
    assert log.left_shares[:, 0].max() > 1.05
    plain = odometry.from_arrays(log.t, log.gyro_z, log.left, log.right)
    assert sum(odometry.effectiveness_s(log)) < sum(odometry.effectiveness_s(plain))


def test_statistics_and_scores_cover_six_wheels(ackermann):
    stats = run_statistics(ackermann.log, ackermann.truth, ackermann.info)
    assert 0 <= stats["one_slips_other_tracks"] <= 1
    for key in ("er1_precision", "er1_recall", "fewest_precision", "fewest_recall"):
        assert 0 <= stats[key] <= 1 or np.isnan(stats[key]), key
    elog = encoder_log(ackermann.log)
    assert elog.left.shape[1] == 3 and elog.left_shares is not None


def test_the_environment_takes_the_robot():
    from rover_sim.env import RoverEnv

    env = RoverEnv(robot="rocker-bogie")
    assert env.action_spec().shape == (12,) and env.observation_spec()["encoder_counts"].shape \
        == (6,)
    env.reset()
    command = np.concatenate([np.full(6, 0.6), np.full(6, 0.3)])
    for _ in range(60):
        ts = env.step(command)
    counts = ts.observation["encoder_counts"]
    assert (counts > 100).all()  # every wheel turned forward
    steer = env.physics.decode(env.physics.snapshot_view.copy())["steer"][0]
    np.testing.assert_allclose(steer, 0.3, atol=0.05)  # the servos reached the command
    with pytest.raises(ValueError, match=r"shape \(12,\)"):
        env.step(np.zeros(6))


def test_the_pioneer_refuses_ackermann_steering(tmp_path):
    out = _cli("run", "--steering", "ackermann", "--path", "winding", "--speed", "300",
               "--out", str(tmp_path / "r"))
    assert out.returncode == 2 and out.stderr.count("\n") == 1
    assert "needs steered wheels" in out.stderr and not (tmp_path / "r").exists()


def test_reproduce_runs_the_paper_on_six_wheels(tmp_path):
    out = tmp_path / "six"
    result = _cli("reproduce", "--smoke", "--quiet", "--robot", "rocker-bogie", "--out", str(out))
    assert result.returncode == 0, result.stderr
    data = json.loads((out / "results.json").read_text())
    assert data["robot"] == "rocker-bogie" and len(data["claims"]) == 6
    assert "90 s" in data["claims"][5]["text"]
    speeds = {r["speed_mm_s"] for r in data["table1"]}
    assert max(speeds) == 600.0  # the paper's 1500 mm/s run at the rover's top speed
    assert (out / "mechanism_slip_detection.png").is_file()


def test_reproduce_names_the_steering_option_for_a_robot_without_steered_wheels(tmp_path):
    """As `rover-sim run` says it (--steering: ...); reproduce said the library's words alone."""
    out = _cli("reproduce", "--steering", "ackermann", "--robot", "rocker-bogie,pioneer-at",
               "--out", str(tmp_path / "r"))
    assert out.returncode == 2, out.stderr
    assert out.stderr.splitlines() == [
        "rover-sim reproduce: error: --steering: steering 'ackermann' needs steered wheels; the "
        "pioneer-at is skid-steered only (steering = skid)"]
    assert list(tmp_path.iterdir()) == []
