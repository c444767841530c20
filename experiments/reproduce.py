"""The paper's experiment set run and evaluated: every planned run simulated on an executor
(local worker processes or Ray, on ``experiments.engine``, as a sweep's runs are), each
post-processed with every rule (by the parent as its result arrives, once its controller's
calibration runs are in: ``EarlyEvaluation``), assembled into ``results.json``'s content and
written, the figures drawn on the same workers (``figures.draw_figures``), each worker warmed
for them (``figures.warm_up``) once it has no run left, while the last runs end.

In one call: ``reproduce(out, seeds=[1])`` writes results.json, report.md and the figures and
returns the results. The command line, ``cli.reproduce``, is a front end to it; the run lists
are ``experiments.paper``'s, the report ``experiments.report``'s.

The work lives beside the output, in ``DIR.partial/`` (``open_work``), each run written into it
atomically the moment it ends; the finished reproduction is renamed to ``DIR``. A reproduction
that is killed leaves ``DIR.partial/``; the next one with the same settings resumes from it,
reusing every finished run whose recorded configuration is the one planned (a run's files are a
function of its configuration alone, and every run is evaluated from its files, so a resumed
reproduction's results equal an uninterrupted one's).
"""

from __future__ import annotations

import contextlib
import importlib.util
import json
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from controllers import ControllerName
from experiments.engine import (
    CONFIG_FIELDS,
    Interrupted,
    PlannedRun,
    Progress,
    Role,
    Task,
    Tasks,
    Timeline,
    execute,
)
from experiments.evaluation import (
    PRIMARY_LEVEL,
    CalibrationLevel,
    calibrations,
    encoder_log,
    evaluate,
    rule_calibration,
    rule_paths,
    run_statistics,
)
from experiments.mechanism import profile
from experiments.paper import plan as paper_plan
from experiments.store import RunDirectories
from experiments.work_directory import (  # noqa: F401  (the reproduction's API, re-exported)
    FINAL_FILES,
    PARTIAL_SUFFIX,
    SETTINGS,
    STORE_WHAT,
    WorkError,
    finish,
    open_work,
    work_dir,
)
from odometry import Rule, rms_end_point_error_mm
from rover_sim.atomic import TMP_SUFFIX
from rover_sim.config import RunConfig
from rover_sim.robots import robot, robot_key
from rover_sim.runner import RunStatus

#: Set by the paper's run lists (experiments.paper.plan); the overrides may not change them.
PLANNED_KEYS = {"path", "speed_mm_s", "controller", "seed", "robot_seed", "track_seed"}


def simulate_task(payload: dict) -> dict:
    """Worker: simulate one run, save its directory in the store (``store.RunDirectories``),
    return what the evaluation needs, as a resumed reproduction reads a finished run from its
    files (``run_files.read_saved``: from the text written, without reading it back)."""
    from rover_sim.run_files import read_saved, save_run
    from rover_sim.runner import simulate

    t0, cpu0 = time.perf_counter(), time.process_time()
    config = RunConfig.from_dict(payload["config"])
    try:
        result = simulate(config)
    except Exception as exc:  # reported by name in the parent, never a worker crash
        return {"name": payload["name"], "error": f"{type(exc).__name__}: {exc}"}
    if result.info["mujoco_warnings"]:
        return {"name": payload["name"],
                "error": "MuJoCo warnings: " + ", ".join(result.info["mujoco_warnings"])}
    t1, cpu1 = time.perf_counter(), time.process_time()
    # saved as store.RunDirectories saves it (run_files.write_run into out/NAME), read back as
    # store.saved reads it, from the text written (run_files.read_saved)
    run_dir = Path(payload["out"]) / payload["name"]
    written = save_run(result, run_dir)
    t2 = time.perf_counter()
    try:
        saved = read_saved(run_dir, written)
    except ValueError as exc:  # what a resumed reproduction could not read back
        return {"name": payload["name"], "error": str(exc)}
    t3, cpu3 = time.perf_counter(), time.process_time()
    # its parts (engine.Timeline): the run's timed part (loop, derivation), the rest of
    # simulate (build, settle: its set-up); cpu_s below the wall time: it waited for a core
    run_s = result.info["wall_time_s"]
    timing = {"pid": os.getpid(), "start": t0, "end": t3, "cpu_s": cpu3 - cpu0,
              "save_read_cpu_s": cpu3 - cpu1,
              "run_s": run_s, "setup_s": t1 - t0 - run_s, "save_s": t2 - t1, "read_s": t3 - t2,
              "physics_steps": result.info["physics_steps"], "path": str(config.path)}
    return {**saved, "name": payload["name"], "wall_s": t3 - t0, "timing": timing}


def run_all(runs: list[PlannedRun], out: Path, executor=None, *, jobs: int | None = None,
            quiet: bool = True, timeline: Timeline | None = None,
            warm_up: Callable[[dict], dict] | None = None,
            on_result: Callable[[str, dict], None] | None = None) -> dict[str, dict]:
    """Simulate every planned run on ``executor`` (``experiments.executors``; None: local worker
    processes, ``jobs`` of them), longest first, each written into ``out/NAME`` as it ends; a
    line per run unless ``quiet``; each run's timing into ``timeline``. Returns name -> what
    the evaluation needs (or its error).

    ``warm_up`` (a task function, given with ``executor``): sent to each worker that has no run
    left, once per slot of the executor, not waited for: what the workers do next (the
    figures, ``figures.warm_up``) starts from there while the last runs end and the parent
    evaluates. ``on_result(name, result)``: called with each result as it arrives."""
    from experiments.executors import LocalExecutor

    if not runs:
        return {}
    progress = Progress(sum(r.cost for r in runs))
    warming = [warm_up] * (executor.capacity if warm_up is not None and executor else 0)

    def report(task: Task, res: dict) -> None:
        if on_result is not None:
            on_result(task.key, res)
        if timeline is not None:
            timeline.task(task.key, res.get("timing"))
        if warming and not queue.pending:  # its worker has nothing left to run
            executor.submit(warming.pop(), {})
        elapsed, eta = progress.done(task.item.cost)
        if not quiet:
            _report_progress(task.item, res, len(queue.results), len(runs), elapsed, eta)

    # (a name may hold directories: seed_4/runs/t1_straight_50_1)
    queue = Tasks((Task(r.id, simulate_task, {"name": r.id, "config": r.config,
                                              "out": str(out)}, r.cost, r)
                   for r in runs), on_result=report)
    with (contextlib.closing(LocalExecutor(jobs, max_tasks_per_child=1000)) if executor is None
          else contextlib.nullcontext(executor)) as executor:
        execute(queue, executor, ahead=1)  # a worker never waits for its next run
    return queue.results


def _report_progress(run: PlannedRun, res: dict, n_done: int, n_runs: int, elapsed: float,
                     eta: float) -> None:
    if "error" in res:
        state = "FAILED " + res["error"]
    else:
        miss = 1000 * res["info"]["end_point_distance_m"]
        state = f"{res['wall_s']:5.1f} s, end {miss:.0f} mm from the End Point"
    print(f"[{n_done:2d}/{n_runs}] {run.id:<24} {state}   (elapsed {elapsed:4.0f} s, ETA "
          f"{eta:4.0f} s)", file=sys.stderr, flush=True)


def reproduce_cases(cases: dict[str, tuple[int, RunConfig]], out: Path, *, jobs: int | None,
                    quiet: bool, smoke: bool = False, executor=None,
                    timeline: Timeline | None = None,
                    warm_up: Callable[[dict], dict] | None = None) -> dict[str, dict]:
    """The paper's experiment set for every case, {directory prefix ("" or "NAME/"): (seed,
    base configuration)}, on one executor (``run_all``'s): a case's runs go to
    ``out/PREFIXruns/NAME``. A run already there, finished with the configuration planned, is
    reused (``resumed_runs`` counts them); one of another configuration is redone. Returns each
    case's results.json content (without its claims), its wall time the pool's, shared out.
    Interrupted: ``engine.Interrupted`` with the runs saved in ``out``. ``timeline``: the
    phases "runs" and "evaluation" and each run's timing (``engine.Timeline``). ``warm_up``:
    ``run_all``'s, for what the executor's workers do next."""
    from dataclasses import replace

    from experiments.paper import plan

    runs = {key: plan(seed, base, smoke=smoke) for key, (seed, base) in cases.items()}
    named = [replace(r, id=f"{key}runs/{r.id}") for key in cases for r in runs[key]]
    t0 = time.perf_counter()
    store = RunDirectories(out, STORE_WHAT)
    results = store.finished(named)  # the rest are run; a run of another config is redone
    if results and not quiet:
        print(f"resuming: {len(results)} of {len(named)} runs already done in {out}",
              file=sys.stderr, flush=True)
    reused = set(results)
    timeline = Timeline() if timeline is None else timeline
    early = EarlyEvaluation({f"{key}runs/{r.id}": (key, r) for key in cases for r in runs[key]})
    try:
        for name, res in results.items():
            early.add(name, res)
        with timeline.phase("runs"):
            results.update(run_all([r for r in named if r.id not in reused], out, executor,
                                   jobs=jobs, quiet=quiet, timeline=timeline,
                                   warm_up=warm_up, on_result=early.add))
    except Interrupted:  # saved: every run whose directory is in place (written atomically)
        early.close(cancel=True)
        raise Interrupted(store.count_saved(named), len(named), out) from None
    except BaseException:
        early.close(cancel=True)
        raise
    out_data = {}
    with timeline.phase("evaluation"):
        early.close()
        for key in cases:
            mine = {r.id: results[f"{key}runs/{r.id}"] for r in runs[key]}
            out_data[key] = evaluate_all(runs[key], mine, early.done[key])
    wall = (time.perf_counter() - t0) / len(cases)
    for key, (seed, base) in cases.items():
        out_data[key] = {"seed": seed, "robot": robot(base.robot).name,
                         "steering": str(base.steering),
                         "wall_time_s": wall, "smoke": smoke, "seeds_together": len(cases),
                         "resumed_runs": sum(f"{key}runs/{r.id}" in reused for r in runs[key]),
                         **out_data[key]}
    return out_data


def evaluate_all(runs: list[PlannedRun], results: dict[str, dict],
                 early: dict[str, dict] | None = None) -> dict:
    """Calibrate per controller, evaluate every run with every rule at every calibration level,
    assemble results.json (its rows, tables and figure at ``PRIMARY_LEVEL``). ``early``:
    {"calibration": {controller: ...}, "rows": {run id: row}} already made of these results
    (``EarlyEvaluation``), each the same as made here."""
    failed = [name for name, r in results.items() if "error" in r]
    if failed:
        raise ValueError(f"runs failed: {', '.join(failed)} ({results[failed[0]]['error']})")
    early = early or {"calibration": {}, "rows": {}}
    cals = {}
    for controller in ControllerName:
        cals[str(controller)] = (early["calibration"].get(str(controller))
                                 or _calibrations(results, controller))
    rows = {"table1": [], "table2": []}
    for run in runs:
        if run.role is Role.EXPERIMENT:
            row = early["rows"].get(run.id) or _row(run, results[run.id], cals)
            rows[run.experiment].append(row)
    geometric = results[f"calibration_{ControllerName.PID}"]["info"]["track_width_m"]
    return {"geometric_track_width_m": geometric, "calibration": cals,
            "calibration_level": str(PRIMARY_LEVEL),
            "table1": rows["table1"], "table2": table2(rows["table2"]),
            "table2_runs": rows["table2"], "fig7": fig7(rows["table2"])}


def _calibrations(results: dict[str, dict], controller: ControllerName) -> dict:
    """The calibrations of ``controller`` from its two calibration runs' results."""
    track = results[f"calibration_{controller}"]
    straight = results[f"calibration_straight_{controller}"]
    return calibrations((track["log"], track["info"]),
                        (straight["log"], straight["truth"], straight["info"]))


class EarlyEvaluation:
    """``evaluate_all``'s calibrations and rows made while the runs are simulated: a thread of
    the parent takes each result as it arrives (``add``), calibrates a controller once its two
    calibration runs are in and evaluates each experiment's run once its controller's
    calibration is made, while the workers simulate the rest (the parent would otherwise wait);
    ``done[case]`` after ``close``. Each is a function of the runs' results alone, the same
    whenever it is made; whatever fails here (a failed run, a calibration or row that raises)
    is left undone, for ``evaluate_all`` to make or to fail on as it would have.

    ``planned``: {name in the run store: (case prefix, the planned run)}."""

    def __init__(self, planned: dict[str, tuple[str, PlannedRun]]) -> None:
        import queue
        import threading

        self.planned = planned
        self.done = {key: {"calibration": {}, "rows": {}} for key, _ in planned.values()}
        self._results: dict[str, dict[str, dict]] = {key: {} for key in self.done}
        self._inbox: queue.SimpleQueue = queue.SimpleQueue()
        self._cancelled = False
        self._thread = threading.Thread(target=self._work, name="early evaluation", daemon=True)
        self._thread.start()

    def add(self, name: str, result: dict) -> None:
        """Take the result of the run ``name`` (not waiting for its evaluation)."""
        self._inbox.put((name, result))

    def close(self, *, cancel: bool = False) -> None:
        """Evaluate what has arrived (``cancel``: leave it), then end the thread."""
        self._cancelled = cancel
        self._inbox.put(None)
        self._thread.join()

    def _work(self) -> None:
        while (item := self._inbox.get()) is not None:
            name, result = item
            if name in self.planned and "error" not in result and not self._cancelled:
                key, run = self.planned[name]
                self._results[key][run.id] = result
                self._advance(key)

    def _advance(self, key: str) -> None:
        results, done = self._results[key], self.done[key]
        cals = done["calibration"]
        for controller in ControllerName:
            if str(controller) not in cals and {f"calibration_{controller}",
                                                f"calibration_straight_{controller}"} <= set(
                                                    results):
                with contextlib.suppress(Exception):  # evaluate_all's to make, or to fail on
                    cals[str(controller)] = _calibrations(results, controller)
        for run in (run for k, run in self.planned.values() if k == key):
            if (run.role is Role.EXPERIMENT and run.id in results and run.id not in done["rows"]
                    and run.values[CONFIG_FIELDS.index("controller")] in cals):
                with contextlib.suppress(Exception):
                    done["rows"][run.id] = _row(run, results[run.id], cals)


def _row(run: PlannedRun, res: dict, cals: dict) -> dict:
    """One evaluated run: its settings, every rule's end-point error at every calibration level
    (``levels``; the rule keys hold ``PRIMARY_LEVEL``'s), its statistics."""
    c = run.run_config
    levels = {str(level): evaluate(res["log"], res["truth"], res["info"],
                                   cals[c.controller][level])
              for level in CalibrationLevel}
    row = {"name": run.id, "path": str(c.path), "speed_mm_s": c.speed_mm_s, "seed": c.seed,
           "controller": str(c.controller), "status": res["info"]["status"],
           "end_point_distance_mm": 1000 * res["info"]["end_point_distance_m"]}
    for rule in Rule:
        row[str(rule)] = levels[PRIMARY_LEVEL][rule]
    row["levels"] = levels
    row.update(run_statistics(res["log"], res["truth"], res["info"]))
    row["mechanism"] = _mechanism(res, cals[c.controller][PRIMARY_LEVEL])
    return row


def _mechanism(res: dict, calibration: dict) -> dict:
    """The run's mechanism profile (``experiments.mechanism.profile``) under ``calibration``."""
    mpc = float(res["info"]["metres_per_count"])
    scales = {str(rule): rule_calibration(rule, calibration, mpc)[0] for rule in Rule}
    paths = rule_paths(res["log"], res["info"], calibration)
    return profile(encoder_log(res["log"]), res["truth"], res["info"], paths, scales)


def at_level(data: dict, level: str) -> dict:
    """results.json's content with every row's rule errors (and Table II) taken at ``level``."""
    def moved(row: dict) -> dict:
        return {**row, **{str(rule): row["levels"][level][rule] for rule in Rule}}

    table1 = [moved(r) for r in data["table1"]]
    runs = [moved(r) for r in data["table2_runs"]]
    return {**data, "calibration_level": level, "table1": table1, "table2_runs": runs,
            "table2": table2(runs)}


def rms(rows: list[dict], rule: str) -> float:
    """Table II's "Mean Square Error" E of ``rule`` over rows, mm (NaN for no rows)."""
    if not rows:
        return float("nan")
    return rms_end_point_error_mm([r[rule]["x_mm"] for r in rows],
                                  [r[rule]["y_mm"] for r in rows])


def table2(rows: list[dict]) -> dict:
    """{controller: {"runs": n, "rms_mm": {rule: E}}} over the Table II runs."""
    out = {}
    for controller in ControllerName:
        sel = [r for r in rows if r["controller"] == controller]
        out[str(controller)] = {"runs": len(sel),
                                "rms_mm": {str(rule): rms(sel, rule) for rule in Rule}}
    return out


def fig7(rows: list[dict]) -> list[dict]:
    """Figure 7: S_L, S_R per speed and controller, the mean of the runs."""
    out = []
    for v in sorted({r["speed_mm_s"] for r in rows}):
        for controller in ControllerName:
            sel = [r for r in rows if r["controller"] == controller and r["speed_mm_s"] == v]
            out.append({"speed_mm_s": v, "controller": str(controller),
                        "s_left": float(np.mean([r["s_left"] for r in sel])),
                        "s_right": float(np.mean([r["s_right"] for r in sel])),
                        "runs": len(sel)})
    return out


def stopped(rows: list[dict]) -> list[dict]:
    """The rows of runs that stopped at the End Point."""
    return [r for r in rows if r["status"] == RunStatus.STOPPED]


# --- the reproduction in one call, and its files ----------------------------------------------

def cases_of(robots: list[str], seeds: list[int], base: RunConfig,
             steering: str | None = None) -> dict[str, tuple[int, RunConfig]]:
    """{directory prefix: (seed, base configuration)} of every robot and seed: "" for one of
    each, ROBOT/ and seed_S/ (nested) where there are several."""
    cases = {}
    for name in robots:
        config = base.with_overrides({"robot": name, **({"steering": steering} if steering
                                                        else {})})
        for seed in seeds:
            prefix = (f"{robot(name).name}/" if len(robots) > 1 else "") + (
                f"seed_{seed}/" if len(seeds) > 1 else "")
            cases[prefix] = (seed, config)
    return cases


class OverrideError(ValueError):
    """An override ``key`` that a reproduction does not take: the paper's run lists set it
    (``argument`` None), or it is ``reproduce``'s own ``argument`` ("robot", "steering")."""

    def __init__(self, key: str, argument: str | None = None) -> None:
        self.key, self.argument = key, argument
        why = (f"give it as reproduce's {argument}s argument" if argument else
               "the experiments set the path, speed, controller and seeds themselves")
        super().__init__(f"overrides: {key} is not for the overrides ({why})")


def base_config(overrides: dict) -> RunConfig:
    """The configuration every run starts from: the defaults and ``overrides``, which may not
    set what the paper's run lists set themselves (``PLANNED_KEYS``), nor the robot
    (``OverrideError``)."""
    from rover_sim.config import locate

    for key in overrides:
        name = locate(key)[1]
        if name in PLANNED_KEYS:
            raise OverrideError(key)
        if name in ("robot", "steering"):
            raise OverrideError(key, name)
    return RunConfig().with_overrides(overrides)


def reproduce(out: str | os.PathLike[str], *, seeds: Sequence[int] = (1,),
              robots: Sequence[str] = ("pioneer-at",), steering: str | None = None,
              overrides: dict | None = None, smoke: bool = False, force: bool = False,
              jobs: int | None = None, executor=None, quiet: bool = True,
              export: str | None = None, timeline: Timeline | None = None
              ) -> dict[str, dict]:
    """The paper's experiment set simulated, evaluated and written, in one call: results.json,
    report.md and the figures in ``out`` (several seeds or robots: each in ``out/seed_S/``,
    ``out/ROBOT/``, with summary.md and summary.json); returns {case prefix ("" for one case):
    results.json's content}.

    The work lives in ``out.partial/`` (locked while it runs) and is resumed from there by the
    same call (module doc); ``out`` is replaced only with ``force``, and only if it holds
    nothing but an earlier reproduction's files. ``executor``: an ``experiments.executors``
    executor (the caller's to close); None: ``jobs`` local worker processes (default: every
    core). Stopped (Ctrl-C): ``engine.Interrupted``, the finished runs kept. ``export``
    ("mcap"): every run's ROS 2 bag beside its CSVs as well (``export_runs``). ``timeline``
    (``engine.Timeline``): where the time went, by phase and by run."""
    from rover_sim.run_files import check_out_dir

    if export is not None and export not in EXPORTS:
        raise ValueError(f"export must be one of {', '.join(EXPORTS)}, got {export!r}")
    if export is not None and importlib.util.find_spec("rosbags") is None:  # before any run
        raise ValueError("export mcap needs rosbags: pip install 'rover-sim[ros]'")
    out = Path(out)
    seeds, overrides = list(seeds), dict(overrides or {})
    robots = [str(robot_key(r)) for r in robots]  # a robot file by its absolute path
    cases = cases_of(robots, seeds, base_config(overrides), steering)
    check_out_dir(out, force=force, marker="summary.json" if len(cases) > 1 else "results.json")
    settings = {"seeds": seeds, "robots": robots, "steering": steering, "smoke": smoke,
                "overrides": overrides}
    with contextlib.ExitStack() as stack:
        work, _ = open_work(out, settings, force=force, stack=stack)
        for stale in work.glob(f"**/runs/*/.{BAG}.*{TMP_SUFFIX}"):  # a bag's write cut short
            stale.unlink()
        if not quiet:
            n_runs = sum(len(paper_plan(seed, config, smoke=smoke))
                         for seed, config in cases.values())
            print(f"reproducing Ojeda & Borenstein: {n_runs} runs, seed(s) "
                  f"{','.join(map(str, seeds))}, {', '.join(robots)}"
                  + (" (smoke)" if smoke else "") + f" (working in {work})", file=sys.stderr)
        timeline = Timeline() if timeline is None else timeline
        if executor is None:  # the runs' workers, then the figures'
            from experiments.executors import LocalExecutor

            executor = stack.enter_context(contextlib.closing(
                LocalExecutor(jobs, max_tasks_per_child=1000)))
        from experiments.figures import warm_up  # the figures' workers, ready as runs end

        done = reproduce_cases(cases, work, jobs=jobs, quiet=quiet, smoke=smoke,
                               executor=executor, timeline=timeline, warm_up=warm_up)
        if export is not None:
            with timeline.phase("export"):
                export_runs(work, quiet=quiet)
        with timeline.phase("report"):
            write_results(done, work, jobs=executor.capacity, overrides=overrides,
                          executor=executor)
        with timeline.phase("finish"):
            finish(work, out)
    return done


#: What ``reproduce(export=...)`` writes beside each run's CSVs: its ROS 2 bag, ``BAG``.
EXPORTS = ("mcap",)
BAG = "run.mcap"


def export_runs(work: Path, *, quiet: bool = True) -> None:
    """Every run directory in ``work`` without its bag gets one, ``BAG``, written as
    ``rover-sim export RUN --format mcap`` writes it (``experiments.export.write_mcap``) and
    recorded in the run's manifest (a resumed reproduction's runs keep theirs)."""
    from experiments.export import write_mcap
    from rover_sim.atomic import add_to_manifest
    from rover_sim.run_files import read_run

    runs = sorted(p.parent for p in work.glob("**/runs/*/run.json")
                  if not (p.parent / BAG).exists())
    for k, run in enumerate(runs):
        write_mcap(read_run(run), run / BAG)
        add_to_manifest(run, BAG)
        if not quiet:
            print(f"[{k + 1:2d}/{len(runs)}] {run.relative_to(work) / BAG}", file=sys.stderr,
                  flush=True)


def write_results(done: dict[str, dict], work: Path, *, jobs: int | None,
                  overrides: dict, executor=None) -> None:
    """Each case's results.json, figures and report (in ``work/PREFIX``; the figures drawn on
    ``executor``'s workers, ``figures.draw_figures``), and for several cases the summary.md and
    summary.json of the claims and Table II per seed or robot."""
    from experiments.claims import check_claims
    from experiments.figures import draw_figures
    from experiments.report import robots_markdown, summary_markdown, write_report

    where = {key: work / key if key else work for key in done}
    for key, data in done.items():
        data.update(jobs=jobs, overrides=overrides)
        data["claims"] = check_claims(data)
        where[key].mkdir(parents=True, exist_ok=True)
        (where[key] / "results.json").write_text(json.dumps(data, indent=2) + "\n")
    figures = draw_figures({key: (data, where[key]) for key, data in done.items()}, executor)
    for key, data in done.items():
        write_report(data, where[key], figures[key])
    if len(done) > 1:
        summary = {"cases": {key.strip("/"): {"seed": d["seed"], "robot": d["robot"]}
                             for key, d in done.items()},
                   "seeds": sorted({d["seed"] for d in done.values()}),
                   "overrides": overrides,
                   "claims": {key.strip("/"): {c["id"]: c["holds"] for c in d["claims"]}
                              for key, d in done.items()},
                   "table2": {key.strip("/"): {c: t["rms_mm"] for c, t in d["table2"].items()}
                              for key, d in done.items()}}
        (work / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        robots = {d["robot"] for d in done.values()}
        if len(robots) > 1:
            text = robots_markdown({key.strip("/"): d for key, d in done.items()})
        else:
            text = summary_markdown({d["seed"]: d for d in done.values()})
        (work / "summary.md").write_text(text)
