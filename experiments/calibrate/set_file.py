"""A parameter file: ``{key: value}`` in JSON (``best.json``) or TOML, each key a ``--set`` name,
applied as ``--set KEY=VALUE`` would be (``rover-sim run | reproduce | sweep --set-file FILE``:
``cli.run.set_items``).

    {"controller_bandwidth_rad_s": 4.6, "current_limit_nm": 4.2, "sand_depth_m": 0.022}

A TOML file may group a section's keys in its table (``[soil]`` ``bekker_n = 1.0`` is
``soil.bekker_n``). A file that cannot be read, is no table, names an unknown parameter or a
value the run's configuration refuses is one ``ValueError`` line naming the file.
"""

from __future__ import annotations

import json
import tomllib
from pathlib import Path
from typing import Any

from rover_sim.config import SECTIONS, RunConfig, canonical_name


def read_set_file(path: str | Path) -> dict[str, Any]:
    """The parameters in ``path`` (JSON, or TOML: by its suffix, else whichever parses), each
    checked by building a configuration with them."""
    where = str(path)
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as exc:
        raise ValueError(f"{where}: cannot read it ({exc.strerror or exc})") from None
    except UnicodeDecodeError:
        raise ValueError(f"{where}: not a text file") from None
    data = _parse(text, Path(path).suffix.lower(), where)
    if not isinstance(data, dict) or not data:
        raise ValueError(f"{where}: expected a table of parameters {{KEY: VALUE}}, got "
                         f"{'an empty one' if data == {} else type(data).__name__}")
    flat: dict[str, Any] = {}
    for key, value in data.items():
        items = {f"{key}.{k}": v for k, v in value.items()} \
            if key in SECTIONS and isinstance(value, dict) else {key: value}
        for name, item in items.items():
            if name in flat:  # "soil.bekker_n" and [soil] bekker_n
                raise ValueError(f"{where}: {name} is given twice")
            flat[name] = item
    seen: dict[str, str] = {}
    for key in flat:
        try:
            canonical = canonical_name(key)
        except ValueError as exc:
            raise ValueError(f"{where}: {exc}") from None
        if canonical in seen:
            raise ValueError(f"{where}: {seen[canonical]} and {key} set the same parameter")
        seen[canonical] = key
    try:
        RunConfig().with_overrides(flat)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None
    return flat


class _GivenTwice(Exception):
    """A JSON object that names a key twice (json.loads would keep the last silently)."""


def _unique(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    data: dict[str, Any] = {}
    for key, value in pairs:
        if key in data:
            raise _GivenTwice(key)
        data[key] = value
    return data


def _parse(text: str, suffix: str, where: str) -> Any:
    def as_json() -> Any:
        return json.loads(text, object_pairs_hook=_unique)

    def as_toml() -> Any:
        return tomllib.loads(text)

    order = {".json": (as_json,), ".toml": (as_toml,)}.get(suffix, (as_json, as_toml))
    for parse in order:
        try:
            return parse()
        except _GivenTwice as exc:
            raise ValueError(f"{where}: {exc.args[0]} is given twice") from None
        except (ValueError, tomllib.TOMLDecodeError):
            continue
    kinds = {".json": "JSON", ".toml": "TOML"}.get(suffix, "JSON or TOML")
    raise ValueError(f"{where}: not valid {kinds}")


def write_set_file(path: str | Path, params: dict[str, Any]) -> None:
    """``params`` as a JSON parameter file, atomically (what ``read_set_file`` reads back)."""
    from rover_sim.atomic import write_json

    write_json(Path(path), dict(params), indent=2)


def toml_value(value: Any) -> str:
    """A value in TOML's words (strings, booleans, numbers, lists, inline tables)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(v)}" for k, v in value.items()) \
            + "}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if value is None:
        raise ValueError("null has no TOML form: leave the key out for the default")
    return repr(value)


def sweep_spec_with(text: str, path: str | Path, where: str) -> str:
    """A sweep spec's TOML ``text`` with ``path``'s parameters added to its [fixed] (refused if
    the spec sets one of them itself), as the spec the sweep runs and records."""
    found = read_set_file(path)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{where}: not valid TOML: {exc}") from None
    spec_keys = {}
    for table in ("grid", "fixed"):
        for key, value in (data.get(table) or {}).items():
            names = [f"{key}.{k}" for k in value] if key in SECTIONS and isinstance(value, dict) \
                else [key]
            for name in names:
                try:
                    spec_keys[canonical_name(name)] = (table, name)
                except ValueError:
                    pass  # the spec's own check names it
    for key in found:
        if canonical_name(key) in spec_keys:
            table, name = spec_keys[canonical_name(key)]
            raise ValueError(f"{path}: {key} is also in {where}'s [{table}] ({name}): give it "
                             "once")
    lines = [f"# {where} with the parameters of {path} in [fixed]", ""]
    for table in ("grid", "fixed", "calibration"):
        rows = dict(data.get(table) or {})
        if table == "fixed":
            rows.update(found)
        if rows:
            lines.append(f"[{table}]")
            lines += [f"{json.dumps(k)} = {toml_value(v)}" for k, v in rows.items()]
            lines.append("")
    return "\n".join(lines)
