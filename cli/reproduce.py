"""Reproduce the paper: Table I, Table II and Figure 7 in simulation, beside the published numbers.

Runs (embedded defaults, Ojeda & Borenstein Section 3):
  Table I   straight path, two runs at each of 50, 100, 150, 200, 500, 1000, 1500 mm/s; winding
            path at 100, 200, 200, 200, 300, 500, 500 mm/s; per-wheel PID.
  Table II  the winding path at 100, 200, 400, 600 mm/s, twice each, under PID and under CCC
            (eight runs per controller); their effectiveness S (Eq. 5-7) is Figure 7.
  Calibration  per controller, at 200 mm/s, each on its own sand: a winding run to fit the
            effective track width against the gyro (a skid-steer turns as if its track were
            wider) and a straight 10 m run to scale the distance per count (UMBmark-style).
Each run's single log is post-processed with Baseline, Fewest Pulses, Expert Rules #1 and #2 and
gyro heading, as the paper post-processed each recorded data set with every rule, at three
calibration levels (none, track, track and distance; the tables use the last, the report shows
all three).

Works in DIR.partial/ beside --out DIR, each run saved there the moment it ends, and renames it
to DIR when everything is done (an existing DIR is replaced only with --force, and only if it
holds nothing but an earlier reproduction's files, unchanged). Resume: a reproduction that was
stopped (Ctrl-C, kill -9, a power cut) leaves DIR.partial/; the same command again continues from
it: every finished run is reused (its files are checked against their manifest and its recorded
configuration against the plan), the others are run, and the results equal those of an
uninterrupted reproduction. Other settings are refused while DIR.partial/ holds unfinished work
(--force discards it). Nothing is left beside DIR once it is written. While a reproduction
runs, DIR.partial/ is locked: a second one into the same DIR is refused. SIGTERM (as Ctrl-C)
ends the workers and says how many runs are saved; the same command resumes from them.
The same in Python, in one call: experiments.reproduce.reproduce(DIR, seeds=[1], smoke=True).

DIR then holds:
  results.json  every run's end-point errors in the paper's frame (X lateral, Y along the track,
                mm; error = computed - true end point), Table II's RMS error per rule and
                controller, Figure 7's S per speed and controller, the paper's claims checked.
                Every row also holds its errors at each calibration level and the mechanism: the
                wheels' true slip statistics and the heading error and over-count along the path.
  report.md     the claims one by one, the tables beside the paper's numbers, the calibration
                with and without, the mechanism beside what the paper implies, the figures.
  fig7_effectiveness.png, fig8_baseline_winding.png, fig9_table1_errors.png,
  fig10_expert_rule_2.png, mechanism_heading_error.png, mechanism_over_count.png,
  mechanism_slip_turn_rate.png, mechanism_slip_pattern.png, mechanism_slip_detection.png
  runs/NAME/    each run's log.csv, truth.csv, series.csv, model.xml, run.json, manifest.json
                (with --export mcap also run.mcap, the run's ROS 2 bag).
  settings.json the seeds, --smoke and --set this reproduction was made with.
  manifest.json every file above with its size and SHA-256: what --force may replace.
With several seeds (--seed 4-10): DIR/seed_S/ holds each seed's files as above, DIR/summary.md and
summary.json the claims and Table II per seed (seeds 1-3 calibrated the track; others held out).

Examples:
  rover-sim reproduce --out reproduction --seed 1 --jobs 2
  rover-sim reproduce --out held-out --seed 4-10
  rover-sim reproduce --out husky --robot models/husky_class/robot.toml --smoke
"""

from __future__ import annotations

import argparse
import contextlib
import json
import signal
import sys
import time
from collections.abc import Iterator
from pathlib import Path

from checks import integer
from cli.run import names, parse_sets, set_error, set_items
from experiments.reproduce import EXPORTS, cases_of, finish, write_results
from rover_sim.config import RunConfig
from rover_sim.robots import PIONEER_AT, Steering, robot, robot_key

MAX_SEEDS = 100


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("reproduction"), metavar="DIR",
                   help="output directory (default ./reproduction); the work lives in "
                        "DIR.partial/ until done, and rerunning the same command resumes it")
    p.add_argument("--seed", default="1", metavar="S",
                   help="reproduction seed: one robot, per-run sand and sensor noise (default 1); "
                        "a list or range (1,2,3 or 4-10) reproduces each seed into DIR/seed_S/ "
                        "and writes DIR/summary.md and summary.json (the claims per seed)")
    p.add_argument("--robot", default=PIONEER_AT, metavar="ROBOT",
                   help="the robot: pioneer-at (the paper's, default), rocker-bogie (a "
                        "FIDO-class six-wheeler, driven at most at its 600 mm/s top speed), "
                        "husky-class, or any robot's file PATH/robot.toml; a list "
                        "(pioneer-at,rocker-bogie) reproduces each into DIR/NAME/ and "
                        "compares them, claim by claim, in DIR/summary.md")
    p.add_argument("--steering", default=None, choices=names(Steering),
                   help="skid (default: wheels straight, the paper's case) or ackermann (robots "
                        "with steered wheels)")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="runs at once (default: every core; for Ray: the cluster's CPUs)")
    p.add_argument("--executor", choices=("local", "ray"), default="local",
                   help="local worker processes (default) or Ray, as for `rover-sim sweep` (a "
                        "Ray cluster's workers write the runs into DIR.partial/: it must be on "
                        "a file system they share)")
    p.add_argument("--address", default=None, metavar="ADDR",
                   help="Ray cluster address (e.g. auto); default: a local Ray instance")
    p.add_argument("--force", action="store_true",
                   help="replace an earlier reproduction in DIR when done (never other files), "
                        "or discard an unfinished one of other settings in DIR.partial/")
    p.add_argument("--smoke", action="store_true",
                   help="a reduced, fast version (a few runs) for CI; not the paper's experiment")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a run parameter for every run (as in `rover-sim run --set`)")
    p.add_argument("--export", default=None, choices=EXPORTS,
                   help="mcap: also write every run's ROS 2 bag, runs/NAME/run.mcap, beside "
                        "its CSVs (as `rover-sim export RUN --format mcap` writes it; needs the "
                        "[ros] extra)")
    p.add_argument("--set-file", type=Path, default=None, metavar="FILE",
                   help="parameters {KEY: VALUE} in a JSON or TOML file, applied as --set "
                        "(e.g. a calibration's best.json)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def robot_list(text: str) -> list[str]:
    """``--robot``: one robot (a built-in name or a robot file) or a comma list of distinct
    ones, as configs hold them (``rover_sim.robots.robot_key``), each file read and checked."""
    keys = []
    for part in str(text).split(","):
        try:
            keys.append(robot_key(part.strip()))
            robot(keys[-1])
        except ValueError as exc:
            raise ValueError(f"--robot: {exc}") from None
    if len({robot(k).name for k in keys}) != len(keys):
        raise ValueError(f"--robot: the robots of a list must be distinct, got {text!r}")
    return keys


def base_config(items: list[str], set_file: Path | None = None) -> tuple[RunConfig, dict]:
    """The configuration every run starts from: the defaults, ``--set-file``'s parameters and
    ``--set``'s (``cli.run.set_items``), which may not touch what the paper's run lists set
    themselves (``experiments.reproduce.base_config``). A refusal names where its key came
    from: ``--set KEY: ...`` or ``--set-file FILE: KEY: ...``."""
    from experiments.reproduce import OverrideError
    from experiments.reproduce import base_config as library_base_config

    every = set_items(set_file, items)
    from_file = {item.partition("=")[0] for item in every[:len(every) - len(items)]}
    overrides = parse_sets(every)

    def given(key: str) -> str:
        return f"--set-file {set_file}: {key}" if key in from_file else f"--set {key}"

    try:
        return library_base_config(overrides), overrides
    except OverrideError as exc:
        if exc.argument:
            raise ValueError(f"{given(exc.key)}: use --{exc.argument}") from None
        raise ValueError(f"{given(exc.key)}: the experiments set it themselves (use --seed for "
                         "another robot, sand and noise)") from None
    except ValueError as exc:
        error = set_error(exc, {k: v for k, v in overrides.items() if k not in from_file})
        if error is exc and set_error(exc, overrides) is not exc:  # about a key of the file
            error = ValueError(f"--set-file {set_file}: {exc}")
        raise error from None


def seed_list(text: str) -> list[int]:
    """``--seed``: one seed, a comma list or a range (4-10), as distinct integers >= 0, at
    most ``MAX_SEEDS`` of them; a range's size is checked before its seeds are listed."""
    seeds: list[int] = []
    for part in str(text).split(","):
        low, sep, high = part.strip().partition("-")
        bounds = [low.strip(), *([high.strip()] if sep else [])]
        if not all(b.isascii() and b.isdigit() and len(b) <= 18 for b in bounds) or (
                int(bounds[-1]) < int(bounds[0])):
            raise ValueError(f"--seed must be a seed, a list (1,2,3) or a range (4-10) of "
                             f"integers >= 0, got {text!r}")
        seed_range = range(int(bounds[0]), int(bounds[-1]) + 1)
        if len(seeds) + (seed_range.stop - seed_range.start) > MAX_SEEDS:
            raise ValueError(f"--seed {text!r}: more than {MAX_SEEDS} seeds (at most "
                             f"{MAX_SEEDS} at once)")
        for seed in seed_range:
            if seed in seeds:
                raise ValueError(f"--seed {text!r}: seed {seed} is given twice")
            seeds.append(seed)
    return seeds


def main(args: argparse.Namespace) -> int:
    from experiments.engine import BusyError, Interrupted
    from experiments.executors import WorkerError, make_executor
    from experiments.reproduce import WorkError, reproduce, work_dir

    out: Path = args.out
    if args.jobs is not None:
        integer(args.jobs, "--jobs", low=1)
    seeds, robots = seed_list(args.seed), robot_list(args.robot)
    for key in robots if args.steering is not None else ():  # named as --steering
        try:
            RunConfig().with_overrides({"robot": key, "steering": args.steering})
        except ValueError as exc:
            raise ValueError(f"--steering: {exc}") from None
    _, overrides = base_config(args.set, args.set_file)
    if args.address and args.executor != "ray":
        raise ValueError("--address is for --executor ray")
    t0 = time.perf_counter()
    executor = None if args.executor == "local" else make_executor(args.executor, args.jobs,
                                                                   args.address)
    with stop_on_sigterm() as stop:
        try:
            done = reproduce(out, seeds=seeds, robots=robots, steering=args.steering,
                             overrides=overrides, smoke=args.smoke, force=args.force,
                             jobs=args.jobs, executor=executor, quiet=args.quiet,
                             export=args.export)
        except WorkerError as exc:
            print(f"rover-sim reproduce: error: {exc}", file=sys.stderr)
            return 1
        except WorkError as exc:
            raise ValueError(exc.describe(f"--out {out}", "--force")) from None
        except BusyError as exc:
            raise ValueError(f"--out {out}: another rover-sim reproduce is writing into "
                             f"{exc.path} now; wait for it to end, or give another --out"
                             ) from None
        except Interrupted as exc:
            print(f"rover-sim reproduce: stopped ({stop.name}): {exc.finished} of {exc.total} "
                  f"runs are saved in {exc.where}; the same command resumes from them",
                  file=sys.stderr)
            return stop.exit_status
        except KeyboardInterrupt:  # outside the runs: evaluating them, writing the report
            print(f"rover-sim reproduce: stopped ({stop.name}); every finished run is saved in "
                  f"{work_dir(out)}; the same command resumes from them", file=sys.stderr)
            return stop.exit_status
        finally:
            if executor is not None:
                executor.close()
    many = len(done) > 1
    wall = time.perf_counter() - t0
    if not args.quiet:
        held = sum(c["holds"] for d in done.values() for c in d["claims"])
        total = sum(len(d["claims"]) for d in done.values())
        print(f"done in {wall:.1f} s: {held}/{total} of the paper's claims hold; see "
              f"{out / ('summary.md' if many else 'report.md')}", file=sys.stderr)
    claims = {key.strip("/") or "all": {c["id"]: c["holds"] for c in d["claims"]}
              for key, d in done.items()}
    print(json.dumps({"out": str(out), "wall_time_s": round(wall, 1),
                      "claims": claims if many else claims["all"],
                      **({} if many else {"table2": {c: t["rms_mm"] for c, t in
                                                     done[""]["table2"].items()}})}))
    return 0


class _Stop:
    """Which signal stopped the work: Ctrl-C (SIGINT) unless SIGTERM came."""

    name, exit_status = "Ctrl-C", 130


@contextlib.contextmanager
def stop_on_sigterm() -> Iterator[_Stop]:
    """SIGTERM handled as Ctrl-C while the block runs (the engine then ends the workers and
    says what is saved), instead of dying with the pool's semaphores left to the resource
    tracker ("leaked semaphore objects")."""
    stop = _Stop()

    def handler(signum, frame) -> None:
        stop.name, stop.exit_status = "SIGTERM", 128 + signum
        raise KeyboardInterrupt

    before = signal.signal(signal.SIGTERM, handler)
    try:
        yield stop
    finally:
        signal.signal(signal.SIGTERM, before)


# The Python API's (experiments.reproduce), named here for older callers.
__all__ = ["add_arguments", "base_config", "cases_of", "finish", "main", "robot_list",
           "seed_list", "write_results"]
