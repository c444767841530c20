"""Model assembly and stepping: the Pioneer AT scene, the seeded sand track, the drive train.

``build_spec`` edits the Menagerie-style scene (``models/pioneer_at/scene.xml``) through
``mujoco.MjSpec`` — heightfield data, sand contact parameters, drive-train overrides — and
``Simulation`` owns the compiled model and data with named read-outs, in dm_control's spirit
(``Physics``): the runner asks for wheel angles, chassis pose, yaw rate; it never indexes raw
arrays itself.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from controllers.plant import WheelPlant
from rover_sim.config import WHEELS, RunConfig
from rover_sim.track import Heightfield, make_heightfield

_BAD_STATE = [int(mujoco.mjtWarning.mjWARN_BADQPOS), int(mujoco.mjtWarning.mjWARN_BADQVEL),
              int(mujoco.mjtWarning.mjWARN_BADQACC)]
MODEL_DIR = Path(__file__).resolve().parents[1] / "models" / "pioneer_at"
#: MuJoCo's warning texts of this process, newest last (see ``_collect_mujoco_warnings``).
MUJOCO_MESSAGES: list[str] = []


def _collect_mujoco_warnings() -> None:
    """Keep MuJoCo's warnings (bad QACC, ...) instead of printing them to stderr and writing
    MUJOCO_LOG.TXT into the working directory: the simulator reports a diverged run in one line
    of its own (``Simulation.warnings``). Left alone if the user installed a handler."""
    if mujoco.get_mju_user_warning() is None:
        def keep(message: str) -> None:
            MUJOCO_MESSAGES.append(str(message))
            del MUJOCO_MESSAGES[:-20]

        mujoco.set_mju_user_warning(keep)
SCENE_XML = MODEL_DIR / "scene.xml"


@dataclass(frozen=True)
class WheelGeometry:
    """Read from the compiled model: wheel radius (m), geometric track B (m), wheelbase (m)."""

    wheel_radius_m: float
    track_width_m: float
    wheelbase_m: float


def build_spec(
    config: RunConfig, track_rng: np.random.Generator, drive_rng: np.random.Generator
) -> tuple[mujoco.MjSpec, Heightfield]:
    """The scene as an ``MjSpec`` with this run's track and drive train.

    ``track_rng`` draws the heightfield, ``drive_rng`` the per-wheel gearbox friction spread.
    """
    spec = mujoco.MjSpec.from_file(str(SCENE_XML))
    spec.option.timestep = config.timestep_s
    spec.option.impratio = config.track.friction_stiffness

    field = make_heightfield(config.track, track_rng)
    hfield = spec.hfield("sand")
    nrow, ncol = field.heights.shape
    hfield.nrow, hfield.ncol = nrow, ncol
    hfield.size = [_g6(field.size_xy[0]), _g6(field.size_xy[1]), _g6(field.elevation), 0.05]
    # Quantized to 1e-4 of the span (a few micrometres) so that model.xml, which MuJoCo writes
    # with six significant digits, reloads to exactly the model that ran.
    hfield.userdata = (np.round(field.normalised().ravel() * 1e4) / 1e4).tolist()
    sand = spec.geom("sand")
    sand.pos = [_g6(field.centre[0]), _g6(field.centre[1]), _g6(field.z_min)]
    track = config.track
    sand.friction = [track.friction, sand.friction[1], sand.friction[2]]
    sand.solref = [track.softness_timeconst_s, 1.0]
    solimp = list(sand.solimp)
    solimp[0], solimp[1], solimp[2] = track.impedance_min, 0.95, track.sinkage_m
    sand.solimp = solimp

    dt = config.drive_train
    spread = drive_rng.normal(0.0, 1.0, len(WHEELS)).clip(-2.0, 2.0) * dt.gearbox_friction_spread
    for k, wheel in enumerate(WHEELS):
        joint = spec.joint(wheel)
        base = joint.frictionloss if dt.gearbox_friction_nm is None else dt.gearbox_friction_nm
        joint.frictionloss = _g6(base * (1.0 + spread[k]) + dt.extra_friction_nm.get(wheel, 0.0))
        if dt.gearbox_damping_nms is not None:
            joint.damping = [float(dt.gearbox_damping_nms)]
        if dt.rotor_inertia_kgm2 is not None:
            joint.armature = float(dt.rotor_inertia_kgm2)
        act = spec.actuator(wheel)
        stall = act.gainprm[0] if dt.stall_torque_nm is None else dt.stall_torque_nm
        if dt.stall_torque_nm is not None or dt.noload_speed_rad_s is not None:
            noload = (
                stall / -act.biasprm[2] if dt.noload_speed_rad_s is None else dt.noload_speed_rad_s
            )
            gain = list(act.gainprm)
            gain[0] = stall
            act.gainprm = gain
            bias = list(act.biasprm)
            bias[2] = -stall / noload
            act.biasprm = bias
        if dt.current_limit_nm is not None:
            act.forcerange = [-dt.current_limit_nm, dt.current_limit_nm]
    return spec, field


def _strided(indices: list[int]) -> slice:
    """Equally spaced indices as a slice (so that indexing gives a view), else ValueError."""
    step = indices[1] - indices[0]
    if step <= 0 or any(b - a != step for a, b in zip(indices, indices[1:], strict=False)):
        raise ValueError(f"model layout: indices {indices} are not equally spaced")
    return slice(indices[0], indices[-1] + 1, step)


def _g6(value: float) -> float:
    """Rounded to the six significant digits with which MuJoCo writes XML."""
    return float(f"{value:.6g}")


class Simulation:
    """The compiled scene with named read-outs. Wheel arrays are ordered as ``WHEELS``.

    Args:
      spec: from ``build_spec``; compiled here.
      config: the run's configuration (rates, rolling resistance).
    """

    def __init__(self, spec: mujoco.MjSpec, config: RunConfig):
        _collect_mujoco_warnings()
        self.spec = spec
        self.config = config
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self.nstep = config.physics_steps_per_control
        m = self.model

        def adr(name: str, dim: int) -> slice:
            sid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SENSOR, name)
            if sid < 0:
                raise ValueError(f"model has no sensor {name!r}")
            start = m.sensor_adr[sid]
            return slice(start, start + dim)

        self._gyro = adr("gyro", 3)
        self._pos = adr("chassis_pos", 3)
        self._quat = adr("chassis_quat", 4)
        self._clock = adr("clock", 1).start
        angle_ids = [adr(f"angle_{w}", 1).start for w in WHEELS]
        rate_ids = [adr(f"rate_{w}", 1).start for w in WHEELS]
        load_ids = [adr(f"load_{w}", 1).start for w in WHEELS]
        hub_ids = [adr(f"hubvel_{w}", 3).start for w in WHEELS]
        wheel_body = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"wheel_{w}") for w in WHEELS]
        d = self.data
        self._angle_cols, self._rate_cols = _strided(angle_ids), _strided(rate_ids)
        self._load_cols, self._hub_cols = _strided(load_ids), _strided(hub_ids)
        # Views into MuJoCo's arrays (no copies, no fancy indexing in the control loop).
        self._angles = d.sensordata[_strided(angle_ids)]
        self._rates = d.sensordata[_strided(rate_ids)]
        self._loads = d.sensordata[_strided(load_ids)]
        self._hub_x = d.sensordata[_strided(hub_ids)]  # x component: along the chassis
        self._wheel_xfrc = d.xfrc_applied[_strided(wheel_body), :3]
        self._chassis_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "chassis")
        self._chassis_x_axis = d.xmat[self._chassis_body, 0::3]  # first column of the rotation
        self._gyro_z = d.sensordata[self._gyro.start + 2 : self._gyro.start + 3]
        self._ctrl = d.ctrl
        self._quat_now = d.sensordata[self._quat]
        self._xy_now = d.sensordata[self._pos.start : self._pos.start + 2]
        self._c_rr = config.track.rolling_resistance
        self._wheel_force_rows = list(self._wheel_xfrc)  # (3,) views, one per wheel
        self.geometry = wheel_geometry(m)
        mujoco.mj_forward(m, self.data)
        self._yaw_unwrapped = 0.0
        self._yaw_last = 0.0

    # --- stepping -----------------------------------------------------------------------------
    def control_step(self, u: np.ndarray) -> None:
        """Apply motor commands u (4,) in [-1, 1] and advance one control period."""
        self._ctrl[:] = u
        if self._c_rr > 0.0:
            self._apply_rolling_resistance()
        mujoco.mj_step(self.model, self.data, self.nstep)

    def _apply_rolling_resistance(self) -> None:
        """Compaction resistance F = c_rr * N at each hub, against the hub's motion along the
        chassis x axis (held over the control period; N from the tyre's touch sensor)."""
        # tanh: a smooth sign, so that a standing wheel feels no force (1 cm/s transition).
        # Scalar Python writing the twelve force components straight into MuJoCo's array: in a
        # loop between physics steps (cold caches) this costs about half of numpy's ufuncs.
        c = -self._c_rr
        tanh = math.tanh
        ax, ay, az = self._chassis_x_axis.tolist()
        for row, v, n in zip(self._wheel_force_rows, self._hub_x.tolist(), self._loads.tolist(),
                             strict=True):
            f = c * n * tanh(100.0 * v)
            row[0] = f * ax
            row[1] = f * ay
            row[2] = f * az

    # --- snapshots: the logging path of the control loop ------------------------------------
    @property
    def snapshot_size(self) -> int:
        """Length of one snapshot row (MuJoCo's ``nsensordata``)."""
        return int(self.model.nsensordata)

    @property
    def snapshot_view(self) -> np.ndarray:
        """(snapshot_size,) live read-only view of every sensor reading: ``rows[k] = view``
        copies one snapshot with a single C call; :meth:`decode` turns a stack of rows into
        named read-outs after the run."""
        view = self.data.sensordata.view()
        view.flags.writeable = False
        return view

    def decode(self, rows: np.ndarray) -> dict[str, np.ndarray]:
        """Named read-outs of (n, snapshot_size) snapshots, the same quantities and formulas as
        the single-sample read-outs: ``pos`` (n, 3) and ``quat`` (n, 4, w x y z) of the chassis
        in the world frame, ``yaw`` (n,) wrapped to (-pi, pi], ``angles``, ``rates``, ``hub_x``,
        ``loads``, ``slip`` (n, 4), ``gyro_z`` (n,) and ``clock`` (n,), the simulation time
        the row's readings describe, s."""
        rows = np.atleast_2d(rows)
        w, qx, qy, qz = (rows[:, self._quat.start + i] for i in range(4))
        out = {
            "pos": rows[:, self._pos].copy(),
            "quat": rows[:, self._quat].copy(),
            "yaw": np.arctan2(2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz)),
            "angles": rows[:, self._angle_cols].copy(),
            "rates": rows[:, self._rate_cols].copy(),
            "hub_x": rows[:, self._hub_cols].copy(),
            "loads": rows[:, self._load_cols].copy(),
            "gyro_z": rows[:, self._gyro.start + 2].copy(),
            "clock": rows[:, self._clock].copy(),
        }
        out["slip"] = slip_ratio(out["rates"] * self.geometry.wheel_radius_m, out["hub_x"])
        return out

    # --- read-outs ----------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """MuJoCo's simulation time, s (the state's time)."""
        return float(self.data.time)

    @property
    def sensor_time(self) -> float:
        """The time the sensor readings describe, s: MuJoCo evaluates sensors at the start of a
        step, so after ``mj_step`` this is one physics step before :attr:`time`."""
        return float(self.data.sensordata[self._clock])

    def wheel_angles(self) -> np.ndarray:
        """(4,) hinge positions, rad, as MuJoCo reports them."""
        return self._angles.copy()

    @property
    def wheel_angles_view(self) -> np.ndarray:
        """(4,) live read-only view of the hinge positions (no copy; changes as MuJoCo steps)."""
        view = self._angles.view()
        view.flags.writeable = False
        return view

    def wheel_rates(self) -> np.ndarray:
        """(4,) hinge velocities, rad/s (truth: the controller never sees these)."""
        return self._rates.copy()

    def hub_speeds(self) -> np.ndarray:
        """(4,) ground speed of each hub along the chassis x axis, m/s."""
        return self._hub_x.copy()

    def wheel_loads(self) -> np.ndarray:
        """(4,) contact normal force on each tyre, N."""
        return self._loads.copy()

    def body_rate_z(self) -> float:
        """Yaw rate about the chassis z axis at the IMU, rad/s (what a strapdown gyro sees)."""
        return self._gyro_z.item()

    def pose(self) -> tuple[float, float, float]:
        """(x, y, yaw) of the chassis in the start frame; yaw unwrapped (accumulated) rad."""
        w, qx, qy, qz = self._quat_now.tolist()  # Python floats: cheaper arithmetic
        yaw = math.atan2(2.0 * (w * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))
        step = (yaw - self._yaw_last + math.pi) % (2.0 * math.pi) - math.pi
        self._yaw_unwrapped += step
        self._yaw_last = yaw
        x, y = self._xy_now.tolist()
        return x, y, self._yaw_unwrapped

    def chassis_world_pose(self) -> np.ndarray:
        """(7,) chassis (IMU site) position (m) and quaternion (w, x, y, z) in the world frame."""
        s = self.data.sensordata
        return np.concatenate([s[self._pos], s[self._quat]])

    def slip_ratios(self) -> np.ndarray:
        """(4,) slip ratio s = (omega r - v) / max(|omega r|, |v|): > 0 slip, < 0 skid."""
        return slip_ratio(self.wheel_rates() * self.geometry.wheel_radius_m, self.hub_speeds())

    def warnings(self) -> list[str]:
        """Names of MuJoCo warnings raised so far (empty when the physics is healthy)."""
        return [
            mujoco.mjtWarning(i).name
            for i, n in enumerate(self.data.warning.number)
            if n > 0
        ]

    def diverged(self) -> bool:
        """True once the state is not finite or MuJoCo had to reset a bad state."""
        number = self.data.warning.number
        return bool(number[_BAD_STATE].any()) or not np.isfinite(self.data.qpos[:3]).all()

    def to_xml(self) -> str:
        """The model exactly as run, loadable by ``mujoco.MjModel.from_xml_path``."""
        return self.spec.to_xml()


def slip_ratio(rim_speed: np.ndarray, hub_speed: np.ndarray) -> np.ndarray:
    """s = (omega r - v) / max(|omega r|, |v|, 1 mm/s): > 0 slip (spin), < 0 skid (drag), in
    [-2, 2]; speeds in m/s, any matching shapes."""
    den = np.maximum(np.maximum(np.abs(rim_speed), np.abs(hub_speed)), 1e-3)
    return (rim_speed - hub_speed) / den


def wheel_plant(model: mujoco.MjModel, wheel: str = "lf") -> WheelPlant:
    """The drive train of one wheel as the controllers' design model, read from the model."""
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, wheel)
    dof = model.jnt_dofadr[jid]
    aid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, wheel)
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"wheel_{wheel}")
    bid = model.geom_bodyid[gid]
    stall = float(model.actuator_gainprm[aid, 0])
    root = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "chassis")
    return WheelPlant(
        stall_torque=stall,
        no_load_speed=stall / -float(model.actuator_biasprm[aid, 2]),
        current_limit_torque=float(model.actuator_forcerange[aid, 1]),
        coulomb_friction=float(model.dof_frictionloss[dof]),
        viscous_friction=float(model.dof_damping[dof]),
        rotor_inertia=float(model.dof_armature[dof]),
        wheel_inertia=float(model.body_inertia[bid].max()),
        vehicle_mass=float(model.body_subtreemass[root]),
        wheel_radius=float(model.geom_size[gid, 0]),
    )


def wheel_geometry(model: mujoco.MjModel) -> WheelGeometry:
    """Wheel radius, track and wheelbase from the compiled model (one home: the MJCF)."""
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "wheel_lf")
    radius = float(model.geom_size[gid, 0])
    pos = {
        w: model.body_pos[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"wheel_{w}")]
        for w in WHEELS
    }
    track = float(pos["lf"][1] - pos["rf"][1])
    wheelbase = float(pos["lf"][0] - pos["lb"][0])
    return WheelGeometry(radius, track, wheelbase)
