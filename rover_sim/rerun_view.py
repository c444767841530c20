"""Open a saved run in the Rerun viewer: the 3D track, the chassis and wheels over time, the
true and dead-reckoned paths of every odometry rule, and the plots of counts, slip, yaw rate and
wheel rates.

DIR is a run directory written by `rover-sim run --out DIR`. Its recording DIR/recording.rrd is
used if it exists; otherwise one is built from the run's files and kept there for next time (in
the system's temporary directory if DIR is not writable). The viewer is the `rerun` binary of
the installed rerun-sdk wheel.

Examples:
  rover-sim view runs/w200                  native viewer (needs a display)
  rover-sim view runs/w200 --web            web viewer served on http://127.0.0.1:9090 (Ctrl-C ends)
  rover-sim view runs/w200 --save w200.rrd  only write the recording (headless machines)
  rover-sim view runs/w200 --rrd-only       only make sure DIR/recording.rrd exists
"""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RECORDING = "recording.rrd"
STARTUP_WAIT_S = 2.0  # a viewer that fails to start (no display, bad file) exits within this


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
                   "runs until Ctrl-C")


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


def build_recording(source, path: Path, option: str = "--save") -> Path:
    """The recording of ``source`` (a run directory or a ``RunResult``) written to ``path``,
    atomically: a partial file never stays; ``option`` names ``path`` in errors."""
    from rover_sim.rerun_log import record_run
    from rover_sim.run_files import public_file_mode

    path = Path(path)
    parent = path.resolve().parent
    if not parent.is_dir():
        raise ValueError(f"{option} {path}: directory {parent} does not exist")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".rrd", dir=parent)
    os.close(fd)
    try:
        record_run(source, tmp)
        os.chmod(tmp, public_file_mode())  # mkstemp makes it private
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def recording_for(run_dir: Path) -> Path:
    """DIR/recording.rrd, built if missing (in the temporary directory if DIR is read-only)."""
    existing = run_dir / RECORDING
    if existing.is_file():
        return existing
    if os.access(run_dir, os.W_OK | os.X_OK):
        return build_recording(run_dir, existing)
    name = f"rover_sim-{run_dir.resolve().name}-{os.getpid()}.rrd"
    return build_recording(run_dir, Path(tempfile.gettempdir()) / name)


def viewer_executable() -> str:
    """The `rerun` binary of the rerun-sdk wheel (``RERUN_CLI_PATH`` overrides; PATH last)."""
    candidates = []
    if os.environ.get("RERUN_CLI_PATH"):
        candidates.append(Path(os.environ["RERUN_CLI_PATH"]))
    try:
        import rerun_cli  # the wheel's launcher package; the binary sits beside it

        exe = "rerun.exe" if sys.platform.startswith("win") else "rerun"
        candidates.append(Path(rerun_cli.__file__).resolve().parent / exe)
    except ImportError:
        pass
    for c in candidates:
        if c.is_file() and os.access(c, os.X_OK):
            return str(c)
    found = shutil.which("rerun")
    if found:
        return found
    raise OSError("the Rerun viewer binary was not found (is rerun-sdk 0.41 installed?); "
                  "use --save FILE to only write the recording")


def viewer_command(rrd: Path, *, web: bool) -> list[str]:
    """The command line that opens ``rrd``."""
    return [viewer_executable(), *(["--web-viewer"] if web else []), str(rrd)]


def has_display() -> bool:
    """Whether a native window can open (always assumed off Linux)."""
    if not sys.platform.startswith("linux"):
        return True
    return any(os.environ.get(v) for v in ("DISPLAY", "WAYLAND_DISPLAY", "WAYLAND_SOCKET"))


def spawn_native(rrd: Path) -> int:
    """Start the native viewer detached; a start-up failure becomes one OSError line."""
    if not has_display():
        raise OSError("no display (DISPLAY and WAYLAND_DISPLAY are unset): use --web for the "
                      f"browser viewer, or open {rrd} on a machine with a display")
    command = viewer_command(rrd, web=False)
    log = tempfile.TemporaryFile()
    try:
        proc = subprocess.Popen(command, stdin=subprocess.DEVNULL, stdout=log, stderr=log,
                                start_new_session=True)
    except OSError as exc:
        raise OSError(f"cannot start the Rerun viewer {command[0]}: {exc.strerror}") from None
    deadline = time.monotonic() + STARTUP_WAIT_S
    while time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    if proc.returncode is not None and proc.returncode != 0:
        log.seek(0)
        raise OSError(f"the Rerun viewer failed to start: {_last_error(log.read())}")
    log.close()
    print(f"opened {rrd} in the Rerun viewer (pid {proc.pid})")
    return 0


def serve_web(rrd: Path) -> int:
    """Serve the web viewer in the foreground until it is stopped (Ctrl-C)."""
    command = viewer_command(rrd, web=True)
    try:
        rc = subprocess.call(command, stdin=subprocess.DEVNULL)
    except OSError as exc:
        raise OSError(f"cannot start the Rerun viewer {command[0]}: {exc.strerror}") from None
    if rc not in (0, -2, 130):  # -2 / 130: stopped by Ctrl-C
        raise OSError(f"the Rerun web viewer exited with status {rc}")
    return 0


def _last_error(output: bytes) -> str:
    """The viewer's own error line (``Error: ...``), without colour codes."""
    import re

    text = re.sub(r"\x1b\[[0-9;]*m", "", output.decode("utf-8", "replace"))
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    errors = [ln for ln in lines if ln.startswith("Error") or " ERROR " in ln]
    line = (errors or lines or ["no output"])[-1]
    line = re.sub(r" at \S+\.rs:\d+:", ":", line)  # the Rust source location says nothing here
    return line if len(line) <= 300 else line[:297] + "..."


def main(args: argparse.Namespace) -> int:
    run_dir: Path = args.run_dir
    check_run_dir(run_dir)
    if args.save is not None:
        from rover_sim.run_files import check_recording

        check_recording(args.save, "--save", force=args.force)
        print(build_recording(run_dir, args.save))
        return 0
    rrd = recording_for(run_dir)
    if args.rrd_only:
        print(rrd)
        return 0
    return serve_web(rrd) if args.web else spawn_native(rrd)
