"""Reproduce the paper: Table I, Table II and Figure 7 in simulation, beside the published numbers.

Runs (embedded defaults, Ojeda & Borenstein Section 3):
  Table I   straight path, two runs at each of 50, 100, 150, 200, 500, 1000, 1500 mm/s; winding
            path at 100, 200, 200, 200, 300, 500, 500 mm/s; per-wheel PID.
  Table II  the winding path at 100, 200, 400, 600 mm/s, twice each, under PID and under CCC
            (eight runs per controller); their effectiveness S (Eq. 5-7) is Figure 7.
  Calibration  one winding run per controller at 200 mm/s, to fit the effective track width
            against the gyro (a skid-steer turns as if its track were wider).
Each run's single log is post-processed with Baseline, Fewest Pulses, Expert Rules #1 and #2 and
gyro heading, as the paper post-processed each recorded data set with every rule.

Writes into --out DIR (all at once, when everything is done; an existing DIR is only replaced
with --force):
  results.json  every run's end-point errors in the paper's frame (X lateral, Y along the track,
                mm; error = computed - true end point), Table II's RMS error per rule and
                controller, Figure 7's S per speed and controller, the paper's claims checked.
  report.md     the tables beside the paper's numbers, the claims one by one, the figures.
  fig7_effectiveness.png, fig8_baseline_winding.png, fig9_table1_errors.png, fig10_expert_rule_2.png
  runs/NAME/    each run's log.csv, truth.csv, series.csv, model.xml, run.json.

Example:  rover-sim reproduce --out reproduction --seed 1 --jobs 2
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from experiments.evaluation import calibrate, evaluate, run_statistics
from experiments.paper import PlannedRun, plan
from rover_sim.config import CONTROLLER_NAMES, RunConfig
from rover_sim.run_files import replace_dir

#: Set by the paper's run lists (experiments.paper.plan); --set may not change them.
PLANNED_KEYS = {"path", "speed_mm_s", "controller", "seed", "robot_seed", "track_seed"}
RESULT_RULES = {"baseline": "baseline", "fewest": "fewest", "er1": "er1", "er2": "er2",
                "gyro-heading": "gyro_heading"}


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--out", type=Path, default=Path("reproduction"), metavar="DIR",
                   help="output directory (default ./reproduction)")
    p.add_argument("--seed", type=int, default=1, metavar="S",
                   help="reproduction seed: one robot, per-run sand and sensor noise (default 1)")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="worker processes (default: every core)")
    p.add_argument("--force", action="store_true", help="replace an existing DIR when done")
    p.add_argument("--smoke", action="store_true",
                   help="a reduced, fast version (a few runs) for CI; not the paper's experiment")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="override a run parameter for every run (as in `rover-sim run --set`)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")


def simulate_task(payload: dict) -> dict:
    """Worker: simulate one run, write its directory, return what the evaluation needs."""
    from rover_sim.run_files import write_run
    from rover_sim.runner import simulate

    config = RunConfig.from_dict(payload["config"])
    t0 = time.perf_counter()
    try:
        result = simulate(config)
    except Exception as exc:  # reported by name in the parent, never a worker crash
        return {"name": payload["name"], "error": f"{type(exc).__name__}: {exc}"}
    if result.info["mujoco_warnings"]:
        return {"name": payload["name"],
                "error": "MuJoCo warnings: " + ", ".join(result.info["mujoco_warnings"])}
    write_run(result, Path(payload["out"]) / payload["name"])
    return {"name": payload["name"], "log": result.log, "truth": result.truth,
            "info": result.info, "wall_s": time.perf_counter() - t0}


def run_all(runs: list[PlannedRun], out: Path, jobs: int | None, quiet: bool) -> dict[str, dict]:
    """Simulate every planned run on ``jobs`` processes, longest first; a line per run."""
    from experiments.executors import LocalExecutor

    executor = LocalExecutor(jobs, max_tasks_per_child=1000)
    order = sorted(runs, key=lambda r: -r.cost)
    pending = list(order)
    in_flight = {}
    results: dict[str, dict] = {}
    t0 = time.perf_counter()
    total_cost = sum(r.cost for r in runs)
    done_cost = 0.0
    try:
        while pending or in_flight:
            while pending and len(in_flight) < executor.capacity:
                run = pending.pop(0)
                payload = {"name": run.name, "config": run.config.to_dict(), "out": str(out)}
                in_flight[executor.submit(simulate_task, payload)] = run
            for handle, res in executor.wait_any(list(in_flight)):
                run = in_flight.pop(handle)
                results[run.name] = res
                done_cost += run.cost
                if not quiet:
                    elapsed = time.perf_counter() - t0
                    eta = elapsed * (total_cost / done_cost - 1.0)
                    if "error" in res:
                        state = "FAILED " + res["error"]
                    else:
                        miss = 1000 * res["info"]["end_point_distance_m"]
                        state = f"{res['wall_s']:5.1f} s, end {miss:.0f} mm from the End Point"
                    print(f"[{len(results):2d}/{len(runs)}] {run.name:<24} {state}   "
                          f"(elapsed {elapsed:4.0f} s, ETA {eta:4.0f} s)", file=sys.stderr,
                          flush=True)
    finally:
        executor.close()
    return results


def evaluate_all(runs: list[PlannedRun], results: dict[str, dict]) -> dict:
    """Calibrate per controller, evaluate every run with every rule, assemble results.json."""
    failed = [name for name, r in results.items() if "error" in r]
    if failed:
        raise ValueError(f"runs failed: {', '.join(failed)} ({results[failed[0]]['error']})")
    widths = {}
    for controller in CONTROLLER_NAMES:
        cal = results[f"calibration_{controller}"]
        widths[controller] = calibrate(cal["log"], cal["info"]["metres_per_count"])
    rows = {"table1": [], "table2": []}
    for run in runs:
        if run.experiment == "calibration":
            continue
        res = results[run.name]
        c = run.config
        errors = evaluate(res["log"], res["truth"], res["info"], widths[c.controller])
        row = {"name": run.name, "path": c.path, "speed_mm_s": c.speed_mm_s, "seed": c.seed,
               "controller": c.controller, "status": res["info"]["status"],
               "end_point_distance_mm": 1000 * res["info"]["end_point_distance_m"]}
        for rule, key in RESULT_RULES.items():
            row[key] = {"x_mm": errors[rule]["x_mm"], "y_mm": errors[rule]["y_mm"]}
        row.update(run_statistics(res["log"], res["truth"]))
        rows[run.experiment].append(row)
    table2 = {}
    for controller in CONTROLLER_NAMES:
        sel = [r for r in rows["table2"] if r["controller"] == controller]
        table2[controller] = {f"{key}_mm": rms(sel, key) for key in RESULT_RULES.values()}
        table2[controller]["runs"] = len(sel)
    fig7 = []
    for v in sorted({r["speed_mm_s"] for r in rows["table2"]}):
        for controller in CONTROLLER_NAMES:
            sel = [r for r in rows["table2"]
                   if r["controller"] == controller and r["speed_mm_s"] == v]
            fig7.append({"speed_mm_s": v, "controller": controller,
                         "s_left": float(np.mean([r["s_left"] for r in sel])),
                         "s_right": float(np.mean([r["s_right"] for r in sel])),
                         "runs": len(sel)})
    geometric = results[f"calibration_{CONTROLLER_NAMES[0]}"]["info"]["track_width_m"]
    return {"geometric_track_width_m": geometric, "calibration_track_width_m": widths,
            "table1": rows["table1"], "table2": table2, "table2_runs": rows["table2"],
            "fig7": fig7}


def rms(rows: list[dict], rule_key: str) -> float:
    """Table II's "Mean Square Error" E: sqrt(mean(ex^2 + ey^2)) over runs, mm."""
    if not rows:
        return float("nan")
    sq = [r[rule_key]["x_mm"] ** 2 + r[rule_key]["y_mm"] ** 2 for r in rows]
    return float(np.sqrt(np.mean(sq)))


def main(args: argparse.Namespace) -> int:
    from experiments.report import check_claims, write_report
    from rover_sim.run_command import parse_value
    from rover_sim.run_files import check_out_dir

    out: Path = args.out
    if args.jobs is not None and args.jobs < 1:
        raise ValueError(f"--jobs must be a positive integer, got {args.jobs}")
    if args.seed < 0:
        raise ValueError(f"--seed must be a non-negative integer, got {args.seed}")
    check_out_dir(out, force=args.force, marker="results.json")
    parent = out.resolve().parent
    overrides = {}
    for item in args.set:
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"--set {item!r}: expected KEY=VALUE")
        if key in PLANNED_KEYS:
            raise ValueError(f"--set {key}: the experiments set it themselves (use --seed for "
                             "another robot, sand and noise)")
        overrides[key] = parse_value(value)
    base = RunConfig().with_overrides(overrides)
    runs = plan(args.seed, base, smoke=args.smoke)

    t0 = time.perf_counter()
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=parent))
    try:
        if not args.quiet:
            print(f"reproducing Ojeda & Borenstein: {len(runs)} runs, seed {args.seed}"
                  + (" (smoke)" if args.smoke else ""), file=sys.stderr)
        (tmp / "runs").mkdir()
        results = run_all(runs, tmp / "runs", args.jobs, args.quiet)
        data = evaluate_all(runs, results)
        wall = time.perf_counter() - t0
        data = {"seed": args.seed, "wall_time_s": wall, "smoke": args.smoke,
                "jobs": args.jobs or os.cpu_count(), "overrides": overrides, **data}
        data["claims"] = check_claims(data)
        (tmp / "results.json").write_text(json.dumps(data, indent=2) + "\n")
        write_report(data, tmp)
        replace_dir(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    if not args.quiet:
        held = sum(c["holds"] for c in data["claims"])
        print(f"done in {wall:.1f} s: {held}/{len(data['claims'])} of the paper's claims hold; "
              f"see {out / 'report.md'}", file=sys.stderr)
    print(json.dumps({"out": str(out), "wall_time_s": round(wall, 1),
                      "table2": data["table2"],
                      "claims": {c["id"]: c["holds"] for c in data["claims"]}}))
    return 0
