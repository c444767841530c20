"""Open a saved run in the Rerun viewer: the 3D track, the chassis and wheels over time, the
true and dead-reckoned paths of every odometry rule, and the plots of counts, slip, yaw rate and
wheel rates.

DIR is a run directory written by `rover-sim run --out DIR`. Its recording DIR/recording.rrd is
used if it exists; otherwise one is built from the run's files and kept there for next time (in
the system's temporary directory if DIR is not writable). The viewer is the `rerun` binary of
the installed rerun-sdk wheel.

The web viewer (--web) listens on 127.0.0.1 only, the page on --port (9090) and the
recording's stream on --grpc-port (9876); it prints the address that opens the recording, on a
line of its own, and runs until Ctrl-C, SIGTERM or SIGHUP, which end it. --bind 0.0.0.0 makes it
reachable from other machines (with no authentication): open the printed address there with
this machine's name in place of 127.0.0.1, in both places.

Examples:
  rover-sim view runs/w200                  native viewer (needs a display)
  rover-sim view runs/w200 --web            web viewer on 127.0.0.1; prints the address to open
  rover-sim view runs/w200 --web --port 8080 --grpc-port 8081
  rover-sim view runs/w200 --save w200.rrd  only write the recording (headless machines)
  rover-sim view runs/w200 --rrd-only       only make sure DIR/recording.rrd exists
"""

from __future__ import annotations

import argparse
from pathlib import Path

from cli.viewer import DEFAULT_BIND, GRPC_PORT, WEB_PORT  # light: no mujoco, no rerun


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("run_dir", type=Path, metavar="DIR", help="a run directory (has run.json)")
    out = p.add_mutually_exclusive_group()
    out.add_argument("--save", type=Path, default=None, metavar="FILE.rrd",
                     help="build the recording from the run's files into FILE.rrd and exit "
                     "without opening a viewer")
    out.add_argument("--rrd-only", action="store_true",
                     help="only make sure DIR/recording.rrd exists (build it if missing); "
                     "print its path; no viewer")
    p.add_argument("--force", action="store_true", help="let --save replace an existing FILE.rrd")
    p.add_argument("--web", action="store_true",
                   help="serve the web viewer (rerun --web-viewer) instead of the native one; "
                   "prints the address to open; runs until Ctrl-C")
    p.add_argument("--bind", type=ip_address, default=None, metavar="IP",
                   help=f"with --web: the address to listen on (default {DEFAULT_BIND}, this "
                   "machine only; 0.0.0.0 or :: for every interface)")
    p.add_argument("--port", type=port_number, default=None, metavar="PORT",
                   help=f"with --web: the page's port (default {WEB_PORT})")
    p.add_argument("--grpc-port", type=port_number, default=None, metavar="PORT",
                   help=f"with --web: the port of the recording's stream (default {GRPC_PORT})")


def ip_address(text: str) -> str:
    """An IPv4 or IPv6 address, as --bind takes it."""
    import ipaddress

    try:
        return str(ipaddress.ip_address(text))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an IP address (e.g. 127.0.0.1, or "
                                         "0.0.0.0 for every interface)") from None


def port_number(text: str) -> int:
    """A TCP port, 1-65535."""
    try:
        port = int(text)
    except ValueError:
        port = 0
    if not 1 <= port <= 65535:
        raise argparse.ArgumentTypeError(f"{text!r} is not a port (1-65535)")
    return port


def trajectories_of(run_dir: Path) -> dict:
    """Every odometry rule's dead-reckoned path of a run directory, with track widths fitted on
    its own log (``experiments.evaluation.own_calibration``)."""
    from experiments.evaluation import own_calibration, rule_paths
    from rover_sim.run_files import read_run

    files = read_run(run_dir)
    calibration, _ = own_calibration(files["log"], files["info"])
    return rule_paths(files["log"], files["info"], calibration)


def check_run_dir(run_dir: Path) -> None:
    """One clear line for a DIR that is not a run directory."""
    if not run_dir.exists():
        raise ValueError(f"{run_dir} does not exist")
    if not run_dir.is_dir():
        raise ValueError(f"{run_dir} is not a directory")
    missing = [n for n in ("run.json", "log.csv", "truth.csv") if not (run_dir / n).is_file()]
    if missing:
        raise ValueError(f"{run_dir} is not a run directory (no {', '.join(missing)}); "
                         "write one with `rover-sim run --out DIR`")


def main(args: argparse.Namespace) -> int:
    from cli import viewer
    from rover_sim import rerun_view

    run_dir: Path = args.run_dir
    given = [f"--{n.replace('_', '-')}" for n in ("bind", "port", "grpc_port")
             if getattr(args, n) is not None]
    if given and not args.web:
        raise ValueError(f"{' and '.join(given)}: only with --web (where the web viewer listens)")
    if args.force and args.save is None:  # it rebuilt nothing: DIR/recording.rrd was opened
        raise ValueError(f"--force: only with --save FILE.rrd (it lets --save replace one); to "
                         f"rebuild {run_dir / 'recording.rrd'}, remove it")
    address = viewer.WebAddress(args.bind or DEFAULT_BIND, args.port or WEB_PORT,
                                    args.grpc_port or GRPC_PORT) if args.web else None
    check_run_dir(run_dir)
    if address is not None and args.save is None and not args.rrd_only:
        viewer.check_ports(address)  # before the recording is built
    if args.save is not None:
        from rover_sim.run_files import check_recording

        check_recording(args.save, force=args.force)
        print(rerun_view.build_recording(run_dir, args.save,
                                         trajectories=trajectories_of(run_dir)))
        if args.save.resolve().parent == run_dir.resolve():  # as DIR/recording.rrd is
            from rover_sim.atomic import add_to_manifest

            add_to_manifest(run_dir, args.save.name)  # run --force may replace it still
        return 0
    rrd = rerun_view.recording_for(run_dir, lambda: trajectories_of(run_dir))
    if args.rrd_only:
        print(rrd)
        return 0
    return viewer.serve_web(rrd, address) if args.web else viewer.spawn_native(rrd)
