"""The figures' workers warmed as the runs end (reproduce.run_all's ``warm_up``): each worker
with no run left gets one warm-up, after every run has been handed out, never before."""

from __future__ import annotations

import sys

import experiments.reproduce as reproduce_module
from experiments.figures import warm_up
from experiments.paper import plan
from experiments.reproduce import base_config, run_all


class InOrder:
    """A synchronous executor: each task runs when waited for, first submitted first done;
    it records what was submitted, in order."""

    capacity = 2

    def __init__(self) -> None:
        self.submitted: list[str] = []
        self._tasks: dict[int, tuple] = {}

    def submit(self, fn, payload) -> int:
        self.submitted.append(fn.__name__)
        self._tasks[len(self.submitted)] = (fn, payload)
        return len(self.submitted)

    def wait_any(self, handles):
        first = min(handles)
        fn, payload = self._tasks[first]
        return [(first, fn(payload))]


def fake_run(payload: dict) -> dict:
    return {"name": payload["name"]}


def warm(payload: dict) -> dict:
    return {}


def test_each_worker_is_warmed_once_when_no_run_is_left(monkeypatch, tmp_path) -> None:
    monkeypatch.setattr(reproduce_module, "simulate_task", fake_run)
    runs = plan(1, base_config({}), smoke=True)
    executor = InOrder()
    results = run_all(runs, tmp_path, executor, warm_up=warm)
    assert sorted(results) == sorted(r.id for r in runs)
    assert executor.submitted == ["fake_run"] * len(runs) + ["warm"] * executor.capacity


def test_without_warm_up_only_the_runs_are_sent(monkeypatch, tmp_path) -> None:
    monkeypatch.setattr(reproduce_module, "simulate_task", fake_run)
    runs = plan(1, base_config({}), smoke=True)
    executor = InOrder()
    run_all(runs, tmp_path, executor)
    assert executor.submitted == ["fake_run"] * len(runs)


def test_warm_up_leaves_pyplot_imported_and_says_nothing() -> None:
    assert warm_up({}) == {}
    assert "matplotlib.pyplot" in sys.modules
