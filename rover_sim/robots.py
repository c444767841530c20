"""The robots the testbed drives, each read from its robot file: one registry, ``models/``.

A robot is an MJCF scene (the robot on our sand track, Menagerie layout: ``scene.xml`` includes
the robot file and adds the track) and a robot file, ``robot.toml``, that says what the code
must know beside it::

    name = "pioneer-at"          # how runs, logs and reports name it
    mjcf = "scene.xml"           # the scene, relative to this file
    left = ["lf", "lb"]          # the driven wheels' hinge joints, each side front to back
    right = ["rf", "rb"]
    steered = false              # every wheel has a steering joint steer_<w> and servo
    firmware_track_width_m = 0.56  # or steering_efficiency = 0.7 (track B / chi): give one
    counts_per_rev = 9963        # the wheel encoders' counts per revolution
    top_speed_mm_s = 1500        # the fastest the robot is driven

Everything else is read from the compiled model (``rover_sim.model.wheel_geometry``,
``wheel_plant``): wheel radius, track, wheelbase, masses, the drive train. The wheel names are
the log contract's (a left wheel's starts with ``l``, a right one's with ``r``) and the MJCF's:
each wheel ``w`` is a hinge joint ``w`` in a body ``wheel_<w>`` with its tyre cylinder geom
``wheel_<w>``, a drive actuator ``w`` (the drive motors first, in wheel order) and sensors
``angle_<w>``, ``rate_<w>``, ``hubvel_<w>``; the chassis a body ``chassis`` with sensors
``gyro``, ``chassis_pos``, ``chassis_quat`` and ``clock``; the track a heightfield and geom
``sand`` over a plane ``floor``, which ``rover_sim.model.build_spec`` writes and the soil
attaches to. A robot file that breaks any of this is one ``RobotFileError`` line.

The built-in robots are the folders under ``models/`` that hold a ``robot.toml``: ``pioneer-at``
(the paper's beltless Pioneer AT, ``models/pioneer_at``), ``rocker-bogie`` (a FIDO-class six-wheel
rocker-bogie, ``models/rocker_bogie``) and ``husky-class`` (a 57 kg four-wheel skid-steer,
``models/husky_class``). A run names a robot by its built-in name or by the path of its file
(``RunConfig.robot``; ``--robot PATH/robot.toml``).
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from enum import StrEnum
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

import mujoco

#: A robot folder's robot file.
ROBOT_FILE = "robot.toml"
#: The keys of a robot file, required unless marked optional.
KEYS = {"name": "str", "mjcf": "str", "left": "list", "right": "list", "steered": "bool",
        "firmware_track_width_m": "number, optional", "steering_efficiency": "number, optional",
        "counts_per_rev": "int", "top_speed_mm_s": "number"}
#: The speeds the paper's experiment set commands (Table I): a top speed lies in this range.
SPEED_RANGE_MM_S = (50.0, 1500.0)
#: The encoders' largest resolution (``rover_sim.sensors.MAX_COUNTS_PER_REV``).
MAX_COUNTS_PER_REV = 2**31


class RobotFileError(ValueError):
    """A robot file that cannot be used: ``path`` and what is wrong with it, in one line."""

    def __init__(self, path: Path | str, what: str) -> None:
        self.path, self.what = Path(path), what
        super().__init__(f"robot file {path}: {what}")

    def __reduce__(self):
        return type(self), (self.path, self.what)


class Steering(StrEnum):
    """How a robot with steerable wheels turns (``RunConfig.steering``)."""

    SKID = "skid"  # wheels straight ahead; turning by the sides' speed difference
    ACKERMANN = "ackermann"  # every wheel steered about one centre, rates by its distance to it


@dataclass(frozen=True)
class Robot:
    """A robot as its robot file describes it (module doc).

    Attributes:
      name: how runs and reports name it.
      scene: the MJCF scene file (the robot on the sand track).
      left, right: the driven wheels of each side, front to back (joint, actuator, body
        ``wheel_<w>`` and sensor names; the order of every array, log column and controller
        input).
      steered: whether every wheel has a steering joint ``steer_<w>`` with a position servo
        (actuators after the drive motors, in wheel order).
      counts_per_rev: the wheel encoders' counts per revolution (``RunConfig.encoder`` may
        override it).
      top_speed_mm_s: the fastest the robot is driven: the paper's experiment set drives it no
        faster (``experiments.paper``).
      firmware_track_width_m: the firmware's own track width where the robot has one (the
        Pioneer's: 0.56 m), else None.
      steering_efficiency: else the skid-steer firmware's chi, effective track = B / chi of the
        compiled model (Mandow et al. 2007 measured 0.69-0.76 on a Pioneer 3-AT).
      source: the robot file.
    """

    name: str
    scene: Path
    left: tuple[str, ...]
    right: tuple[str, ...]
    steered: bool
    counts_per_rev: int
    top_speed_mm_s: float
    firmware_track_width_m: float | None = None
    steering_efficiency: float | None = None
    source: Path | None = None

    @property
    def wheels(self) -> tuple[str, ...]:
        """Every driven wheel: the left side's, then the right's."""
        return self.left + self.right

    @property
    def per_side(self) -> int:
        return len(self.left)

    def firmware_track(self, geometric_track_m: float) -> float:
        """The track width (m) the firmware turns a twist into side speeds with."""
        if self.firmware_track_width_m is not None:
            return self.firmware_track_width_m
        return geometric_track_m / float(self.steering_efficiency)


def _models_dir() -> Path:
    """The MJCF folder: the package ``rover_sim.models`` of an installed wheel (or of an editable
    install), else a source checkout's top-level ``models/`` beside ``rover_sim/``."""
    try:
        root = resources.files("rover_sim.models")
    except ModuleNotFoundError:  # a checkout on sys.path (or an older editable install)
        return Path(__file__).resolve().parents[1] / "models"
    if not isinstance(root, Path):
        raise ImportError(f"rover_sim's models are not plain files ({root}): MuJoCo reads MJCF "
                          "from disk, so install the wheel unzipped (pip install)")
    return root


MODELS_DIR = _models_dir()


def _read_toml(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise RobotFileError(path, "no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise RobotFileError(path, f"cannot be read ({exc})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise RobotFileError(path, f"is not TOML ({exc})") from None


#: The paper's robot, the default.
PIONEER_AT = "pioneer-at"


def _built_in() -> dict[str, Path]:
    """name -> robot file of every folder under ``models/`` that holds one: the paper's robot
    first, then by name."""
    found = {}
    for path in sorted(MODELS_DIR.glob(f"*/{ROBOT_FILE}")):
        name = _read_toml(path).get("name")
        if not isinstance(name, str) or name in found:
            raise RobotFileError(path, f"a built-in robot file needs a name of its own, got "
                                       f"{name!r}")
        found[name] = path.resolve()
    return {n: found[n] for n in sorted(found, key=lambda n: (n != PIONEER_AT, n))}


#: The built-in robots: name -> robot file (module doc).
BUILT_IN = _built_in()
#: The built-in robots' names, as the command line and configs use them.
RobotName = StrEnum("RobotName", {n.upper().replace("-", "_"): n for n in BUILT_IN})


def robot_key(value: Any) -> str:
    """How a config holds the robot ``value`` names: a built-in name as a ``RobotName``, a robot
    file as its absolute path (a built-in's own file as its name); ValueError otherwise."""
    if isinstance(value, str) and value in BUILT_IN:
        return RobotName(value)
    if isinstance(value, str | Path) and str(value).endswith(".toml"):
        path = Path(value).expanduser().resolve()
        for name, own in BUILT_IN.items():
            if own == path:
                return RobotName(name)
        return str(path)
    if isinstance(value, str | Path) and str(value) and (Path(value) / ROBOT_FILE).is_file():
        raise ValueError(f"robot {str(value)!r} is a directory: give its robot file "
                         f"{Path(value) / ROBOT_FILE}")
    raise ValueError(f"unknown robot {value!r}; choose from {', '.join(BUILT_IN)} or give a "
                     f"robot file PATH/{ROBOT_FILE}")


def robot(value: str) -> Robot:
    """The robot ``value`` names (a built-in name or a robot file's path): its file read and
    checked against its compiled model (once per process); ValueError (``RobotFileError`` for
    a file at fault) otherwise."""
    key = robot_key(value)
    return load_robot(BUILT_IN[key] if key in BUILT_IN else Path(key))


@cache
def load_robot(path: Path) -> Robot:
    """The robot file ``path`` read and checked (module doc); ``RobotFileError`` otherwise."""
    path = Path(path).resolve()
    data = _read_toml(path)
    unknown = sorted(set(data) - set(KEYS))
    if unknown:
        raise RobotFileError(path, f"unknown key {unknown[0]!r}; the keys are "
                                   f"{', '.join(KEYS)}")
    missing = [k for k, kind in KEYS.items() if "optional" not in kind and k not in data]
    if missing:
        raise RobotFileError(path, f"no {missing[0]} ({KEYS[missing[0]]})")
    fields = _checked_fields(path, data)
    scene = (path.parent / fields["mjcf"]).resolve()
    if not scene.is_file():
        raise RobotFileError(path, f"mjcf {fields['mjcf']!r}: no such file ({scene})")
    try:
        model = mujoco.MjModel.from_xml_path(str(scene))
    except ValueError as exc:
        raise RobotFileError(path, f"mjcf {fields['mjcf']!r} does not load: "
                                   f"{str(exc).strip().splitlines()[0]}") from None
    found = Robot(scene=scene, source=path, **{k: v for k, v in fields.items() if k != "mjcf"})
    problem = model_problem(model, found)
    if problem is not None:
        raise RobotFileError(path, f"mjcf {fields['mjcf']!r}: {problem}")
    return found


def _checked_fields(path: Path, data: dict[str, Any]) -> dict[str, Any]:
    """The robot file's values, each checked on its own and with the others (module doc)."""
    def number(key: str, low: float, high: float, *, low_open: bool = False) -> float:
        value = data[key]
        if isinstance(value, bool) or not isinstance(value, int | float) or not (
                math.isfinite(value) and (value > low if low_open else value >= low)
                and value <= high):
            raise RobotFileError(path, f"{key} must be a number in {'(' if low_open else '['}"
                                       f"{low:g}, {high:g}], got {value!r}")
        return float(value)

    for key in ("name", "mjcf"):
        if not isinstance(data[key], str) or not data[key].strip():
            raise RobotFileError(path, f"{key} must be a non-empty string, got {data[key]!r}")
    if data["name"] in BUILT_IN and BUILT_IN[data["name"]] != path:
        raise RobotFileError(path, f"name {data['name']!r} is a built-in robot's; give yours "
                                   "another")
    sides = {side: _side(path, data, side) for side in ("left", "right")}
    n_left, n_right = len(sides["left"]), len(sides["right"])
    if n_left != n_right:
        raise RobotFileError(path, f"{n_left + n_right} driven wheels ({n_left} left, {n_right} "
                                   f"right): the sides of an over-constrained rover have as many "
                                   "wheels each")
    if n_left < 2:
        raise RobotFileError(path, "one driven wheel a side: the paper's rules compare at least "
                                   "two wheels of a side (an over-constrained rover)")
    repeated = sorted({w for w in sides["left"] + sides["right"]
                       if (sides["left"] + sides["right"]).count(w) > 1})
    if repeated:
        raise RobotFileError(path, f"wheel {repeated[0]!r} is named twice")
    if not isinstance(data["steered"], bool):
        raise RobotFileError(path, f"steered must be true or false, got {data['steered']!r}")
    given = [k for k in ("firmware_track_width_m", "steering_efficiency") if k in data]
    if len(given) != 1:
        raise RobotFileError(path, "give one of firmware_track_width_m (the firmware's track, m) "
                                   "or steering_efficiency (track B / chi)"
                                   + (", not both" if given else ""))
    cpr = data["counts_per_rev"]
    if isinstance(cpr, bool) or not isinstance(cpr, int) or not 1 <= cpr <= MAX_COUNTS_PER_REV:
        raise RobotFileError(path, f"counts_per_rev must be an integer in [1, 2**31], got "
                                   f"{cpr!r}")
    fields = {"name": data["name"], "mjcf": data["mjcf"], "left": sides["left"],
              "right": sides["right"], "steered": data["steered"], "counts_per_rev": cpr,
              "top_speed_mm_s": number("top_speed_mm_s", *SPEED_RANGE_MM_S)}
    if given[0] == "firmware_track_width_m":
        fields["firmware_track_width_m"] = number("firmware_track_width_m", 0.0, 100.0,
                                                  low_open=True)
    else:
        fields["steering_efficiency"] = number("steering_efficiency", 0.0, 1.0, low_open=True)
    return fields


def _side(path: Path, data: dict[str, Any], side: str) -> tuple[str, ...]:
    wheels = data[side]
    if not isinstance(wheels, list) or not all(isinstance(w, str) and w for w in wheels):
        raise RobotFileError(path, f"{side} must be a list of joint names, front to back, got "
                                   f"{wheels!r}")
    wrong = [w for w in wheels if not w.startswith(side[0]) or w.startswith("share_")]
    if wrong:
        raise RobotFileError(path, f"{side} wheel {wrong[0]!r}: the log contract names a "
                                   f"{side} wheel {side[0]}... (e.g. {side[0]}f, {side[0]}b)")
    return tuple(wheels)


def model_problem(model: mujoco.MjModel, of: Robot) -> str | None:
    """What the compiled scene lacks that ``of``'s runs rely on (module doc), as a phrase; None
    if nothing."""
    def named(kind: mujoco.mjtObj, name: str) -> int:
        return mujoco.mj_name2id(model, kind, name)

    obj = mujoco.mjtObj
    for kind, name, what in [(obj.mjOBJ_BODY, "chassis", "body"),
                             (obj.mjOBJ_HFIELD, "sand", "heightfield"),
                             (obj.mjOBJ_GEOM, "sand", "geom"), (obj.mjOBJ_GEOM, "floor", "geom"),
                             *((obj.mjOBJ_SENSOR, s, "sensor")
                               for s in ("gyro", "chassis_pos", "chassis_quat", "clock"))]:
        if named(kind, name) < 0:
            return f"no {what} {name!r} (the track and chassis every robot's scene has)"
    n = len(of.wheels)
    for k, wheel in enumerate(of.wheels):
        joint = named(obj.mjOBJ_JOINT, wheel)
        if joint < 0:
            return f"no joint {wheel!r} (a driven wheel of the robot file)"
        if model.jnt_type[joint] != mujoco.mjtJoint.mjJNT_HINGE:
            return f"joint {wheel!r} is no hinge"
        body = named(obj.mjOBJ_BODY, f"wheel_{wheel}")
        if body < 0 or model.jnt_bodyid[joint] != body:
            return f"joint {wheel!r} is not in a body 'wheel_{wheel}'"
        geom = named(obj.mjOBJ_GEOM, f"wheel_{wheel}")
        if geom < 0 or model.geom_bodyid[geom] != body or (
                model.geom_type[geom] != mujoco.mjtGeom.mjGEOM_CYLINDER):
            return f"no tyre cylinder geom 'wheel_{wheel}' in body 'wheel_{wheel}'"
        actuators = [(wheel, k, joint)]
        if of.steered:
            steer = named(obj.mjOBJ_JOINT, f"steer_{wheel}")
            if steer < 0:
                return f"no steering joint 'steer_{wheel}' (the robot file says steered)"
            actuators.append((f"steer_{wheel}", n + k, steer))
        for name, index, target in actuators:
            act = named(obj.mjOBJ_ACTUATOR, name)
            if act < 0 or model.actuator_trnid[act, 0] != target:
                return f"no actuator {name!r} on joint {name!r}"
            if act != index:
                return (f"actuator {name!r} is number {act}, not {index}: the drive motors come "
                        "first, in wheel order (left then right, front to back), then any "
                        "steering servos")
        for sensor in (f"angle_{wheel}", f"rate_{wheel}", f"hubvel_{wheel}",
                       *((f"steer_{wheel}",) if of.steered else ())):
            if named(obj.mjOBJ_SENSOR, sensor) < 0:
                return f"no sensor {sensor!r}"
    return None
