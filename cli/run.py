"""Simulate one run of a robot on the sand track and write its files: the beltless Pioneer AT
(the default), a six-wheel rocker-bogie rover (--robot rocker-bogie, skid- or Ackermann-steered)
or any robot from its robot file (--robot PATH/robot.toml).

The run directory (--out) receives:
  log.csv     the odometry log: t, lf, lb, rf, rb, gyro_z (cumulative encoder counts of the
              left-front, left-back, right-front, right-back wheels; lf, lm, lb, rf, rm, rb for
              the six-wheeler; gyro_z = mean yaw rate in rad/s, counter-clockwise positive, over
              the interval ending at t; with --steering ackermann also share_<wheel>, each
              wheel's commanded share of its side). First row = start.
  truth.csv   ground truth per log row: t, x, y, yaw (start frame: x forward, y left; m, rad),
              angle_* (hinge angles, rad), slip_* (slip ratio: >0 wheel spins faster than it
              travels, <0 skids) and, for steered wheels, steer_* (steering angles, rad).
  series.csv  commanded and actual wheel rates and the true yaw rate, for plots.
  model.xml   the MuJoCo model exactly as run.
  run.json    every parameter (seed included), sensor constants, timing, final pose, and the
              paper's effectiveness measure S (Eq. 5-7).
  manifest.json  every file above with its size and SHA-256: what --force may replace.

Examples:
  rover-sim run --path winding --speed 200 --controller pid --seed 1 --out runs/w200
  rover-sim run --path straight --speed 50 --soil lete-sand --set gearbox_friction_nm=0.6 --out r
  rover-sim run --robot rocker-bogie --steering ackermann --path winding --speed 300 --out rb
  rover-sim run --robot models/husky_class/robot.toml --path straight --speed 500 --out h
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from controllers import P2OS, ControllerName
from rover_sim.config import RunConfig, canonical_name, locate, parse_set_options
from rover_sim.paths import PathName
from rover_sim.robots import Steering
from rover_sim.soil.presets import PRESETS

#: The options that name a run parameter themselves, and that parameter.
OPTION_PARAMETERS = {"--path": "path", "--speed": "speed_mm_s", "--controller": "controller",
                     "--seed": "seed", "--cpr": "counts_per_rev", "--soil": "soil.preset",
                     "--robot": "robot", "--steering": "steering"}


def names(choices) -> list[str]:
    """An enum's values as plain strings, so that argparse's "invalid choice" line lists them
    as 'straight', not as <PathName.STRAIGHT: 'straight'>."""
    return [str(choice) for choice in choices]


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot", default=None, metavar="ROBOT",
                   help="pioneer-at: the paper's beltless Pioneer AT (default); rocker-bogie: a "
                   "FIDO-class six-wheel rover; husky-class: a 57 kg four-wheel skid-steer; or "
                   "any robot's file PATH/robot.toml (README \"Robot files\")")
    p.add_argument("--steering", default=None, choices=names(Steering),
                   help="skid: wheels straight, turning by the sides' speed difference (default; "
                   "the paper's case); ackermann: every wheel steered about one centre "
                   "(robots with steered wheels)")
    p.add_argument("--path", required=True, choices=names(PathName), help="straight (10 m) or "
                   "winding (~11.2 m zig-zag for 10 m of progress, Figure 6)")
    p.add_argument("--speed", required=True, type=float, metavar="MM_PER_S",
                   help="commanded speed in mm/s, 50-1500 (Table I)")
    p.add_argument("--controller", default=None, choices=[*names(ControllerName), P2OS],
                   help="pid: independent per-wheel PID (the paper's conventional controller); "
                   "ccc: cross-coupled control; p2os: the Pioneer's own firmware servo (5 ms "
                   "KP/KV/KI PID, TRANSACC profile, stall monitor; --set trans_kp=...). "
                   "Default pid")
    p.add_argument("--seed", type=int, default=None,
                   help="seeds every random draw (default 0)")
    p.add_argument("--out", required=True, type=Path, metavar="DIR", help="run directory to create")
    p.add_argument("--force", action="store_true",
                   help="replace an earlier run directory, once the new run is complete; only "
                   "if it holds nothing but that run's files, unchanged (its manifest.json)")
    p.add_argument("--cpr", type=int, default=None, metavar="N",
                   help="encoder counts per wheel revolution (default: the robot file's; the "
                   "Pioneer's 9963 = 0.07 mm per count)")
    p.add_argument("--soil", default=None, choices=list(PRESETS), metavar="PRESET",
                   help="the sand: " + ", ".join(PRESETS) + " (default track: the paper's sand, "
                   "calibrated; parameters in rover_sim/soil/presets.py, each settable by --set)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override any run parameter, e.g. bekker_n=1.0, friction_angle_deg=33 "
                   "(or friction=0.65, the sand's coefficient tan(friction angle)) or "
                   "gyro.arw_deg_per_sqrt_h=0; repeatable, each parameter once. Keys: see "
                   "run.json's config")
    p.add_argument("--set-file", type=Path, default=None, metavar="FILE",
                   help="parameters {KEY: VALUE} in a JSON or TOML file, applied as --set "
                   "(e.g. a calibration's best.json)")
    p.add_argument("--rerun", type=Path, default=None, metavar="FILE.rrd",
                   help="also record the run for the Rerun viewer into FILE.rrd (--force "
                   "replaces only a Rerun recording there)")
    p.add_argument("--quiet", action="store_true", help="no progress line")


def config_from_args(args: argparse.Namespace) -> RunConfig:
    """The run's configuration: the options, then --set; a parameter set twice is refused."""
    typed = {option: value for option in OPTION_PARAMETERS
             if (value := getattr(args, option.lstrip("-"))) is not None}
    if args.robot is not None:  # named as --robot, as reproduce and sweep name it
        from rover_sim.robots import robot

        try:
            robot(args.robot)
        except ValueError as exc:
            raise ValueError(f"--robot: {exc}") from None
    overrides = {OPTION_PARAMETERS[option]: value for option, value in typed.items()}
    items = set_items(getattr(args, "set_file", None), args.set)
    from_file = {item.partition("=")[0] for item in items[:len(items) - len(args.set)]}
    settings = parse_sets(items)
    for key in settings:
        for option in typed:
            if canonical_name(key) == canonical_name(OPTION_PARAMETERS[option]):
                given = f"--set-file {args.set_file} ({key})" if key in from_file else \
                    f"--set {key}"
                raise ValueError(f"{given} and {option} set the same parameter: give one")
    overrides.update(settings)
    try:
        return RunConfig().with_overrides(overrides)
    except ValueError as exc:  # name the option the user typed, beside the parameter
        message = str(exc)
        for option, key in OPTION_PARAMETERS.items():
            if message.startswith(f"{key} ") and key not in settings and option in typed:
                raise ValueError(f"{option}: {message}") from None
        raise set_error(exc, settings) from None


def parse_sets(items: list[str]) -> dict:
    """``parse_set_options(items)``, an unknown or ambiguous key named as the ``--set`` that
    gave it, with the closest parameter name: ``--set bekker: unknown parameter 'bekker' (did
    you mean 'bekker_n'?)``."""
    import difflib

    from rover_sim.config import parameter_names

    for item in items:
        key, sep, _ = item.partition("=")
        if not sep or not key:
            continue  # parse_set_options names it
        try:
            canonical_name(key)
        except ValueError as exc:
            close = difflib.get_close_matches(key, parameter_names(), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close and "unknown" in str(exc) else ""
            raise ValueError(f"--set {key}: {exc}{hint}") from None
    return parse_set_options(items)


def set_items(path: Path | None, items: list[str]) -> list[str]:
    """``--set`` items with ``--set-file``'s parameters first (``KEY=JSON``, --set's words); a
    parameter both in the file and in ``items`` is refused."""
    if path is None:
        return list(items)
    from experiments.calibrate.set_file import read_set_file

    try:
        found = read_set_file(path)
    except ValueError as exc:
        raise ValueError(f"--set-file {exc}") from None
    given = {canonical_name(k): k for k in found}
    for item in items:
        try:
            key = canonical_name(item.partition("=")[0])
        except ValueError:
            continue  # --set's own check names it
        if key in given:
            raise ValueError(f"--set-file {path} ({given[key]}) and --set {item} set the same "
                             "parameter: give one")
    return [f"{k}={json.dumps(v)}" for k, v in found.items()] + list(items)


def set_error(exc: ValueError, settings: dict) -> ValueError:
    """``exc`` naming the ``--set KEY`` it is about (``--set encoder.counts_per_rev: ...``), when
    its message starts with the parameter of one of ``settings``."""
    message = str(exc)
    for key in settings:
        name = locate(key)[1]
        if message.startswith((f"{name} ", f"{name}: ", f"{name}[")):  # a table's entry too
            return ValueError(f"--set {key}: {message}")
    return exc


class Progress:
    """The run's progress on ``stream``: one line redrawn in place (carriage returns) on a
    terminal; a line per tenth of the run where it is piped or logged."""

    def __init__(self, label: str, stream) -> None:
        self.label, self.stream = label, stream
        self.tty = stream.isatty()
        self.shown = -1

    def __call__(self, frac: float) -> None:
        percent = int(100 * frac)
        if self.tty:
            print(f"\r{self.label}: {percent:3d}%", end="", file=self.stream, flush=True)
        elif percent // 10 > self.shown:
            self.shown = percent // 10
            print(f"{self.label}: {10 * self.shown:3d}%", file=self.stream, flush=True)

    def end(self) -> None:
        if self.tty:
            print(file=self.stream)


def main(args: argparse.Namespace) -> int:
    from experiments.evaluation import own_calibration, rule_paths
    from rover_sim.run_files import check_out_dir, check_recording, write_run
    from rover_sim.runner import simulate

    config = config_from_args(args)
    check_out_dir(args.out, force=args.force)
    inside = args.rerun is not None and args.rerun.resolve().parent == args.out.resolve()
    if args.rerun is not None:
        if args.rerun.suffix != ".rrd":
            raise ValueError(f"--rerun {args.rerun}: a Rerun recording is a FILE.rrd")
        if not inside:  # inside, it is written with the run (and replaced with it by --force)
            check_recording(args.rerun, force=args.force)

    progress = None if args.quiet else Progress(
        f"{config.path} {config.speed_mm_s:g} mm/s {config.controller}", sys.stderr)
    result = simulate(config, progress=progress, keep=args.rerun is not None)
    if progress is not None:
        progress.end()
    extra = {}
    if args.rerun is not None:
        from rover_sim.rerun_view import build_recording

        calibration, _ = own_calibration(result.log, result.info)
        paths = rule_paths(result.log, result.info, calibration)
        if inside:  # written with the run's other files, all or nothing
            extra[args.rerun.name] = lambda path: build_recording(result, path,
                                                                  trajectories=paths)
        else:  # first, so that a failure leaves no half-finished set of files
            build_recording(result, args.rerun, trajectories=paths)
    write_run(result, args.out, force=args.force, extra_files=extra)
    info = result.info
    summary = {k: info[k] for k in ("status", "final_pose", "end_point_distance_m", "sim_time_s",
                                    "wall_time_s", "effectiveness_s")}
    summary["out"] = str(args.out)
    print(json.dumps(summary))
    if info["status"] != "stopped":  # written all the same, for inspection
        print(f"rover-sim run: the run ended {info['status']!r} before the End Point",
              file=sys.stderr)
        return 1
    return 0
