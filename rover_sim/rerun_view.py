"""Recordings of saved runs for the Rerun viewer, built atomically from a run
(``rover_sim.rerun_log`` draws them). Starting the viewer on them, its ports and its signals,
is the command's: ``cli.viewer``.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from rover_sim.atomic import atomic_file, check_name
from rover_sim.errors import OutputNotWritableError

#: A run directory's own recording, built the first time the run is viewed.
RECORDING = "recording.rrd"


def build_recording(source, path: Path, *, trajectories: dict | None = None) -> Path:
    """The recording of ``source`` (a run directory or a ``RunResult``) written to ``path``,
    atomically: a partial file never stays; ``trajectories`` as
    ``rover_sim.rerun_log.record_run`` takes them. A directory that does not exist is an
    ``OutputNotWritableError``."""
    from rover_sim.rerun_log import record_run

    path = Path(path)
    check_name(path)
    parent = path.resolve().parent
    if not parent.is_dir():
        raise OutputNotWritableError(path, f"is in {parent}, which does not exist")
    with atomic_file(path) as tmp:
        record_run(source, tmp, trajectories=trajectories)
    return path


def recording_for(run_dir: Path, trajectories: Callable[[], dict]) -> Path:
    """DIR/recording.rrd, built if missing (in the temporary directory if DIR is read-only);
    ``trajectories()`` gives the paths to draw when it must be built."""
    existing = run_dir / RECORDING
    if existing.is_file():
        from rover_sim.atomic import is_recording

        if not is_recording(existing):  # never opened as one, nor replaced: not rover-sim's
            raise ValueError(f"{existing} is not a Rerun recording; move it away, and a new one "
                             "is built there")
        return existing
    if os.access(run_dir, os.W_OK | os.X_OK):
        from rover_sim.atomic import add_to_manifest

        built = build_recording(run_dir, existing, trajectories=trajectories())
        add_to_manifest(run_dir, RECORDING)  # still rover-sim's alone: force may replace it
        return built
    name = f"rover_sim-{run_dir.resolve().name}-{os.getpid()}.rrd"
    return build_recording(run_dir, Path(tempfile.gettempdir()) / name,
                           trajectories=trajectories())
