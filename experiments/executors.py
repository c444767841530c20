"""Where a sweep's tasks run: local worker processes or a Ray cluster, behind one small interface.

An executor runs ``fn(payload) -> dict`` for module-level functions ``fn`` that never raise (the
task functions turn every failure into a result dict): ``submit``, ``wait_any``, ``terminate``
(an interruption: end the workers now) and ``close``. The scheduling is
``experiments.engine.execute``'s, for reproductions and sweeps alike: it keeps at most
``executor.capacity`` tasks in flight, so neither the parent's memory nor the executor's queue
grows with the number of runs, and collects results with ``wait_any``.

- ``LocalExecutor``: a ``concurrent.futures.ProcessPoolExecutor`` on the ``spawn`` context with
  ``max_tasks_per_child`` (each worker is replaced after 64 runs, so leaks in a run cannot
  accumulate, while the start-up of a fresh worker, ~1 s of imports, stays rare). Keeping at
  most ``max_workers`` tasks in flight also sidesteps CPython gh-115634
  (3.11-3.13: a pool with ``max_tasks_per_child`` and a queued backlog can stop replacing
  workers and hang). A worker that is done ends without the interpreter's tear-down of its
  modules (``_exit_now``), so closing the pool takes milliseconds, not a second.
- ``RayExecutor``: the same functions as Ray tasks, on ``ray.init(address=...)`` or on a local
  instance. Ray is an optional extra (``pip install -e '.[ray]'``).

Ray's workers import the task functions from the package (``experiments.sweep.tasks``), so every
node needs rover-sim installed, the same version as the driver's; the source tree is not needed
(the wheel holds the models, the paper's tables and the compiled soil plugin). Either the nodes'
set-up installs the wheel (``pip install rover_sim-0.1.0-cp311-cp311-linux_x86_64.whl`` in the
image or the cluster's ``setup_commands``), or the job's ``runtime_env`` does:
``ray job submit --runtime-env-json '{"pip": ["/shared/rover_sim-...whl"]}' -- rover-sim sweep
SPEC --out DIR --executor ray --address auto`` (Ray merges that runtime_env with the worker
environment below), or from Python ``RayExecutor(address=..., runtime_env={"pip": [...]})``.
A ``working_dir`` of the checkout is no substitute: it leaves out the git-ignored plugin library
and installs no dependencies.
A worker that cannot import the package fails the sweep with one line saying so.

This module imports nothing heavy at top level: a spawned worker imports it (to run the
initializer) before any numpy or MuJoCo import, so the thread limits below take effect.
"""

from __future__ import annotations

import multiprocessing
import os
import threading
import time
from collections.abc import Callable, Iterable
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from typing import Any

from checks import integer

#: Environment of every worker: one thread per BLAS/OpenMP pool (the parallelism is across
#: processes), and no rendering back-end for MuJoCo.
WORKER_ENV = {
    "OMP_NUM_THREADS": "1",
    "OPENBLAS_NUM_THREADS": "1",
    "MKL_NUM_THREADS": "1",
    "NUMEXPR_NUM_THREADS": "1",
    "VECLIB_MAXIMUM_THREADS": "1",
}
WORKER_ENV_DEFAULTS = {"MUJOCO_GL": "disable"}

Task = Callable[[dict], dict]


class WorkerError(RuntimeError):
    """A task could not run at all (a worker process died, the cluster went away)."""


def _exit_now() -> None:
    """A worker's last act (atexit): its std streams flushed, the process ends without the
    interpreter's tear-down of its modules (numpy, MuJoCo, SciPy, matplotlib: 0.8-1.0 s per
    pool shutdown, the parent waiting). By then the pool has every result and the worker's
    files are closed and in place (each written atomically)."""
    import sys

    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (AttributeError, OSError, ValueError):
            pass
    os._exit(0)


def _init_worker(parent_pid: int) -> None:
    """Runs first in each local worker: set the thread limits, leave Ctrl-C to the parent,
    exit if the sweep dies, and exit at once when done (``_exit_now``).

    A worker whose parent was killed (SIGKILL leaves no chance to clean up) would otherwise finish
    its run and then wait forever on the pool's queue; the watchdog makes it exit within a second.
    """
    import atexit
    import signal

    atexit.register(_exit_now)

    # Ctrl-C reaches the whole process group: the parent alone answers it (it ends the workers
    # and says what is saved), so a worker does not die mid-run printing a traceback.
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.environ.update(WORKER_ENV)
    for key, value in WORKER_ENV_DEFAULTS.items():
        os.environ.setdefault(key, value)

    def watch() -> None:
        while True:
            time.sleep(1.0)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="parent-watchdog", daemon=True).start()


class LocalExecutor:
    """Tasks in local worker processes (``spawn`` context), ``jobs`` at a time.

    Args:
      jobs: number of worker processes; None = ``os.cpu_count()``.
      max_tasks_per_child: runs per worker process before it is replaced by a fresh one.
    """

    name = "local"

    def __init__(self, jobs: int | None = None, *, max_tasks_per_child: int = 64) -> None:
        self.capacity = _check_jobs(jobs) if jobs is not None else (os.cpu_count() or 1)
        _quiet_resource_tracker()
        self._pool = ProcessPoolExecutor(
            max_workers=self.capacity,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=_init_worker,
            initargs=(os.getpid(),),
            max_tasks_per_child=max_tasks_per_child,
        )

    def describe(self) -> str:
        return f"local executor, {self.capacity} worker process(es)"

    def submit(self, fn: Task, payload: dict) -> Future:
        return self._pool.submit(fn, payload)

    def wait_any(self, handles: Iterable[Future]) -> list[tuple[Future, dict]]:
        """Block until at least one task ends; return every ended task with its result."""
        done, _ = wait(list(handles), return_when=FIRST_COMPLETED)
        out = []
        for future in done:
            try:
                out.append((future, future.result()))
            except Exception as exc:  # BrokenProcessPool: a worker died (OOM killer, segfault)
                raise WorkerError(f"a worker process died ({type(exc).__name__}: {exc}); "
                                  "rerun the same command to resume") from exc
        return out

    def terminate(self) -> None:
        """End the workers now, their tasks unfinished (an interrupted sweep or reproduction:
        what finished is on record), and release the pool's semaphores."""
        # the pool's own processes: ProcessPoolExecutor ends them publicly only from 3.14 on
        # (terminate_workers); before, its private _processes is the way
        processes = list((getattr(self._pool, "_processes", None) or {}).values())
        for process in processes:
            process.terminate()
        for process in processes:
            process.join(5.0)
        # A worker ended while it was writing its result leaves part of a message in the
        # results pipe, and the pool's manager thread waits for the rest forever (so would
        # shutdown, and the interpreter's exit: 1 SIGTERM'd study in 40 hung here). With the
        # workers gone, this process's copy of the pipe's write end is the last one: closed,
        # the manager reads the end of the pipe, takes the pool as broken and ends.
        writer = getattr(getattr(self._pool, "_result_queue", None), "_writer", None)
        if writer is not None and not any(p.is_alive() for p in processes):
            writer.close()
        self._pool.shutdown(wait=True, cancel_futures=True)

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


def _quiet_resource_tracker() -> None:
    """Start multiprocessing's resource tracker without its "leaked semaphore" warning.

    When this process is killed (kill -9), the tracker it leaves unlinks the worker pool's
    semaphores, as it should, and warns that they leaked: a warning about its own, successful
    clean-up, which reads as a fault. The tracker inherits the environment it is started in."""
    from multiprocessing import resource_tracker

    saved = os.environ.get("PYTHONWARNINGS")
    os.environ["PYTHONWARNINGS"] = "ignore:resource_tracker:UserWarning"
    try:
        resource_tracker.ensure_running()
    finally:
        if saved is None:
            os.environ.pop("PYTHONWARNINGS")
        else:
            os.environ["PYTHONWARNINGS"] = saved


def _check_reachable(address: str, timeout_s: float = 5.0) -> None:
    """ValueError unless a ``host:port`` Ray address accepts a TCP connection within
    ``timeout_s`` (``ray.init`` itself retries for minutes against a wrong address)."""
    import socket

    target = address.split("://", 1)[-1]
    if address == "auto" or ":" not in target:
        return  # "auto" and bare names are Ray's to resolve
    host, _, port = target.rpartition(":")
    try:
        with socket.create_connection((host, int(port)), timeout=timeout_s):
            pass
    except (OSError, ValueError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc) or type(exc).__name__
        raise ValueError(f"cannot reach Ray at {address!r} ({reason})") from None


class RayExecutor:
    """Tasks on Ray: the cluster at ``address`` (``ray start --head``), else a local instance.

    If Ray is already initialised in this process (a test, a notebook), that instance is used and
    left running. Otherwise this executor starts or connects, and disconnects on ``close``.

    Args:
      jobs: tasks in flight at once; None = the cluster's CPU count. For a local instance it is
        also the instance's ``num_cpus``.
      address: a Ray address (``"auto"``, ``"127.0.0.1:6379"``, ``"ray://host:10001"``).
      runtime_env: the job's Ray ``runtime_env`` (e.g. ``{"pip": [WHEEL]}``, which installs the
        package on the workers), merged with the workers' thread limits (``worker_runtime_env``).
        Only for a Ray this executor starts: an initialised Ray keeps its own.
    """

    name = "ray"

    def __init__(self, jobs: int | None = None, *, address: str | None = None,
                 runtime_env: dict | None = None) -> None:
        try:
            import ray
        except ImportError:
            raise ValueError("the Ray executor needs Ray, which is not installed: "
                             "pip install -e '.[ray]'") from None
        self._ray = ray
        self._address = address
        if jobs is not None:
            _check_jobs(jobs)
        self._owns = not ray.is_initialized()
        if not self._owns and runtime_env:
            raise ValueError("runtime_env is for a Ray instance the executor starts; Ray is "
                             "already initialised here: give it to that ray.init")
        if self._owns:
            runtime_env = worker_runtime_env(runtime_env)
            if address:
                _check_reachable(address)
            try:
                if address:
                    ray.init(address=address, runtime_env=runtime_env, log_to_driver=False)
                else:
                    ray.init(num_cpus=jobs or os.cpu_count() or 1, include_dashboard=False,
                             runtime_env=runtime_env, log_to_driver=False)
            except ConnectionError as exc:
                raise ValueError(f"cannot connect to Ray at {address!r}: {exc}") from None
        cpus = int(ray.cluster_resources().get("CPU", 1))
        self.capacity = jobs or max(cpus, 1)
        self._remote: dict[Task, Any] = {}

    def describe(self) -> str:
        where = f"the cluster at {self._address}" if self._address else "a local instance"
        return f"ray executor on {where}, {self.capacity} task(s) in flight"

    def submit(self, fn: Task, payload: dict):
        remote = self._remote.get(fn)
        if remote is None:
            remote = self._remote[fn] = self._ray.remote(num_cpus=1)(fn)
        return remote.remote(payload)

    def wait_any(self, handles: Iterable[Any]) -> list[tuple[Any, dict]]:
        ray = self._ray
        handles = list(handles)
        ready, _ = ray.wait(handles, num_returns=1)
        more, _ = ray.wait([h for h in handles if h not in ready],
                           num_returns=len(handles) - len(ready), timeout=0)
        out = []
        for ref in ready + more:
            try:
                out.append((ref, ray.get(ref)))
            except ray.exceptions.RayError as exc:  # worker or node died after Ray's retries
                raise _ray_task_error(exc) from exc
        return out

    def terminate(self) -> None:
        """End the tasks in flight: a Ray this executor started is shut down (with its workers);
        an initialised one is left as it is."""
        self.close()

    def close(self) -> None:
        if self._owns:
            self._ray.shutdown()
            self._owns = False


def worker_runtime_env(runtime_env: dict | None = None) -> dict:
    """``runtime_env`` with the workers' thread limits and defaults (``WORKER_ENV``,
    ``WORKER_ENV_DEFAULTS``) added to its ``env_vars``; a variable it sets keeps its value."""
    extra = dict(runtime_env or {})
    env_vars = {**WORKER_ENV_DEFAULTS, **WORKER_ENV, **extra.pop("env_vars", {})}
    return {**extra, "env_vars": env_vars}


def _ray_task_error(exc: Exception) -> WorkerError:
    """The one line for a Ray task that could not run: a worker without the package says so."""
    cause = getattr(exc, "cause", None) or exc
    lines = [line.strip() for line in str(cause).splitlines() if line.strip()]
    if "failed to import on the worker" in str(cause):
        missing = [line for line in lines if line.startswith(("ModuleNotFoundError",
                                                              "ImportError"))]
        reason = missing[-1] if missing else lines[0]
        return WorkerError(
            f"the Ray workers cannot import rover-sim ({reason}): every node needs the package "
            "(the driver's version) installed, by the nodes' set-up (pip install the wheel) or "
            "by the job's runtime_env (ray job submit --runtime-env-json "
            "'{\"pip\": [\"/shared/rover_sim-...whl\"]}' -- rover-sim sweep ...)")
    return WorkerError(f"a Ray task could not run ({type(cause).__name__}: "
                       f"{lines[0] if lines else type(exc).__name__}); rerun the same command to "
                       "resume")


def make_executor(name: str, jobs: int | None = None, address: str | None = None):
    """The executor called ``name`` ("local" or "ray")."""
    if name == "local":
        if address:
            raise ValueError("a Ray address is for the ray executor, not the local one")
        return LocalExecutor(jobs)
    if name == "ray":
        return RayExecutor(jobs, address=address)
    raise ValueError(f"unknown executor {name!r}; choose local or ray")


def _check_jobs(jobs: int) -> int:
    return integer(jobs, "jobs", low=1)
