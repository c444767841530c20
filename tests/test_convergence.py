"""The default physics step is converged: half of it gives the same statistics
(``benchmarks/convergence.py``, at a small size), and the benchmark's own arithmetic.

The tolerance is the benchmark's: every statistic's seed mean at the default step lies within the
seed-to-seed spread at half the step (its range over the seeds, highest less lowest). Measured on
the winding path at 600 mm/s, seeds 1-3 (the figures of ``models/pioneer_at/README.md``,
"Convergence in the physics step"): S is 0.0247 at 2.5 ms and 0.0249 at 5 ms (0.0245 at 0.5 ms,
whose seeds range over 0.0234-0.0251). A broken step fails it: with MuJoCo's default impedance
on the floor, whose tyres then chatter, S was 0.0349 at 2.5 ms and 0.0392 at 5 ms against
0.0320 at 0.5 ms and a range of 0.0018.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from conftest import ROOT
from rover_sim.config import RunConfig

sys.path.insert(0, str(ROOT / "benchmarks"))
import convergence  # noqa: E402  (a benchmark script, not a package)


def _table(values: dict[str, list[list[float]]], steps=(0.0005, 0.001, 0.0025)):
    v = {k: np.array(x, dtype=float) for k, x in values.items()}
    shape = next(iter(v.values())).shape
    return convergence.Table(convergence.Setting("winding", 200.0, "pid"), steps,
                             tuple(range(1, shape[1] + 1)), v, np.ones(shape),
                             np.ones(shape, dtype=bool))


def test_a_step_is_within_when_its_mean_moves_less_than_the_finest_seed_range():
    # seeds at the finest step 1, 2, 4: mean 7/3, range 3
    table = _table({"S": [[1, 2, 4], [3, 4, 5], [6, 6, 6]]})
    assert table.spread() == {"S": (1.0, 4.0)}
    # means 7/3, 4 (moved 5/3 <= 3), 6 (moved 11/3 > 3)
    assert table.within().tolist() == [True, True, False]
    assert convergence.converged_step([table]) == 0.001


def test_every_statistic_and_every_table_must_agree():
    good = {"S": [[1, 2, 4], [2, 3, 4], [2, 3, 4]]}
    bad_middle = {"S": [[1, 2, 4], [2, 3, 4], [2, 3, 4]], "Y": [[0, 1, 2], [5, 5, 5], [1, 1, 1]]}
    assert convergence.converged_step([_table(good)]) == 0.0025
    # the 1 ms step fails Y, so 2.5 ms does not count although it is within again
    assert convergence.converged_step([_table(good), _table(bad_middle)]) is None
    text = convergence.format_table(_table(bad_middle))
    assert "5*" in text and text.splitlines()[-1].split()[-3:] == ["yes", "NO", "yes"]


def test_a_diverged_run_is_never_within():
    assert _table({"S": [[1, 2], [np.nan, 2]]}, steps=(0.0005, 0.001)).within().tolist() == [
        True, False]


def test_seed_lists():
    assert convergence.seed_list("1-3") == (1, 2, 3)
    assert convergence.seed_list("1,4-5,9") == (1, 4, 5, 9)


@pytest.mark.parametrize("args, says", [
    (["--set", "no_such=1"], "convergence: unknown parameter 'no_such'"),
    (["--steps", "3,1"], "must divide"),
    (["--seeds", "1"], "at least 2 seeds"),
])
def test_bad_options_are_one_line_and_no_run(args, says):
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "convergence.py"), *args],
                          capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert done.returncode != 0
    assert says in done.stderr and "Traceback" not in done.stderr
    assert done.stdout == ""


def test_half_the_default_step_gives_the_same_statistics():
    default = RunConfig().timestep_s
    steps = (default / 2, default)
    table = convergence.measure(convergence.Setting("winding", 600.0, "pid"), steps, (1, 2, 3),
                                report=lambda line: None)
    assert table.ended.all()
    outside = [k for k in table.values if not table.statistic_within(k)[1]]
    assert outside == [], "\n" + convergence.format_table(table)


def test_the_benchmark_prints_its_tables_and_its_verdict(capsys):
    convergence.main(["--seeds", "1,2", "--steps", "1,5", "--speed", "1500", "--paths",
                      "straight"])
    out = capsys.readouterr().out.splitlines()
    assert out[-1].startswith("largest step within the seed-to-seed spread on every statistic: ")
    rows = {line[:28].strip() for line in out}
    assert set(convergence.statistic_names()) <= rows
    assert "runs that reached the End" in rows
