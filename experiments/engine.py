"""One experiment engine for ``rover-sim reproduce``, ``rover-sim sweep`` and the calibration
study: the planned run, tasks, the queue that releases them, the scheduler that runs them on an
executor (``experiments.executors``: local processes or Ray), and the lock on the directory they
write.

- ``PlannedRun``: one simulation of a plan, as both planners give it (the paper's run lists,
  ``experiments.paper.plan``; a sweep's grid, ``experiments.sweep.plan.make_plan``): its ``id``
  (its name in the store), its configuration, its ``role`` (an experiment's run, or a
  calibration's), what it ``needs`` done before it runs, and its planner's labels.
- ``Task``: one unit of work: ``key`` (its name in the store: a run's directory, a record's id),
  ``fn`` (a module-level function that never raises: every failure is a result dict) and its
  ``payload``, and ``cost`` (simulated seconds: the costliest ready task goes first).
- A queue (``TaskQueue``) says which task is ready next and takes each result as it ends; a
  result may release more tasks (a sweep's calibration releases its setting's runs).
  ``Tasks`` is the queue of independent tasks, costliest first (a reproduction's runs).
- ``execute(queue, executor)``: keeps ``executor.capacity`` tasks in flight (so neither memory
  nor the executor's queue grows with the number of tasks; ``ahead`` more if asked), hands
  each result to the queue the moment it arrives (where the store records it), and on an
  interruption (Ctrl-C, or SIGTERM turned into ``KeyboardInterrupt`` by the command) ends
  the workers and raises ``Interrupted`` with the count of tasks it finished.
- ``locked(directory)``: an exclusive ``flock`` on the directory itself while a reproduction or
  sweep writes there; a second one into the same directory is refused (``BusyError``).
- ``Timeline``: where the wall time went: the parent's phases and each task's own timing as its
  worker reports it (``benchmarks/reproduce_cost.py`` prints it).

What is finished is kept in a store (``experiments.store``), written the moment a task ends and
found again by the same command (resume).
"""

from __future__ import annotations

import contextlib
import dataclasses
import errno
import os
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from enum import StrEnum
from pathlib import Path
from typing import Any, Protocol

from rover_sim.config import RunConfig

#: RunConfig's fields in order: a planned run's ``values`` are its config dict's in this order.
CONFIG_FIELDS = tuple(f.name for f in dataclasses.fields(RunConfig))


class Role(StrEnum):
    """What a planned run is for: an experiment's run (evaluated with every rule), or a
    calibration's (fitting the effective track width or the distance per count that the
    experiments' runs are evaluated with)."""

    EXPERIMENT = "experiment"
    CALIBRATION = "calibration"


def _copy(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _copy(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_copy(v) for v in value]
    return value


@dataclass(frozen=True, slots=True)
class PlannedRun:
    """One simulation of a plan (module doc).

    - ``id``: its name in the store: a reproduction's run directory (``t2_ccc_600_1``,
      ``seed_4/runs/...``), a sweep's record (the 16-hex ``config_hash`` of its config).
    - ``values``: its config dict's values in ``CONFIG_FIELDS`` order, as ``RunConfig.to_dict()``
      gives them (runs of a sweep share their sections' dicts here); ``config`` is that dict (a
      fresh copy on every access), ``run_config`` the ``RunConfig``.
    - ``role``: ``Role.EXPERIMENT`` or ``Role.CALIBRATION``.
    - ``needs``: the ids of what must be finished before it runs (a sweep's run: its setting's
      calibration; a reproduction's runs need nothing: they are calibrated when all are done).
    - ``experiment``: the planner's group: "table1", "table2", "calibration" for the paper's
      runs, "sweep" for a sweep's; ``params``: a sweep's grid point (its spec's parameters).
    """

    id: str
    values: tuple = field(repr=False)
    role: Role = Role.EXPERIMENT
    needs: tuple[str, ...] = ()
    experiment: str = ""
    params: dict[str, Any] | None = None

    @classmethod
    def of(cls, id: str, config: RunConfig, **labels: Any) -> PlannedRun:
        """The planned run ``id`` of ``config`` (``labels``: role, needs, experiment, params)."""
        return cls(id, tuple(config.to_dict().values()), **labels)

    @property
    def config(self) -> dict[str, Any]:
        """Its config as ``RunConfig.to_dict()`` gives it (what run.json and records hold)."""
        return {name: _copy(v) for name, v in zip(CONFIG_FIELDS, self.values, strict=True)}

    @property
    def run_config(self) -> RunConfig:
        return RunConfig.from_dict(self.config)

    @property
    def cost(self) -> float:
        """Simulated seconds (its path's length at its speed, ``path_length_m``), to schedule
        the longest first."""
        plain = dict(zip(CONFIG_FIELDS, self.values, strict=True))
        return path_length_m(plain["path"]) / (plain["speed_mm_s"] / 1000.0)


def path_length_m(name: str) -> float:
    """The length of the path ``name``, m: the paper's two at their lengths by construction
    (``rover_sim.paths``: the straight one to the End Point, the winding one solved to its
    length), any other built (the parent's scheduling then builds no path, nor imports what
    building one needs, before its first run)."""
    from rover_sim.paths import END_POINT_M, WINDING_LENGTH_M, PathName, make_path

    nominal = {PathName.STRAIGHT: END_POINT_M[0], PathName.WINDING: WINDING_LENGTH_M}
    return nominal[name] if name in nominal else make_path(name).length_m


@dataclass(frozen=True, slots=True)
class Task:
    """One unit of work for an executor (module doc); ``item`` is the caller's (the planned run
    or calibration it is), carried back with the result."""

    key: str
    fn: Callable[[dict], dict]
    payload: dict
    cost: float = 1.0
    item: Any = field(default=None, compare=False)


class TaskQueue(Protocol):
    def next_task(self) -> Task | None:
        """The next task ready to run, or None if none is ready now."""

    def done(self, task: Task, result: dict) -> None:
        """Take ``task``'s result (record it); may make more tasks ready."""


class Tasks:
    """Independent tasks, the costliest first; each result goes to ``on_result`` (if given) and
    into ``results`` (key -> result)."""

    def __init__(self, tasks: Iterable[Task],
                 on_result: Callable[[Task, dict], None] | None = None) -> None:
        self.pending = sorted(tasks, key=lambda t: -t.cost)
        self.pending.reverse()  # popped from the end: the costliest first, ties in given order
        self.results: dict[str, dict] = {}
        self.on_result = on_result

    def next_task(self) -> Task | None:
        return self.pending.pop() if self.pending else None

    def done(self, task: Task, result: dict) -> None:
        self.results[task.key] = result
        if self.on_result is not None:
            self.on_result(task, result)


class Interrupted(Exception):
    """The work was stopped (Ctrl-C, SIGTERM) with ``finished`` of its ``total`` tasks (runs)
    ended and recorded in ``where``; the workers are ended. What was recorded stays: the same
    call resumes."""

    def __init__(self, finished: int, total: int | None = None,
                 where: str | os.PathLike[str] | None = None) -> None:
        self.finished, self.total = finished, total
        self.where = None if where is None else Path(where)
        of = "" if total is None else f" of {total}"
        at = "" if where is None else f" in {where}"
        super().__init__(f"stopped: {finished}{of} saved{at}; the same call resumes")


def execute(queue: TaskQueue, executor, *, ahead: int = 0) -> int:
    """Run every task ``queue`` releases on ``executor``, at most ``executor.capacity`` at once
    (and ``ahead`` more waiting in the executor's queue, so that a worker that ends a task
    starts the next at once instead of waiting for this process to take its result and hand
    it one); return how many ended. The executor is the caller's to close."""
    in_flight: dict[Any, Task] = {}
    finished = 0
    try:
        while True:
            while (len(in_flight) < executor.capacity + ahead
                   and (task := queue.next_task())):
                in_flight[executor.submit(task.fn, task.payload)] = task
            if not in_flight:
                return finished
            for handle, result in executor.wait_any(list(in_flight)):
                queue.done(in_flight.pop(handle), result)
                finished += 1
    except KeyboardInterrupt:
        executor.terminate()
        raise Interrupted(finished) from None


class BusyError(ValueError):
    """Another process is writing into ``path`` (a reproduction's or sweep's directory)."""

    def __init__(self, path: str | os.PathLike[str], what: str) -> None:
        self.path, self.what = Path(path), what
        super().__init__(f"{path}: another {what} is writing there now; wait for it to end, "
                         "or give another directory")


@contextlib.contextmanager
def locked(directory: str | os.PathLike[str], what: str) -> Iterator[None]:
    """An exclusive, non-blocking ``flock`` on ``directory`` itself (no lock file: nothing is
    added to it, and a directory renamed when done keeps its lock) while the block runs;
    ``BusyError`` if another process holds it. A file system that cannot lock (some network
    mounts) leaves the directory unlocked: every record is written atomically all the same."""
    import fcntl

    fd = os.open(directory, os.O_RDONLY | os.O_DIRECTORY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise BusyError(directory, what) from None
        yield
    finally:
        os.close(fd)


class Timeline:
    """Where an experiment's wall time goes: ``phases`` (name -> (start, end)) of the parent and
    ``phase_cpu_s`` (name -> the parent's CPU time in it, s), ``tasks`` (key -> the timing its
    worker reported: ``start``, ``end`` and its parts, in s,
    with ``received``, when the parent had its result). Times are ``time.perf_counter()``, one
    clock for every process of a machine (Linux: CLOCK_MONOTONIC)."""

    def __init__(self) -> None:
        self.phases: dict[str, tuple[float, float]] = {}
        self.phase_cpu_s: dict[str, float] = {}
        self.tasks: dict[str, dict[str, Any]] = {}

    @contextlib.contextmanager
    def phase(self, name: str) -> Iterator[None]:
        """Time the block as the parent's phase ``name`` (its wall and CPU time)."""
        t0, cpu0 = time.perf_counter(), time.process_time()
        try:
            yield
        finally:
            self.phases[name] = (t0, time.perf_counter())
            self.phase_cpu_s[name] = time.process_time() - cpu0

    def task(self, key: str, timing: dict[str, Any] | None) -> None:
        """Keep a task's ``timing`` (none: nothing), stamped with when its result arrived."""
        if timing is not None:
            self.tasks[key] = {**timing, "received": time.perf_counter()}


class Progress:
    """The elapsed time and an ETA from the cost done so far (``done(cost)`` per task)."""

    def __init__(self, total_cost: float) -> None:
        self.t0, self.total, self.done_cost = time.perf_counter(), total_cost, 0.0

    def done(self, cost: float) -> tuple[float, float]:
        """Count ``cost`` as done; (elapsed s, ETA s)."""
        self.done_cost += cost
        elapsed = time.perf_counter() - self.t0
        ratio = self.total / self.done_cost if self.done_cost > 0 else 1.0
        return elapsed, max(0.0, elapsed * (ratio - 1.0))
