"""The plan of a sweep: every grid point as a full RunConfig with a stable id, and one
calibration run per physical setting (everything but path, speed and seeds); and what it will
cost, known from the spec alone before any planning.

Planning is linear in the number of runs and cheap per run (tens of microseconds; a run is
seconds): a grid point's sections (track, soil, ...) are built and validated once per distinct
combination of the values that set them, and each point builds only its RunConfig from them, its
config dict and its id from those sections' cached dicts and JSON. The configs, ids and errors
are exactly ``RunConfig().with_overrides(params)``'s: ``plan_by_definition``, its slow twin, is that
definition, kept beside it for its equivalence test and its benchmark.
"""

from __future__ import annotations

import dataclasses
import gc
import hashlib
import itertools
import json
import math
from dataclasses import dataclass
from json.encoder import encode_basestring_ascii
from typing import Any

from experiments.engine import CONFIG_FIELDS, PlannedRun, Role
from experiments.evaluation import (
    CALIBRATION_SPEED_MM_S,
    calibration_config,
    distance_calibration_config,
    physical_key,
)
from experiments.sweep.spec import CALIBRATION_KEYS, SweepSpec, canonical, describe
from rover_sim.config import SECTIONS, RunConfig, locate, section_from_dict
from rover_sim.paths import WINDING_LENGTH_M, PathName
from rover_sim.robots import robot

#: RunConfig's fields in order (its dict's keys), and sorted (its id's JSON).
_FIELDS = CONFIG_FIELDS
_ENCODE = json.JSONEncoder(sort_keys=True, separators=(",", ":")).encode
_SORTED_PREFIXES = tuple((name, _ENCODE(name) + ":") for name in sorted(_FIELDS))
_PLAIN = (str, int, float, bool, type(None))


def config_hash(config: dict[str, Any]) -> str:
    """A stable id of a full config dict: 16 hex digits of the SHA-256 of its sorted JSON."""
    text = json.dumps(config, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


@dataclass(frozen=True)
class Plan:
    """A sweep's runs (``engine.PlannedRun``, role experiment, ``params`` their grid point,
    ``needs`` their setting's calibration id) and its calibrations: calibration_id -> the two
    calibration runs (role calibration), {"track": winding, "distance": straight}."""

    runs: list[PlannedRun]
    calibrations: dict[str, dict[str, PlannedRun]]

    def calibration_config(self, calibration_id: str) -> dict[str, dict[str, Any]]:
        """The calibration's two configs as its record holds them (and its id hashes)."""
        return {k: r.config for k, r in self.calibrations[calibration_id].items()}


def calibration_id(run: PlannedRun) -> str:
    """The calibration a sweep's run is evaluated with: what it needs first."""
    return run.needs[0]


@dataclass(frozen=True)
class _Section:
    """One validated section config, its dict and that dict's sorted JSON."""

    config: Any
    plain: dict[str, Any]
    text: str


class _Planner:
    """Builds grid points from index tuples (one index per grid key), sharing the work."""

    def __init__(self, spec: SweepSpec) -> None:
        self.spec, self.keys = spec, list(spec.grid)
        base = RunConfig().to_dict()
        self.base_top = {k: v for k, v in base.items() if k not in SECTIONS}
        self.base_sections = {s: base[s] for s in SECTIONS}
        where = {k: locate(k) for k in [*spec.grid, *spec.fixed]}
        self.top_axes = [(i, where[k][1]) for i, k in enumerate(self.keys) if where[k][0] is None]
        self.top_fixed = {where[k][1]: v for k, v in spec.fixed.items() if where[k][0] is None}
        self.section_axes = {s: [(i, where[k][1]) for i, k in enumerate(self.keys)
                                 if where[k][0] == s] for s in SECTIONS}
        self.section_fixed = {s: {where[k][1]: v for k, v in spec.fixed.items()
                                  if where[k][0] == s} for s in SECTIONS}
        self.setting_axes = [i for i, k in enumerate(self.keys)
                             if canonical(k) not in CALIBRATION_KEYS]
        self.sections: dict[tuple, _Section] = {}
        # the encoders' resolution is the robot's (its robot file's) unless the spec sets it
        self.robot_axis = next((i for i, f in self.top_axes if f == "robot"), None)
        self.robot_counts = "counts_per_rev" not in {
            *self.section_fixed["encoder"], *(f for _, f in self.section_axes["encoder"])}

    def params(self, index: tuple[int, ...]) -> dict[str, Any]:
        """A grid point's spec parameters (grid, then fixed)."""
        grid = self.spec.grid
        return {**{k: grid[k][i] for k, i in zip(self.keys, index, strict=True)},
                **self.spec.fixed}

    def section(self, name: str, index: tuple[int, ...]) -> _Section:
        axes = self.section_axes[name]
        key = (name, *(index[i] for i, _ in axes))
        own = name == "encoder" and self.robot_counts
        if own:
            axis = self.robot_axis
            bot = self.top_fixed.get("robot", self.base_top["robot"]) if axis is None else \
                self.spec.grid[self.keys[axis]][index[axis]]
            key += ("robot", bot)
        found = self.sections.get(key)
        if found is None:
            overrides = {field: self.spec.grid[self.keys[i]][index[i]] for i, field in axes}
            if own:
                overrides["counts_per_rev"] = robot(bot).counts_per_rev
            data = {**self.base_sections[name], **self.section_fixed[name], **overrides}
            config = section_from_dict(name, data)  # RunConfig's own checks run per point
            plain = json.loads(json.dumps(dataclasses.asdict(config)))
            found = self.sections[key] = _Section(config, plain, _ENCODE(plain))
        return found

    def build(self, index: tuple[int, ...]) -> tuple[RunConfig, tuple, str]:
        """The point's RunConfig, its config's values (RunConfig's order) and its run_id."""
        sections = {s: self.section(s, index) for s in SECTIONS}  # in with_overrides' order
        data = {**self.base_top, **self.top_fixed,
                **{field: self.spec.grid[self.keys[i]][index[i]] for i, field in self.top_axes},
                **{s: sec.config for s, sec in sections.items()}}
        config = RunConfig.from_dict(data)
        values = tuple(sections[name].plain if name in sections else _plain(getattr(config, name))
                       for name in _FIELDS)
        plain = dict(zip(_FIELDS, values, strict=True))
        text = ",".join(prefix + (sections[name].text if name in sections
                                  else _json_scalar(plain[name]))
                        for name, prefix in _SORTED_PREFIXES)
        run_id = hashlib.sha256(("{" + text + "}").encode()).hexdigest()[:16]
        return config, values, run_id


def _plain(value: Any) -> Any:
    """A top-level value as ``RunConfig.to_dict()`` (a JSON round trip) gives it."""
    if type(value) in _PLAIN:
        return value
    if isinstance(value, str):  # a StrEnum: JSON writes its text
        return str.__str__(value)
    return json.loads(json.dumps(value))


def _json_scalar(value: Any) -> str:
    """``json.dumps(value)`` (compact, sorted), with fast paths for plain scalars."""
    kind = type(value)
    if value is None:
        return "null"
    if kind is float and math.isfinite(value):
        return float.__repr__(value)
    if kind is int:
        return int.__repr__(value)
    if kind is str:
        return encode_basestring_ascii(value)
    return _ENCODE(value)


def make_plan(spec: SweepSpec, *, where: str = "spec") -> Plan:
    """Every run's config, run_id and calibration; raises ValueError on an impossible point
    (the first in grid order)."""
    enabled = gc.isenabled()
    gc.disable()  # a plan is a million small objects and no cycle: collections would rescan them
    try:
        return _make_plan(spec, where)
    finally:
        if enabled:
            gc.enable()


def _make_plan(spec: SweepSpec, where: str) -> Plan:
    planner = _Planner(spec)
    runs, calibrations, ids = [], {}, {}
    cal_of_key: dict[str, str] = {}
    cal_of_setting: dict[tuple, str] = {}
    needs: dict[str, tuple[str]] = {}  # one tuple per calibration, shared by its runs
    for index in itertools.product(*(range(len(v)) for v in spec.grid.values())):
        try:
            config, values, run_id = planner.build(index)
        except ValueError as exc:
            raise ValueError(f"{where}: grid point {describe(planner.params(index))}: "
                             f"{exc}") from None
        setting = tuple(index[i] for i in planner.setting_axes)
        cal_id = cal_of_setting.get(setting)
        if cal_id is None:
            key = physical_key(config)
            if key not in cal_of_key:
                cal = _calibration(spec, config, where)
                cal_of_key[key] = config_hash(cal)
                calibrations[cal_of_key[key]] = _calibration_runs(cal)
                needs[cal_of_key[key]] = (cal_of_key[key],)
            cal_id = cal_of_setting[setting] = cal_of_key[key]
        params = planner.params(index)
        if run_id in ids:
            raise ValueError(f"{where}: grid points {describe(ids[run_id])} and "
                             f"{describe(params)} are the same run")
        ids[run_id] = params
        runs.append(PlannedRun(run_id, values, Role.EXPERIMENT, needs[cal_id], "sweep", params))
    return Plan(runs, calibrations)


def plan_by_definition(spec: SweepSpec) -> Plan:
    """The plan by its definition: one ``RunConfig().with_overrides(params)`` per grid point,
    the first run of each physical setting (seeds reset) standing for its calibration. The slow
    twin of ``make_plan`` (~1 ms a point against its ~0.1 ms), kept as what ``make_plan`` must
    equal (``tests/test_sweep_plan.py``) and what it is measured against
    (``benchmarks/sweep_planning.py``)."""
    base, runs, calibrations, cal_of_key = RunConfig(), [], {}, {}
    for params in spec.points():
        config = base.with_overrides(params)
        key = physical_key(config)
        if key not in cal_of_key:
            setting = config.with_overrides({"seed": 0, "track_seed": None})
            cal = {"track": calibration_config(setting).with_overrides(spec.calibration),
                   "distance": distance_calibration_config(setting).with_overrides(
                       spec.calibration)}
            cal = {k: v.to_dict() for k, v in cal.items()}
            cal_of_key[key] = config_hash(cal)
            calibrations[cal_of_key[key]] = _calibration_runs(cal)
        d = config.to_dict()
        runs.append(PlannedRun(config_hash(d), tuple(d.values()), Role.EXPERIMENT,
                               (cal_of_key[key],), "sweep", params))
    return Plan(runs, calibrations)


def _calibration(spec: SweepSpec, config: RunConfig, where: str) -> dict[str, Any]:
    """The calibration runs' configs of ``config``'s physical setting. The setting's first run
    in grid order stands for it, with the seeds reset so that the calibration does not depend
    on which seeds the grid lists."""
    try:
        setting = config.with_overrides({"seed": 0, "track_seed": None})
        cal = {"track": calibration_config(setting).with_overrides(spec.calibration),
               "distance": distance_calibration_config(setting).with_overrides(
                   spec.calibration)}
    except ValueError as exc:
        raise ValueError(f"{where}: [calibration]: {exc}") from None
    return {k: v.to_dict() for k, v in cal.items()}


def _calibration_runs(cal: dict[str, dict[str, Any]]) -> dict[str, PlannedRun]:
    """A calibration's two configs as planned runs, each named by its config's hash."""
    return {k: PlannedRun(config_hash(c), tuple(c.values()), Role.CALIBRATION,
                          experiment="calibration") for k, c in cal.items()}


# --- what a sweep will cost, from the spec alone ---------------------------------------------

#: Wall time of a run per simulated second on one core of the development machine, s: its
#: simulation and its files, at the 5 ms step (2026-12-20, seed 1, median of 3: a straight run at
#: 1000 mm/s, 15.9 s simulated in 0.159 s; winding at 200 mm/s, 60.1 s in 0.451 s).
WALL_PER_SIMULATED_S = 0.008
#: Simulated time of a run beyond its path's length at its speed (settling, speeding up,
#: stopping), s: 5.9 and 4.1 s in those two runs.
EXTRA_SIMULATED_S = 5.0
_PATH_LENGTH_M = {PathName.STRAIGHT: 10.0, PathName.WINDING: WINDING_LENGTH_M}


@dataclass(frozen=True)
class Estimate:
    """A sweep's size and rough cost: runs, physical settings (each two calibration runs) and
    the computing time on one core, s."""

    runs: int
    settings: int
    core_seconds: float


def _values(spec: SweepSpec, key: str, default: Any) -> list:
    for table in (spec.grid, spec.fixed):
        for k, v in table.items():
            if canonical(k) == key:
                return v if table is spec.grid else [v]
    return [default]


def _run_seconds(path: Any, speed_mm_s: Any) -> float:
    length = _PATH_LENGTH_M.get(path, WINDING_LENGTH_M)
    speed = speed_mm_s if isinstance(speed_mm_s, int | float) and speed_mm_s > 0 else 200.0
    return WALL_PER_SIMULATED_S * (length / (speed / 1000.0) + EXTRA_SIMULATED_S)


def estimate(spec: SweepSpec) -> Estimate:
    """The sweep's size and cost, from the spec's lists alone (no run is built): the runs are
    the product of the grid's list lengths, the settings that of the axes other than path,
    speed and seeds."""
    runs = settings = 1
    for key, values in spec.grid.items():
        runs *= len(values)
        if canonical(key) not in CALIBRATION_KEYS:
            settings *= len(values)
    base = RunConfig()
    paths = _values(spec, "path", base.path)
    speeds = _values(spec, "speed_mm_s", base.speed_mm_s)
    per_run = sum(_run_seconds(p, s) for p in paths for s in speeds) / (len(paths) * len(speeds))
    cal_speed = spec.calibration.get("speed_mm_s", CALIBRATION_SPEED_MM_S)
    per_setting = (_run_seconds(PathName.WINDING, cal_speed)
                   + _run_seconds(PathName.STRAIGHT, cal_speed))
    return Estimate(runs, settings, runs * per_run + settings * per_setting)
