"""The calibration study: Optuna trials of a ``Space``, each the paper's experiment set (or a
reduced run set) on the calibration seeds, scored by ``objective``, run on the engine's
executors (``experiments.executors``: local worker processes or Ray) through the reproduction's
own ``run_all`` and ``evaluate_all``.

DIR holds the study: ``study.json`` (the settings it was made with: the space's text, seeds,
sampler, run set; another command's settings are refused), ``journal.log`` (Optuna's
``JournalStorage`` on a ``JournalFileBackend``: every trial's parameters, values and terms,
appended and fsync'ed as they happen), ``work/`` (the runs of the trial in progress, one
directory per parameter point, removed when the trial ends) and the outputs (``report``).

Resume: the same command after Ctrl-C, SIGTERM, ``kill -9`` or a power cut continues the study.
A finished trial (complete, pruned, or failed by its physics) is in the journal and is never
run again; ``--trials N`` counts them.

A candidate whose runs cannot be evaluated (a run failed: physics diverged, a MuJoCo warning; a
calibration run gave no usable track width: the wheels spun while the robot barely turned) is
a result, not an accident: it is told to Optuna as PRUNED (its last reported value, if any, kept;
``reason`` recorded), so TPE ranks it below every complete trial and keeps away from it, where a
FAIL would be ignored and its region sampled again. trials.csv and report.md call it FAIL.

The trial in progress when the study stopped is left RUNNING in the journal: on the next start
(the study's lock on DIR says no other process owns it) it is marked FAIL with ``orphaned`` set,
so it is not counted, and its parameters are enqueued again (once: the new trial records
``retry_of``), so the point the sampler chose is still evaluated; its runs already saved in
``work/`` are reused. A journal line cut short by a power cut (no final newline) is removed
before the journal is read, and a lock file of Optuna's left by a killed process is removed (the
DIR lock is the guard). The samplers are seeded with the number of trials already in the
journal, so a resumed TPE draws new points, not the first ones again.

Affordable: trials go seed by seed; after each seed but the last, the objective on the seeds
so far is reported and Optuna's ``MedianPruner`` stops a trial worse than the median of the
trials before it at that step. ``RUN_SETS["reduced"]`` is a fifth of the paper's simulated
time; ``full`` is the paper's set, ``smoke`` the reproduction's few fast runs (for tests).
"""

from __future__ import annotations

import hashlib
import json
import shutil
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import TextIO

from experiments.calibrate import objective
from experiments.calibrate.space import Space
from experiments.engine import Interrupted, locked
from experiments.executors import WorkerError
from rover_sim.atomic import write_json
from rover_sim.errors import OutputError

#: Seeds from this one on are held out: never used by a study (issue 20).
HELD_OUT_FROM = 4
SAMPLERS = ("tpe", "cmaes", "nsga2")
JOURNAL, SETTINGS, WORK = "journal.log", "study.json", "work"
STUDY_NAME = "calibrate"
#: The run sets: the paper's run names a trial simulates per seed (None: all of them).
#: "reduced": the calibration runs (both controllers: every rule is evaluated with them), two
#: straight and two winding Table I runs, and Table II's 200 and 600 mm/s runs under each
#: controller: ~500 s simulated of the paper's ~2340.
RUN_SETS: dict[str, tuple[str, ...] | None] = {
    "reduced": ("t1_straight_200_1", "t1_straight_1000_1", "t1_winding_200_2",
                "t1_winding_500_6", "t2_pid_200_1", "t2_pid_600_1", "t2_ccc_200_1",
                "t2_ccc_600_1", "calibration_pid", "calibration_straight_pid",
                "calibration_ccc", "calibration_straight_ccc"),
    "full": None,
    "smoke": None,  # experiments.paper.plan(smoke=True): all of its eight runs
}
#: Increase when the objective's formula changes: a study of another version is refused.
OBJECTIVE_VERSION = 1
NSGA2_POPULATION = 16
PRUNER_STARTUP_TRIALS = 5


class StudyDirError(OutputError):
    """The study's directory cannot be used as asked (``reason`` follows its path)."""


def check_settings(seeds: list[int], trials: int, sampler: str, run_set: str) -> None:
    """One ValueError line, starting with the setting's name (seeds, trials, sampler, run
    set), for seeds that are held out, or a bad count, sampler or run set."""
    from checks import integer

    integer(trials, "trials", low=1)
    held = [s for s in seeds if s >= HELD_OUT_FROM]
    if held or not seeds or min(seeds) < 0 or len(set(seeds)) != len(seeds):
        raise ValueError(f"seeds: distinct calibration seeds 0-{HELD_OUT_FROM - 1}, got "
                         f"{','.join(map(str, seeds)) or 'none'}" + (
                             f" (seeds {HELD_OUT_FROM} and above are held out: never used by "
                             "a study, to test its best candidates on)" if held else ""))
    if sampler not in SAMPLERS:
        raise ValueError(f"sampler must be one of {', '.join(SAMPLERS)}, got {sampler!r}")
    if run_set not in RUN_SETS:
        raise ValueError(f"run set must be one of {', '.join(RUN_SETS)}, got {run_set!r}")


def study_settings(space_text: str, seeds: list[int], sampler: str, run_set: str) -> dict:
    return {"command": "calibrate", "objective_version": OBJECTIVE_VERSION, "seeds": seeds,
            "sampler": sampler, "run_set": run_set, "space": space_text}


def settings_differ(earlier: dict, settings: dict) -> str:
    """How a study's recorded settings differ from ``settings``, each with its value there and
    the one given: ``seeds 1 there, 1,2 given; run set smoke there, reduced given``."""
    def shown(key: str, value) -> str:
        if key == "seeds" and isinstance(value, list):
            return ",".join(map(str, value))
        return "none" if value is None else str(value)

    parts = []
    for key, value in settings.items():
        if earlier.get(key) == value:
            continue
        name = key.replace("_", " ")
        parts.append(f"another {name}, its text in study.json" if key == "space" else
                     f"{name} {shown(key, earlier.get(key))} there, {shown(key, value)} given")
    return "; ".join(parts) or "its study.json has other keys"


def open_dir(out: Path, settings: dict) -> bool:
    """Make ``out`` for a new study, or find the study of the same ``settings`` there (True:
    resume); ``StudyDirError`` for a directory of anything else (nothing in it is touched)."""
    if out.is_symlink() or (out.exists() and not out.is_dir()):
        raise StudyDirError(out, "is in the way (not a directory)")
    if out.exists():
        try:
            earlier = json.loads((out / SETTINGS).read_text(encoding="utf-8"))
        except FileNotFoundError:
            earlier = None
            if any(out.iterdir()):
                raise StudyDirError(out, f"is not empty and holds no calibration study (no "
                                         f"{SETTINGS})", remedy="give a new directory") from None
        except (OSError, ValueError):
            raise StudyDirError(out, f"holds an unreadable {SETTINGS}",
                                remedy="give a new directory") from None
        if earlier is not None and not isinstance(earlier, dict):
            raise StudyDirError(out, f"holds a {SETTINGS} that is no study's (not an object)",
                                remedy="give a new directory")
        if earlier is not None:
            if earlier == settings:
                return True
            raise StudyDirError(out, "holds a study of other settings ("
                                f"{settings_differ(earlier, settings)})", remedy="give the "
                                "same ones to continue it, or a new directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
        write_json(out / SETTINGS, settings, indent=2, durable=True)
    except OSError as exc:
        raise StudyDirError(out, f"cannot be written ({exc.strerror or exc})") from None
    return False


def repair_journal(path: Path) -> None:
    """Remove a last journal line cut short (no newline: a power cut mid-append) and the lock
    link Optuna's file backend leaves when its process is killed holding it."""
    lock = path.with_name(path.name + ".lock")
    if lock.is_symlink():
        lock.unlink()
    if not path.is_file():
        return
    with path.open("rb+") as f:
        data = f.read()
        if data and not data.endswith(b"\n"):
            f.truncate(data.rfind(b"\n") + 1)


def journal_fault(path: Path) -> str | None:
    """None if every line of the journal ``path`` (missing: none) is an Optuna operation (a
    JSON object with an integer ``op_code``), else which line is not: read before Optuna, which
    passes over a bad last line as one cut short and appends after it."""
    if not path.is_file():
        return None
    with path.open("rb") as f:
        for number, line in enumerate(f, start=1):
            try:
                entry = json.loads(line)
            except ValueError:
                entry = None
            if not isinstance(entry, dict) or type(entry.get("op_code")) is not int:
                return f"line {number} is not an Optuna operation"
    return None


def require(module: str, what: str) -> None:
    """ValueError (one line) unless ``module``, an optional dependency, is installed."""
    import importlib.util

    if importlib.util.find_spec(module) is None:
        raise ValueError(f"{what} needs {module}, which is not installed: "
                         "pip install -e '.[calibrate]'")


def load_study(out: Path, sampler: str, n_params: int, multi: bool):
    """The study in ``out``'s journal (made if new), with a fresh sampler seeded by the trials
    already there."""
    import optuna
    from optuna.storages.journal import JournalFileBackend, JournalStorage

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage = JournalStorage(JournalFileBackend(str(out / JOURNAL)))
    names = [s.study_name for s in storage.get_all_studies()]
    seed = len(storage.get_all_trials(storage.get_study_id_from_name(STUDY_NAME))) \
        if STUDY_NAME in names else 0
    samplers = {"tpe": lambda: optuna.samplers.TPESampler(seed=seed),
                "cmaes": lambda: optuna.samplers.CmaEsSampler(
                    seed=seed, warn_independent_sampling=False),
                "nsga2": lambda: optuna.samplers.NSGAIISampler(
                    seed=seed, population_size=NSGA2_POPULATION)}
    pruner = optuna.pruners.MedianPruner(n_startup_trials=PRUNER_STARTUP_TRIALS,
                                         n_warmup_steps=0)
    directions = ["minimize"] * (len(objective.OBJECTIVES) if multi else 1)
    return optuna.create_study(storage=storage, study_name=STUDY_NAME, load_if_exists=True,
                               sampler=samplers[sampler](), pruner=pruner,
                               directions=directions)


def recover(study) -> list[int]:
    """Every trial left RUNNING (its process was killed): enqueued again unless a trial already
    retries it, then marked FAIL and ``orphaned`` (not counted). Returns their numbers."""
    from optuna.trial import TrialState

    trials = study.get_trials(deepcopy=False)
    retried = {t.user_attrs.get("retry_of") for t in trials}
    found = []
    for t in trials:
        if t.state == TrialState.RUNNING:
            retire(study, t, enqueue=t.number not in retried, reason="interrupted")
            found.append(t.number)
    return found


def retire(study, trial, *, enqueue: bool, reason: str) -> None:
    """``trial`` (a FrozenTrial or a Trial in progress) failed ``orphaned``: its point enqueued
    again (first: a kill between the two steps leaves it RUNNING, to be retired again)."""
    from optuna.trial import TrialState

    storage, trial_id = study._storage, trial._trial_id
    if enqueue:
        study.enqueue_trial(dict(storage.get_trial(trial_id).params),
                            user_attrs={"retry_of": trial.number})
    storage.set_trial_user_attr(trial_id, "orphaned", reason)
    storage.set_trial_state_values(trial_id, TrialState.FAIL)


def outcome(trial) -> str:
    """What became of a trial, as trials.csv says it: COMPLETE, PRUNED, FAIL (its runs could
    not be evaluated: ``reason``), RUNNING, WAITING."""
    return "FAIL" if "reason" in trial.user_attrs else trial.state.name


def counted(trial) -> bool:
    """A finished trial that counts toward ``--trials``: complete, pruned, or failed by its
    physics (not one orphaned by an interruption)."""
    from optuna.trial import TrialState

    return trial.state in (TrialState.COMPLETE, TrialState.PRUNED) or (
        trial.state == TrialState.FAIL and "orphaned" not in trial.user_attrs)


def work_dir(out: Path, overrides: dict) -> Path:
    """Where the runs of the parameter point ``overrides`` are kept while its trial runs."""
    key = hashlib.sha256(json.dumps(overrides, sort_keys=True).encode()).hexdigest()[:16]
    return out / WORK / key


def simulate_seeds(seeds: list[int], overrides: dict, run_set: str, work: Path,
                   executor) -> list[dict]:
    """The run set on each seed, its runs together on ``executor`` (runs already saved in
    ``work`` reused), each seed evaluated as the reproduction evaluates it: one results.json
    content per seed (``evaluate_all``'s, with its seed)."""
    from experiments.paper import plan
    from experiments.reproduce import STORE_WHAT, base_config, evaluate_all, run_all
    from experiments.store import RunDirectories

    base = base_config(overrides)
    names = RUN_SETS[run_set]
    plans = {s: [r for r in plan(s, base, smoke=run_set == "smoke")
                 if names is None or r.id in names] for s in seeds}
    named = [replace(r, id=f"seed_{s}/{r.id}") for s in seeds for r in plans[s]]
    work.mkdir(parents=True, exist_ok=True)
    results = RunDirectories(work, STORE_WHAT).finished(named)
    results.update(run_all([r for r in named if r.id not in results], work, executor))
    return [{"seed": s, **evaluate_all(plans[s], {r.id: results[f"seed_{s}/{r.id}"]
                                                  for r in plans[s]})} for s in seeds]


def mechanism(seeds: list[dict]) -> dict[str, float]:
    """The mechanism's means over the winding and the straight runs (Table I's and II's)."""
    import numpy as np

    rows = [r for d in seeds for r in d["table1"] + d["table2_runs"]]
    out = {}
    for path in objective.PATHS:
        sel = [r for r in rows if r["path"] == path]
        for k in ("over_count", "one_slips_other_tracks", "front_back_slip_correlation"):
            vals = [r[k] for r in sel if r.get(k) is not None]
            out[f"{path}_{k}"] = float(np.nanmean(vals)) if vals else float("nan")
        out[f"{path}_s"] = float(np.mean([(r["s_left"] + r["s_right"]) / 2 for r in sel])) \
            if sel else float("nan")
    return out


def _finite(value: float) -> float | None:
    return value if value == value and abs(value) != float("inf") else None


def record(trial, found: dict[str, dict], seeds_done: list[dict], t0: float) -> None:
    """The trial's terms, statistics and cost, in its user attributes (the journal)."""
    trial.set_user_attr("terms", {k: _finite(t["d"]) for k, t in found.items()})
    trial.set_user_attr("sim", {k: _finite(t["sim"]) for k, t in found.items()})
    trial.set_user_attr("groups", objective.group_scores(found))
    trial.set_user_attr("value", objective.value(found))
    trial.set_user_attr("seeds", [d["seed"] for d in seeds_done])
    trial.set_user_attr("mechanism", {k: _finite(v) for k, v in mechanism(seeds_done).items()})
    trial.set_user_attr("wall_s", time.perf_counter() - t0)


def evaluate(trial, space: Space, seeds: list[int], run_set: str, out: Path, executor,
             *, prune: bool):
    """Run ``trial`` seed by seed (all seeds at once without pruning); tell-ready values,
    or ``optuna.TrialPruned``. Its runs' directory is removed once it is done."""
    import optuna

    t0 = time.perf_counter()
    overrides = {**space.fixed, **{k: trial.params[k] for k in space.keys}}
    work = work_dir(out, overrides)
    steps = [[s] for s in seeds] if prune else [list(seeds)]
    done: list[dict] = []
    try:
        for step, group in enumerate(steps):
            done += simulate_seeds(group, overrides, run_set, work, executor)
            found = objective.terms(done)
            record(trial, found, done, t0)
            if step < len(steps) - 1:
                trial.report(objective.value(found), step)
                if trial.should_prune():
                    raise optuna.TrialPruned()
    except (ValueError, optuna.TrialPruned):  # the trial ends: its runs go
        shutil.rmtree(work, ignore_errors=True)
        raise
    shutil.rmtree(work, ignore_errors=True)  # (interrupted, they stay for its retry)
    return found


def run_study(space: Space, space_text: str, out: str | Path, executor, *, trials: int,
              seeds: list[int], sampler: str = "tpe", run_set: str = "reduced",
              log: TextIO = sys.stderr):
    """Run (or continue) the study in ``out`` until ``trials`` trials are finished, then write
    its outputs (``report.write_outputs``); returns the Optuna study. Stopped (Ctrl-C,
    SIGTERM as KeyboardInterrupt): ``engine.Interrupted`` with the trials finished."""
    check_settings(seeds, trials, sampler, run_set)
    require("optuna", "a calibration study")
    if sampler == "cmaes":
        require("cmaes", "the CMA-ES sampler")
    out = Path(out)
    settings = study_settings(space_text, seeds, sampler, run_set)
    resumed = open_dir(out, settings)
    with locked(out, "calibration study"):
        repair_journal(out / JOURNAL)
        fault = journal_fault(out / JOURNAL)
        if fault is not None:
            raise StudyDirError(out, f"holds a {JOURNAL} that Optuna cannot read ({fault})",
                                remedy="give a new directory")
        try:
            study = load_study(out, sampler, len(space.params), sampler == "nsga2")
        except (ValueError, KeyError, TypeError, AttributeError, AssertionError) as exc:
            # a line that is not Optuna's (its replay asserts on an unknown op_code)
            raise StudyDirError(out, f"holds a {JOURNAL} that Optuna cannot read "
                                f"({type(exc).__name__}: {exc})",
                                remedy="give a new directory") from None
        orphans = recover(study)
        done = sum(counted(t) for t in study.get_trials(deepcopy=False))
        print(f"calibrate: {len(space.params)} parameters, seeds {','.join(map(str, seeds))}, "
              f"{run_set} run set, {sampler}; {done} of {trials} trials done"
              + (f" (resumed; trial(s) {', '.join(map(str, orphans))} interrupted, re-queued)"
                 if orphans else " (resumed)" if resumed else "") + f" -> {out}",
              file=log, flush=True)
        _loop(study, space, out, executor, trials=trials, seeds=seeds, run_set=run_set,
              multi=sampler == "nsga2", log=log)
        from experiments.calibrate.report import write_outputs

        write_outputs(study, space, out, settings)
        work = out / WORK
        if work.is_dir() and not any(work.iterdir()):
            work.rmdir()
    return study


def _loop(study, space: Space, out: Path, executor, *, trials: int, seeds: list[int],
          run_set: str, multi: bool, log: TextIO) -> None:
    import optuna
    from optuna.trial import TrialState

    from experiments.calibrate.report import progress_line, write_tables

    t_start, ran = time.perf_counter(), 0
    distributions = space.distributions()
    while (done := sum(counted(t) for t in study.get_trials(deepcopy=False))) < trials:
        trial = study.ask(distributions)
        try:
            found = evaluate(trial, space, seeds, run_set, out, executor,
                             prune=not multi and len(seeds) > 1)
        except optuna.TrialPruned:
            study.tell(trial, state=TrialState.PRUNED)
        except (Interrupted, KeyboardInterrupt, WorkerError) as exc:
            stopped = isinstance(exc, Interrupted | KeyboardInterrupt)
            retire(study, trial, enqueue=True,
                   reason="interrupted" if stopped else "a worker died")
            if stopped:
                raise Interrupted(done, trials, out / JOURNAL) from None
            raise
        except ValueError as exc:  # runs failed (physics diverged), a calibration failed
            trial.set_user_attr("reason", " ".join(str(exc).split())[:500])
            study.tell(trial, state=TrialState.PRUNED)  # (module doc: "A candidate whose")
        else:
            study.tell(trial, list(objective.objectives(found)) if multi else
                       objective.value(found))
        ran += 1
        write_tables(study, space, out)
        rate = (time.perf_counter() - t_start) / ran
        print(progress_line(study, trial.number, done + 1, trials, rate * (trials - done - 1)),
              file=log, flush=True)
