"""SPACE.toml: what a calibration searches, checked whole before any work.

    # every searched parameter by its --set name (rover-sim run --help), its range, its scale
    # and where the range comes from
    [params.controller_bandwidth_rad_s]
    low = 3.0
    high = 12.0
    scale = "linear"          # or "log" (low > 0); default linear
    source = "RunConfig: the loop's gain margins at 100 Hz"

    [fixed]                   # optional: set for every run of every trial (as --set)
    "driver.mode" = "joystick"

A parameter's range must lie inside what the run's configuration accepts: each endpoint is
built into a ``RunConfig`` (``experiments.reproduce.base_config``, so what the paper's run lists
set, the path, speed, controller and seeds, is refused too) and its ``ValueError`` is the
refusal. The limits thus have one home, ``rover_sim.config`` and the sections it holds. A space
that is not right is one ``SpaceError`` line naming the file and the key.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from checks import is_number
from rover_sim.config import canonical_name, field_kind

#: The keys of a parameter's table.
PARAM_KEYS = ("low", "high", "scale", "source")
SCALES = ("linear", "log")


class SpaceError(ValueError):
    """A SPACE.toml that cannot be searched: one line naming the file and what is wrong."""


@dataclass(frozen=True)
class Param:
    """One searched parameter: its ``--set`` ``key``, its range [``low``, ``high``] (``log``:
    searched on a log scale), whether it is an integer, and the ``source`` of the range."""

    key: str
    low: float
    high: float
    log: bool
    source: str
    integer: bool = False

    def position(self, value: float) -> float:
        """Where ``value`` lies in the range, 0 at ``low`` to 1 at ``high`` (on its scale)."""
        if self.log:
            return math.log(value / self.low) / math.log(self.high / self.low)
        return (value - self.low) / (self.high - self.low)


@dataclass(frozen=True)
class Space:
    """The searched ``params`` (in the file's order) and the ``fixed`` overrides of every run."""

    params: tuple[Param, ...]
    fixed: dict[str, Any] = field(default_factory=dict)

    @property
    def keys(self) -> list[str]:
        return [p.key for p in self.params]

    def distributions(self) -> dict:
        """The Optuna distributions of the parameters, by key (imports Optuna)."""
        from optuna.distributions import FloatDistribution, IntDistribution

        return {p.key: (IntDistribution(int(p.low), int(p.high), log=p.log) if p.integer else
                        FloatDistribution(p.low, p.high, log=p.log)) for p in self.params}


def read_space(path: str | Path) -> tuple[Space, str]:
    """The space in ``path`` and its text; ``SpaceError`` (one line) if it is not right."""
    where = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise SpaceError(f"{where}: cannot read the space ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise SpaceError(f"{where}: not a text file") from None
    return parse_space(text, where=where), text


def parse_space(text: str, *, where: str = "space") -> Space:
    """The space of a SPACE.toml's ``text``, checked whole (module doc)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SpaceError(f"{where}: not valid TOML: {exc}") from None
    unknown = sorted(set(data) - {"params", "fixed"})
    if unknown:
        raise SpaceError(f"{where}: unknown table {unknown[0]!r}; a space has [params.KEY] "
                         "tables and an optional [fixed]")
    params_in, fixed = data.get("params"), data.get("fixed", {})
    if not isinstance(params_in, dict) or not params_in:
        raise SpaceError(f"{where}: no parameters: give at least one [params.KEY] table")
    if not isinstance(fixed, dict):
        raise SpaceError(f"{where}: fixed must be a table ([fixed])")
    fixed = _flat(fixed)
    seen: dict[str, str] = {}
    for key in fixed:
        _claim(key, "[fixed]", seen, where)
    _build(fixed, where, "[fixed]")
    params = []
    for key, table in _flat_params(params_in).items():
        _claim(key, f"[params.{key}]", seen, where)
        params.append(_param(key, table, fixed, where))
    return Space(tuple(params), fixed)


def _flat(table: dict, prefix: str = "") -> dict[str, Any]:
    """A [fixed] table with TOML's dotted keys (``soil.bekker_n = 1``) joined again; a
    parameter whose value is a table (``extra_friction_nm = {lb = 1}``) stays one."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict) and not prefix and _is_section(key):
            out.update(_flat(value, f"{name}."))
        else:
            out[name] = value
    return out


def _flat_params(table: dict) -> dict[str, Any]:
    """[params.KEY] tables, [params.soil.bekker_n] (a dotted key) joined to ``soil.bekker_n``."""
    out: dict[str, Any] = {}
    for key, value in table.items():
        if isinstance(value, dict) and _is_section(key) and not set(value) & set(PARAM_KEYS):
            out.update({f"{key}.{k}": v for k, v in value.items()})
        else:
            out[key] = value
    return out


def _is_section(key: str) -> bool:
    from rover_sim.config import SECTIONS

    return key in SECTIONS


def _claim(key: str, table: str, seen: dict[str, str], where: str) -> None:
    try:
        canonical = canonical_name(key)
    except ValueError as exc:
        raise SpaceError(f"{where}: {table}: {exc}") from None
    if canonical in seen:
        raise SpaceError(f"{where}: {seen[canonical]} and {table} set the same parameter: "
                         "give one")
    seen[canonical] = table


def _build(overrides: dict[str, Any], where: str, what: str) -> None:
    """Refuse ``overrides`` that no run of the paper's experiment set can take."""
    from experiments.reproduce import OverrideError, base_config

    try:
        base_config(overrides)
    except OverrideError as exc:  # its words are reproduce's (its robots argument)
        why = ("a study calibrates the Pioneer AT, the paper's robot, on skid steering"
               if exc.argument else "the experiments set the path, speed, controller and "
               "seeds themselves")
        raise SpaceError(f"{where}: {what}: {exc.key} cannot be set ({why})") from None
    except ValueError as exc:
        raise SpaceError(f"{where}: {what}: {exc}") from None


def _param(key: str, table: Any, fixed: dict[str, Any], where: str) -> Param:
    name = f"[params.{key}]"
    if not isinstance(table, dict):
        raise SpaceError(f"{where}: params.{key} must be a table ([params.{key}] with low, "
                         "high, scale, source)")
    extra = sorted(set(table) - set(PARAM_KEYS))
    if extra:
        raise SpaceError(f"{where}: {name}: unknown key {extra[0]!r}; a parameter has "
                         f"{', '.join(PARAM_KEYS)}")
    kind = field_kind(key)
    if "float" not in kind and "int" not in kind or kind.startswith("dict"):
        raise SpaceError(f"{where}: {name}: {key} is not a number and cannot be searched")
    integer = "float" not in kind
    low, high = table.get("low"), table.get("high")
    for label, value in (("low", low), ("high", high)):
        if not is_number(value) or not math.isfinite(value) or (
                integer and not isinstance(value, int)):
            raise SpaceError(f"{where}: {name}: {label} must be a finite "
                             f"{'integer' if integer else 'number'}, got {value!r}")
    if not low < high:
        raise SpaceError(f"{where}: {name}: low ({low:g}) must be below high ({high:g})")
    scale = table.get("scale", "linear")
    if scale not in SCALES:
        raise SpaceError(f"{where}: {name}: scale must be linear or log, got {scale!r}")
    if scale == "log" and low <= 0:
        raise SpaceError(f"{where}: {name}: a log scale needs low > 0, got {low:g}")
    source = table.get("source")
    if not isinstance(source, str) or not source.strip():
        raise SpaceError(f"{where}: {name}: source must say where the range comes from")
    for label, value in (("low", low), ("high", high)):
        _build({**fixed, key: value}, where, f"{name} {label} {value:g}")
    return Param(key, low, high, scale == "log", source.strip(), integer)
