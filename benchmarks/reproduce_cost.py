"""Benchmark: ``rover-sim reproduce`` against its physics limit, and where the rest goes.

The physics limit of a reproduction is every run's physics steps times the bare ``mj_step`` time
of a step, over the workers: what the reproduction would take if the workers did nothing but
step MuJoCo. The bare step time is measured in this process by replaying runs' own ``mj_step``
calls (``closed_loop.py``'s recorder and bare loop). By default (``--replay every``) every
run of the plan is replayed after the reproduction, once on each clock, and each run's steps
are charged at its own figure: a step's cost differs from run to run (the straight path at
1500 mm/s costs about a fifth more a step than at 200 mm/s; the winding path half as much
again as the straight one). ``--replay representative`` (quicker) replays only the seed's two
calibration runs, at 200 mm/s on the straight and on the winding path (``--smoke``: its 1500
and 500 mm/s runs), once before the reproduction and once after, the faster of the two taken
(another process's load can only slow it; each time the faster of ``REPLAYS`` replays), and
charges each run's steps at its path's figure.
Targets (issue 19 item 4): the reproduction within 1.3x of its limit and within 60 s on 2 cores.

Then one reproduction (``experiments.reproduce.reproduce`` into a temporary directory, as
``rover-sim reproduce --seed S`` makes it) with its ``engine.Timeline``, printed as:

- wall time, physics steps, the limit and the ratio wall / limit;
- the parent's phases: the runs (the parent evaluating each run as it arrives, once its
  controller is calibrated: ``reproduce.EarlyEvaluation``), the evaluation (what is left of
  it), the report (results.json, report.md, the
  figures, drawn on the workers, each worker warmed for them once it had no run left:
  matplotlib's import paid during the last runs and the evaluation), the finish (manifest,
  rename), and the time outside them (planning, the work directory, the pool's start and
  close);
- the workers' time in the runs phase (worker-seconds): the runs' own timed part (loop and
  derivation; beside it the same steps at the bare time), their set-up (the episode's build,
  the settle, the controller's design), saving the run's files and reading them back (from
  the text written, ``run_files.read_saved``; its CPU time printed below), and the
  idle worker-seconds: start-up (before every worker first had a run), gaps (a worker between
  runs) and the tail (after the last run started, fewer than ``jobs`` runs left);
- CPU time, which the machine's other load leaves out (on a shared machine the wall times are
  as loaded as it was): the workers' in their runs against their physics at the bare CPU time
  per step, the parent's per phase;
- the time from a run's end in its worker to its result in the parent (pickling).

    python benchmarks/reproduce_cost.py [--seed 1] [--jobs 2] [--smoke]
                                        [--replay every|representative]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a plain checkout

# Nothing heavy is imported at the top: the spawned workers import this script again (as
# ``__mp_main__``), and their start-up should be the command's (whose script imports nothing
# heavy either), not MuJoCo's viewer libraries or matplotlib as well.

#: The runs whose mj_step calls are replayed bare with ``--replay representative``: one per
#: path, at 200 mm/s (the smoke's quick look: its own fastest runs, one per path).
REPLAYED = ("calibration_straight_pid", "calibration_pid")
REPLAYED_SMOKE = ("t1_straight_1500_1", "t1_winding_500_1")
#: Bare replays of each on each clock, the fastest taken (another process's load only slows).
REPLAYS = 2


def bare_step_s(seed: int, tmp: Path, *, smoke: bool = False, every: bool = False
                ) -> tuple[dict[str, float], dict[str, float]]:
    """({key: bare mj_step wall time per physics step, s}, {key: its CPU time, s}): with
    ``every``, of each planned run by its id (its own ``mj_step`` calls replayed once on each
    clock), else of the seed's runs ``REPLAYED`` by their path (each replayed ``REPLAYS``
    times on each clock, the fastest taken)."""
    from closed_loop import StateRecorder, bare_steps_per_second, python_operator

    from experiments.paper import plan
    from experiments.reproduce import base_config
    from rover_sim.run_files import write_run
    from rover_sim.runner import simulate

    runs = {r.id: r for r in plan(seed, base_config({}), smoke=smoke)}
    names = list(runs) if every else (REPLAYED_SMOKE if smoke else REPLAYED)
    wall, cpu = {}, {}
    for name in names:
        config = runs[name].run_config
        with python_operator(), StateRecorder(len(config.wheels)) as rec:  # every call seen
            result = simulate(config)
        model_xml = write_run(result, tmp / name) / "model.xml"
        key = name if every else str(config.path)
        for clock, out in ((time.perf_counter, wall), (time.process_time, cpu)):
            out[key] = 1.0 / max(bare_steps_per_second(model_xml, rec.states, rec.nsteps,
                                                       clock)
                                 for _ in range(1 if every else REPLAYS))
    return wall, cpu


def under_busy(tasks: list[dict], start: float, end: float, jobs: int) -> dict[str, float]:
    """Idle worker-seconds in [start, end] (fewer than ``jobs`` tasks running), split into
    start-up (before ``jobs`` ran at once for the first time), tail (after the last task
    started) and gaps (between), with the wall time of the tail."""
    events = sorted([(t["start"], 1) for t in tasks] + [(t["end"], -1) for t in tasks])
    last_start = max(t["start"] for t in tasks)
    idle = {"start-up": 0.0, "gaps": 0.0, "tail": 0.0}
    busy, now, full_once = 0, start, False
    for when, change in [*events, (end, 0)]:
        if when > now and busy < jobs:
            part = "tail" if now >= last_start else ("gaps" if full_once else "start-up")
            idle[part] += (jobs - busy) * (when - now)
        now = max(now, when)
        busy += change
        full_once = full_once or busy >= jobs
    idle["tail_wall_s"] = end - last_start
    return idle


def _run_id(task_key: str) -> str:
    """A timeline task's run id (its key is the run's path in the work directory)."""
    return task_key.rsplit("/", 1)[-1]


def report(timeline, wall: float, bare: dict[str, float], bare_cpu: dict[str, float],
           jobs: int) -> None:
    """Print the figures of one reproduction (``engine.Timeline``), its runs' steps charged at
    ``bare`` (``bare_cpu``) per step, by run id or else by path."""
    tasks = list(timeline.tasks.values())
    keys = [_run_id(key) if _run_id(key) in bare else t["path"]
            for key, t in timeline.tasks.items()]
    steps = sum(t["physics_steps"] for t in tasks)
    charged = list(zip(keys, tasks, strict=True))
    physics = sum(t["physics_steps"] * bare[k] for k, t in charged)  # worker-seconds
    physics_cpu = sum(t["physics_steps"] * bare_cpu[k] for k, t in charged)
    limit = physics / jobs
    phases = {name: end - start for name, (start, end) in timeline.phases.items()}
    r0, r1 = timeline.phases["runs"]
    parts = {k: sum(t[k] for t in tasks) for k in ("run_s", "setup_s", "save_s", "read_s")}
    other = sum(t["end"] - t["start"] for t in tasks) - sum(parts.values())
    idle = under_busy(tasks, r0, r1, jobs)
    transfer = [t["received"] - t["end"] for t in tasks]
    print(f"{len(tasks)} runs, {steps} physics steps")
    outside = wall - sum(phases.values())
    print(f"parent: outside the phases (planning, the pool's start and close) {outside:.1f} s, "
          f"runs {phases['runs']:.1f} s, evaluation "
          f"{phases['evaluation']:.1f} s, report {phases['report']:.1f} s, finish "
          f"{phases['finish']:.1f} s")
    print(f"workers in the runs phase ({jobs} x {phases['runs']:.1f} = "
          f"{jobs * phases['runs']:.1f} worker-s): runs {parts['run_s']:.1f} (their physics at "
          f"bare {physics:.1f}: {physics / parts['run_s']:.2f} of bare), set-up "
          f"{parts['setup_s']:.1f}, save {parts['save_s']:.1f}, read back "
          f"{parts['read_s']:.1f}, other {other:.1f}; idle: start-up {idle['start-up']:.1f}, "
          f"gaps {idle['gaps']:.1f}, tail {idle['tail']:.1f} (the last "
          f"{idle['tail_wall_s']:.1f} s after the last run started)")
    busy = sum(t["end"] - t["start"] for t in tasks)
    worker_cpu = sum(t["cpu_s"] for t in tasks)
    files_cpu = sum(t["save_read_cpu_s"] for t in tasks)
    parent_cpu = sum(timeline.phase_cpu_s.values())
    print(f"CPU time (the machine's other load left out): the workers' in their runs "
          f"{worker_cpu:.1f} s of {busy:.1f} s busy (the rest: waiting for a core; saving and "
          f"reading back {files_cpu:.1f}), against "
          f"their physics at bare CPU {physics_cpu:.1f} s ({physics_cpu / worker_cpu:.2f} of "
          f"bare); the parent's {parent_cpu:.1f} s (" + ", ".join(
              f"{name} {cpu:.1f}" for name, cpu in timeline.phase_cpu_s.items()) + "); CPU "
          f"ratio (workers' + parent's) / physics {(worker_cpu + parent_cpu) / physics_cpu:.2f}")
    print(f"result to parent: mean {1e3 * sum(transfer) / len(transfer):.0f} ms, max "
          f"{1e3 * max(transfer):.0f} ms")
    print(f"reproduction: wall {wall:.1f} s, physics limit {limit:.1f} s ({jobs} workers), "
          f"ratio {wall / limit:.2f} (target <= 1.3); runs phase alone "
          f"{phases['runs'] / limit:.2f}; target 60 s: {'met' if wall <= 60 else 'NOT met'}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seed", type=int, default=1, help="reproduction seed (default 1)")
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1,
                   help="worker processes (default: every core)")
    p.add_argument("--smoke", action="store_true", help="the smoke plan (8 runs): a quick look")
    p.add_argument("--replay", choices=("every", "representative"), default="every",
                   help="the limit from every run's own bare replay (default; after the "
                   "reproduction, about twice its CPU time), or from two representative runs "
                   "per path, before and after")
    args = p.parse_args()
    from experiments.engine import Timeline
    from experiments.reproduce import reproduce

    every = args.replay == "every"
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}", flush=True)
    with tempfile.TemporaryDirectory() as tmp:
        if not every:
            before, cpu_before = bare_step_s(args.seed, Path(tmp) / "before", smoke=args.smoke)
        timeline = Timeline()
        t0 = time.perf_counter()
        reproduce(Path(tmp) / "reproduction", seeds=[args.seed], smoke=args.smoke,
                  jobs=args.jobs, timeline=timeline)
        wall = time.perf_counter() - t0
        after, cpu_after = bare_step_s(args.seed, Path(tmp) / "after", smoke=args.smoke,
                                       every=every)
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    if every:
        steps = {_run_id(k): t["physics_steps"] for k, t in timeline.tasks.items()}
        mean = sum(after[k] * n for k, n in steps.items()) / sum(steps.values())
        print(f"bare mj_step per step, every run's own replay after the reproduction: "
              f"{1e6 * min(after.values()):.1f}-{1e6 * max(after.values()):.1f} us, "
              f"step-weighted mean {1e6 * mean:.1f} us")
        report(timeline, wall, after, cpu_after, args.jobs)
        return
    for when, bare in (("before", before), ("after", after)):
        print(f"bare mj_step per step {when} the reproduction: "
              + ", ".join(f"{path} {1e6 * s:.1f} us" for path, s in bare.items()))
    # the less disturbed of the two (a shared machine's load only slows it): the limit is the
    # lower, the ratio the larger for it
    report(timeline, wall, {path: min(before[path], after[path]) for path in before},
           {path: min(cpu_before[path], cpu_after[path]) for path in before}, args.jobs)


if __name__ == "__main__":
    main()
