"""Run a grid of simulations on the local cores or a Ray cluster; resumable and loss-free.

Usage: rover-sim sweep SPEC.toml --out DIR [--jobs N] [--executor local|ray] [--address ADDR]

The spec (TOML) is a grid. Every run parameter may be a key (flat, e.g. ``friction``, or dotted,
e.g. ``track.friction``: the names ``RunConfig.with_overrides`` accepts; ints are accepted for
float parameters). The runs are the Cartesian product of the [grid] lists, in spec order (the
last key varies fastest):

    [grid]                          # every value a non-empty list
    path = ["straight", "winding"]
    speed_mm_s = [100, 500]
    controller = ["pid", "ccc"]
    friction = [0.4, 0.6]
    seed = [1, 2]

    [fixed]                         # optional: single values applied to every run
    gearbox_friction_nm = 0.3

    [calibration]                   # optional: the calibration runs' path, speed_mm_s, seed,
    speed_mm_s = 200                # track_seed, robot_seed (default: winding, 200 mm/s,
                                    # seed 10000; the rest is the setting's first run's)

Every run is evaluated with every odometry rule (experiments.evaluation.RULE_NAMES) using the
effective track widths calibrated once per physical setting (everything but path, speed and
seeds) on a calibration run against the gyro. A setting's calibration runs first (in parallel
with the others); its runs follow as soon as it is done. The whole spec is checked, every grid
point built as a RunConfig, before anything runs: a bad spec gets one error line.

Outputs in DIR:
  spec.toml                 a copy of the spec; DIR refuses a different spec
  runs/<run_id>.json        one file per finished run (run_id: hash of the run's full config)
  calibrations/<id>.json    one file per finished calibration
  results.csv, .parquet     one row per run and rule: the spec's parameters, rule, x_mm, y_mm,
                            error_mm, theta_error_deg, track_width_m, s_left, s_right, slip
                            statistics, travelled_m, status, reason, wall_time_s, run_id
  summary.md, summary.json  per path and rule: n, median and RMS end-point error by speed and by
                            friction, over runs that stopped at the path's end
  error_vs_speed.png, error_vs_friction.png
                            median end-point error per rule; bars span all seeds (and the other
                            grid axes) at each value

Status: "stopped" (reached the end), "lost" (left the path), "timeout", or "failed" with a
reason (physics diverged, a MuJoCo warning, a bad combination, a failed calibration). A failed
run is a result: the sweep goes on.

Resuming: each run and calibration file is written atomically the moment it ends; results are
reassembled from the files. Rerunning the same command after an interruption (even kill -9)
skips every finished run and repeats none; --retry-failed reruns the failed ones.

Executors: "local" (default) runs --jobs worker processes (default: all cores). "ray" runs the
same tasks on a Ray cluster started with `ray start --head` (--address ADDR, e.g. "auto") or on a
local Ray instance; it needs the extra: pip install -e '.[ray]'. Same seeds, same run_ids, same
numbers, whichever executor ran them. Progress (one line per finished run, with an ETA) goes to
stderr.
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import itertools
import json
import math
import os
import sys
import time
import tomllib
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from experiments.evaluation import (
    RULE_NAMES,
    calibrate,
    calibration_config,
    evaluate,
    physical_key,
    run_statistics,
)
from experiments.executors import WorkerError, make_executor
from rover_sim.config import RunConfig, parameter_names

TABLES = ("grid", "fixed", "calibration")
#: What a [calibration] table may set (not the physical setting, which is the runs').
CALIBRATION_KEYS = tuple(k for k in ("path", "speed_mm_s", "seed", "track_seed", "robot_seed")
                         if k in parameter_names())
RULE_COLUMNS = ("x_mm", "y_mm", "error_mm", "theta_error_deg", "track_width_m")
STAT_COLUMNS = ("s_left", "s_right", "slip_mean", "slip_abs_mean", "slip_p95", "skid_fraction",
                "spin_fraction", "travelled_m")
RUN_COLUMNS = ("status", "reason", "wall_time_s", "run_id", "calibration_id",
               "calibration_status")


# --------------------------------------------------------------------------------------- spec

@dataclass(frozen=True)
class SweepSpec:
    """A validated spec. Keys are as written in the spec; values normalised (int -> float for
    float parameters), so ``speed_mm_s = 100`` and ``= 100.0`` give the same runs."""

    grid: dict[str, list] = field(default_factory=dict)
    fixed: dict[str, Any] = field(default_factory=dict)
    calibration: dict[str, Any] = field(default_factory=dict)

    def points(self) -> list[dict[str, Any]]:
        """Every run's spec parameters (grid, then fixed), in grid order."""
        keys = list(self.grid)
        return [{**dict(zip(keys, values, strict=True)), **self.fixed}
                for values in itertools.product(*self.grid.values())]


@dataclass(frozen=True)
class PlannedRun:
    run_id: str
    params: dict[str, Any]
    config: dict[str, Any]
    calibration_id: str


@dataclass(frozen=True)
class Plan:
    runs: list[PlannedRun]
    calibrations: dict[str, dict[str, Any]]  # calibration_id -> the calibration run's config


def load_spec(path: str | os.PathLike) -> tuple[SweepSpec, str]:
    """The validated spec in ``path`` and its text."""
    text = Path(path).read_text()
    return parse_spec(text, where=str(path)), text


def parse_spec(text: str, *, where: str = "spec") -> SweepSpec:
    """Parse and check a spec's TOML text; every problem is one ``ValueError`` line."""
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
    grid_in, fixed_in = _undot(data.get("grid", {})), _undot(data.get("fixed", {}))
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
        if key not in CALIBRATION_KEYS:
            raise ValueError(f"{where}: [calibration] {key!r} cannot be set; choose from "
                             f"{', '.join(CALIBRATION_KEYS)} (the physical setting is the run's)")
        if isinstance(value, list | dict):
            raise ValueError(f"{where}: [calibration] {key} must be a single value")
        calibration[key] = _normalise(key, value, where, "calibration")
    spec = SweepSpec(grid, fixed, calibration)
    make_plan(spec, where=where)  # builds every RunConfig: impossible values fail here
    return spec


def make_plan(spec: SweepSpec, *, where: str = "spec") -> Plan:
    """Every run's config, run_id and calibration; raises ValueError on an impossible point."""
    base = RunConfig()
    runs, calibrations, ids, cal_of_setting = [], {}, {}, {}
    for params in spec.points():
        try:
            config = base.with_overrides(params)
        except ValueError as exc:
            raise ValueError(f"{where}: grid point {_describe(params)}: {exc}") from None
        key = physical_key(config)
        if key not in cal_of_setting:
            # the setting's first run in grid order stands for it, with the seeds reset so
            # that the calibration does not depend on which seeds the grid lists
            try:
                cal = calibration_config(config.with_overrides({"seed": 0, "track_seed": None}))
                cal = cal.with_overrides(spec.calibration)
            except ValueError as exc:
                raise ValueError(f"{where}: [calibration]: {exc}") from None
            cal_of_setting[key] = config_hash(cal.to_dict())
            calibrations[cal_of_setting[key]] = cal.to_dict()
        cal_id = cal_of_setting[key]
        run_id = config_hash(config.to_dict())
        if run_id in ids:
            raise ValueError(f"{where}: grid points {_describe(ids[run_id])} and "
                             f"{_describe(params)} are the same run")
        ids[run_id] = params
        runs.append(PlannedRun(run_id, params, config.to_dict(), cal_id))
    return Plan(runs, calibrations)


def config_hash(config: dict[str, Any]) -> str:
    """A stable id of a full config dict: 16 hex digits of the SHA-256 of its sorted JSON."""
    text = json.dumps(config, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _canonical_names() -> dict[str, str]:
    """Spec key -> canonical dotted name (``friction`` -> ``track.friction``)."""
    names = parameter_names()
    out = {}
    for name in names:
        if "." in name:
            out[name] = name
        else:
            dotted = [n for n in names if n.endswith(f".{name}")]
            out[name] = dotted[0] if len(dotted) == 1 else name
    return out


def _field_types() -> dict[str, str]:
    """Canonical name -> the annotation of its dataclass field (a string)."""
    from rover_sim.config import DriveTrainConfig, EncoderConfig, GyroConfig, TrackConfig

    types = {f.name: str(f.type) for f in dataclasses.fields(RunConfig)}
    for section, cls in (("track", TrackConfig), ("drive_train", DriveTrainConfig),
                         ("encoder", EncoderConfig), ("gyro", GyroConfig)):
        types.update({f"{section}.{f.name}": str(f.type) for f in dataclasses.fields(cls)})
    return types


_CANONICAL = _canonical_names()
_SECTIONS = {name.split(".", 1)[0] for name in _CANONICAL if "." in name}
_TYPES = _field_types()


def _undot(table: dict[str, Any]) -> dict[str, Any]:
    """TOML reads ``track.friction = 0.4`` as a table ``track``: turn it back into the key."""
    out = {}
    for key, value in table.items():
        if key not in _CANONICAL and key in _SECTIONS and isinstance(value, dict):
            out.update({f"{key}.{name}": v for name, v in value.items()})
        else:
            out[key] = value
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
    kind = _TYPES.get(_CANONICAL.get(key, key), "")
    if kind.startswith("float") and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if kind.startswith("dict") and isinstance(value, dict):
        for k, v in value.items():
            if not isinstance(v, int | float) or isinstance(v, bool):
                raise ValueError(f"{where}: [{table}] {key}.{k} must be a number, got {v!r}")
        return {k: float(v) if isinstance(v, int) else v for k, v in value.items()}
    if not isinstance(value, str | int | float | bool | dict):
        raise ValueError(f"{where}: [{table}] {key}: unsupported value {value!r}")
    return value


def _toml(value: Any) -> str:
    return json.dumps(value) if isinstance(value, str) else str(value)


def _fmt(value: Any) -> str:
    return f"{value:g}" if isinstance(value, float) else str(value)


def _describe(params: dict[str, Any]) -> str:
    return " ".join(f"{k}={_fmt(v)}" for k, v in params.items())


# -------------------------------------------------------------------- tasks (in the workers)

def calibration_task(payload: dict) -> dict:
    """Simulate a calibration run and fit the effective track widths (never raises)."""
    t0 = time.perf_counter()
    try:
        from rover_sim.runner import simulate

        result = simulate(RunConfig.from_dict(payload["config"]))
        warnings = result.info["mujoco_warnings"]
        if warnings:
            return _failed(t0, f"MuJoCo warnings: {', '.join(warnings)}")
        widths = calibrate(result.log, result.info["metres_per_count"])
        if not all(math.isfinite(b) and b > 0 for b in widths.values()):
            return _failed(t0, f"calibration gave no usable track width: {widths}")
        return {"status": result.info["status"], "reason": None,
                "track_widths": {k: float(v) for k, v in widths.items()},
                "wall_time_s": time.perf_counter() - t0}
    except Exception as exc:  # a failed calibration is a result, recorded with its reason
        return _failed(t0, _reason(exc))


def run_task(payload: dict) -> dict:
    """Simulate one run and evaluate it with every rule (never raises). Only small dicts leave
    the worker: the logs stay here."""
    t0 = time.perf_counter()
    try:
        from rover_sim.runner import simulate

        result = simulate(RunConfig.from_dict(payload["config"]))
        info = result.info
        if info["mujoco_warnings"]:
            return _failed(t0, f"MuJoCo warnings: {', '.join(info['mujoco_warnings'])}")
        rules = evaluate(result.log, result.truth, info, payload["track_widths"])
        stats = run_statistics(result.log, result.truth)
        return {"status": info["status"], "reason": None, "rules": rules, "stats": stats,
                "sim": {"sim_time_s": info["sim_time_s"], "physics_steps": info["physics_steps"],
                        "end_point_distance_m": info["end_point_distance_m"]},
                "wall_time_s": time.perf_counter() - t0}
    except Exception as exc:  # e.g. FloatingPointError when the physics diverges
        return _failed(t0, _reason(exc))


def _failed(t0: float, reason: str) -> dict:
    return {"status": "failed", "reason": reason, "wall_time_s": time.perf_counter() - t0}


def _reason(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {lines[0] if lines else ''}".rstrip(": ")


# ------------------------------------------------------------------------- files of a sweep

def write_json_atomic(path: Path, data: Any) -> None:
    """Write ``data`` to ``path`` so that a reader (or a kill) sees the old file or the new."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "w") as f:
        json.dump(data, f, indent=1, sort_keys=True)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _read_json(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def check_out_dir(out: Path, spec: SweepSpec) -> bool:
    """Raise if ``out`` holds another sweep (or anything else); True if it is a sweep to resume."""
    if not out.exists():
        return False
    if not out.is_dir():
        raise ValueError(f"--out {out} exists and is not a directory")
    copy = out / "spec.toml"
    if not copy.exists():
        if any(out.iterdir()):
            raise ValueError(f"--out {out} is not empty and holds no sweep (no spec.toml)")
        return False
    try:
        old = parse_spec(copy.read_text(), where=str(copy))
    except (ValueError, UnicodeDecodeError):
        raise ValueError(f"--out {out}: its sweep record {copy} is unreadable; give a new "
                         "--out") from None
    if old != spec:
        raise ValueError(f"{out} was made from a different spec ({copy}); give a new --out or "
                         "the same spec")
    return True


# ------------------------------------------------------------------------------- the sweep

@dataclass
class SweepReport:
    total_runs: int
    previously_done: int
    executed_runs: int
    executed_calibrations: int
    failed_runs: int
    wall_time_s: float
    outputs: list[Path]


def run_sweep(spec: SweepSpec, spec_text: str, out: str | os.PathLike, executor, *,
              retry_failed: bool = False, log: TextIO = sys.stderr) -> SweepReport:
    """Run every unfinished run of ``spec`` on ``executor``, recording each as it ends, then
    assemble the results. The executor is the caller's to close."""
    t_start = time.perf_counter()
    out = Path(out)
    resuming = check_out_dir(out, spec)
    plan = make_plan(spec)
    runs_dir, cal_dir = out / "runs", out / "calibrations"
    try:
        if not resuming:  # the spec first: a directory with anything in it has its spec.toml
            out.mkdir(parents=True, exist_ok=True)
            _write_text(out / "spec.toml", spec_text)
        runs_dir.mkdir(exist_ok=True)
        cal_dir.mkdir(exist_ok=True)
    except OSError as exc:
        raise ValueError(f"--out {out}: cannot write there ({exc.strerror or exc})") from None
    for stale in itertools.chain(runs_dir.glob(".*.tmp"), cal_dir.glob(".*.tmp")):
        stale.unlink(missing_ok=True)  # left by a sweep killed mid-write

    def finished(record: dict | None) -> bool:
        return record is not None and not (retry_failed and record["status"] == "failed")

    done = {r.run_id for r in plan.runs if finished(_read_json(runs_dir / f"{r.run_id}.json"))}
    cals = {cid: rec for cid in plan.calibrations
            if finished(rec := _read_json(cal_dir / f"{cid}.json"))}
    todo = [r for r in plan.runs if r.run_id not in done]
    waiting: dict[str, list[PlannedRun]] = {}
    run_queue: deque[PlannedRun] = deque()
    for r in todo:
        (run_queue.append(r) if r.calibration_id in cals
         else waiting.setdefault(r.calibration_id, []).append(r))
    cal_queue = deque(waiting)
    n_total, n_prev = len(plan.runs), len(done)
    n_tasks = len(cal_queue) + len(todo)
    print(f"sweep: {n_total} runs ({n_prev} already done), {len(plan.calibrations)} "
          f"calibration(s) ({len(cal_queue)} to run) on {executor.describe()} -> {out}",
          file=log, flush=True)

    physical = [k for k in spec.grid if _CANONICAL[k] not in CALIBRATION_KEYS]
    cal_desc = {}
    for r in plan.runs:
        cal_desc.setdefault(r.calibration_id, _describe({k: r.params[k] for k in physical}))
    counters = {"runs": n_prev, "tasks": 0, "cals": 0, "failed": 0}
    t0 = time.perf_counter()

    def eta() -> str:
        k = counters["tasks"]
        if k == 0 or k >= n_tasks:
            return "0s"
        return _duration((time.perf_counter() - t0) / k * (n_tasks - k))

    def record_run(r: PlannedRun, result: dict, cal: dict) -> None:
        rec = {"run_id": r.run_id, "params": r.params, "config": r.config,
               "calibration_id": r.calibration_id, "calibration_status": cal["status"],
               "track_widths": cal.get("track_widths"), **result}
        write_json_atomic(runs_dir / f"{r.run_id}.json", rec)
        counters["runs"] += 1
        counters["tasks"] += 1
        counters["failed"] += result["status"] == "failed"
        why = f" ({result['reason']})" if result["reason"] else ""
        print(f"[{counters['runs']:>{len(str(n_total))}}/{n_total}] {r.run_id} "
              f"{_describe({k: r.params[k] for k in spec.grid})}: {result['status']}{why} in "
              f"{result['wall_time_s']:.1f} s, ETA {eta()}", file=log, flush=True)

    in_flight: dict[Any, tuple[str, Any]] = {}
    while True:
        while len(in_flight) < executor.capacity and (cal_queue or run_queue):
            if cal_queue:
                cid = cal_queue.popleft()
                payload = {"config": plan.calibrations[cid]}
                in_flight[executor.submit(calibration_task, payload)] = ("cal", cid)
            else:
                r = run_queue.popleft()
                payload = {"config": r.config,
                           "track_widths": cals[r.calibration_id]["track_widths"]}
                in_flight[executor.submit(run_task, payload)] = ("run", r)
        if not in_flight:
            break
        for handle, result in executor.wait_any(list(in_flight)):
            kind, item = in_flight.pop(handle)
            if kind == "run":
                record_run(item, result, cals[item.calibration_id])
                continue
            rec = {"calibration_id": item, "config": plan.calibrations[item], **result}
            write_json_atomic(cal_dir / f"{item}.json", rec)
            cals[item] = rec
            counters["cals"] += 1
            counters["tasks"] += 1
            widths = result.get("track_widths")
            what = (f"B baseline {widths['baseline']:.3f} m, er1 {widths['er1']:.3f} m"
                    if widths else result["reason"])
            print(f"[calibration {counters['cals']}/{n_tasks - len(todo)}] {item} "
                  f"{cal_desc[item]}: "
                  f"{result['status']} ({what}) in {result['wall_time_s']:.1f} s, ETA {eta()}",
                  file=log, flush=True)
            for r in waiting.pop(item, []):
                if result["status"] == "failed":
                    record_run(r, {"status": "failed", "wall_time_s": 0.0,
                                   "reason": f"calibration failed: {result['reason']}"}, rec)
                else:
                    run_queue.append(r)

    outputs = assemble(out, spec, plan)
    wall = time.perf_counter() - t_start
    n_failed = sum(1 for r in plan.runs
                   if (_read_json(runs_dir / f"{r.run_id}.json") or {}).get("status") == "failed")
    print(f"sweep: done: {n_total} runs ({n_total - n_prev} now, {n_failed} failed in all) in "
          f"{_duration(wall)}; wrote {', '.join(p.name for p in outputs)}", file=log, flush=True)
    return SweepReport(n_total, n_prev, len(todo), counters["cals"], n_failed, wall, outputs)


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}h{m:02d}m{s:02d}s" if h else (f"{m}m{s:02d}s" if m else f"{s}s")


# -------------------------------------------------------------------------------- outputs

def result_rows(out: Path, spec: SweepSpec, plan: Plan) -> list[dict[str, Any]]:
    """One row per run and rule, in grid order then rule order, from the run files."""
    param_keys = list(spec.grid) + list(spec.fixed)
    rows = []
    for r in plan.runs:
        rec = _read_json(out / "runs" / f"{r.run_id}.json")
        if rec is None:
            continue
        rules, stats = rec.get("rules") or {}, rec.get("stats") or {}
        for rule in RULE_NAMES:
            row: dict[str, Any] = {k: _cell(r.params[k]) for k in param_keys}
            row["rule"] = rule
            row.update({c: rules.get(rule, {}).get(c, math.nan) for c in RULE_COLUMNS})
            row.update({c: stats.get(c, math.nan) for c in STAT_COLUMNS})
            row.update(status=rec["status"], reason=rec.get("reason"),
                       wall_time_s=rec["wall_time_s"], run_id=r.run_id,
                       calibration_id=r.calibration_id,
                       calibration_status=rec.get("calibration_status"))
            row["_speed_mm_s"] = r.config["speed_mm_s"]
            row["_friction"] = r.config["track"]["friction"]
            row["_path"] = r.config["path"]
            row["_controller"] = r.config["controller"]
            rows.append(row)
    return rows


def _cell(value: Any) -> Any:
    return json.dumps(value, sort_keys=True) if isinstance(value, dict) else value


def assemble(out: Path, spec: SweepSpec, plan: Plan) -> list[Path]:
    """(Re)write results.csv/.parquet, summary.md/.json and the plots from the run files."""
    rows = result_rows(out, spec, plan)
    columns = [c for c in rows[0] if not c.startswith("_")] if rows else []
    public = [{c: row[c] for c in columns} for row in rows]
    written = [_write_csv(out / "results.csv", columns, public)]
    parquet = _write_parquet(out / "results.parquet", public)
    if parquet:
        written.append(parquet)
    summary = summarise(rows)
    write_json_atomic(out / "summary.json", summary)
    _write_text(out / "summary.md", summary_markdown(summary))
    written += [out / "summary.md", out / "summary.json"]
    written += plot(rows, out)
    return written


def _write_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _write_csv(path: Path, columns: list[str], rows: list[dict]) -> Path:
    import csv

    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: "" if v is None or (isinstance(v, float) and math.isnan(v))
                             else v for k, v in row.items()})
    os.replace(tmp, path)
    return path


def _write_parquet(path: Path, rows: list[dict]) -> Path | None:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        print("sweep: pyarrow is not installed, no results.parquet (pip install -e "
              "'.[parquet]')", file=sys.stderr)
        return None
    tmp = path.with_name(f".{path.name}.tmp")
    pq.write_table(pa.Table.from_pylist(rows), tmp)
    os.replace(tmp, path)
    return path


def summarise(rows: list[dict]) -> dict[str, Any]:
    """Per path, rule and speed (and friction): n, median and RMS end-point error (mm), over the
    runs that stopped at the end of the path; and the count of runs by status."""
    import numpy as np

    statuses: dict[str, int] = {}
    for row in rows:
        if row["rule"] == RULE_NAMES[0]:
            statuses[row["status"]] = statuses.get(row["status"], 0) + 1
    ok = [row for row in rows if row["status"] == "stopped"]
    by: dict[str, list] = {}
    for axis in ("speed_mm_s", "friction"):
        groups: dict[tuple, list[float]] = {}
        for row in ok:
            groups.setdefault((row["_path"], row[f"_{axis}"], row["rule"]), []).append(
                row["error_mm"])
        entries = []
        for (path, value, rule), errors in sorted(
                groups.items(), key=lambda g: (g[0][0], g[0][1], RULE_NAMES.index(g[0][2]))):
            e = np.asarray(errors)
            entries.append({"path": path, axis: value, "rule": rule, "n": int(e.size),
                            "median_error_mm": float(np.median(e)),
                            "rms_error_mm": float(np.sqrt(np.mean(e**2)))})
        by[axis] = entries
    return {"runs_by_status": statuses, "rules": list(RULE_NAMES), "by": by}


def summary_markdown(summary: dict[str, Any]) -> str:
    lines = ["# Sweep summary", "",
             "Runs by status: " + ", ".join(f"{k} {v}" for k, v in
                                            sorted(summary["runs_by_status"].items())), "",
             "End-point error (mm) over the runs that stopped at the end of the path: "
             "median / RMS, n runs.", ""]
    rules = summary["rules"]
    for axis, entries in summary["by"].items():
        for path in sorted({e["path"] for e in entries}):
            cells: dict[Any, dict[str, str]] = {}
            for e in entries:
                if e["path"] == path:
                    cells.setdefault(e[axis], {})[e["rule"]] = (
                        f"{e['median_error_mm']:.0f} / {e['rms_error_mm']:.0f} ({e['n']})")
            lines += [f"## {path} path, by {axis}", "",
                      f"| {axis} | " + " | ".join(rules) + " |",
                      "|---" * (len(rules) + 1) + "|"]
            for value in sorted(cells):
                lines.append(f"| {_fmt(value)} | "
                             + " | ".join(cells[value].get(r, "-") for r in rules) + " |")
            lines.append("")
    return "\n".join(lines)


def plot(rows: list[dict], out: Path) -> list[Path]:
    """error_vs_speed.png and error_vs_friction.png: one panel per path, one line per rule
    (median end-point error), bars from the smallest to the largest error over the seeds and
    the other grid axes at each value."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    ok = [row for row in rows if row["status"] == "stopped"]
    paths = sorted({row["_path"] for row in ok})
    written = []
    for axis, label in (("speed_mm_s", "commanded speed (mm/s)"),
                        ("friction", "tyre-sand friction coefficient")):
        fig, axes = plt.subplots(1, max(len(paths), 1), figsize=(6 * max(len(paths), 1), 4.2),
                                 squeeze=False)
        for ax, path in zip(axes[0], paths, strict=False):
            for k, rule in enumerate(RULE_NAMES):
                values: dict[float, list[float]] = {}
                for row in ok:
                    if row["_path"] == path and row["rule"] == rule:
                        values.setdefault(row[f"_{axis}"], []).append(row["error_mm"])
                xs = np.array(sorted(values))
                if xs.size == 0:
                    continue
                med = np.array([np.median(values[x]) for x in xs])
                lo = np.array([np.min(values[x]) for x in xs])
                hi = np.array([np.max(values[x]) for x in xs])
                # a small offset per rule keeps the bars of the rules apart
                span = (xs.max() - xs.min()) or max(abs(xs[0]), 1.0)
                dx = (k - (len(RULE_NAMES) - 1) / 2) * 0.012 * span
                ax.errorbar(xs + dx, med, yerr=[med - lo, hi - med], marker="o", capsize=3,
                            label=rule)
            ax.set_title(f"{path} path")
            ax.set_xlabel(label)
            ax.set_ylabel("end-point error (mm)")
            ax.grid(alpha=0.3)
            ax.legend(fontsize="small")
        if not paths:
            axes[0][0].text(0.5, 0.5, "no run stopped at the end of its path", ha="center",
                            transform=axes[0][0].transAxes)
        fig.suptitle("End-point error by rule: median; bars span the seeds (and other grid axes)")
        fig.tight_layout()
        path_png = out / f"error_vs_{'speed' if axis == 'speed_mm_s' else 'friction'}.png"
        tmp = path_png.with_name(f".{path_png.name}.tmp.png")
        fig.savefig(tmp, dpi=110)
        plt.close(fig)
        os.replace(tmp, path_png)
        written.append(path_png)
    written.append(plot_effectiveness(ok, out))
    return written


def plot_effectiveness(ok: list[dict], out: Path) -> Path:
    """effectiveness_vs_speed.png: the paper's Figure 7 over the sweep, S (Eq. 5-7, mean of the
    sides) against speed per controller and path; median, bars over the seeds."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    runs = {row["run_id"]: row for row in ok}  # S is per run, not per rule
    fig, ax = plt.subplots(figsize=(6, 4.2))
    groups: dict[tuple[str, str], dict[float, list[float]]] = {}
    for row in runs.values():
        s = (row["s_left"] + row["s_right"]) / 2
        groups.setdefault((row["_controller"], row["_path"]), {}).setdefault(
            row["_speed_mm_s"], []).append(s)
    for (controller, path), values in sorted(groups.items()):
        xs = np.array(sorted(values))
        med = np.array([np.median(values[x]) for x in xs])
        lo = np.array([np.min(values[x]) for x in xs])
        hi = np.array([np.max(values[x]) for x in xs])
        ax.errorbar(xs, med, yerr=[med - lo, hi - med], marker="*" if controller == "pid" else "o",
                    capsize=3, label=f"{controller.upper()}, {path}")
    ax.set_xlabel("commanded speed (mm/s)")
    ax.set_ylabel("effectiveness S (Eq. 5-7)")
    ax.set_title("Figure 7 over the sweep: front/back count differences")
    ax.grid(alpha=0.3)
    if groups:
        ax.legend(fontsize="small")
    fig.tight_layout()
    path_png = out / "effectiveness_vs_speed.png"
    tmp = path_png.with_name(f".{path_png.name}.tmp.png")
    fig.savefig(tmp, dpi=110)
    plt.close(fig)
    os.replace(tmp, path_png)
    return path_png


# ---------------------------------------------------------------------------------- command

def add_arguments(parser) -> None:
    parser.add_argument("spec", metavar="SPEC.toml", help="the sweep's grid (format above)")
    parser.add_argument("--out", required=True, metavar="DIR",
                        help="output directory; rerun with the same DIR to resume")
    parser.add_argument("--jobs", type=int, default=None, metavar="N",
                        help="runs at once (default: all cores; for Ray: the cluster's CPUs)")
    parser.add_argument("--executor", choices=("local", "ray"), default="local",
                        help="local worker processes (default) or Ray")
    parser.add_argument("--address", default=None, metavar="ADDR",
                        help="Ray cluster address (e.g. auto); default: a local Ray instance")
    parser.add_argument("--retry-failed", action="store_true",
                        help="rerun the runs (and calibrations) recorded as failed")


def main(args) -> int:
    spec, text = load_spec(args.spec)
    check_out_dir(Path(args.out), spec)  # refuse before starting any worker
    executor = make_executor(args.executor, args.jobs, args.address)
    try:
        report = run_sweep(spec, text, args.out, executor, retry_failed=args.retry_failed)
    except WorkerError as exc:
        print(f"rover-sim sweep: error: {exc}", file=sys.stderr)
        return 1
    finally:
        executor.close()
    return 0 if report.failed_runs < report.total_runs else 1
