"""A reproduction's work directory, ``DIR.partial/``: made, checked, resumed and finished.

The work lives beside the output (``open_work``), each run written into it atomically the moment
it ends; the finished reproduction is renamed to ``DIR`` (``finish``). A reproduction that is
killed leaves ``DIR.partial/``; the next one with the same settings resumes from it. Before
anything in it is read or removed, it is checked to hold only what rover-sim wrote there: the
settings, the last step's files, ``runs/`` of saved runs, and the seeds' (``seed_S/``) and, for
several robots, the robots' directories (``ROBOT/``, ``ROBOT/seed_S/``) holding the same.
"""

from __future__ import annotations

import contextlib
import json
import re
import shutil
from pathlib import Path

from experiments.store import RunDirectories
from rover_sim.atomic import MANIFEST, TMP_SUFFIX, not_ours, write_json
from rover_sim.errors import FORCE_ARGUMENT, OutputError
from rover_sim.robots import robot

#: The writer a reproduction's store names when it is busy (``engine.BusyError``).
STORE_WHAT = "reproduction"
#: Beside ``--out DIR``: the reproduction's work until it is complete.
PARTIAL_SUFFIX = ".partial"
#: In ``DIR.partial/`` (and so in ``DIR``): the settings it was made with.
SETTINGS = "settings.json"
#: What the last step writes at the top (and into each ``seed_S/``), with the figures (*.png).
FINAL_FILES = ("results.json", "report.md", "summary.json", "summary.md", MANIFEST)


def work_dir(out: Path) -> Path:
    """Where the reproduction into ``out`` works until it is complete: ``out.partial``."""
    return out.parent / (out.name + PARTIAL_SUFFIX)


def describe_settings(settings: dict) -> str:
    """The options that made ``settings``, as typed: ``--seed 1 --smoke --set bekker_n=1.0``."""
    seeds = ",".join(str(s) for s in settings.get("seeds", []))
    sets = "".join(f" --set {k}={json.dumps(v)}" for k, v in settings.get("overrides", {}).items())
    return f"--seed {seeds}" + (" --smoke" if settings.get("smoke") else "") + sets


class WorkError(OutputError):
    """The work directory ``path`` of a reproduction into ``out`` cannot be used as asked: an
    ``OutputError`` (``reason`` follows the path, ``remedy`` says what to do, ``{force}`` the way
    to force) that also names ``out``. ``str()`` speaks to a Python caller (``force=True``);
    ``describe`` lets a command name ``out`` and the way to force in its own words."""

    def __init__(self, out: Path, path: Path, reason: str, remedy: str = "") -> None:
        super().__init__(path, reason, remedy=remedy)
        self.out = Path(out)

    def describe(self, name: str, force: str | None = FORCE_ARGUMENT) -> str:
        return f"{name}: " + super().describe(str(self.path), force)

    def __str__(self) -> str:
        return self.describe(str(self.out))

    def __reduce__(self):
        return type(self), (self.out, self.path, self.reason, self.remedy)


def open_work(out: Path, settings: dict, *, force: bool = False,
              stack: contextlib.ExitStack | None = None) -> tuple[Path, bool]:
    """``out.partial``, the directory this reproduction works in: made new, or an unfinished one
    of the same ``settings`` (then True: resume). Refused before any work (``WorkError``): one
    that holds anything rover-sim did not write, or one of other settings (discarded with
    ``force``). Given ``stack``, the directory is locked (``Store.lock``) on it before
    anything in it is read or removed: a second reproduction into ``out`` is refused
    (``engine.BusyError``) while this one runs."""
    work = work_dir(out)

    def lock() -> None:
        if stack is not None:
            stack.enter_context(RunDirectories(work, STORE_WHAT).lock())

    settings = {"command": "reproduce", **json.loads(json.dumps(settings))}
    if work.is_symlink() or (work.exists() and not work.is_dir()):
        raise WorkError(out, work, "is in the way (not a directory rover-sim made)")
    if work.exists():
        lock()
        try:
            earlier = json.loads((work / SETTINGS).read_text(encoding="utf-8"))
        except FileNotFoundError:
            earlier = f"no {SETTINGS}"
        except (OSError, ValueError):
            earlier = f"its {SETTINGS} is unreadable"
        if not isinstance(earlier, dict) or earlier.get("command") != "reproduce":
            why = earlier if isinstance(earlier, str) else f"its {SETTINGS} is not a reproduction's"
            raise WorkError(out, work, f"exists and is not an unfinished reproduction ({why})",
                            "move it away")
        stray = _stray(work, _case_dirs(earlier))
        if stray is not None:
            raise WorkError(out, work, f"holds {stray}", "move it out, then rerun")
        if earlier == settings:
            _clear_final(work)
            return work, True
        if not force:
            raise WorkError(out, work, f"holds an unfinished reproduction of other settings "
                                       f"({describe_settings(earlier)})",
                            "give them again to finish it, or {force} to discard it")
        shutil.rmtree(work)
    try:
        work.mkdir()
        lock()
        write_json(work / SETTINGS, settings, indent=2)
    except OSError as exc:
        raise WorkError(out, work, f"cannot be made ({exc.strerror})") from None
    return work, False


def _ours_by_name(path: Path) -> bool:
    """A file the last step writes, or a temporary of an atomic write cut short."""
    name = path.name
    if name.startswith(".") and name.endswith(TMP_SUFFIX):
        return True
    return path.is_file() and (name in FINAL_FILES or name.endswith(".png"))


def _stray(work: Path, cases: tuple[str, ...] = ()) -> str | None:
    """What in the work directory rover-sim did not write there, as a phrase; None if nothing.
    ``cases``: the robots' directories of a reproduction of several (``cases_of``), each holding
    what a one-robot work directory holds but its settings."""
    return _stray_in(work, work, cases)


def _stray_in(where: Path, work: Path, cases: tuple[str, ...]) -> str | None:
    for entry in sorted(where.iterdir()):
        rel = entry.relative_to(work).as_posix()
        if entry.is_symlink():
            return f"{rel}, which rover-sim did not write"
        if _ours_by_name(entry) or (where == work and entry.name == SETTINGS and entry.is_file()):
            continue
        if entry.is_dir() and entry.name in cases:
            reason = _stray_in(entry, work, ())
        elif entry.is_dir() and entry.name == "runs":
            reason = _stray_runs(entry, rel)
        elif entry.is_dir() and re.fullmatch(r"seed_\d+", entry.name):
            reason = _stray_in(entry, work, ())
        else:
            reason = f"{rel}, which rover-sim did not write"
        if reason is not None:
            return reason
    return None


def _case_dirs(settings: object) -> tuple[str, ...]:
    """The robots' directories a work directory of ``settings`` may hold (several robots)."""
    robots = settings.get("robots") if isinstance(settings, dict) else None
    if not isinstance(robots, list) or len(robots) < 2:
        return ()
    names = []
    for key in robots:
        try:
            names.append(robot(key).name)
        except (ValueError, TypeError, OSError):
            continue  # a robot file gone since: its directory is not recognised as ours
    return tuple(names)


def _stray_runs(runs: Path, rel: str) -> str | None:
    for run in sorted(runs.iterdir()):
        if run.name.startswith(".") and run.name.endswith(TMP_SUFFIX):
            continue
        if run.is_symlink() or not run.is_dir():
            return f"{rel}/{run.name}, which rover-sim did not write"
        reason = not_ours(run, "run.json")
        if reason is not None:
            return f"{reason} (in {rel}/{run.name})"
    return None


def _clear_final(work: Path) -> None:
    """Remove from a work directory to resume what its last step wrote and the temporaries of
    atomic writes cut short; its finished runs stay."""
    levels = [work]  # and its robots' and seeds' directories, nested (``cases_of``)
    for case in sorted(work.iterdir()):
        if case.is_dir() and not case.is_symlink() and case.name != "runs":
            levels += [case, *sorted(d for d in case.glob("seed_*") if d.is_dir())]
    for where in levels:
        for item in (*where.iterdir(), *((where / "runs").glob(f".*{TMP_SUFFIX}"))):
            if item.name == SETTINGS or not _ours_by_name(item):
                continue
            if item.is_dir() and not item.is_symlink():
                shutil.rmtree(item)
            else:
                item.unlink()


def finish(work: Path, out: Path) -> None:
    """The finished work directory becomes ``out``, with its manifest (an earlier reproduction
    there is replaced once the new one is in place); if that fails, the work stays where it is
    (the error says so)."""
    from rover_sim.atomic import replace_dir, write_manifest

    write_manifest(work)
    try:
        replace_dir(work, out)
    except ValueError as exc:
        stays = f"; the finished reproduction stays in {work}"
        if isinstance(getattr(exc, "reason", None), str) and hasattr(exc, "describe"):
            exc.reason += stays  # a typed output error (path, reason) stays one, for cli's words
            raise
        raise ValueError(f"{exc}{stays}") from None
