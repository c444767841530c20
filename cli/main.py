"""The `rover-sim` command: one entry point, one subcommand per capability.

Each subcommand is a module of ``cli`` with two functions: ``add_arguments(parser)`` and
``main(args) -> int``. They are imported lazily so that ``rover-sim odometry`` (pure numpy)
never imports MuJoCo.

Bad input anywhere raises ``ValueError`` (or ``OSError`` for files); this module
turns it into one line on stderr and exit status 2, never a traceback. The library's output
errors (``rover_sim.errors.OutputError``) name a path and no flag: here they are said in the
command's words, the option that gave the path (``--out runs/a already holds files; choose a
new one, or --force to replace it``). A ``RuntimeError``
(a worker process died, the physics diverged) is reported the same way with status 1. Set
``ROVER_SIM_DEBUG=1`` to see the traceback instead.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from pathlib import Path

# name -> (module, one-line help). Order is the order of `rover-sim --help`.
SUBCOMMANDS: dict[str, tuple[str, str]] = {
    "run": ("cli.run", "simulate one run and write its logs"),
    "odometry": ("cli.odometry", "apply an odometry rule to an encoder/gyro log"),
    "reproduce": ("cli.reproduce", "rerun the paper's Tables I-II and Figure 7"),
    "sweep": ("cli.sweep", "run a grid of simulations (local cores or Ray)"),
    "calibrate": ("cli.calibrate", "search physical parameters against the paper's numbers"),
    "wheel-rig": ("cli.wheel_rig", "one wheel on the soil model: sinkage, drawbar pull, torque"),
    "view": ("cli.view", "open a saved run in the Rerun viewer"),
    "plot": ("cli.plot", "draw a saved run as a PNG (paths, errors, slip, counts)"),
    "export": ("cli.export", "write a saved run as a ROS 2 bag (MCAP) or TUM trajectories (evo)"),
}

DESCRIPTION = """\
MuJoCo testbed for over-constrained rovers, after Ojeda & Borenstein,
"Methods for the Reduction of Odometry Errors in Over-constrained Mobile Robots".
A beltless Pioneer AT (four independently driven wheels; --robot rocker-bogie for a
six-wheeled FIDO-class rover) drives over a terramechanics sand track; quantized
encoders and a fibre-optic gyro feed the paper's odometry rules (Baseline, Fewest
Pulses, Expert Rules #1 and #2).

Units: SI inside (m, s, rad); speeds on the command line in mm/s as in the paper.

Start with `rover-sim reproduce` (the paper, about 15 s on 2 cores), then
`rover-sim run --help`, `rover-sim odometry --help`, `rover-sim sweep --help`.
"""


class OneLineParser(argparse.ArgumentParser):
    """An argparse parser whose usage errors are one line on stderr and exit status 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="rover-sim",
        description=DESCRIPTION,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=OneLineParser)
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        module = _load(module_name)
        sp = sub.add_parser(
            name,
            help=help_text,
            description=getattr(module, "__doc__", None) or help_text,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        module.add_arguments(sp)
        sp.set_defaults(_module=module, _parser=sp)
    return parser


def _load(module_name: str):
    return importlib.import_module(module_name)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    # Build only the parser of the chosen subcommand when one is named, so that a
    # pure-numpy subcommand does not import the simulator.
    if argv and argv[0] in SUBCOMMANDS:
        parser = OneLineParser(prog="rover-sim")
        sub = parser.add_subparsers(dest="command", parser_class=OneLineParser)
        module_name, help_text = SUBCOMMANDS[argv[0]]
        module = _load(module_name)
        sp = sub.add_parser(
            argv[0],
            description=getattr(module, "__doc__", None) or help_text,
            formatter_class=argparse.RawDescriptionHelpFormatter,
        )
        module.add_arguments(sp)
        sp.set_defaults(_module=module, _parser=sp)
    else:
        parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "_module", None) is None:
        parser.print_help()
        print("rover-sim: error: a command is required (see above)", file=sys.stderr)
        return 2
    try:
        return int(args._module.main(args) or 0)
    except KeyboardInterrupt:
        print("rover-sim: interrupted", file=sys.stderr)
        return 130
    except MemoryError:
        if os.environ.get("ROVER_SIM_DEBUG"):
            raise
        print(f"rover-sim {args.command}: error: out of memory", file=sys.stderr)
        return 1
    except (ValueError, OSError, RuntimeError, ArithmeticError) as exc:
        if os.environ.get("ROVER_SIM_DEBUG"):
            raise
        message = flag_words(exc, args) if _is_output_error(exc) else os_words(exc, args)
        message = " ".join(message.split()) or type(exc).__name__
        print(f"rover-sim {args.command}: error: {message}", file=sys.stderr)
        return 2 if isinstance(exc, ValueError | OSError) else 1


def _is_output_error(exc: BaseException) -> bool:
    from rover_sim.errors import OutputError  # light: pure standard library

    return isinstance(exc, OutputError)


def flag_words(exc, args: argparse.Namespace) -> str:
    """A ``rover_sim.errors.OutputError`` in the command's words: its path named with the
    option that gave it (``--out runs/a``; a positional argument by its path alone), and
    ``--force`` as the way to force where the command has one."""
    parser = getattr(args, "_parser", None)
    actions = parser._actions if parser is not None else []
    force = "--force" if any(a.dest == "force" for a in actions) else None
    name = str(exc.path)
    for action in actions:
        value = getattr(args, action.dest, None)
        if action.option_strings and isinstance(value, str | os.PathLike) and \
                _same_path(value, exc.path):
            shown = str(value) if str(value) else "''"
            name = f"{max(action.option_strings, key=len)} {shown}"
            break
    return exc.describe(name, force)


def os_words(exc: BaseException, args: argparse.Namespace) -> str:
    """An ``OSError`` about a file as ``--out NAME: File name too long`` (the option that gave
    the name, where one did), not Python's ``[Errno 36] File name too long: 'NAME'``; any
    other error as its own words."""
    if not isinstance(exc, OSError) or exc.filename is None or not exc.strerror:
        return str(exc)
    name = os.fsdecode(exc.filename) if isinstance(exc.filename, bytes | str) else \
        str(exc.filename)
    parser = getattr(args, "_parser", None)
    for action in parser._actions if parser is not None else []:
        value = getattr(args, action.dest, None)
        if action.option_strings and isinstance(value, str | os.PathLike) and \
                _same_path(value, Path(name)):
            name = f"{max(action.option_strings, key=len)} {value}"
            break
    return f"{name}: {exc.strerror}"


def _same_path(value, path: Path) -> bool:
    if not str(value).strip():
        return not str(path).strip() or str(path) == "."
    try:
        return Path(value) == path or Path(value).resolve() == path.resolve()
    except (OSError, RuntimeError, ValueError):
        return False


if __name__ == "__main__":
    sys.exit(main())
