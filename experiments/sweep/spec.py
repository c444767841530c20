"""A sweep spec: the TOML grid of run parameters, parsed and checked before anything runs.

Every run parameter may be a key (flat, e.g. ``roughness_m``, or dotted, e.g.
``track.roughness_m``: the names ``RunConfig.with_overrides`` accepts; ints are accepted for
float parameters). The format is in ``cli.sweep``'s help.
"""

from __future__ import annotations

import difflib
import itertools
import json
import math
import os
import tomllib
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rover_sim.config import canonical_name, field_kind, parameter_names

TABLES = ("grid", "fixed", "calibration")
#: TOML's integers are 64-bit, as are the results table's (results.parquet) columns.
INT64_LIMIT = 2**63
#: What is not the physical setting (a setting's calibration does not depend on them).
CALIBRATION_KEYS = ("path", "speed_mm_s", "seed", "track_seed", "robot_seed")
#: What a [calibration] table may set: not the physical setting (the runs'), nor the path.
CALIBRATION_SETTABLE = ("speed_mm_s", "seed", "track_seed", "robot_seed")
#: Why the calibration's path is fixed: each of its two runs needs its own.
CALIBRATION_PATH_REASON = (
    "the track width is fitted on the winding path (a straight run barely turns, so every "
    "run's calibration would fail) and the distance per count on the straight one (its "
    "length is the straight line from start to stop)")


def canonical(name: str) -> str:
    """The canonical dotted name of a spec key (itself when ambiguous or unknown)."""
    try:
        return canonical_name(name)
    except ValueError:  # an ambiguous flat name: with_overrides names the choices
        return name


#: Spec key -> its canonical dotted name (``roughness_m`` -> ``track.roughness_m``).
_CANONICAL = {name: canonical(name) for name in parameter_names()}
_SECTIONS = {name.split(".", 1)[0] for name in _CANONICAL if "." in name}


@dataclass(frozen=True)
class SweepSpec:
    """A validated spec. Keys are as written in the spec; values normalised (int -> float for
    float parameters), so ``speed_mm_s = 100`` and ``= 100.0`` give the same runs."""

    grid: dict[str, list] = field(default_factory=dict)
    fixed: dict[str, Any] = field(default_factory=dict)
    calibration: dict[str, Any] = field(default_factory=dict)

    def points(self) -> Iterator[dict[str, Any]]:
        """Every run's spec parameters (grid, then fixed), in grid order, one at a time."""
        keys = list(self.grid)
        for values in itertools.product(*self.grid.values()):
            yield {**dict(zip(keys, values, strict=True)), **self.fixed}

    @property
    def n_runs(self) -> int:
        """The number of runs: the product of the grid's list lengths (no run is built)."""
        return math.prod(len(values) for values in self.grid.values())


def read_spec_file(path: str | os.PathLike) -> tuple[SweepSpec, str]:
    """The spec in ``path``, its structure checked (no grid point built yet), and its text."""
    try:
        text = Path(path).read_text()
    except OSError as exc:
        raise ValueError(f"{path}: cannot read the spec ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a text file") from None
    return read_spec(text, where=str(path)), text


def read_spec(text: str, *, where: str = "spec") -> SweepSpec:
    """Parse a spec's TOML text and check its structure (``experiments.sweep.parse_spec`` also
    builds every grid point); every problem is one ``ValueError`` line."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{where}: not valid TOML: {exc}") from None
    return check_spec(data, where=where)


def check_spec(data: dict[str, Any], *, where: str = "spec") -> SweepSpec:
    for key, value in data.items():
        if key not in TABLES:
            hint = (" (run parameters go under [grid] or [fixed])"
                    if key in _CANONICAL else "")
            raise ValueError(f"{where}: unknown top-level key {key!r}{hint}; a spec has the "
                             "tables [grid], [fixed] and [calibration]")
        if not isinstance(value, dict):
            raise ValueError(f"{where}: {key} must be a table ([{key}]), got {value!r}")
    grid_in = _undot(data.get("grid", {}), "grid", where)
    fixed_in = _undot(data.get("fixed", {}), "fixed", where)
    if not grid_in and not fixed_in:
        raise ValueError(f"{where}: no runs: the spec needs a [grid] (or [fixed]) table")
    seen: dict[str, str] = {}
    grid: dict[str, list] = {}
    for key, values in grid_in.items():
        _check_key(key, "grid", where, seen)
        if not isinstance(values, list):
            raise ValueError(f"{where}: [grid] {key} must be a list of values, got {values!r} "
                             f"(write {key} = [{_toml(values)}], or put it under [fixed])")
        if not values:
            raise ValueError(f"{where}: [grid] {key} is an empty list")
        values = [_normalise(key, v, where, "grid") for v in values]
        dumps = [json.dumps(v, sort_keys=True) for v in values]
        if len(set(dumps)) != len(dumps):
            raise ValueError(f"{where}: [grid] {key} lists a value twice: {values!r}")
        grid[key] = values
    fixed = {}
    for key, value in fixed_in.items():
        _check_key(key, "fixed", where, seen)
        if isinstance(value, list):
            raise ValueError(f"{where}: [fixed] {key} must be a single value, got a list "
                             "(lists go under [grid])")
        fixed[key] = _normalise(key, value, where, "fixed")
    calibration = {}
    for key, value in data.get("calibration", {}).items():
        if key == "path":
            raise ValueError(f"{where}: [calibration] path cannot be set: "
                             f"{CALIBRATION_PATH_REASON}")
        if key not in CALIBRATION_SETTABLE:
            raise ValueError(f"{where}: [calibration] {key!r} cannot be set; choose from "
                             f"{', '.join(CALIBRATION_SETTABLE)} (the physical setting is the "
                             "run's)")
        if isinstance(value, list | dict):
            raise ValueError(f"{where}: [calibration] {key} must be a single value")
        calibration[key] = _normalise(key, value, where, "calibration")
    return SweepSpec(grid, fixed, calibration)


def _undot(table: dict[str, Any], name: str, where: str) -> dict[str, Any]:
    """TOML reads ``soil.bekker_n = 1.1`` as a table ``soil``: turn it back into the key (a
    quoted ``"soil.bekker_n"`` beside it is the same key given twice: refused)."""
    out = {}
    for key, value in table.items():
        items = {f"{key}.{k}": v for k, v in value.items()} if (
            key not in _CANONICAL and key in _SECTIONS and isinstance(value, dict)) \
            else {key: value}
        for full, item in items.items():
            if full in out:
                raise ValueError(f"{where}: [{name}] {full} is given twice")
            out[full] = item
    return out


def _check_key(key: str, table: str, where: str, seen: dict[str, str]) -> None:
    if key not in _CANONICAL:
        close = difflib.get_close_matches(key, list(_CANONICAL), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ValueError(f"{where}: [{table}] unknown parameter {key!r}{hint}; see "
                         "rover_sim.config.parameter_names()")
    canonical = _CANONICAL[key]
    if canonical in seen:
        raise ValueError(f"{where}: [{table}] {key} sets the same parameter as "
                         f"{seen[canonical]}")
    seen[canonical] = f"[{table}] {key}"


def _normalise(key: str, value: Any, where: str, table: str) -> Any:
    if isinstance(value, list):
        raise ValueError(f"{where}: [{table}] {key}: a value must not be a list: {value!r}")
    kind = field_kind(key) if key in _CANONICAL else ""
    if kind.startswith("float") and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if kind.startswith("dict") and isinstance(value, dict):
        for k, v in value.items():
            if not isinstance(v, int | float) or isinstance(v, bool):
                raise ValueError(f"{where}: [{table}] {key}.{k} must be a number, got {v!r}")
        return {k: float(v) if isinstance(v, int) else v for k, v in value.items()}
    if not isinstance(value, str | int | float | bool | dict):
        raise ValueError(f"{where}: [{table}] {key}: unsupported value {value!r}")
    if isinstance(value, int) and not -INT64_LIMIT <= value < INT64_LIMIT:
        raise ValueError(f"{where}: [{table}] {key}: {value} is beyond the 64-bit integers of "
                         f"TOML and of the results table (|value| < 2**63)")
    return value


def _toml(value: Any) -> str:
    return json.dumps(value) if isinstance(value, str) else str(value)


def fmt(value: Any) -> str:
    """A parameter value as the progress lines and summaries write it."""
    return f"{value:g}" if isinstance(value, float) else str(value)


def describe(params: dict[str, Any]) -> str:
    """``key=value`` pairs of a grid point."""
    return " ".join(f"{k}={fmt(v)}" for k, v in params.items())
