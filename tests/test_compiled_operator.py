"""The compiled operator (rover_sim/firmware/operator.c, issue 19 item 4) against the Python one.

- Decision for decision on the poses of a run, the C operator's wheel rates, steering
  angles, done flag and driver state equal rover_sim.driver's bit for bit: the follower and the
  joystick, the straight and the winding path, four and six wheels, skid and Ackermann
  steering, runs that end at the End Point, by timeout and lost; afterwards the joystick's
  corrections and its operator stream are where the Python left them.
- A whole compiled-firmware run with the loop in C gives the Python loop's log, truth, series
  and run.json exactly; an Ackermann run decides in C only where numpy's angle functions are
  the C library's.
- The C operator's float modulo is Python's, signs of zeros included.
- A divergence inside the C loop ends the run in the Python loop's PhysicsError.
"""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest

import rover_sim.runner as runner
from rover_sim.config import RunConfig
from rover_sim.driver import DriverState, Joystick, make_driver
from rover_sim.episode import Episode, rng_for
from rover_sim.firmware import register
from rover_sim.firmware.operator import CompiledOperator, numpy_angles_are_libm
from rover_sim.model import wheel_plant
from rover_sim.paths import make_path
from rover_sim.physics import PhysicsError

#: The Driver attributes the C state mirrors (Joystick's after the follower's).
FOLLOWER = ("state", "overshot", "settled", "_hint", "_t0", "_t_prev", "_v_prev", "_pose_prev",
            "_still_since", "_stop_time", "_aim")
JOYSTICK = ("stick", "_pending", "corrections")

CASES = {  # name: (RunConfig overrides, the status the run ends in)
    "straight_follower": ({"path": "straight", "speed_mm_s": 600}, DriverState.DONE),
    "winding_joystick": ({"path": "winding", "speed_mm_s": 300, "seed": 2,
                          "driver": {"mode": "joystick"}}, DriverState.DONE),
    "six_wheels_ccc": ({"path": "winding", "speed_mm_s": 400, "robot": "rocker-bogie",
                        "controller": "ccc"}, DriverState.DONE),
    "timed_out": ({"path": "straight", "speed_mm_s": 300,
                   "driver": {"timeout_factor": 1.0, "timeout_margin_s": 0.0}},
                  DriverState.TIMED_OUT),
    "lost": ({"path": "winding", "speed_mm_s": 300, "driver": {"max_path_error_m": 0.002}},
             DriverState.LOST),
    "ackermann_joystick": ({"path": "winding", "speed_mm_s": 300, "robot": "rocker-bogie",
                            "steering": "ackermann", "driver": {"mode": "joystick"}},
                           DriverState.DONE),
}


def _config(overrides: dict) -> RunConfig:
    return RunConfig.from_dict({"controller": "pid", "firmware": "compiled", **overrides})


def _bits(a) -> bytes:
    return np.asarray(a, dtype=float).tobytes()


def _same_state(python, compiled) -> None:
    names = FOLLOWER + (JOYSTICK if isinstance(python, Joystick) else ())
    for name in names:
        want, got = getattr(python, name), getattr(compiled, name)
        assert repr(got) == repr(want), name  # repr: floats to the last bit, None, enums


def lockstep(config: RunConfig) -> tuple[object, int]:
    """Run ``config`` with the Python loop, a twin C operator deciding on every same pose
    beside it (without stepping): compared at every decision. (The Python driver at the end,
    the decisions made.)"""
    episode = Episode.build(config)
    plant = wheel_plant(episode.physics.model)
    firmware = episode.install_firmware(runner.design_gains(config, plant), plant)
    start = episode.settle(None)
    loop = runner._Loop(episode, start)
    twin = make_driver(make_path(config.path), config.speed_mm_s / 1000.0, config.driver,
                       rng=rng_for(episode.seed, "operator"))
    n, physics = len(config.wheels), episode.physics
    command, rows, steer = np.zeros(n), np.zeros_like(loop.operator_cmd), np.zeros(n)
    if config.steering == "ackermann":  # the twin's steering angles into its own array
        kinematics = {"wheel_radius": physics.geometry.wheel_radius_m,
                      "wheel_xy": physics.geometry.wheel_xy, "steer": steer}
    else:
        r, track, per_side = runner.skid_kinematics(episode)
        kinematics = {"wheel_radius": r, "track": track, "per_side": per_side}
    compiled = CompiledOperator(twin, physics, start, command, rows, dt=loop.dt,
                                operator_every=loop.operator_every,
                                check_every=loop.check_every, max_control=loop.max_control,
                                **kinematics)
    k, done, decisions = 0, False, 0
    while not done:
        done_c = compiled.decide(k)  # first: Python's pose() moves the physics' unwrapping
        rates, done = loop.decide(k)
        assert done_c == done and _bits(rows[k // loop.operator_every]) == _bits(rates), k
        assert _bits(command) == _bits(rates)
        if config.steering == "ackermann":
            assert _bits(steer) == _bits(physics.steer_ctrl), k
        _same_state(loop.driver, compiled.finish())
        firmware.command[:] = rates
        periods = 1 if done else min(loop.operator_every, loop.max_control - k)
        physics.advance(periods * physics.nstep)
        k, decisions = k + periods, decisions + 1
    if isinstance(twin, Joystick):  # the operator streams: the same next draw
        assert twin.rng.standard_normal() == loop.driver.rng.standard_normal()
    return loop.driver, decisions


@pytest.mark.parametrize("name", sorted(CASES))
def test_decisions_equal_the_python_operator_bit_for_bit(name):
    overrides, status = CASES[name]
    driver, decisions = lockstep(_config(overrides))
    assert driver.state is status
    assert decisions >= 2
    if isinstance(driver, Joystick):  # the comparison covered the sticks' moves
        assert len(driver.corrections) >= 5


def _run(config: RunConfig, in_c: bool, monkeypatch) -> runner.RunResult:
    with monkeypatch.context() as patch:
        if not in_c:
            patch.setattr(runner, "compiled_operator", lambda episode: False)
        return runner.simulate(config)


@pytest.mark.parametrize("name", ["winding_joystick", "six_wheels_ccc", "ackermann_joystick"])
def test_run_in_c_gives_the_python_loops_files(name, monkeypatch):
    config = _config(CASES[name][0])
    assert runner.compiled_operator(Episode.build(config))
    in_c, in_python = _run(config, True, monkeypatch), _run(config, False, monkeypatch)
    for part in ("log", "truth", "series"):
        a, b = getattr(in_c, part), getattr(in_python, part)
        assert a.keys() == b.keys()
        for key in a:
            assert a[key].tobytes() == b[key].tobytes(), (part, key)
    timed = {"wall_time_s", "loop_wall_time_s"}
    assert {k: v for k, v in in_c.info.items() if k not in timed} == {
        k: v for k, v in in_python.info.items() if k not in timed}
    assert in_c.model_xml == in_python.model_xml


def test_ackermann_runs_in_c_where_numpys_angles_are_the_c_librarys(monkeypatch):
    """An Ackermann run decides in C where numpy's angle functions give the C library's bits
    (as here: the lockstep case above depends on it), else in Python; either gives the same
    run."""
    config = _config(CASES["ackermann_joystick"][0])
    episode = Episode.build(config)
    assert numpy_angles_are_libm(len(config.wheels))
    assert runner.compiled_operator(episode)
    monkeypatch.setattr(runner, "numpy_angles_are_libm", lambda n: False)
    assert not runner.compiled_operator(episode)
    assert runner.compiled_operator(Episode.build(_config(CASES["six_wheels_ccc"][0])))


@pytest.mark.parametrize("x", [5.0, -5.0, 0.0, -0.0, 2 * math.pi, -2 * math.pi, 1e-300,
                               -1e-300, 7.0e15, math.pi])
@pytest.mark.parametrize("divisor", [2.0 * math.pi, -2.0 * math.pi])
def test_float_modulo_is_pythons(x, divisor):
    """The C operator's modulo (the yaw wraps of Physics.pose and Driver._settle) is Python's
    float %: the divisor's sign, and the zero's sign as Python gives it."""
    py_mod = register().rover_operator_py_mod
    py_mod.restype, py_mod.argtypes = ctypes.c_double, [ctypes.c_double, ctypes.c_double]
    assert repr(py_mod(x, divisor)) == repr(x % divisor)


def test_divergence_inside_the_c_loop_is_a_physics_error(monkeypatch):
    """MuJoCo's warning, raised inside an mj_step that C calls, reaches the Python handler and
    the run ends in one PhysicsError, as the Python loop's does."""
    drive = CompiledOperator.drive

    def spoiled(self, k):
        if k > 300:
            self._data.qvel[:] = np.nan
        return drive(self, k)

    monkeypatch.setattr(CompiledOperator, "drive", spoiled)
    with pytest.raises(PhysicsError, match="mjWARN_BADQVEL"):
        runner.simulate(_config({"path": "straight", "speed_mm_s": 500}))
