"""The reproduction's evaluation begun while its runs are simulated (``EarlyEvaluation``): the
same results.json content as the evaluation made after every run, whatever order the runs
arrive in; what fails is left to ``evaluate_all``, which fails as before."""

from __future__ import annotations

import json
import random
from dataclasses import replace

import pytest

from experiments.engine import Role
from experiments.paper import plan
from experiments.reproduce import EarlyEvaluation, evaluate_all
from experiments.store import RunDirectories


@pytest.fixture(scope="module")
def smoke_runs(smoke_reproduction):
    """The smoke reproduction's planned runs (seed 3) and their results as its store reads them."""
    out, _ = smoke_reproduction
    runs = plan(3, smoke=True)
    stored = RunDirectories(out / "runs", "reproduction").finished(runs)
    assert set(stored) == {r.id for r in runs}
    return runs, stored


def early_of(runs, results: dict, order: list[str]) -> EarlyEvaluation:
    early = EarlyEvaluation({r.id: ("", r) for r in runs})
    for name in order:
        early.add(name, results[name])
    early.close()
    return early


@pytest.mark.parametrize("arrival", ["planned", "calibrations last", "shuffled"])
def test_the_early_evaluation_is_the_late_one(smoke_runs, arrival):
    runs, results = smoke_runs
    order = [r.id for r in runs]
    if arrival == "calibrations last":
        order.sort(key=lambda name: name.startswith("calibration"))
    elif arrival == "shuffled":
        random.Random(4).shuffle(order)
    early = early_of(runs, results, order)
    done = early.done[""]
    experiments = {r.id for r in runs if r.role is Role.EXPERIMENT}
    assert set(done["rows"]) == experiments and set(done["calibration"]) == {"pid", "ccc"}
    late = evaluate_all(runs, results)
    assert json.dumps(evaluate_all(runs, results, done)) == json.dumps(late)


def test_a_failed_run_is_left_to_evaluate_all_to_fail_on(smoke_runs):
    runs, stored = smoke_runs
    failed = next(r.id for r in runs if r.role is Role.EXPERIMENT)
    results = {**stored, failed: {"name": failed, "error": "RuntimeError: boom"}}
    early = early_of(runs, results, [r.id for r in runs])
    assert failed not in early.done[""]["rows"] and early.done[""]["rows"]
    with pytest.raises(ValueError) as late:
        evaluate_all(runs, results)
    with pytest.raises(ValueError) as with_early:
        evaluate_all(runs, results, early.done[""])
    assert str(with_early.value) == str(late.value) == (
        f"runs failed: {failed} (RuntimeError: boom)")


def test_cases_are_evaluated_apart(smoke_runs):
    runs, results = smoke_runs
    planned = {f"{key}runs/{r.id}": (key, r) for key in ("seed_3/", "seed_4/") for r in runs}
    early = EarlyEvaluation(planned)
    for name in planned:
        if name.startswith("seed_3/"):
            early.add(name, results[planned[name][1].id])
    early.add("seed_4/runs/not_planned", {"name": "not_planned"})
    early.close()
    assert len(early.done["seed_3/"]["rows"]) == sum(r.role is Role.EXPERIMENT for r in runs)
    assert early.done["seed_4/"] == {"calibration": {}, "rows": {}}


def test_a_resumed_reproductions_runs_are_evaluated_as_they_are_planned(smoke_runs):
    """The store's names hold the case prefix ("runs/..."), the rows the plan's ids."""
    runs, results = smoke_runs
    named = [replace(r, id=f"runs/{r.id}") for r in runs]
    early = EarlyEvaluation({n.id: ("", r) for n, r in zip(named, runs, strict=True)})
    for n, r in zip(named, runs, strict=True):
        early.add(n.id, results[r.id])
    early.close()
    assert set(early.done[""]["rows"]) == {r.id for r in runs if r.role is Role.EXPERIMENT}
