"""The operator's loop in C: ``operator.c`` (see ``operator.h``), the host's side of it.

For a run with the compiled firmware, ``rover_sim.runner`` hands its whole closed loop to the
firmware library (an Ackermann run where ``numpy_angles_are_libm``). :class:`CompiledOperator`
copies the run's driver (``rover_sim.driver.Driver`` or ``Joystick``, its constants and state),
the start frame, the path and the loop's sizes into the C struct;
:meth:`CompiledOperator.drive` runs the decisions and the ``mj_step`` calls between them in C
until the next divergence check (one call a simulated second); :meth:`CompiledOperator.finish`
writes the final state back into the Python driver and ``Physics``' yaw unwrapping, as if the
Python loop had run. The Python driver stays the reference; ``tests/test_compiled_operator.py``
holds the two equal bit for bit.

The joystick's reaction times are the run's operator stream's normals, drawn up front in the
order the Python draws them one at a time (numpy gives the same values either way).
"""

from __future__ import annotations

import ctypes
import math
from functools import cache

import numpy as np

from rover_sim.driver import REACTION_TIME_S, Driver, DriverState, Joystick
from rover_sim.firmware import register

_D, _I, _P = ctypes.c_double, ctypes.c_int, ctypes.POINTER(ctypes.c_double)
#: The states in the C enum's order (operator.h): DriverState's.
STATES = tuple(DriverState)


class OperatorStruct(ctypes.Structure):
    """operator.h's ``Operator``, field for field (``rover_operator_size`` checks the size)."""

    _fields_ = [
        ("xs", _P), ("ys", _P), ("s", _P), ("npoints", _I),
        ("quat_adr", _I), ("pos_adr", _I),
        *((name, _D) for name in ("x0", "y0", "yaw0", "cos0", "sin0", "yaw_unwrapped",
                                  "yaw_last", "speed", "timeout", "stop_tolerance",
                                  "two_brake", "approach_gain", "creep", "accel",
                                  "lookahead_base", "lookahead_time", "lookahead_min",
                                  "lookahead_max", "length", "zone_start", "max_err2",
                                  "end_x", "end_y", "end_dx", "end_dy", "still_speed",
                                  "still_yaw_rate", "settle_time", "settle_timeout")),
        ("joystick", _I), ("speed_steps", _I),
        *((name, _D) for name in ("preview_time", "dead_band", "steer_step", "reaction_time",
                                  "reaction_sd", "reaction_low", "reaction_high")),
        ("normals", _P), ("nnormals", _I), ("normals_used", _I),
        ("corrections", _P), ("corrections_cap", _I), ("ncorrections", _I),
        *((name, _I) for name in ("state", "started", "hint", "overshot", "settled",
                                  "pending")),
        *((name, _D) for name in ("t0", "t_prev", "v_prev", "prev_x", "prev_y", "prev_yaw",
                                  "still_since", "stop_time", "aim_lateral", "aim_dist2",
                                  "stick_v", "stick_omega", "pending_seen", "pending_move",
                                  "pending_v", "pending_omega", "dt")),
        ("operator_every", _I), ("nstep", _I), ("check_every", _I), ("max_control", _I),
        ("wheel_radius", _D), ("track", _D), ("n", _I), ("per_side", _I),
        ("command", _P), ("operator_cmd", _P), ("operator_rows", _I),
        ("ackermann", _I), ("wheel_x", _P), ("wheel_y", _P), ("steer", _P),
    ]


#: The wheels the C operator holds at most (firmware.h's FW_MAX_WHEELS).
MAX_WHEELS = 8


def _pointer(a: np.ndarray):
    return a.ctypes.data_as(_P)


@cache
def _library():
    """The firmware library, its operator's signatures set, checked against the twin."""
    lib = register()
    lib.rover_operator_drive.argtypes = [ctypes.c_void_p, ctypes.c_void_p,
                                         ctypes.POINTER(OperatorStruct), _I, ctypes.POINTER(_I)]
    lib.rover_operator_decide.argtypes = [ctypes.c_void_p, ctypes.POINTER(OperatorStruct), _I]
    if lib.rover_operator_size() != ctypes.sizeof(OperatorStruct):
        raise ImportError("the firmware library's operator differs from its host's twin: "
                          "rebuild it (pip install -e .)")
    return lib


@cache
def numpy_angles_are_libm(n: int) -> bool:
    """Whether numpy's arctan2, cos and sin on (n,) arrays, as controllers.AckermannKinematics
    calls them, give the C library's bits on this machine (what Python's math and the C
    operator call). numpy may use its own vectorised routines on some processors; then an
    Ackermann run decides in Python, so that either loop gives the same bytes."""
    rng = np.random.default_rng(0)
    for _ in range(256):
        vy, vx = rng.uniform(-2.0, 2.0, (2, n))
        delta = np.arctan2(vy, vx)
        cos, sin = np.cos(delta).tolist(), np.sin(delta).tolist()
        for j, d in enumerate(delta.tolist()):
            if (d, cos[j], sin[j]) != (math.atan2(vy[j], vx[j]), math.cos(d), math.sin(d)):
                return False
    return True


class CompiledOperator:
    """A run's driver and loop as ``operator.c``'s struct, for ``run_loop_compiled``.

    Args:
      driver: the run's operator, as ``make_driver`` built it (not yet commanded).
      physics: the run's ``Physics`` (its pose sensors and yaw unwrapping).
      start: the start frame (``x``, ``y``, ``yaw``; its cos and sin as ``relative`` uses).
      command: the firmware's command slots (``Firmware.command``).
      operator_cmd: the loop's (rows, n) record of the decisions' wheel rates.
      loop: dt (control period, s), operator_every, check_every, max_control;
      kinematics: wheel radius, m, and either skid steering's firmware track, m, and wheels a
        side, or Ackermann steering's wheel contact points ``wheel_xy`` (n, 2), m, in the body
        frame and the steering servos' ctrl ``steer`` (n,).
    """

    def __init__(self, driver: Driver, physics, start, command: np.ndarray,
                 operator_cmd: np.ndarray, *, dt: float, operator_every: int,
                 check_every: int, max_control: int, wheel_radius: float,
                 track: float = 0.0, per_side: int = 0, wheel_xy: np.ndarray | None = None,
                 steer: np.ndarray | None = None):
        self._lib = _library()
        if driver.state is not DriverState.DRIVING or driver._t0 is not None:
            raise ValueError("the compiled operator starts from a driver not yet commanded")
        self.driver, self.physics = driver, physics
        self._model, self._data = physics.model, physics.data
        op = self.op = OperatorStruct()
        self._keep: list[np.ndarray] = []  # the arrays the struct points into, kept with it
        self._set_path(driver.path)
        op.quat_adr, op.pos_adr = physics.pose_addresses()
        op.x0, op.y0, op.yaw0 = start.x, start.y, start.yaw
        op.cos0, op.sin0 = start._cos, start._sin
        op.yaw_unwrapped, op.yaw_last = physics.yaw_unwrapping
        self._set_follower(driver)
        if isinstance(driver, Joystick):
            self._set_joystick(driver, rows=operator_cmd.shape[0])
        op.state, op.hint = STATES.index(DriverState.DRIVING), -1
        op.still_since = np.nan  # Driver's None: not yet stopped
        op.dt, op.operator_every, op.check_every, op.max_control = (
            dt, operator_every, check_every, max_control)
        op.nstep = physics.nstep
        op.wheel_radius, op.track, op.per_side = wheel_radius, track, per_side
        self._set_outputs(command, operator_cmd, wheel_xy, steer)

    def _set_path(self, path) -> None:
        self._keep += [np.ascontiguousarray(a, dtype=float) for a in
                       (path.points[:, 0], path.points[:, 1], path.arc_length)]
        op = self.op
        op.xs, op.ys, op.s = (_pointer(a) for a in self._keep[-3:])
        op.npoints = len(path.arc_length)

    def _set_outputs(self, command: np.ndarray, operator_cmd: np.ndarray,
                     wheel_xy: np.ndarray | None, steer: np.ndarray | None) -> None:
        """The arrays the decisions are written into (and Ackermann's geometry)."""
        outputs = (command, operator_cmd) if steer is None else (command, operator_cmd, steer)
        if not all(a.dtype == np.float64 and a.flags.c_contiguous and a.flags.writeable
                   for a in outputs) or operator_cmd.shape[1:] != command.shape or (
                       steer is not None and steer.shape != command.shape):
            raise ValueError("the command (n,), operator_cmd (rows, n) and steer (n,) must be "
                             "writeable C-contiguous float64 arrays")
        op, n = self.op, len(command)
        if not 4 <= n <= MAX_WHEELS:
            raise ValueError(f"the compiled operator drives 4-{MAX_WHEELS} wheels, got {n}")
        op.n = n
        op.command, op.operator_cmd = _pointer(command), _pointer(operator_cmd)
        op.operator_rows = operator_cmd.shape[0]
        if steer is not None:
            xy = np.asarray(wheel_xy, dtype=float)
            self._keep += [np.ascontiguousarray(xy[:, 0]), np.ascontiguousarray(xy[:, 1]), steer]
            op.ackermann, op.steer = 1, _pointer(steer)
            op.wheel_x, op.wheel_y = _pointer(self._keep[-3]), _pointer(self._keep[-2])

    def _set_follower(self, d: Driver) -> None:
        c, op = d.config, self.op
        op.speed, op.timeout, op.stop_tolerance = d.speed_m_s, d.timeout_s, d._stop_tolerance
        op.two_brake, op.creep, op.accel = d._two_brake, d._creep, d._accel
        op.approach_gain = d._approach_gain
        (op.lookahead_base, op.lookahead_time, op.lookahead_min,
         op.lookahead_max) = d._lookahead_law
        op.length, op.zone_start, op.max_err2 = d._length, d._zone_start, d._max_err2
        (op.end_x, op.end_y), (op.end_dx, op.end_dy) = d._end, d._end_dir
        op.still_speed, op.still_yaw_rate = c.still_speed_m_s, c.still_yaw_rate_rad_s
        op.settle_time, op.settle_timeout = c.settle_time_s, c.settle_timeout_s

    def _set_joystick(self, j: Joystick, rows: int) -> None:
        c, op = j.config, self.op
        op.joystick, op.speed_steps = 1, j._speed_steps
        op.preview_time, op.dead_band, op.steer_step = (j._preview_time, j._dead_band,
                                                        c.steer_step_rad_s)
        op.reaction_time, op.reaction_sd = c.reaction_time_s, c.reaction_time_sd_s
        op.reaction_low, op.reaction_high = REACTION_TIME_S
        # at most one reaction time a decision: the stream's first ``rows`` normals
        self._rng_start = j.rng.bit_generator.state
        self._normals = j.rng.standard_normal(rows)
        self._corrections = np.zeros((rows, 4))
        op.normals, op.nnormals = _pointer(self._normals), rows
        op.corrections, op.corrections_cap = _pointer(self._corrections), rows

    def drive(self, k: int) -> tuple[int, bool]:
        """Decide and step from control period ``k`` until done, the bound, or the next
        divergence check's period is passed: (the period reached, done)."""
        done = _I(0)
        k = self._lib.rover_operator_drive(self._model._address, self._data._address,
                                           ctypes.byref(self.op), k, ctypes.byref(done))
        return k, bool(done.value)

    def decide(self, k: int) -> bool:
        """One decision at control period ``k``, without stepping (the tests' call)."""
        return bool(self._lib.rover_operator_decide(self._data._address,
                                                    ctypes.byref(self.op), k))

    def finish(self) -> Driver:
        """Write the C state back into the driver and the physics' yaw unwrapping; the
        driver, as the Python loop would have left it."""
        d, op = self.driver, self.op
        d.state = STATES[op.state]
        d.overshot, d.settled = bool(op.overshot), bool(op.settled)
        d._hint = op.hint if op.hint >= 0 else None
        if op.started:
            d._t0 = op.t0
        d._t_prev, d._v_prev = op.t_prev, op.v_prev
        d._pose_prev = (op.prev_x, op.prev_y, op.prev_yaw)
        d._still_since = None if np.isnan(op.still_since) else op.still_since
        d._stop_time, d._aim = op.stop_time, (op.aim_lateral, op.aim_dist2)
        if isinstance(d, Joystick):
            self._finish_joystick(d)
        self.physics.yaw_unwrapping = (op.yaw_unwrapped, op.yaw_last)
        return d

    def _finish_joystick(self, j: Joystick) -> None:
        op = self.op
        if op.normals_used > op.nnormals or op.ncorrections > op.corrections_cap:
            raise RuntimeError("the compiled joystick ran out of its reaction times")
        j.stick = (op.stick_v, op.stick_omega)
        j._pending = ((op.pending_seen, op.pending_move, op.pending_v, op.pending_omega)
                      if op.pending else None)
        j.corrections = [tuple(row) for row in self._corrections[:op.ncorrections].tolist()]
        # the stream as the Python would have left it: the normals it drew, and no more
        j.rng.bit_generator.state = self._rng_start
        j.rng.standard_normal(op.normals_used)
