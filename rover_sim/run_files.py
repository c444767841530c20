"""A run directory on disk: ``log.csv``, ``truth.csv``, ``series.csv``, ``model.xml``, ``run.json``
and ``manifest.json``.

Written all-or-nothing through ``rover_sim.atomic``: everything goes into a hidden temporary
sibling directory, which gets its ``manifest.json`` and is renamed into place at the end. An
existing run is never overwritten half-way: without ``force`` it is refused before anything runs;
with ``force`` the old directory is replaced only once the new one is complete, and only if it
holds nothing but what rover-sim wrote there.
"""

from __future__ import annotations

import io
import json
import math
from pathlib import Path

import numpy as np

from rover_sim.atomic import (
    RECORDING_FOURCCS,
    atomic_directory,
    check_name,
    check_replaceable,
    check_signed_file,
    check_writable,
    not_ours,
)
from rover_sim.errors import (
    OutputError,
    OutputExistsError,
    OutputNotOursError,
    OutputNotWritableError,
)
from rover_sim.tables import format_rows

#: The Pioneer's log and truth columns; ``log_columns``/``truth_columns`` give any run's.
LOG_COLUMNS = ("t", "lf", "lb", "rf", "rb", "gyro_z")
TRUTH_COLUMNS = ("t", "x", "y", "yaw", "angle_lf", "angle_lb", "angle_rf", "angle_rb",
                 "slip_lf", "slip_lb", "slip_rf", "slip_rb")
SERIES_FILE = "series.csv"


def log_columns(log: dict) -> tuple[str, ...]:
    """log.csv's columns of a run (the log contract): t, every encoder (left then right, front
    to back), gyro_z, and each encoder's commanded share when the run was steered."""
    encoders = [k for k in log if k[0] in "lr" and k not in ("t", "gyro_z")]
    shares = [f"share_{w}" for w in encoders if f"share_{w}" in log]
    return ("t", *encoders, "gyro_z", *shares)


def truth_columns(truth: dict) -> tuple[str, ...]:
    """truth.csv's columns of a run: t, x, y, yaw, every wheel's angle and slip (and steering
    angle, for steered wheels)."""
    keep = ("angle_", "slip_", "steer_")
    return ("t", "x", "y", "yaw", *[k for p in keep for k in truth if k.startswith(p)])


def check_out_dir(out: Path, *, force: bool = False, marker: str = "run.json") -> None:
    """Refuse, before any work, an output that exists (unless ``force``), that the final rename
    could not replace (a mount point), or that cannot be written: one ``rover_sim.errors``
    error carrying ``out`` and the reason.

    ``force`` replaces only an earlier output of this tool: a directory whose every file is in
    its manifest, unchanged, ``marker`` among them (``rover_sim.atomic.not_ours``). A directory
    that holds anything else is never touched, nor is anything that is not a directory.
    """
    if not str(out).strip():
        raise OutputError(out, "names no directory", remedy="give the run directory to write")
    out = Path(out)
    check_name(out)
    here = Path.cwd().resolve()
    if out.resolve() == here or out.resolve() in here.parents:
        raise OutputError(out, "is the current directory or holds it",
                          remedy="choose a new one")
    check_replaceable(out)  # a link, a device, a FIFO, a socket, a mount point
    if out.exists() and not out.is_dir():
        raise OutputNotOursError(out, "exists and is not a directory")
    if out.is_dir() and any(out.iterdir()):
        if not force:
            raise OutputExistsError(out, "already holds files")
        reason = not_ours(out, marker)
        if reason is not None:
            raise OutputNotOursError(out, f"holds {reason}")
    parent = out.resolve().parent
    try:  # missing parents are made, as mkdir -p would
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise OutputNotWritableError(out, f"is in {parent}, which cannot be made "
                                     f"({exc.strerror})") from None
    check_writable(out)


def check_recording(path: Path, *, force: bool) -> None:
    """Refuse, before any work, a recording path that is no ``.rrd`` file, would replace an
    existing file without ``force``, or even with it anything but a Rerun recording (a device,
    a FIFO, another file), or lies in a directory that cannot be written."""
    check_signed_file(path, force=force, suffix=".rrd", signatures=RECORDING_FOURCCS,
                      what="a Rerun recording")


def write_csv(path: Path, columns: dict[str, np.ndarray], formats: dict[str, str]) -> None:
    """The columns as a CSV table, each value in its column's %-format (default ``%.9g``),
    formatted by ``rover_sim.tables`` (compiled) or, where it cannot, by Python: the same text."""
    _write_table(path, columns, formats)


def _write_table(path: Path, columns: dict[str, np.ndarray], formats: dict[str, str], *,
                 read_back: bool = False) -> tuple[str, np.ndarray | None]:
    """``write_csv``; returns (the rows' text, with ``read_back`` and the compiled writer the
    table as a reader parses that text: rows x columns of float64, else None)."""
    names = list(columns)
    cells = [formats.get(name, "%.9g") for name in names]
    compiled = format_rows([columns[name] for name in names], cells, read_back=read_back)
    if compiled is not None:
        body, parsed = compiled
        data = np.column_stack(parsed) if parsed else None
    else:  # one format per row: a cell's text is the same as formatted alone, at half the cost
        row = ",".join(cells)
        values = [columns[name].tolist() for name in names]
        body = "".join(f"{row % cells}\n" for cells in zip(*values, strict=True))
        data = None
    Path(path).write_text(",".join(names) + "\n" + body)
    return body, data


def write_run(result, out: Path, *, force: bool = False, extra_files: dict | None = None) -> Path:
    """Write a ``RunResult`` into ``out`` atomically; returns ``out``.

    ``extra_files``: name -> callable(path) writing more files into the run (e.g. a recording).
    """
    _write_run(result, Path(out), force=force, extra_files=extra_files)
    return Path(out)


def save_run(result, out: Path) -> dict:
    """``write_run(result, out)``; returns what was written, for ``read_saved``."""
    return _write_run(result, Path(out), read_back=True)


def read_saved(out: Path, written: dict) -> dict:
    """What ``read_run(out, series=False)`` reads from the files ``save_run`` wrote (``written``
    is its answer), taken from the text written instead and checked the same way (the same
    ValueError): a reproduction's worker returns a run as a resumed reproduction reads it,
    without reading it and parsing its numbers a second time."""
    out = Path(out)
    info = _read_info(out / "run.json", written["run.json"])
    tables = {}
    for name in ("log.csv", "truth.csv"):
        columns, body, data = written[name]
        header = ",".join(columns).strip().split(",")  # as read_csv reads the header line
        tables[name] = _table(out / name, header, body, counts=name == "log.csv", data=data)
    return _checked_run(out, info, tables["log.csv"], tables["truth.csv"])


def _write_run(result, out: Path, *, force: bool = False, extra_files: dict | None = None,
               read_back: bool = False) -> dict:
    """``write_run``; returns {"run.json": its text, "log.csv", "truth.csv": (header, body,
    parsed table or None)}, the tables parsed only with ``read_back`` (``_write_table``)."""
    check_out_dir(out, force=force)
    written = {}
    with atomic_directory(out) as tmp:
        columns = log_columns(result.log)
        count_fmt = {w: "%d" for w in columns if w[0] in "lr" and w != "t"}
        written["log.csv"] = (columns, *_write_table(
            tmp / "log.csv", {k: result.log[k] for k in columns},
            {"t": "%.4f", "gyro_z": "%.9e", **count_fmt}, read_back=read_back))
        # Angles at full precision, so that the counts can be recomputed from the file exactly.
        columns = truth_columns(result.truth)
        angle_fmt = {k: "%.17g" for k in columns if k.startswith("angle_")}
        written["truth.csv"] = (columns, *_write_table(
            tmp / "truth.csv", {k: result.truth[k] for k in columns},
            {"t": "%.4f", **angle_fmt}, read_back=read_back))
        write_csv(tmp / SERIES_FILE, {"t": result.log["t"], **result.series}, {"t": "%.4f"})
        (tmp / "model.xml").write_text(result.model_xml)
        written["run.json"] = json.dumps(result.info, indent=2, sort_keys=True) + "\n"
        (tmp / "run.json").write_text(written["run.json"])
        for name, writer in (extra_files or {}).items():
            writer(tmp / name)
    return written


#: run.json's numbers that reading a run needs (``runner.describe`` writes them): each positive.
RUN_NUMBERS = ("metres_per_count", "track_width_m", "firmware_track_width_m", "wheel_radius_m")


def read_csv(path: Path, *, counts: bool = True) -> dict[str, np.ndarray]:
    """A CSV written by ``write_csv`` back as columns of float64, with ``counts`` the encoder
    columns (log.csv's, named l... or r..., not share_) as int64, each an integer; a file that
    is not such a table is one ValueError naming it (and the row, where one is at fault). Read
    truth.csv and series.csv with ``counts=False``: series.csv's ``rate_*`` are no counts."""
    path = Path(path)
    try:
        with open(path, encoding="utf-8") as f:
            header = f.readline().strip().split(",")
            body = f.read()
    except UnicodeDecodeError:
        raise ValueError(f"{path} is not a text CSV file") from None
    except FileNotFoundError:
        raise ValueError(f"{path}: no such file") from None
    except OSError as exc:
        raise ValueError(f"{path} cannot be read ({exc.strerror or exc})") from None
    return _table(path, header, body, counts=counts)


def _table(path: Path, header: list[str], body: str, *, counts: bool,
           data: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """``read_csv``'s columns of a table's ``header`` and ``body`` (its rows' text), parsed
    (``data``: already parsed, rows x columns) and checked."""
    if not body.strip():
        raise ValueError(f"{path} has no data rows")
    if not body.endswith("\n"):
        raise ValueError(f"{path} is cut short: its last line has no line end")
    if data is None:
        try:
            data = np.loadtxt(io.StringIO(body), delimiter=",", ndmin=2)
        except ValueError as exc:
            raise ValueError(_table_error(path, body, len(header), exc)) from None
    if data.shape[1] != len(header):
        raise ValueError(f"{path}: {data.shape[1]} values per row under {len(header)} column "
                         "names")
    cols = {}
    for j, name in enumerate(header):
        col = data[:, j]
        if counts and name[:1] in ("l", "r") and not name.startswith("share_"):
            bad = ~np.isfinite(col) | (col != np.round(col)) | (np.abs(col) > 2.0**53)
            if bad.any():
                i = int(np.flatnonzero(bad)[0])
                raise ValueError(f"{path}: row {i + 1} (line {i + 2}), column '{name}': "
                                 f"{float(col[i])!r} is not an integer count")
            col = col.astype(np.int64)
        cols[name] = col
    return cols


def _table_error(path: Path, body: str, columns: int, exc: ValueError) -> str:
    """One line for a table numpy could not read: the first line with the wrong number of
    values or an empty one (a cut or damaged file), else numpy's reason without its advice."""
    for number, line in enumerate(body.splitlines(), start=2):
        values = line.split(",")
        if line.strip() and len(values) != columns:
            return (f"{path}: line {number} has {len(values)} values, the header names "
                    f"{columns}: the file is cut short or damaged")
        if line.strip() and not all(v.strip() for v in values):
            empty = next(j for j, v in enumerate(values, start=1) if not v.strip())
            return (f"{path}: line {number} has no value in column {empty}: the file is cut "
                    "short or damaged")
    return f"{path}: {str(exc).splitlines()[0].split(';')[0]}"


def read_run(run_dir: Path, *, series: bool = True) -> dict:
    """A run directory's files: {"log", "truth", "series", "info"}, checked as far as reading
    them needs: run.json a run's record with ``RUN_NUMBERS``, log.csv the log contract
    (``odometry.from_columns``, ``odometry.check_plausible``), truth.csv a row per log row.
    Anything else is one ValueError naming the file and what is wrong. ``series=False`` leaves
    series.csv unread (an evaluation needs only the others; it is most of the bytes)."""
    run_dir = Path(run_dir)
    if not (run_dir / "run.json").is_file():
        raise ValueError(f"{run_dir} is not a run directory (no run.json)")
    info = _read_info(run_dir / "run.json")
    for name in ("log.csv", "truth.csv"):
        if not (run_dir / name).is_file():
            raise ValueError(f"{run_dir} has no {name}: not a complete run directory")
    out = _checked_run(run_dir, info, read_csv(run_dir / "log.csv"),
                       read_csv(run_dir / "truth.csv", counts=False))
    if series and (run_dir / SERIES_FILE).is_file():
        out["series"] = read_csv(run_dir / SERIES_FILE, counts=False)
        rows = len(out["series"].get("t", ()))
        if rows != len(out["log"]["t"]):  # a row per log row: the viewer's plots share its time
            raise ValueError(f"{run_dir / SERIES_FILE} has {rows} rows, log.csv "
                             f"{len(out['log']['t'])}: one of them is cut short")
    return out


def _checked_run(run_dir: Path, info: dict, log: dict, truth: dict) -> dict:
    """{"info", "log", "truth"} of a run read from ``run_dir``, log.csv checked against the
    log contract, truth.csv for its columns and rows (``read_run``)."""
    _check_log(run_dir / "log.csv", log, info)
    wheels = [k for k in log if k[:1] in ("l", "r") and not k.startswith("share_")]
    missing = [k for k in ("t", "x", "y", "yaw", *(f"{c}_{w}" for c in ("angle", "slip")
                                                   for w in wheels)) if k not in truth]
    if missing:  # a wheel's too: the plot, the viewer and the evaluation read them
        raise ValueError(f"{run_dir / 'truth.csv'} has no column '{missing[0]}'")
    if len(truth["t"]) != len(log["t"]):
        raise ValueError(f"{run_dir / 'truth.csv'} has {len(truth['t'])} rows, log.csv "
                         f"{len(log['t'])}: one of them is cut short")
    return {"info": info, "log": log, "truth": truth}


def _read_info(path: Path, text: str | None = None) -> dict:
    """run.json (``text``: its text, already read) as a run's record: an object with a
    'config' object and ``RUN_NUMBERS``."""
    try:
        info = json.loads(path.read_text(encoding="utf-8") if text is None else text)
    except (ValueError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path} is not valid JSON ({exc})") from None
    if not isinstance(info, dict) or not isinstance(info.get("config", {}), dict):
        raise ValueError(f"{path} is not a run's record (expected an object with a 'config' "
                         "object)")
    for key in RUN_NUMBERS:
        value = info.get(key)
        if key not in info:
            raise ValueError(f"{path} has no '{key}': not a run's record (rover-sim run writes "
                             "it)")
        if (isinstance(value, bool) or not isinstance(value, int | float)
                or not math.isfinite(value) or value <= 0):
            raise ValueError(f"{path}: '{key}' is {value!r}, not a positive number")
    return info


def _check_log(path: Path, log: dict, info: dict) -> None:
    """log.csv against the log contract and its plausibility bound (ValueError naming it)."""
    from odometry import LogError, check_plausible, from_columns

    try:
        check_plausible(from_columns(log), float(info["metres_per_count"]))
    except LogError as exc:
        raise exc.located(str(path), lambda row: row + 1) from None
