"""Benchmark: do the paper's statistics converge in the physics step?

Every (path, seed) is simulated at each physics step (``RunConfig.with_overrides`` of
``timestep_s``; everything else the run's defaults) and evaluated by the project's own evaluation
(``experiments.evaluation.run_statistics`` and ``evaluate``, ``experiments.mechanism``'s slip):

- S, the paper's effectiveness (Eq. 5-7), the mean of the two sides';
- the wheels' true over-count (rim minus ground travel over ground travel), %;
- the fraction of intervals in which one wheel of a side slips (> 10 %) while the other tracks
  (< 2 %), %;
- every rule's X (lateral) and Y (along) end-point error, mm, at the ``nominal`` calibration
  (the manufacturer's distance per count and the firmware's track width: no calibration runs, so
  that each figure is a function of its own run alone; a fitted calibration is a function of
  runs that converge, or not, alike).

Each statistic is printed as its mean over the seeds at every step, beside the seed-to-seed
spread at the finest step: the range from the lowest to the highest seed's value (as issue 19
quotes them, "S 0.030-0.033 on seeds 1-3"). A statistic lies within the spread at a step when its
seed mean there differs from the finest step's by no more than that range's width; a step is
within the spread when every statistic of every path is. The last line names the largest step
that is, with every finer step too. A benchmark prints figures; it never fails on them.

    python benchmarks/convergence.py [--seeds 1-3] [--steps 0.5,1,2.5,5] [--speed 200]
                                     [--paths straight,winding] [--controller pid]
                                     [--set KEY=VALUE ...]
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # run from a plain checkout

import numpy as np  # noqa: E402

from experiments.evaluation import FITTED_RULES, evaluate, run_statistics  # noqa: E402
from odometry import Rule  # noqa: E402
from rover_sim.config import RunConfig, parse_set_options  # noqa: E402
from rover_sim.physics import PhysicsError  # noqa: E402
from rover_sim.runner import RunStatus, simulate  # noqa: E402

#: The statistics of a run, in print order (the rules' end-point errors follow them).
STATISTICS = ("S", "over-count %", "one slips, other tracks %")


@dataclass(frozen=True)
class Setting:
    """What a table holds fixed: the path, the commanded speed (mm/s), the controller and any
    other overrides of the run's defaults (``RunConfig.with_overrides``' keys)."""

    path: str
    speed_mm_s: float
    controller: str
    overrides: tuple[tuple[str, Any], ...] = ()

    def config(self, seed: int, step_s: float) -> RunConfig:
        """The run of this setting with ``seed`` at physics step ``step_s``."""
        base = RunConfig(path=self.path, speed_mm_s=self.speed_mm_s, controller=self.controller,
                         seed=seed)
        return base.with_overrides({**dict(self.overrides), "timestep_s": step_s})


def statistic_names() -> list[str]:
    """Every statistic's name, in print order."""
    rules = [f"{rule} {axis} mm" for rule in Rule for axis in ("X", "Y")]
    return [*STATISTICS, *rules]


def nominal_calibration(info: dict) -> dict:
    """The ``nominal`` calibration level of ``experiments.evaluation``: the firmware's track
    width and the nominal distance per count (run.json's values)."""
    width = float(info["firmware_track_width_m"])
    return {"track_widths": {str(rule): width for rule in FITTED_RULES},
            "distance_scale": {str(rule): 1.0 for rule in FITTED_RULES}}


def run_figures(setting: Setting, seed: int, step_s: float
                ) -> tuple[dict[str, float], float, bool]:
    """One run's statistics (``statistic_names``) at physics step ``step_s``, its wall time, s,
    and whether it stopped at the End Point. A run whose physics diverged gives NaN for every
    statistic."""
    config = setting.config(seed, step_s)
    t0 = time.perf_counter()
    try:
        result = simulate(config)
    except PhysicsError:
        return dict.fromkeys(statistic_names(), float("nan")), time.perf_counter() - t0, False
    wall = time.perf_counter() - t0
    stats = run_statistics(result.log, result.truth, result.info)
    errors = evaluate(result.log, result.truth, result.info, nominal_calibration(result.info))
    out = {"S": 0.5 * (stats["s_left"] + stats["s_right"]),
           "over-count %": 100.0 * stats["over_count"],
           "one slips, other tracks %": 100.0 * stats["one_slips_other_tracks"]}
    for rule in Rule:
        out[f"{rule} X mm"] = errors[str(rule)]["x_mm"]
        out[f"{rule} Y mm"] = errors[str(rule)]["y_mm"]
    return out, wall, result.info["status"] == RunStatus.STOPPED


@dataclass
class Table:
    """One setting's figures, each (steps, seeds): ``values[name]``, the runs' wall time ``wall_s``
    and whether each run stopped at the End Point (``ended``)."""

    setting: Setting
    steps_s: tuple[float, ...]
    seeds: tuple[int, ...]
    values: dict[str, np.ndarray]
    wall_s: np.ndarray
    ended: np.ndarray

    def spread(self) -> dict[str, tuple[float, float]]:
        """Each statistic's seed-to-seed range (lowest, highest seed) at the finest step."""
        finest = int(np.argmin(self.steps_s))
        return {k: (float(np.min(v[finest])), float(np.max(v[finest])))
                for k, v in self.values.items()}

    def within(self) -> np.ndarray:
        """(steps,) whether every statistic lies within the spread at the step (below)."""
        return np.all([self.statistic_within(k) for k in self.values], axis=0)

    def statistic_within(self, name: str) -> np.ndarray:
        """(steps,) whether the statistic's seed mean at each step differs from the finest
        step's by no more than the seed-to-seed spread there (its range, highest less lowest
        seed). A NaN (a diverged run) lies nowhere."""
        low, high = self.spread()[name]
        mean = self.values[name].mean(axis=1)
        return np.abs(mean - mean[int(np.argmin(self.steps_s))]) <= high - low


def measure(setting: Setting, steps_s: tuple[float, ...], seeds: tuple[int, ...],
            report=print) -> Table:
    """Simulate and evaluate every (step, seed) of one setting; ``report`` gets a line a run."""
    names = statistic_names()
    values = {k: np.full((len(steps_s), len(seeds)), np.nan) for k in names}
    wall = np.zeros((len(steps_s), len(seeds)))
    ended = np.zeros((len(steps_s), len(seeds)), dtype=bool)
    for i, step in enumerate(steps_s):
        for j, seed in enumerate(seeds):
            figures, wall[i, j], ended[i, j] = run_figures(setting, seed, step)
            for k in names:
                values[k][i, j] = figures[k]
            report(f"  {setting.path} seed {seed} at {1e3 * step:g} ms: S {figures['S']:.4f}, "
                   f"{wall[i, j]:.1f} s")
    return Table(setting, steps_s, seeds, values, wall, ended)


def format_table(table: Table) -> str:
    """The table as text: every statistic's seed-to-seed range at the finest step, then its
    seed mean at every step, marked * where it is not within the spread."""
    s = table.setting
    finest = 1e3 * min(table.steps_s)
    extra = "".join(f", {k}={v}" for k, v in s.overrides)
    head = (f"{s.path} path, {s.speed_mm_s:g} mm/s, {s.controller}{extra}, seeds "
            f"{','.join(map(str, table.seeds))}: the mean over the seeds at each step, * where "
            f"it differs from the {finest:g} ms mean by more than the seed range at {finest:g} ms")
    cols = "".join(f"{f'{1e3 * st:g} ms':>11}" for st in table.steps_s)
    lines = [head, f"{'statistic':<28}{f'range at {finest:g} ms':>20}{cols}"]
    for k, (low, high) in table.spread().items():
        inside = table.statistic_within(k)
        cells = "".join(f"{m:>10.4g}{' ' if ok else '*'}"
                        for m, ok in zip(table.values[k].mean(axis=1), inside, strict=True))
        lines.append(f"{k:<28}{f'{low:.4g} to {high:.4g}':>20}{cells}")
    walls = "".join(f"{w:>10.1f} " for w in table.wall_s.mean(axis=1))
    lines.append(f"{'wall time per run, s':<28}{'':>20}{walls}")
    ended = "".join(f"{n:>10d} " for n in table.ended.sum(axis=1))
    lines.append(f"{'runs that reached the End':<28}{'':>20}{ended}")
    ok = "".join(f"{'yes' if w else 'NO':>10} " for w in table.within())
    lines.append(f"{'all within the range':<28}{'':>20}{ok}")
    return "\n".join(lines)


def converged_step(tables: list[Table]) -> float | None:
    """The largest step whose statistics, and every finer step's, lie within the finest step's
    seed-to-seed range in every table (None if not even the second finest does)."""
    steps = tables[0].steps_s
    order = np.argsort(steps)
    within = np.all([t.within() for t in tables], axis=0)
    best = None
    for i in order:
        if not within[i]:
            break
        best = steps[i]
    return best if best != min(steps) else None


def seed_list(text: str) -> tuple[int, ...]:
    """"1-3" or "1,2,5" as seeds."""
    seeds: list[int] = []
    for part in text.split(","):
        lo, sep, hi = part.partition("-")
        seeds += list(range(int(lo), int(hi) + 1)) if sep else [int(lo)]
    return tuple(seeds)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--seeds", default="1-3", help="seeds, e.g. 1-3 or 1,2,5 (at least 2)")
    p.add_argument("--steps", default="0.5,1,2.5,5", help="physics steps, ms")
    p.add_argument("--speed", type=float, default=200.0, help="commanded speed, mm/s")
    p.add_argument("--paths", default="straight,winding")
    p.add_argument("--controller", default="pid")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="any other run parameter, as rover-sim run --set takes it (repeatable)")
    args = p.parse_args(argv)
    try:
        args.seeds = seed_list(args.seeds)
        args.steps = tuple(sorted(float(s) / 1e3 for s in args.steps.split(",")))
    except ValueError:
        p.error("--seeds and --steps take numbers, e.g. --seeds 1-3 --steps 0.5,1")
    if len(args.seeds) < 2 or len(args.steps) < 2:
        p.error("the spread needs at least 2 seeds and the comparison at least 2 steps")
    args.paths = tuple(args.paths.split(","))
    return args


def main(argv: list[str] | None = None) -> None:
    args = parse_args(argv)
    try:  # every setting is checked before the first run
        overrides = tuple(parse_set_options(args.set).items())
        settings = [Setting(path, args.speed, args.controller, overrides) for path in args.paths]
        for setting in settings:
            for step in args.steps:
                setting.config(args.seeds[0], step)
    except ValueError as exc:
        sys.exit(f"convergence: {exc}")
    tables = [measure(s, args.steps, args.seeds, lambda line: print(line, flush=True))
              for s in settings]
    for table in tables:
        print()
        print(format_table(table))
    best = converged_step(tables)
    print()
    print("largest step within the seed-to-seed spread on every statistic: "
          + (f"{1e3 * best:g} ms" if best is not None else
             f"none above {1e3 * min(args.steps):g} ms"))


if __name__ == "__main__":
    main()
