"""The operator stand-in and the paper's paths, closed around a kinematic unicycle at 100 Hz."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rover_sim.driver import Driver, DriverConfig, DriverState
from rover_sim.paths import PATHS, WINDING_LENGTH_M, Path, make_path

DT = 0.01  # control step, s (100 Hz, as in the simulator)
SPEEDS = (0.05, 0.2, 0.6, 1.5)  # m/s: both ends of the 50-1500 mm/s range and two in between
# (actual speed / commanded speed, actual yaw rate / commanded yaw rate, first-order lag of the
# actual rates behind the command in s): an ideal unicycle, a sliding skid-steer on sand, and the
# same with a 0.2 s response lag (drive-train and wheel-sand dynamics the driver cannot see).
ROBOTS = {"ideal": (1.0, 1.0, 0.0), "sliding": (0.85, 0.70, 0.0), "lagging": (0.85, 0.70, 0.2)}


def drive(path: Path, speed: float, v_gain: float, w_gain: float, lag_s: float = 0.0) -> dict:
    """Close the loop: Driver -> unicycle (Euler at DT) -> true pose -> Driver, until done."""
    driver = Driver(path, speed, DriverConfig())
    x = y = yaw = 0.0
    va = wa = 0.0
    t = 0.0
    travelled = 0.0
    max_abs_y = 0.0
    steps = 0
    alpha = 1.0 if lag_s == 0.0 else DT / (lag_s + DT)  # discrete first-order lag
    while True:
        v, omega, done = driver.command(x, y, yaw, t)
        assert v >= 0.0, "the driver must never reverse"
        if done:
            break
        va += alpha * (v_gain * v - va)
        wa += alpha * (w_gain * omega - wa)
        x += va * math.cos(yaw) * DT
        y += va * math.sin(yaw) * DT
        yaw += wa * DT
        travelled += va * DT
        max_abs_y = max(max_abs_y, abs(y))
        t += DT
        steps += 1
        assert steps < 1_000_000, "runaway loop"
    ex, ey = path.end_point
    return {
        "driver": driver,
        "end_error": math.hypot(x - ex, y - ey),
        "max_abs_y": max_abs_y,
        "travelled": travelled,
        "t": t,
    }


# The lagging robot is driven up to the paper's fastest run, 600 mm/s: at 1.5 m/s its 0.2 s lag is
# 0.3 m of travel, as long as the lookahead, and on the winding path's 0.76 m-radius turns (3 m/s^2
# of lateral acceleration, beyond what a skid-steer holds on sand) pure pursuit then overshoots by
# ~7 cm and still ends ~1.5 cm off. The brief's two robots are run at all four speeds.
CASES = [
    (name, speed, robot)
    for name in sorted(PATHS)
    for speed in SPEEDS
    for robot in ROBOTS
    if not (robot == "lagging" and speed > 0.6)
]


@pytest.mark.parametrize(("name", "speed", "robot"), CASES)
def test_stops_within_2cm_of_end_point(name: str, speed: float, robot: str) -> None:
    path = make_path(name)
    r = drive(path, speed, *ROBOTS[robot])
    driver = r["driver"]
    assert driver.state is DriverState.DONE and driver.settled
    assert not driver.timed_out and not driver.overshot
    # Paper, Section 3: "consistently ... within a circle of 2 cm radius around the End Point".
    assert r["end_error"] < 0.02
    # 0.75 m: the robot (~0.5 m wide) keeps clear of the 2 m track's edges (1 m from centre).
    assert r["max_abs_y"] <= 0.75
    # Driven distance within 2 % of the path length (pure pursuit cuts corners a little).
    assert r["travelled"] == pytest.approx(path.length_m, rel=0.02)
    # The run ends in reasonable time (well before the timeout).
    assert r["t"] < driver.timeout_s


def test_winding_path_geometry() -> None:
    path = make_path("winding")
    assert path.length_m == pytest.approx(WINDING_LENGTH_M, abs=0.05)  # paper: "~11.2 m"
    np.testing.assert_allclose(path.points[0], [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(path.end_point, [10.0, 0.0], atol=1e-9)
    assert abs(path.heading_at(0.0)) < 1e-3 and abs(path.heading_at(path.length_m)) < 1e-3
    assert np.max(np.abs(path.points[:, 1])) <= 0.70
    curvature = np.abs(np.gradient(path.headings, path.arc_length))
    assert 1.0 / curvature.max() >= 0.6  # m: followable by a skid-steer at 600 mm/s
    assert np.all(np.diff(path.points[:, 0]) > 0.0)  # always progressing towards the End Point
    crossings = np.count_nonzero(np.diff(np.sign(path.points[5:-5, 1])) != 0)
    assert 2 <= crossings <= 5  # "a few crossings" of the track, as in Figure 6


def test_straight_path_geometry() -> None:
    path = make_path("straight")
    assert path.length_m == pytest.approx(10.0, abs=1e-9)
    np.testing.assert_array_equal(path.points[:, 1], 0.0)
    assert path.end_point == (10.0, 0.0)


@pytest.mark.parametrize("name", sorted(PATHS))
def test_closest_arc_length_local_matches_global(name: str) -> None:
    path = make_path(name)
    rng = np.random.default_rng(7)
    s_true = np.sort(rng.uniform(0.0, path.length_m, 200))
    pts = path.point_at(s_true)
    normals = np.stack([-np.sin(path.heading_at(s_true)), np.cos(path.heading_at(s_true))], axis=1)
    queries = pts + rng.uniform(-0.2, 0.2, (200, 1)) * normals  # within 0.2 m of the path
    hint = 0
    for q, s in zip(queries, s_true, strict=True):
        s_local, hint = path.closest_arc_length(q, hint)
        s_global, _ = path.closest_arc_length(q)
        assert s_local == pytest.approx(s_global, abs=1e-9)
        assert s_local == pytest.approx(s, abs=2e-3)  # polyline vs. resampled curve, m


def test_point_and_heading_scalar_match_vectorised() -> None:
    path = make_path("winding")
    s = np.linspace(-1.0, path.length_m + 1.0, 301)
    vec_pts, vec_h = path.point_at(s), path.heading_at(s)
    for k, sk in enumerate(s):
        np.testing.assert_allclose(path.point_at(float(sk)), vec_pts[k], atol=1e-12)
        assert path.heading_at(float(sk)) == pytest.approx(vec_h[k], abs=1e-12)


@pytest.mark.parametrize("name", sorted(PATHS))
def test_the_loops_scalar_calls_are_the_public_ones(name: str) -> None:
    path = make_path(name)
    rng = np.random.default_rng(8)
    hint = 0
    for x, y in zip(np.sort(rng.uniform(-0.5, 10.5, 300)).tolist(),
                    rng.uniform(-0.3, 0.3, 300).tolist(), strict=True):
        s, i = path.closest_from(x, y, hint)
        assert (s, i) == path.closest_arc_length((x, y), hint)
        hint = i
    assert path.closest_from(1.0, 0.0, -5) == path.closest_arc_length((1.0, 0.0), -5)
    # Clipped to the path: its first and last vertices, exactly; a vertex at its arc length.
    assert path.point_at_float(-1.0) == tuple(path.points[0])
    assert path.point_at_float(path.length_m + 1.0) == path.end_point
    j = len(path.arc_length) // 3
    assert path.point_at_float(float(path.arc_length[j])) == tuple(path.points[j])


def test_path_arrays_are_read_only() -> None:
    path = make_path("winding")
    with pytest.raises(ValueError):
        path.points[0, 0] = 1.0


@pytest.mark.parametrize("speed", [0.0, 0.049, 1.51, -0.2, math.nan, math.inf])
def test_bad_speeds_are_refused(speed: float) -> None:
    with pytest.raises(ValueError, match="speed_m_s"):
        Driver(make_path("straight"), speed)


def test_unknown_path_is_refused_with_the_choices() -> None:
    with pytest.raises(ValueError, match="straight.*winding"):
        make_path("zigzag")


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("lookahead_min_m", 0.0),
        ("accel_m_s2", -1.0),
        ("timeout_factor", 0.5),
        ("creep_speed_m_s", math.nan),
    ],
)
def test_driver_config_validation_names_the_field(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        DriverConfig(**{field: value})


def test_overshoot_stops_without_reversing() -> None:
    # The robot is teleported past the End Point: the driver stops, flags it, never reverses.
    driver = Driver(make_path("straight"), 0.6)
    driver.command(9.0, 0.0, 0.0, 0.0)
    v, omega, done = driver.command(10.03, 0.0, 0.0, 0.01)
    assert (v, omega, done) == (0.0, 0.0, False)
    assert driver.overshot and driver.state is DriverState.SETTLING
    t = 0.01
    while not done:
        t += DT
        v, omega, done = driver.command(10.03, 0.0, 0.0, t)
        assert v == 0.0 and omega == 0.0
    assert driver.state is DriverState.DONE and t == pytest.approx(0.31, abs=0.015)
    assert driver.settled


def test_settle_timeout_ends_a_run_whose_pose_keeps_jittering() -> None:
    driver = Driver(make_path("straight"), 0.2)
    driver.command(10.0, 0.0, 0.0, 0.0)  # at the End Point: stop
    assert driver.state is DriverState.SETTLING
    t, done, k = 0.0, False, 0
    while not done:
        k += 1
        t = k * DT
        _, _, done = driver.command(10.0 + 0.001 * (k % 2), 0.0, 0.0, t)  # 0.1 m/s jitter
    assert not driver.settled
    assert t == pytest.approx(DriverConfig().settle_timeout_s, abs=0.015)


def test_timeout_when_the_robot_does_not_move() -> None:
    driver = Driver(make_path("straight"), 1.5)
    t, done = 0.0, False
    while not done:
        _, _, done = driver.command(0.0, 0.0, 0.0, t)
        t += 0.1
    assert driver.timed_out and driver.state is DriverState.TIMED_OUT
    assert t == pytest.approx(driver.timeout_s, abs=0.2)


def test_robot_far_off_the_path_ends_the_run_as_lost() -> None:
    driver = Driver(make_path("winding"), 0.6)
    assert driver.command(0.0, 0.0, 0.0, 0.0)[2] is False
    assert driver.command(0.02, 0.7, 0.0, 0.01)[2] is False  # 0.7 m off: still driving
    assert driver.command(0.04, 0.8, 0.0, 0.02) == (0.0, 0.0, True)
    assert driver.lost and driver.state is DriverState.LOST and driver.done


def test_start_ramp_limits_acceleration() -> None:
    driver = Driver(make_path("straight"), 1.5)
    vs = [driver.command(0.0, 0.0, 0.0, k * DT)[0] for k in range(50)]
    assert vs[0] == 0.0
    assert np.all(np.diff(vs) <= DriverConfig().accel_m_s2 * DT + 1e-12)
