"""The compiled scene and its stepping, in dm_control's spirit (``Physics``).

``Physics`` owns the MuJoCo model and data of one run, steps it one control period at a time and
offers named read-outs, so that callers never index raw arrays: the live views the 100 Hz loop
needs (wheel angles, chassis pose, body yaw rate) and ``decode`` of stored sensor snapshots for
everything else. ``check_divergence`` is the one test of a diverged simulation, raising
``PhysicsError`` (dm_control's names).
"""

from __future__ import annotations

import math
import os
import tempfile

import mujoco
import numpy as np

from rover_sim.config import RunConfig
from rover_sim.model import wheel_geometry
from rover_sim.robots import robot
from rover_sim.soil.attach import RutGrid, decode_soil, soil_columns

#: MuJoCo's signs of a diverged simulation (it resets the state itself after these).
_BAD_STATE = [int(mujoco.mjtWarning.mjWARN_BADQPOS), int(mujoco.mjtWarning.mjWARN_BADQVEL),
              int(mujoco.mjtWarning.mjWARN_BADQACC)]
#: MuJoCo's warning texts of this process, newest last (see ``_collect_mujoco_warnings``).
MUJOCO_MESSAGES: list[str] = []


class PhysicsError(RuntimeError):
    """The simulation diverged (a non-finite state, or MuJoCo had to reset a bad one)."""


def _collect_mujoco_warnings() -> None:
    """Keep MuJoCo's warnings (bad QACC, ...) instead of printing them to stderr and writing
    MUJOCO_LOG.TXT into the working directory: a diverged run is reported in one line of its
    own (``Physics.check_divergence``). Left alone if the user installed a handler."""
    if mujoco.get_mju_user_warning() is None:
        def keep(message: str) -> None:
            MUJOCO_MESSAGES.append(str(message))
            del MUJOCO_MESSAGES[:-20]

        mujoco.set_mju_user_warning(keep)


def _strided(indices: list[int]) -> slice:
    """Equally spaced indices as a slice (so that indexing gives a view), else ValueError."""
    step = indices[1] - indices[0]
    if step <= 0 or any(b - a != step for a, b in zip(indices, indices[1:], strict=False)):
        raise ValueError(f"model layout: indices {indices} are not equally spaced")
    return slice(indices[0], indices[-1] + 1, step)


class Physics:
    """The compiled scene with named read-outs. Wheel arrays are ordered as the robot's wheels
    (``RunConfig.wheels``: left then right, front to back).

    Args:
      spec: from ``rover_sim.model.build_spec``; compiled here.
      config: the run's configuration (control rate).
      rut_grid: the layout of the soil's rut grid (``build_spec``'s), for :meth:`ruts`.
    """

    def __init__(self, spec: mujoco.MjSpec, config: RunConfig, rut_grid: RutGrid):
        _collect_mujoco_warnings()
        self.spec = spec
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.nstep = config.physics_steps_per_control
        self.robot = robot(config.robot)
        self.wheels = self.robot.wheels
        self.geometry = wheel_geometry(self.model, self.robot)
        self._tyre_radii = np.array(self.geometry.tyre_radii_m)  # each tyre's own: true slip
        self.rut_grid = rut_grid
        self._bind_sensors()
        mujoco.mj_forward(self.model, self.data)
        self._yaw_unwrapped = 0.0
        self._yaw_last = 0.0

    def _bind_sensors(self) -> None:
        """Column ranges of every sensor, and live views into MuJoCo's arrays (no copies, no
        fancy indexing in the control loop)."""
        m, d = self.model, self.data

        def adr(name: str, dim: int) -> slice:
            sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, name)
            if sid < 0:
                raise ValueError(f"model has no sensor {name!r}")
            return slice(int(m.sensor_adr[sid]), int(m.sensor_adr[sid]) + dim)

        def columns(prefix: str, dim: int = 1) -> slice:
            return _strided([adr(f"{prefix}_{w}", dim).start for w in self.wheels])

        self._gyro, self._pos, self._quat = adr("gyro", 3), adr("chassis_pos", 3), adr(
            "chassis_quat", 4)
        self._clock = adr("clock", 1).start
        self._angle_cols, self._rate_cols = columns("angle"), columns("rate")
        self._hub_cols = columns("hubvel", 3)  # x component: along the wheel's rolling direction
        self._steer_cols = columns("steer") if self.robot.steered else None
        self._soil_cols = soil_columns(m)
        s = d.sensordata
        self._angles = s[self._angle_cols]
        self._gyro_z = s[self._gyro.start + 2 : self._gyro.start + 3]
        # pose's read-outs as memoryviews: their tolist is the plainest C path to Python floats
        self._quat_now = memoryview(s[self._quat])
        self._xy_now = memoryview(s[self._pos.start : self._pos.start + 2])
        n = len(self.wheels)
        self._ctrl = d.ctrl[:n]  # the drive motors, in wheel order
        self._steer = d.ctrl[n:2 * n] if self.robot.steered else None  # the steering servos

    # --- stepping -----------------------------------------------------------------------------
    def control_step(self, u: np.ndarray, nstep: int | None = None) -> None:
        """Apply motor commands u (n,) in [-1, 1] and advance one control period (or ``nstep``
        physics steps: one cycle of a wheel servo faster than the control rate)."""
        self._ctrl[:] = u
        mujoco.mj_step(self.model, self.data, self.nstep if nstep is None else nstep)

    def advance(self, nstep: int) -> None:
        """Advance ``nstep`` physics steps with the controls as they are (a firmware plugin in
        the model sets the motors' inside each step)."""
        mujoco.mj_step(self.model, self.data, nstep)

    def steer(self, angles: np.ndarray) -> None:
        """Command every wheel's steering servo to an angle (n,), rad (0 = straight ahead;
        robots with steered wheels only)."""
        if self._steer is None:
            raise ValueError(f"the {self.robot.name} has no steered wheels")
        self._steer[:] = angles

    def check_divergence(self) -> None:
        """PhysicsError once the state is not finite or MuJoCo had to reset a bad state."""
        d = self.data
        bad = d.warning.number[_BAD_STATE].any()
        if bad or not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            raise PhysicsError(f"physics diverged at t = {d.time:.2f} s (MuJoCo: "
                               f"{', '.join(self.warnings()) or 'non-finite state'})")

    def warnings(self) -> list[str]:
        """Names of MuJoCo warnings raised so far (empty when the physics is healthy)."""
        return [mujoco.mjtWarning(i).name for i, n in enumerate(self.data.warning.number) if n]

    # --- snapshots: the logging path of the control loop ------------------------------------
    @property
    def snapshot_size(self) -> int:
        """Length of one snapshot row (MuJoCo's ``nsensordata``)."""
        return int(self.model.nsensordata)

    @property
    def snapshot_view(self) -> np.ndarray:
        """(snapshot_size,) live read-only view of every sensor reading: ``rows[k] = view``
        copies one snapshot with a single C call; :meth:`decode` turns a stack of rows into
        named read-outs."""
        return _readonly(self.data.sensordata)

    def decode(self, rows: np.ndarray) -> dict[str, np.ndarray]:
        """Named read-outs of (n, snapshot_size) snapshots: ``pos`` (n, 3) and ``quat`` (n, 4,
        w x y z) of the chassis in the world frame, ``yaw`` (n,) wrapped to (-pi, pi],
        ``angles``, ``rates``, ``hub_x`` (hub ground speed along the wheel's rolling direction,
        m/s), ``steer`` (steering angles, rad; robots with steered wheels), ``slip``, each
        (n, n_wheels) with the robot's wheels in its order (4 on the Pioneer AT, 6 on the
        rocker-bogie), ``gyro_z`` (n,), ``clock`` (n,), the simulation time the row's readings
        describe, s, and the soil's per-wheel read-outs ``soil_<name>`` (n, n_wheels) for the
        names of ``rover_sim.soil.attach.SENSOR_COLUMNS``: normal load, longitudinal and lateral
        force (N), torque (N m), sinkage (m), slip ratio and slip angle (rad) as the soil saw
        them."""
        rows = np.atleast_2d(rows)
        w, qx, qy, qz = (rows[:, self._quat.start + i] for i in range(4))
        out = {
            "pos": rows[:, self._pos].copy(),
            "quat": rows[:, self._quat].copy(),
            "yaw": np.arctan2(2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz)),
            "angles": rows[:, self._angle_cols].copy(),
            "rates": rows[:, self._rate_cols].copy(),
            "hub_x": rows[:, self._hub_cols].copy(),
            **({"steer": rows[:, self._steer_cols].copy()} if self._steer_cols else {}),
            "gyro_z": rows[:, self._gyro.start + 2].copy(),
            "clock": rows[:, self._clock].copy(),
        }
        out["slip"] = slip_ratio(out["rates"] * self._tyre_radii, out["hub_x"])
        out.update({f"soil_{k}": v for k, v in decode_soil(rows, self._soil_cols).items()})
        return out

    def ruts(self) -> np.ndarray:
        """The plastic sinkage the wheels have left so far, m, (ny, nx) over the rut grid."""
        return self.rut_grid.read(self.model, self.data)

    # --- live read-outs of the control loop ---------------------------------------------------
    @property
    def time(self) -> float:
        """MuJoCo's simulation time, s (the state's time)."""
        return float(self.data.time)

    @property
    def sensor_time(self) -> float:
        """The time the sensor readings describe, s: MuJoCo evaluates sensors at the start of a
        step, so after ``mj_step`` this is one physics step before :attr:`time`."""
        return float(self.data.sensordata[self._clock])

    @property
    def wheel_angles_view(self) -> np.ndarray:
        """(n_wheels,) live read-only view of the driven wheels' hinge positions, rad (left
        wheels first, as the robot lists them; changes as MuJoCo steps)."""
        return _readonly(self._angles)

    def body_rate_z(self) -> float:
        """Yaw rate about the chassis z axis at the IMU, rad/s (what a strapdown gyro sees)."""
        return self._gyro_z.item()

    def pose(self) -> tuple[float, float, float]:
        """(x, y, yaw) of the chassis in the world frame; yaw unwrapped (accumulated) rad."""
        w, qx, qy, qz = self._quat_now.tolist()  # Python floats: cheaper arithmetic
        yaw = _atan2(2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        self._yaw_unwrapped += (yaw - self._yaw_last + _PI) % _TWO_PI - _PI
        self._yaw_last = yaw
        x, y = self._xy_now.tolist()
        return x, y, self._yaw_unwrapped

    @property
    def steer_ctrl(self) -> np.ndarray | None:
        """(n,) live view of the steering servos' ctrl, rad (what :meth:`steer` writes; None
        without steered wheels): the compiled operator's."""
        return self._steer

    def pose_addresses(self) -> tuple[int, int]:
        """sensordata addresses of :meth:`pose`'s read-outs: the chassis quaternion (w x y z)
        and position (the compiled operator's, ``rover_sim.firmware.operator``)."""
        return self._quat.start, self._pos.start

    @property
    def yaw_unwrapping(self) -> tuple[float, float]:
        """:meth:`pose`'s state: the unwrapped yaw and the last wrapped one, rad."""
        return self._yaw_unwrapped, self._yaw_last

    @yaw_unwrapping.setter
    def yaw_unwrapping(self, values: tuple[float, float]) -> None:
        self._yaw_unwrapped, self._yaw_last = (float(v) for v in values)

    def to_xml(self) -> str:
        """The model exactly as run, loadable by ``mujoco.MjModel.from_xml_path``: MuJoCo's XML
        writer (``mj_saveXML``) on the spec compiled in ``__init__`` (not changed since), through
        a temporary file. ``MjSpec.to_xml`` gives the same text at 2-2.5x the time: it compiles
        the spec again and runs the writer twice (``mj_saveXMLString``, once for the size)."""
        with tempfile.TemporaryDirectory(prefix="rover-sim-model-") as tmp:
            path = os.path.join(tmp, "model.xml")
            self.spec.to_file(path)
            with open(path, encoding="utf-8") as f:
                return f.read()


_atan2, _PI, _TWO_PI = math.atan2, math.pi, 2.0 * math.pi  # pose's, one look-up each


def _readonly(a: np.ndarray) -> np.ndarray:
    view = a.view()
    view.flags.writeable = False
    return view


def slip_ratio(rim_speed: np.ndarray, hub_speed: np.ndarray) -> np.ndarray:
    """s = (omega r - v) / max(|omega r|, |v|, 1 mm/s): > 0 slip (spin), < 0 skid (drag), in
    [-2, 2]; speeds in m/s, any matching shapes."""
    den = np.maximum(np.maximum(np.abs(rim_speed), np.abs(hub_speed)), 1e-3)
    return (rim_speed - hub_speed) / den
