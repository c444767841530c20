"""Run a grid of simulations on the local cores or a Ray cluster; resumable and loss-free.

Usage: rover-sim sweep SPEC.toml --out DIR [--jobs N] [--executor local|ray] [--address ADDR]
       [--robot ROBOT]

The spec (TOML) is a grid. Every run parameter may be a key (flat, e.g. ``bekker_n``, or
dotted, e.g. ``soil.bekker_n``: the names ``RunConfig.with_overrides`` accepts; ints are accepted
for float parameters). The runs are the Cartesian product of the [grid] lists, in spec order (the
last key varies fastest):

    [grid]                          # every value a non-empty list
    path = ["straight", "winding"]
    speed_mm_s = [100, 500]
    controller = ["pid", "ccc"]
    friction_angle_deg = [28, 33]
    seed = [1, 2]

    [fixed]                         # optional: single values applied to every run
    gearbox_friction_nm = 0.3

    [calibration]                   # optional: the calibration runs' speed_mm_s, seed,
    speed_mm_s = 200                # track_seed, robot_seed (default: 200 mm/s, seed 10000;
                                    # the rest is the setting's first run's). Not the path:
                                    # the track width is fitted on the winding path, the
                                    # distance per count on the straight one

Every run is evaluated with every odometry rule (odometry.Rule) using the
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
                            every other numeric grid axis with several values (not the seeds),
                            over runs that stopped at the path's end
  error_vs_speed.png, error_vs_<key>.png
                            median end-point error per rule against each of those axes; bars
                            span all seeds (and the other grid axes) at each value
  effectiveness_vs_speed.png  the paper's Figure 7 over the sweep: S per controller and path

Status: "stopped" (reached the end), "lost" (left the path), "timeout", or "failed" with a
reason (physics diverged, a MuJoCo warning, a bad combination, a failed calibration). A failed
run is a result: the sweep goes on.

Resuming: each run and calibration file is written atomically the moment it ends; results are
reassembled from the files. Rerunning the same command after an interruption (even kill -9)
skips every finished run and repeats none; --retry-failed reruns the failed ones. SIGTERM (as
Ctrl-C) ends the workers and says how many runs are saved. While a sweep runs, DIR is locked: a
second sweep into the same DIR is refused.

Size: before anything else the command says how many runs the spec has and roughly how long
they take (from the path lengths and speeds, at ~0.008 s of computing per simulated second, the
development machine's); a spec of more than --max-runs runs (default 10000) is refused unless
--max-runs is raised. Planning (every grid point built and checked) takes ~0.1 ms a run.

Executors: "local" (default) runs --jobs worker processes (default: all cores). "ray" runs the
same tasks on a Ray cluster started with `ray start --head` (--address ADDR, e.g. "auto") or on a
local Ray instance; it needs the extra: pip install -e '.[ray]'. Same seeds, same run_ids, same
numbers, whichever executor ran them. Progress (one line per finished run, with an ETA) goes to
stderr.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from checks import integer

#: Default --max-runs: a spec with more runs is refused unless the limit is raised.
MAX_RUNS = 10_000
#: Above this many runs planning takes a second or more: the size is said before planning.
NOTICE_RUNS = 10_000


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
    parser.add_argument("--max-runs", type=int, default=MAX_RUNS, metavar="N",
                        help=f"refuse a spec of more runs than this (default {MAX_RUNS})")
    parser.add_argument("--robot", default=None, metavar="ROBOT",
                        help="every run's robot: a built-in name or a robot file "
                        "PATH/robot.toml (as [fixed] robot = ...; DIR's spec.toml records it)")
    parser.add_argument("--set-file", default=None, metavar="FILE",
                        help="parameters {KEY: VALUE} (JSON or TOML, e.g. a calibration's "
                        "best.json) added to the spec's [fixed]; DIR/spec.toml records them")


def with_robot(text: str, spec, value: str, where: str) -> str:
    """The spec's text with ``robot = VALUE`` under its [fixed] table (``--robot``; the robot
    as configs hold it, a file by its absolute path), so that DIR's copy of the spec records it;
    ValueError if the spec sets the robot itself or the robot file is at fault."""
    import json
    import re
    import tomllib

    from experiments.sweep.spec import canonical
    from rover_sim.robots import robot, robot_key

    if "robot" in {canonical(k) for k in [*spec.grid, *spec.fixed]}:
        raise ValueError(f"--robot: {where} sets the robot itself; give one of them")
    try:
        key = robot_key(value)
        robot(key)
    except ValueError as exc:
        raise ValueError(f"--robot: {exc}") from None
    line = f"robot = {json.dumps(str(key))}  # --robot"
    header = re.search(r"^\[fixed\][ \t]*(#.*)?$", text, flags=re.MULTILINE)
    if header is None:
        added = f"{text.rstrip()}\n\n[fixed]\n{line}\n"
    else:
        added = f"{text[:header.end()]}\n{line}{text[header.end():]}"
    data = tomllib.loads(text)
    data["fixed"] = {**(data.get("fixed") or {}), "robot": str(key)}
    try:
        if tomllib.loads(added) == data:
            return added  # the spec's own text and comments, one line added
    except tomllib.TOMLDecodeError:
        pass  # [fixed] given another way (fixed = {...}): the spec written out again
    from experiments.calibrate.set_file import toml_value

    lines = [f"# {where} with --robot {value} in [fixed]", ""]
    for table in ("grid", "fixed", "calibration"):
        if data.get(table):
            lines += [f"[{table}]", *(f"{json.dumps(k)} = {toml_value(v)}"
                                      for k, v in data[table].items()), ""]
    return "\n".join(lines)


def rough_duration(seconds: float) -> str:
    """A duration to two figures in the largest fitting unit: '40 s', '12 min', '3.5 h'."""
    for unit, size in (("days", 86400.0), ("h", 3600.0), ("min", 60.0)):
        if seconds >= 2 * size:
            return f"{seconds / size:.2g} {unit}" if seconds < 10 * size else \
                f"{seconds / size:.0f} {unit}"
    return f"{seconds:.0f} s"


def describe_size(estimate, workers: int | None) -> str:
    """The runs, settings and computing time of ``estimate`` (``experiments.sweep.Estimate``)."""
    cost = f"about {rough_duration(estimate.core_seconds)} of computing on one core"
    if workers and workers > 1:
        cost += f", {rough_duration(estimate.core_seconds / workers)} on {workers} workers"
    return (f"{estimate.runs} run{'s' * (estimate.runs != 1)} in {estimate.settings} physical "
            f"setting{'s' * (estimate.settings != 1)} (+{2 * estimate.settings} calibration "
            f"runs), {cost}")


def main(args) -> int:
    from cli.reproduce import stop_on_sigterm
    from experiments.engine import BusyError, Interrupted
    from experiments.executors import WorkerError, make_executor
    from experiments.sweep import estimate, make_plan, run_sweep
    from experiments.sweep.spec import read_spec_file
    from experiments.sweep.store import SweepDirError, SweepStore

    for name, value in (("SPEC.toml", args.spec), ("--out", args.out)):
        if not value.strip():  # a shell variable left unset
            raise ValueError(f"{name} is an empty name: give the "
                             f"{'spec' if name == 'SPEC.toml' else 'output directory'}'s path")
    max_runs = integer(args.max_runs, "--max-runs", low=1)
    if args.jobs is not None:
        integer(args.jobs, "--jobs", low=1)
    spec, text = read_spec_file(args.spec)  # the structure only: no run is built yet
    if args.robot is not None:
        text = with_robot(text, spec, args.robot, str(args.spec))
    if args.set_file is not None:
        from experiments.calibrate.set_file import sweep_spec_with

        try:
            text = sweep_spec_with(text, args.set_file, str(args.spec))
        except ValueError as exc:
            raise ValueError(f"--set-file {exc}") from None
    if args.robot is not None or args.set_file is not None:
        from experiments.sweep.spec import read_spec

        spec = read_spec(text, where=str(args.spec))
    size = estimate(spec)
    workers = args.jobs or (os.cpu_count() if args.executor == "local" else None)
    if size.runs > max_runs:
        raise ValueError(f"{args.spec}: {describe_size(size, workers)}: more than --max-runs "
                         f"{max_runs}; raise --max-runs to run them all")
    try:
        SweepStore(Path(args.out)).resumes(spec)  # refuse before planning and any worker
    except SweepDirError as exc:
        raise ValueError(exc.describe(f"--out {args.out}")) from None
    notice = f"sweep: {args.spec}: {describe_size(size, workers)}"
    if size.runs > NOTICE_RUNS:  # planning takes a while: say so first
        print(f"{notice}; planning them (~{rough_duration(1e-4 * size.runs)})", file=sys.stderr,
              flush=True)
    plan = make_plan(spec, where=str(args.spec))  # every grid point built and checked
    if args.address and args.executor != "ray":
        raise ValueError("--address is for --executor ray")
    executor = make_executor(args.executor, args.jobs, args.address)
    with stop_on_sigterm() as stop:
        try:
            if size.runs <= NOTICE_RUNS:  # planned in a blink: a bad point or executor is said
                print(notice, file=sys.stderr, flush=True)
            report = run_sweep(spec, text, args.out, executor, retry_failed=args.retry_failed,
                               plan=plan)
        except WorkerError as exc:
            print(f"rover-sim sweep: error: {exc}", file=sys.stderr)
            return 1
        except SweepDirError as exc:
            raise ValueError(exc.describe(f"--out {args.out}")) from None
        except BusyError:
            raise ValueError(f"--out {args.out}: another rover-sim sweep is writing there now; "
                             "wait for it to end, or give another --out") from None
        except Interrupted as exc:
            print(f"rover-sim sweep: stopped ({stop.name}): {exc.finished} of {exc.total} runs "
                  f"are saved in {exc.where}; the same command resumes from them",
                  file=sys.stderr)
            return stop.exit_status
        except KeyboardInterrupt:  # outside the runs: reading the records, assembling results
            print(f"rover-sim sweep: stopped ({stop.name}); every finished run is saved in "
                  f"{Path(args.out) / 'runs'}; the same command resumes from them",
                  file=sys.stderr)
            return stop.exit_status
        finally:
            executor.close()
    return 0 if report.failed_runs < report.total_runs else 1
