"""The experiment engine (``experiments.engine``) that reproduce, sweep and the calibration study
share: costliest first, never more in flight than the executor holds, every result handed on
the moment it ends, an interruption that ends the workers and counts what finished, and a lock
that keeps a second writer out."""

from __future__ import annotations

from pathlib import Path

import pytest

from experiments.engine import BusyError, Interrupted, Task, Tasks, execute, locked


class FakeExecutor:
    """An executor that runs a task when it is waited for, recording what was in flight."""

    def __init__(self, capacity: int, interrupt_after: int | None = None) -> None:
        self.capacity, self.interrupt_after = capacity, interrupt_after
        self.in_flight: dict[int, tuple] = {}
        self.most_in_flight, self.submitted, self.terminated, self.waits = 0, [], False, 0

    def submit(self, fn, payload):
        handle = len(self.submitted)
        self.submitted.append(payload["key"])
        self.in_flight[handle] = (fn, payload)
        self.most_in_flight = max(self.most_in_flight, len(self.in_flight))
        return handle

    def wait_any(self, handles):
        self.waits += 1
        if self.interrupt_after is not None and self.waits > self.interrupt_after:
            raise KeyboardInterrupt
        first = min(handles)  # the first submitted ends first
        fn, payload = self.in_flight.pop(first)
        return [(first, fn(payload))]

    def terminate(self):
        self.terminated = True


def double(payload: dict) -> dict:
    return {"key": payload["key"], "value": 2 * payload["x"]}


def tasks(costs: list[float]) -> list[Task]:
    return [Task(f"t{i}", double, {"key": f"t{i}", "x": i}, cost) for i, cost in enumerate(costs)]


def test_independent_tasks_run_costliest_first_ties_in_order_at_most_capacity_at_once():
    seen = []
    queue = Tasks(tasks([1.0, 5.0, 3.0, 5.0, 2.0]), on_result=lambda t, r: seen.append(t.key))
    executor = FakeExecutor(capacity=2)
    assert execute(queue, executor) == 5
    assert executor.submitted == ["t1", "t3", "t2", "t4", "t0"]
    assert executor.most_in_flight == 2
    assert seen == ["t1", "t3", "t2", "t4", "t0"]
    assert queue.results == {f"t{i}": {"key": f"t{i}", "value": 2 * i} for i in range(5)}


def test_tasks_ahead_wait_in_the_executor_beyond_its_capacity_in_the_same_order():
    queue = Tasks(tasks([1.0, 5.0, 3.0, 5.0, 2.0]))
    executor = FakeExecutor(capacity=2)
    assert execute(queue, executor, ahead=1) == 5
    assert executor.submitted == ["t1", "t3", "t2", "t4", "t0"]
    assert executor.most_in_flight == 3


def test_a_result_may_release_more_tasks():
    class Chain:
        """t0 releases t1, which releases t2: one at a time, whatever the capacity."""

        def __init__(self) -> None:
            self.ready, self.order = tasks([1.0])[:1], []

        def next_task(self):
            return self.ready.pop() if self.ready else None

        def done(self, task, result):
            self.order.append(task.key)
            i = int(task.key[1:]) + 1
            if i < 3:
                self.ready.append(Task(f"t{i}", double, {"key": f"t{i}", "x": i}))

    chain, executor = Chain(), FakeExecutor(capacity=4)
    assert execute(chain, executor) == 3
    assert chain.order == ["t0", "t1", "t2"] and executor.most_in_flight == 1


def test_an_interruption_ends_the_workers_and_counts_what_finished():
    executor = FakeExecutor(capacity=1, interrupt_after=2)
    queue = Tasks(tasks([3.0, 2.0, 1.0]))
    with pytest.raises(Interrupted) as stopped:
        execute(queue, executor)
    assert stopped.value.finished == 2 and executor.terminated
    assert list(queue.results) == ["t0", "t1"]
    assert str(Interrupted(2, 3, "out/runs")) == ("stopped: 2 of 3 saved in out/runs; the same "
                                                  "call resumes")


def test_a_locked_directory_refuses_a_second_writer_and_is_free_again_after(tmp_path):
    with locked(tmp_path, "sweep"):
        with pytest.raises(BusyError) as busy:
            with locked(tmp_path, "sweep"):
                pass
        assert busy.value.path == tmp_path
        assert str(busy.value) == (f"{tmp_path}: another sweep is writing there now; wait for "
                                   "it to end, or give another directory")
    with locked(tmp_path, "sweep"):  # released when the first block ended
        pass
    assert list(tmp_path.iterdir()) == []  # no lock file left behind


def test_a_planned_run_is_one_type_for_both_planners():
    """The paper's run lists and a sweep's grid give the engine's one ``PlannedRun``: its config
    dict is the RunConfig's, its id the store's name, its role and needs what the scheduler
    reads."""
    from experiments.engine import CONFIG_FIELDS, PlannedRun, Role
    from experiments.paper import plan
    from experiments.sweep import make_plan, parse_spec
    from rover_sim.config import RunConfig

    paper = plan(2, smoke=True)
    grid = make_plan(parse_spec("[grid]\nseed = [1, 2]\n"))
    calibrations = [r for pair in grid.calibrations.values() for r in pair.values()]
    for run in [*paper, *grid.runs, *calibrations]:
        assert type(run) is PlannedRun
        assert list(run.config) == list(CONFIG_FIELDS)
        assert run.run_config.to_dict() == run.config
    assert {r.role for r in paper} == {Role.EXPERIMENT, Role.CALIBRATION}
    assert {r.role for r in calibrations} == {Role.CALIBRATION}
    (cal_id,) = grid.calibrations
    assert [r.needs for r in grid.runs] == [(cal_id,), (cal_id,)]
    config = RunConfig().with_overrides({"speed_mm_s": 500, "path": "straight"})
    run = PlannedRun.of("x", config)
    assert run.run_config == config and run.role is Role.EXPERIMENT and run.needs == ()
    assert run.cost == pytest.approx(10.0 / 0.5)  # the straight path's 10 m at 0.5 m/s


def test_a_planned_runs_cost_takes_the_papers_paths_at_the_lengths_they_are_built_to():
    from experiments.engine import path_length_m
    from rover_sim.paths import make_path

    for name in ("straight", "winding"):  # to the polylines' own lengths within 0.1 mm
        assert path_length_m(name) == pytest.approx(make_path(name).length_m, abs=1e-4)
    assert path_length_m("winding") == 11.2  # the paper's "~11.2 m"


def test_the_record_store_finds_saves_and_lists_what_is_finished(tmp_path):
    from experiments.store import CALIBRATIONS, RUNS, RecordFiles

    store = RecordFiles(tmp_path, "sweep")
    for kind in (RUNS, CALIBRATIONS):
        store.where(kind).mkdir()
    store.save("a", {"run_id": "a", "status": "stopped", "config": {"k": 1}})
    store.save("b", {"run_id": "b", "status": "failed"})
    store.save("c", {"calibration_id": "c", "status": "stopped"}, kind=CALIBRATIONS)
    (store.where(RUNS) / "d.json").write_text("{cut sho")  # unreadable: to redo
    (store.where(RUNS) / ".e.json.x.tmp").write_text("{")  # a save cut short
    assert store.saved("a") == {"run_id": "a", "status": "stopped", "config": {"k": 1}}
    assert store.saved("a", config={"k": 2}) is None
    assert store.saved("c") is None and store.saved("c", kind=CALIBRATIONS)["status"] == "stopped"
    assert sorted(store.finished(["a", "b", "d", "z"])) == ["a", "b"]
    assert sorted(store.finished(["a", "b", "d"], retry_failed=True)) == ["a"]
    assert list(store.finished(["c"], kind=CALIBRATIONS)) == ["c"]
    store.clear_temporaries((RUNS, CALIBRATIONS))
    assert sorted(p.name for p in store.where(RUNS).iterdir()) == ["a.json", "b.json", "d.json"]
    with store.lock(), pytest.raises(BusyError, match="another sweep"):
        with RecordFiles(tmp_path, "sweep").lock():
            pass


class _MarksItsTeardown:
    """Writes its file when the interpreter tears its module down at the process's exit."""

    def __init__(self, path: str) -> None:
        self.path = path

    def __del__(self) -> None:
        Path(self.path).write_text("torn down")


_KEPT: list[_MarksItsTeardown] = []


def write_and_keep(payload: dict) -> dict:
    Path(payload["file"]).write_text("written")
    _KEPT.append(_MarksItsTeardown(payload["teardown"]))
    return {"kept": len(_KEPT)}


def test_a_local_worker_ends_at_once_when_done_its_files_in_place(tmp_path):
    """A worker that is done ends without the interpreter's tear-down of its modules (which took
    the parent's close 0.8-1.0 s once MuJoCo and SciPy were in): what its task wrote is there, and
    nothing that only a tear-down would run has run."""
    from experiments.executors import LocalExecutor

    executor = LocalExecutor(1)
    try:
        payload = {"file": str(tmp_path / "file"), "teardown": str(tmp_path / "teardown")}
        ((_, result),) = executor.wait_any([executor.submit(write_and_keep, payload)])
    finally:
        executor.close()
    assert result == {"kept": 1}
    assert (tmp_path / "file").read_text() == "written"
    assert not (tmp_path / "teardown").exists()
