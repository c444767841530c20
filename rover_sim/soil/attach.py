"""Adding the soil to an ``MjSpec``: the plugin instance, its rut grid over the sand, the floor
under the sand and the sensor that reports each wheel's soil forces.

The tyres then touch MuJoCo's contact only on the floor under the sand (the soil carries them);
the sand heightfield stays a MuJoCo contact for the chassis. The plugin's configuration is
written into the model, so a saved ``model.xml`` steps with its soil when loaded alone.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from rover_sim.soil import PLUGIN_NAME, register
from rover_sim.soil.presets import SoilConfig

INSTANCE = "soil"
#: The plugin state of each wheel, before the rut grid, in the plugin's order (``WHEEL_STATE_SLOTS``
#: of rover_sim/soil/soil.h; tests/test_soil.py compares the compiled names): the relaxed
#: longitudinal slip u and lateral slip q, the travel direction (+1 / -1) and the cosine of the
#: last entry angle (0: no contact), the normal load the tyre's floor contact carried in its
#: last step in contact (N; kept only while the floor's breakaway is on) and the distance
#: travelled against the travel direction since it last went along it (m).
WHEEL_STATE_NAMES = ("slip", "lateral_slip", "travel_direction", "entry_cos", "floor_load",
                     "reverse_travel")
WHEEL_STATES = len(WHEEL_STATE_NAMES)
#: The sensor's columns per wheel, in the plugin's order (``SENSOR_SLOTS`` of soil.h, compared
#: likewise).
SENSOR_COLUMNS = ("load", "fx", "fy", "torque", "sinkage", "slip", "slip_angle")
SENSOR_UNITS = {"load": "N", "fx": "N", "fy": "N", "torque": "N m", "sinkage": "m", "slip": "",
                "slip_angle": "rad"}


@dataclass(frozen=True)
class SoilSite:
    """Where the soil lies: the sand heightfield geom, the nominal sand level z (m, world) and
    the rectangle (x0, y0, x1, y1) its rut grid covers (m, world)."""

    hfield_geom: str
    surface_z: float
    extent: tuple[float, float, float, float]


@dataclass(frozen=True)
class RutGrid:
    """The rut grid: node (0, 0) at (x0, y0) (m, world), nx x ny nodes ``cell`` m apart, for
    ``nwheel`` wheels (their ``WHEEL_STATES`` each precede the grid in the plugin state)."""

    x0: float
    y0: float
    nx: int
    ny: int
    cell: float
    nwheel: int

    def read(self, model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
        """The plastic sinkage on record (m), (ny, nx) with rows along y: a copy."""
        pid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_PLUGIN, INSTANCE)
        adr = int(model.plugin_stateadr[pid]) + WHEEL_STATES * self.nwheel
        return data.plugin_state[adr:adr + self.nx * self.ny].reshape(self.ny, self.nx).copy()


def attach_soil(spec: mujoco.MjSpec, soil: SoilConfig, site: SoilSite, *,
                wheels: Sequence[str], tyres: Sequence[str], floor_geom: str) -> RutGrid:
    """Give ``spec`` the soil: the plugin over ``site`` for the wheel bodies ``wheels`` (tyre
    cylinder geoms ``tyres``), the floor geom ``floor_geom`` at the bottom of the sand, and the
    plugin sensor ``soil`` (``SENSOR_COLUMNS`` per wheel). Returns the rut grid's layout."""
    register()
    values = soil.resolved()
    floor_z = site.surface_z - values["sand_depth_m"]
    floor = spec.geom(floor_geom)
    floor.pos = [floor.pos[0], floor.pos[1], xml_rounded(floor_z)]
    cell = values["rut_cell_m"]
    x0, y0, x1, y1 = site.extent
    nx, ny = math.ceil((x1 - x0) / cell) + 1, math.ceil((y1 - y0) / cell) + 1
    config = {key: repr(float(values[key])) for key in values
              if key not in ("sand_depth_m", "rut_cell_m")}
    config.update(wheels=" ".join(wheels), wheel_geoms=" ".join(tyres),
                  hfield_geom=site.hfield_geom, floor_z=repr(xml_rounded(floor_z)),
                  grid=f"{xml_rounded(x0)!r} {xml_rounded(y0)!r} {nx} {ny} {cell!r}")
    _give_tyres_grip(spec, tyres, floor, values["floor_breakaway_ratio"])
    spec.activate_plugin(PLUGIN_NAME)  # as <extension><plugin plugin=...> in XML
    plugin = spec.add_plugin(name=INSTANCE, plugin_name=PLUGIN_NAME)
    plugin.config = config
    sensor = spec.add_sensor(name=INSTANCE, type=mujoco.mjtSensor.mjSENS_PLUGIN)
    sensor.plugin.name = INSTANCE  # the instance it reads, as <plugin instance="soil"/> in XML
    sensor.plugin.active = True
    return RutGrid(xml_rounded(x0), xml_rounded(y0), nx, ny, cell, len(wheels))


def _give_tyres_grip(spec: mujoco.MjSpec, tyres: Sequence[str], floor, ratio: float) -> None:
    """With a breakaway (``ratio`` = mu_s / mu_k > 1), the tyres' contact with the floor holds
    the static grip: each tyre takes the floor's friction times ``ratio`` and a priority above
    the floor's, so that its contacts (the floor's only: the tyres touch nothing else) use it,
    with the floor's own condim, solref and solimp (which the priority would otherwise take from
    the tyre); the plugin gives back the sliding part (``floor_breakaway``,
    rover_sim/soil/wheel.c). At 1 the model is left as it is: MuJoCo's Coulomb contact at the
    floor's friction."""
    if ratio == 1.0:
        return
    friction = [xml_rounded(floor.friction[0] * ratio), *floor.friction[1:]]
    for name in tyres:
        tyre = spec.geom(name)
        tyre.friction = friction
        tyre.priority = floor.priority + 1
        tyre.condim = floor.condim
        tyre.solref = list(floor.solref)
        tyre.solimp = list(floor.solimp)


def soil_columns(model: mujoco.MjModel) -> slice:
    """The sensordata columns of the soil sensor (wheel-major, ``SENSOR_COLUMNS`` each)."""
    sid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, INSTANCE)
    if sid < 0:
        raise ValueError("the model has no soil sensor")
    start = int(model.sensor_adr[sid])
    return slice(start, start + int(model.sensor_dim[sid]))


def decode_soil(rows: np.ndarray, columns: slice) -> dict[str, np.ndarray]:
    """Per-wheel soil read-outs of (n, nsensordata) snapshots: name -> (n, nwheel)."""
    block = np.atleast_2d(rows)[:, columns]
    per_wheel = block.reshape(block.shape[0], -1, len(SENSOR_COLUMNS))
    return {name: per_wheel[:, :, k].copy() for k, name in enumerate(SENSOR_COLUMNS)}


def xml_rounded(value: float) -> float:
    """Rounded to the six significant digits with which MuJoCo writes XML (``%g``), so that a
    saved model.xml reloads to exactly the model that ran: 0.123456789 -> 0.123457. The one copy,
    used by :mod:`rover_sim.model` too."""
    return float(f"{value:.6g}")
