"""The files of a sweep: ``spec.toml``, ``runs/<run_id>.json``, ``calibrations/<id>.json``: the
experiments' one store (``experiments.store``) in its record layout, and the sweep's own check
that a directory is this spec's sweep.

Each record is written atomically and durably the moment its task ends, so a sweep killed at any
point (even kill -9) loses nothing finished; results are always reassembled from these files, and
rerunning the same command resumes.
"""

from __future__ import annotations

from pathlib import Path

from experiments.store import CALIBRATIONS, RUNS, RecordFiles, read_record
from experiments.sweep.spec import SweepSpec, read_spec
from rover_sim.atomic import write_text
from rover_sim.errors import OutputError
from rover_sim.runner import RunStatus

__all__ = ["CALIBRATIONS", "NEW_DIRECTORY", "RUNS", "SweepDirError", "SweepStore", "read_record"]


#: What to do about a directory of another sweep, in the library's words.
NEW_DIRECTORY = "choose another directory"
#: What a finished task's record of each kind holds beside its status, unless it failed.
RESULT_KEYS = {RUNS: ("rules", "stats"), CALIBRATIONS: ("track_widths", "distance_scale")}


def _is_record(record: object, result_keys: tuple[str, ...]) -> bool:
    if not isinstance(record, dict) or record.get("status") not in set(RunStatus):
        return False
    wall = record.get("wall_time_s")
    if not isinstance(wall, int | float) or isinstance(wall, bool):
        return False
    return record["status"] == RunStatus.FAILED or all(
        isinstance(record.get(key), dict) for key in result_keys)


class SweepDirError(OutputError):
    """A sweep cannot use the directory ``path``: an ``OutputError`` whose ``reason`` follows its
    name and whose ``remedy`` says what to do; ``describe(name)`` lets a command name it in its own
    words (``--out DIR``)."""

    def __init__(self, path: Path, reason: str, remedy: str = "") -> None:
        super().__init__(path, reason, remedy=remedy)


class SweepStore(RecordFiles):
    """The sweep directory ``out`` (``store.RecordFiles``: ``saved``, ``finished``, ``save``,
    ``lock``); ``open`` before writing records."""

    def __init__(self, out: Path) -> None:
        super().__init__(out, "sweep")
        self.out = self.root
        self.runs_dir, self.calibrations_dir = self.where(RUNS), self.where(CALIBRATIONS)

    def saved(self, run_id: str, *, kind: str = RUNS, config: dict | None = None) -> dict | None:
        """A record as ``RecordFiles.saved`` finds it, if it is a finished task's
        (``experiments.sweep.tasks``: a run's status and wall time, and unless it failed its
        result); any other file there (``[]``, ``{}``, another program's) is a task to redo,
        as an unreadable one is."""
        record = super().saved(run_id, kind=kind, config=config)
        return record if _is_record(record, RESULT_KEYS.get(kind, ())) else None

    def resumes(self, spec: SweepSpec) -> bool:
        """True if ``out`` is this spec's sweep; False if it is new or empty;
        ``SweepDirError`` if it holds another sweep, or anything else."""
        out = self.out
        if not out.exists():
            return False
        if not out.is_dir():
            raise SweepDirError(out, "exists and is not a directory")
        copy = out / "spec.toml"
        if not copy.exists():
            if any(out.iterdir()):
                raise SweepDirError(out, "is not empty and holds no sweep (no spec.toml)")
            return False
        try:
            old = read_spec(copy.read_text(), where=str(copy))
        except (ValueError, UnicodeDecodeError):
            raise SweepDirError(out, f"holds a sweep record {copy} that is unreadable",
                                NEW_DIRECTORY) from None
        if old != spec:
            raise SweepDirError(out, f"was made from a different spec ({copy})",
                                f"{NEW_DIRECTORY}, or the same spec")
        return True

    def make(self) -> None:
        """Make the sweep directory (and its parents) if it is not there."""
        try:
            self.out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise SweepDirError(self.out, f"cannot be written ({exc.strerror or exc})") from None

    def open(self, spec_text: str, *, resuming: bool) -> None:
        """Make the directories (the spec first: a sweep directory always has its spec.toml)
        and remove temporaries a killed sweep left mid-write."""
        try:
            if not resuming:
                self.out.mkdir(parents=True, exist_ok=True)
                write_text(self.out / "spec.toml", spec_text)
            self.runs_dir.mkdir(exist_ok=True)
            self.calibrations_dir.mkdir(exist_ok=True)
        except OSError as exc:
            raise SweepDirError(self.out, f"cannot be written ({exc.strerror or exc})") from None
        self.clear_temporaries((RUNS, CALIBRATIONS))
