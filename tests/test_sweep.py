"""`rover-sim sweep`: grid shape, resume after kill -9, bad specs, failed runs, local = Ray.

Runs are kept fast: the straight path at high speed, and a [calibration] table that calibrates at
1500 mm/s instead of the default 200 mm/s (the winding calibration then ends "lost" after ~0.3 s,
which still gives finite track widths: enough to exercise the plumbing, not for science).
"""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from cli.main import main as cli
from experiments import sweep
from experiments.executors import LocalExecutor, RayExecutor
from odometry import Rule

RULE_NAMES = [str(rule) for rule in Rule]
#: Only against a hang: the test waits for events, never for a time.
HANG_S = 600

FAST = """
[fixed]
path = "straight"
speed_mm_s = 1500

[calibration]
speed_mm_s = 1500
"""

MINIMAL = """
[grid]
path = ["straight", "winding"]
speed_mm_s = [100, 500]
controller = ["pid", "ccc"]
friction_angle_deg = [28, 33]
seed = [1, 2]
"""


def write_spec(tmp_path: Path, text: str, name: str = "spec.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def test_minimal_spec_plans_the_cartesian_product():
    spec = sweep.parse_spec(MINIMAL)
    plan = sweep.make_plan(spec)
    assert len(plan.runs) == 2 * 2 * 2 * 2 * 2
    assert len({r.id for r in plan.runs}) == 32
    assert len(plan.calibrations) == 4  # controller x friction angle: the physical settings
    assert plan.runs[0].params == {"path": "straight", "speed_mm_s": 100.0, "controller": "pid",
                                   "friction_angle_deg": 28.0, "seed": 1}
    assert plan.runs[0].config["soil"]["friction_angle_deg"] == 28.0
    # TOML's dotted keys name nested parameters: a column "soil.friction_angle_deg"
    dotted = sweep.parse_spec("[grid]\nsoil.friction_angle_deg = [30]\n")
    assert dotted.grid == {"soil.friction_angle_deg": [30.0]}
    # the driver is swept like any other section
    driver = sweep.make_plan(sweep.parse_spec("[grid]\ndriver.lookahead_max_m = [0.4, 0.5]\n"))
    assert [r.config["driver"]["lookahead_max_m"] for r in driver.runs] == [0.4, 0.5]
    # ints and floats for a float parameter are the same run
    same = sweep.parse_spec(MINIMAL.replace("[100, 500]", "[100.0, 500.0]"))
    assert [r.id for r in sweep.make_plan(same).runs] == [r.id for r in plan.runs]


def test_tiny_grid_gives_one_row_per_run_and_rule(tmp_path):
    spec_text = "[grid]\nseed = [1, 2]\nspeed_mm_s = [1200, 1500]\n" + FAST.replace(
        "speed_mm_s = 1500\n\n[calibration]", "\n[calibration]")
    spec, text = sweep.load_spec(write_spec(tmp_path, spec_text))
    out = tmp_path / "out"
    executor = LocalExecutor(2)
    try:
        report = sweep.run_sweep(spec, text, out, executor)
    finally:
        executor.close()
    assert report.executed_runs == 4 and report.executed_calibrations == 1
    rows = read_csv(out / "results.csv")
    assert len(rows) == 4 * len(RULE_NAMES)
    for column in ("seed", "speed_mm_s", "path", "rule", "x_mm", "y_mm", "error_mm",
                   "theta_error_deg", "track_width_m", "s_left", "s_right", "slip_mean",
                   "slip_p95", "travelled_m", "status", "reason", "wall_time_s", "run_id"):
        assert column in rows[0], column
    assert {r["rule"] for r in rows} == set(RULE_NAMES)
    assert all(r["status"] in ("stopped", "lost", "timeout") for r in rows)
    assert all(float(r["travelled_m"]) > 5.0 for r in rows)
    _check_rows_against_the_evaluation(out, spec, rows)
    import pyarrow.parquet as pq

    table = pq.read_table(out / "results.parquet")
    assert table.num_rows == len(rows)
    assert table.column("error_mm").to_pylist() == pytest.approx(
        [float(r["error_mm"]) for r in rows])
    summary = json.loads((out / "summary.json").read_text())
    assert {e["rule"] for e in summary["by"]["speed_mm_s"]} <= set(RULE_NAMES)
    assert "| speed_mm_s |" in (out / "summary.md").read_text()
    for png in ("error_vs_speed.png", "effectiveness_vs_speed.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert not (out / "error_vs_seed.png").exists()  # seeds are what the bars span
    assert (out / "spec.toml").read_text() == spec_text


def _check_rows_against_the_evaluation(out: Path, spec: sweep.SweepSpec,
                                       rows: list[dict]) -> None:
    """One finished run's rows are what experiments.evaluation computes for that run, re-simulated
    here with the calibration's track widths; its Baseline error is also recomputed by hand."""
    import numpy as np

    import odometry
    from experiments.evaluation import evaluate, run_statistics
    from rover_sim.config import RunConfig
    from rover_sim.runner import simulate

    run = sweep.make_plan(spec).runs[-1]
    rec = json.loads((out / "runs" / f"{run.id}.json").read_text())
    cal = json.loads((out / "calibrations" / f"{run.needs[0]}.json").read_text())
    assert rec["track_widths"] == cal["track_widths"]
    assert rec["distance_scale"] == cal["distance_scale"]
    assert cal["level"] == "track+distance"
    calibration = {"track_widths": cal["track_widths"], "distance_scale": cal["distance_scale"]}
    mine = {r["rule"]: r for r in rows if r["run_id"] == run.id}
    assert list(mine) == list(RULE_NAMES)
    assert {r["seed"] for r in mine.values()} == {str(run.params["seed"])}
    assert {r["speed_mm_s"] for r in mine.values()} == {str(run.params["speed_mm_s"])}

    result = simulate(RunConfig.from_dict(run.config))
    expected = evaluate(result.log, result.truth, result.info, calibration)
    stats = run_statistics(result.log, result.truth, result.info)
    for rule, row in mine.items():
        for column in ("x_mm", "y_mm", "error_mm", "theta_error_deg", "track_width_m",
                       "metres_per_count"):
            assert float(row[column]) == pytest.approx(expected[rule][column], rel=1e-9,
                                                       abs=1e-9), (rule, column)
        # Baseline has its own calibrated width; the others use Expert Rule #1's.
        width = cal["track_widths"]["baseline" if rule == "baseline" else "er1"]
        assert float(row["track_width_m"]) == width, rule
        for column in ("s_left", "s_right", "travelled_m"):
            assert float(row[column]) == pytest.approx(stats[column], rel=1e-9), column
        assert row["status"] == result.info["status"]
    # Baseline by hand: the odometry package, then the paper's frame (X = -y, Y = x, mm).
    log = result.log
    elog = odometry.from_arrays(log["t"], log["gyro_z"], np.stack([log["lf"], log["lb"]], 1),
                                np.stack([log["rf"], log["rb"]], 1))
    mpc = result.info["metres_per_count"] * cal["distance_scale"]["baseline"]
    x, y, _ = odometry.final_pose(odometry.baseline(elog, mpc, cal["track_widths"]["baseline"]))
    assert float(mine["baseline"]["x_mm"]) == pytest.approx(
        -1000 * (y - result.truth["y"][-1]), abs=1e-6)
    assert float(mine["baseline"]["y_mm"]) == pytest.approx(
        1000 * (x - result.truth["x"][-1]), abs=1e-6)
    # The rules give different end points (Fewest Pulses equals Expert Rule #1 with two
    # encoders a side and c = 0.5).
    ends = {(mine[r]["x_mm"], mine[r]["y_mm"]) for r in ("baseline", "er1", "er2",
                                                         "gyro-heading")}
    assert len(ends) == 4


def _sweep_cmd(spec: Path, out: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "cli", "sweep", str(spec), "--out", str(out), *extra]


def _files(out: Path) -> dict[str, tuple[int, int]]:
    return {p.name: (p.stat().st_ino, p.stat().st_mtime_ns) for p in (out / "runs").glob("*.json")}


def _sweep_until_its_first_record(tmp_path):
    """A three-run sweep started in its own session, returned once its first run is recorded:
    (the process, its spec, its --out, its environment)."""
    spec_path = write_spec(tmp_path, "[grid]\nseed = [1, 2, 3]\n" + FAST)
    out = tmp_path / "out"
    env = {**os.environ, "MUJOCO_GL": "disable"}
    proc = subprocess.Popen(_sweep_cmd(spec_path, out, "--jobs", "1"), env=env,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    hang = time.monotonic() + HANG_S
    while not list((out / "runs").glob("*.json")):
        assert proc.poll() is None, proc.stderr.read()
        assert time.monotonic() < hang
        time.sleep(0.05)
    return proc, spec_path, out, env


def test_resume_after_sigkill_loses_and_repeats_nothing(tmp_path):
    proc, spec_path, out, env = _sweep_until_its_first_record(tmp_path)
    hang = time.monotonic() + HANG_S
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    proc.stderr.close()
    # the orphaned worker notices its parent is gone and exits (no process left in the group)
    while True:
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        assert time.monotonic() < hang, "worker processes outlived the killed sweep"
        time.sleep(0.1)
    before = _files(out)
    assert 1 <= len(before) < 3
    assert not (out / "results.csv").exists()

    second = subprocess.run(_sweep_cmd(spec_path, out, "--jobs", "2"), env=env,
                            capture_output=True, text=True, timeout=120)
    assert second.returncode == 0, second.stderr
    assert second.stderr.startswith(f"sweep: {spec_path}: 3 runs in 1 physical setting (+2 "
                                    "calibration runs), about ")  # before anything else
    assert f"3 runs ({len(before)} already done), 1 calibration(s) (0 to run)" in second.stderr
    after = _files(out)
    assert len(after) == 3
    for name, stamp in before.items():  # finished runs were neither rerun nor rewritten
        assert after[name] == stamp
        assert name.removesuffix(".json") not in second.stderr
    plan = sweep.make_plan(sweep.load_spec(spec_path)[0])
    rows = read_csv(out / "results.csv")
    counts = {r.id: sum(row["run_id"] == r.id for row in rows) for r in plan.runs}
    assert counts == {r.id: len(RULE_NAMES) for r in plan.runs}

    third = subprocess.run(_sweep_cmd(spec_path, out), env=env, capture_output=True, text=True,
                           timeout=60)
    assert third.returncode == 0, third.stderr
    assert "3 runs (3 already done)" in third.stderr
    assert _files(out) == after


@pytest.mark.parametrize("text, message", [
    ("[grid]\nbekker_nn = [0.5]\n", "unknown parameter 'bekker_nn' (did you mean 'bekker_n'?)"),
    ("[grid]\nseed = []\n", "[grid] seed is an empty list"),
    ("[grid]\nspeed_mm_s = [100, 5000]\n", "speed_mm_s must be a finite number in [50, 1500]"),
    ("[grid]\nbekker_n = [1.0, -1.0]\n", "bekker_n must be a finite number in (0, 2]"),
    ("[grid]\nfriction_angle_deg = [70]\n",
     "friction_angle_deg must be a finite number in [0, 60)"),
    ("[grid]\ntimestep_s = [0.003]\n", "must divide the physics rate"),
    ("[grid]\nseed = 3\n", "[grid] seed must be a list of values"),
    ("grid = [1, 2]\n", "grid must be a table"),
    ("[grdi]\nseed = [1]\n", "unknown top-level key 'grdi'"),
    ("seed = [1]\n", "run parameters go under [grid] or [fixed]"),
    ("[grid]\nbekker_n = [1.0]\n[fixed]\nsoil.bekker_n = 0.9\n", "sets the same parameter"),
    ("[grid]\nseed = [1, 1]\n", "lists a value twice"),
    ("[fixed]\nseed = [1, 2]\n", "must be a single value"),
    ("[grid]\nseed = [1]\n[calibration]\nbekker_n = 0.9\n", "[calibration] 'bekker_n' cannot"),
    ('[grid]\nseed = [1]\n[calibration]\npath = "straight"\n',
     "[calibration] path cannot be set: the track width is fitted on the winding path"),
    ("[grid]\nseed = [1\n", "not valid TOML"),
    ("", "needs a [grid]"),
    ("[grid]\nextra_friction_nm = [{lb = 1979-05-27}]\n", "extra_friction_nm.lb must be a number"),
    # a seed beyond 64 bits ran every run, then failed writing results.parquet (OverflowError)
    ("[grid]\nseed = [1, 99999999999999999999]\n", "[grid] seed: 99999999999999999999 is beyond "
     "the 64-bit integers of TOML and of the results table (|value| < 2**63)"),
    ("[grid]\nseed = [1]\n[calibration]\nseed = -9223372036854775809\n",
     "[calibration] seed: -9223372036854775809 is beyond the 64-bit integers"),
    # a quoted dotted key beside its table was overwritten by the table's, silently
    ('[grid]\n"soil.bekker_n" = [1.0]\nsoil.bekker_n = [1.2]\n', "[grid] soil.bekker_n is given "
     "twice"),
])
def test_bad_spec_is_refused_with_one_line(tmp_path, capsys, text, message):
    out = tmp_path / "out"
    rc = cli(["sweep", str(write_spec(tmp_path, text)), "--out", str(out)])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.count("\n") == 1 and err.startswith("rover-sim sweep: error: "), err
    assert message in err
    assert not out.exists()  # refused before anything ran


def test_bad_input_at_the_entry_point_prints_no_traceback(tmp_path):
    bad = write_spec(tmp_path, "[grid]\nspeed_mm_s = [5000]\n")
    res = subprocess.run(_sweep_cmd(bad, tmp_path / "out"), capture_output=True, text=True)
    assert res.returncode == 2
    assert "Traceback" not in res.stderr and res.stderr.count("\n") == 1


def test_out_dir_of_another_spec_is_refused(tmp_path, capsys):
    out = tmp_path / "out"
    out.mkdir()
    (out / "spec.toml").write_text("[grid]\nseed = [1, 2]\n")
    rc = cli(["sweep", str(write_spec(tmp_path, "[grid]\nseed = [1, 3]\n")), "--out",
                   str(out)])
    assert rc == 2 and "made from a different spec" in capsys.readouterr().err
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    rc = cli(["sweep", str(write_spec(tmp_path, "[grid]\nseed = [1]\n")), "--out",
                   str(other)])
    assert rc == 2 and "holds no sweep" in capsys.readouterr().err
    rc = cli(["sweep", str(write_spec(tmp_path, "[grid]\nseed = [1]\n")), "--out",
                   str(tmp_path / "x"), "--jobs", "0"])
    assert rc == 2 and "--jobs must be an integer >= 1" in capsys.readouterr().err


def test_diverging_physics_is_recorded_as_failed_and_the_sweep_goes_on(tmp_path):
    # A soil damping of 1e9 Pa s/m (30 000 x the preset's) blows the physics up in a few steps;
    # its setting's calibration fails, so its run is recorded as failed.
    text = ("[grid]\ndamping_pa_s_m = [3e4, 1e9]\n"
            "[fixed]\npath = \"straight\"\n"
            "speed_mm_s = 1500\n[calibration]\nspeed_mm_s = 1500\n")
    spec, spec_text = sweep.load_spec(write_spec(tmp_path, text))
    out = tmp_path / "out"
    executor = LocalExecutor(2)
    try:
        report = sweep.run_sweep(spec, spec_text, out, executor)
    finally:
        executor.close()
    assert report.failed_runs == 1
    rows = read_csv(out / "results.csv")
    assert len(rows) == 2 * len(RULE_NAMES)
    failed = [r for r in rows if r["status"] == "failed"]
    assert {r["damping_pa_s_m"] for r in failed} == {"1000000000.0"}
    assert all(r["reason"].startswith("calibration failed: ") and r["error_mm"] == ""
               for r in failed)
    healthy = [r for r in rows if r["damping_pa_s_m"] == "30000.0"]
    assert all(r["status"] != "failed" and float(r["error_mm"]) >= 0 for r in healthy)


def test_run_task_records_divergence_and_mujoco_warnings(monkeypatch):
    import rover_sim.runner

    config = sweep.make_plan(sweep.parse_spec("[grid]\nseed = [1]\n")).runs[0].config
    payload = {"config": config, "calibration": {"track_widths": {"baseline": 0.9, "er1": 0.8},
                                                 "distance_scale": {"baseline": 1.0, "er1": 1.0}}}

    def diverge(cfg, **_):
        raise FloatingPointError("physics diverged (NaN state)")

    monkeypatch.setattr(rover_sim.runner, "simulate", diverge)
    result = sweep.run_task(payload)
    assert result["status"] == "failed"
    assert result["reason"] == "FloatingPointError: physics diverged (NaN state)"

    class Warned:
        info = {"mujoco_warnings": ["mjWARN_BADQACC"], "status": "stopped"}

    monkeypatch.setattr(rover_sim.runner, "simulate", lambda cfg, **_: Warned())
    calibration_payload = {"config": {"track": config, "distance": config}}
    for task, given in ((sweep.run_task, payload), (sweep.calibration_task, calibration_payload)):
        result = task(given)
        assert (result["status"], result["reason"]) == ("failed", "MuJoCo warnings: "
                                                                  "mjWARN_BADQACC")


def test_missing_ray_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(ValueError, match=r"pip install -e '\.\[ray\]'"):
        RayExecutor(2)


@pytest.fixture(scope="module")
def local_ray():
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


@pytest.mark.shares("ray")  # a local Ray cluster (tests/conftest.py)
def test_ray_and_local_executors_give_identical_results(tmp_path, local_ray):
    spec, text = sweep.load_spec(write_spec(tmp_path, "[grid]\nseed = [3, 4]\n" + FAST))
    tables = {}
    for name, make in (("local", lambda: LocalExecutor(2)), ("ray", lambda: RayExecutor(2))):
        executor = make()
        try:
            sweep.run_sweep(spec, text, tmp_path / name, executor)
        finally:
            executor.close()
        rows = read_csv(tmp_path / name / "results.csv")
        tables[name] = [{k: v for k, v in row.items() if k != "wall_time_s"} for row in rows]
        assert len(rows) == 2 * len(RULE_NAMES)
    assert tables["ray"] == tables["local"]
    assert sorted(os.listdir(tmp_path / "ray" / "runs")) == sorted(
        os.listdir(tmp_path / "local" / "runs"))


def test_a_second_sweep_into_the_same_directory_is_refused_in_one_line(tmp_path, capsys):
    """Two identical `rover-sim sweep SPEC --out D` at once once both did all the work."""
    from experiments.engine import locked

    spec_path = write_spec(tmp_path, "[grid]\nseed = [1]\n" + FAST)
    out = tmp_path / "out"
    out.mkdir()
    with locked(out, "sweep"):  # as the first sweep holds it while it runs
        rc = cli(["sweep", str(spec_path), "--out", str(out), "--jobs", "1"])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.splitlines()[-1] == (f"rover-sim sweep: error: --out {out}: another rover-sim "
                                    "sweep is writing there now; wait for it to end, or give "
                                    "another --out")
    assert list(out.iterdir()) == []  # nothing read, written or removed


def test_sigterm_says_what_is_saved_and_how_to_resume(tmp_path):
    """SIGTERM once printed only Python's "leaked semaphore objects": now one line, the workers
    ended with the sweep, and the same command goes on from what was saved."""
    proc, spec_path, out, env = _sweep_until_its_first_record(tmp_path)
    hang = time.monotonic() + HANG_S
    os.kill(proc.pid, signal.SIGTERM)
    err = proc.stderr.read()
    assert proc.wait() == 128 + signal.SIGTERM
    saved = len(list((out / "runs").glob("*.json")))
    assert err.splitlines()[-1] == (f"rover-sim sweep: stopped (SIGTERM): {saved} of 3 runs "
                                    f"are saved in {out / 'runs'}; the same command resumes "
                                    "from them")
    assert "leaked" not in err and "Traceback" not in err
    while True:  # no worker outlives it
        try:
            os.killpg(proc.pid, 0)
        except ProcessLookupError:
            break
        assert time.monotonic() < hang, "worker processes outlived the stopped sweep"
        time.sleep(0.1)
    again = subprocess.run(_sweep_cmd(spec_path, out, "--jobs", "2"), env=env,
                           capture_output=True, text=True, timeout=HANG_S)
    assert again.returncode == 0, again.stderr
    assert f"3 runs ({saved} already done)" in again.stderr


def test_the_sweep_store_speaks_its_own_words(tmp_path):
    """The library's errors name the directory and what to do, not a flag; cli says --out."""
    from experiments.sweep.store import SweepDirError, SweepStore

    spec = sweep.parse_spec("[grid]\nseed = [1]\n")
    (tmp_path / "file").write_text("mine")
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "spec.toml").write_text("[grid]\nseed = [2]\n")
    with pytest.raises(SweepDirError) as err:
        SweepStore(tmp_path / "file").resumes(spec)
    assert str(err.value) == f"{tmp_path / 'file'} exists and is not a directory"
    with pytest.raises(SweepDirError) as err:
        SweepStore(tmp_path / "other").resumes(spec)
    other = tmp_path / "other"
    assert str(err.value) == (f"{other} was made from a different spec ({other / 'spec.toml'})"
                              "; choose another directory, or the same spec")
    assert err.value.describe("--out other").startswith("--out other was made from")
    assert "--" not in str(err.value)


def test_a_record_that_is_no_finished_tasks_is_a_task_to_redo(tmp_path):
    """A file in runs/ or calibrations/ that parses but is no task's record ([], {}, a record
    without its result) is redone, as an unreadable one is; it once reached the results'
    assembly or the scheduler as a traceback (AttributeError, KeyError 'wall_time_s' or
    'track_widths', exit 1)."""
    from experiments.sweep.store import CALIBRATIONS, RUNS, SweepStore

    store = SweepStore(tmp_path)
    for kind in (RUNS, CALIBRATIONS):
        store.where(kind).mkdir()
    run = {"status": "stopped", "wall_time_s": 0.5, "rules": {}, "stats": {}}
    cal = {"status": "stopped", "wall_time_s": 1.0, "track_widths": {}, "distance_scale": {}}
    failed = {"status": "failed", "reason": "diverged", "wall_time_s": 0.0}
    records = {"ok": run, "failed": failed, "list": [], "empty": {}, "null": None,
               "bad_status": {**run, "status": 5}, "no_wall": {"status": "stopped"},
               "bool_wall": {**run, "wall_time_s": True}, "rules_list": {**run, "rules": []}}
    for name, record in records.items():
        (store.where(RUNS) / f"{name}.json").write_text(json.dumps(record))
    (store.where(CALIBRATIONS) / "ok.json").write_text(json.dumps(cal))
    (store.where(CALIBRATIONS) / "no_result.json").write_text(json.dumps(
        {"status": "stopped", "wall_time_s": 1.0}))
    assert sorted(store.finished(list(records))) == ["failed", "ok"]
    assert sorted(store.finished(["ok", "no_result"], kind=CALIBRATIONS)) == ["ok"]
    assert store.saved("ok") == run and store.saved("list") is None


@pytest.mark.parametrize(("text", "fixed"), [
    ('fixed = {path = "winding"}\n[grid]\nseed = [1]\n', {"path": "winding"}),  # inline table
    ('[grid]\nseed = [1]\n[fixed.soil]\nbekker_n = 1.0\n', {"soil.bekker_n": 1.0}),
    ('# mine\n[fixed]  # kept\npath = "winding"\n[grid]\nseed = [1]\n', {"path": "winding"}),
])
def test_robot_joins_the_fixed_table_however_the_spec_writes_it(text, fixed):
    """--robot beside `fixed = {...}` once made the spec "not valid TOML: Cannot declare
    ('fixed',) twice", blaming a valid spec; a [fixed] header keeps the spec's text."""
    from cli.sweep import with_robot
    from experiments.sweep.spec import read_spec

    spec = read_spec(text, where="spec.toml")
    out = with_robot(text, spec, "husky-class", "spec.toml")
    assert read_spec(out, where="spec.toml").fixed == {**fixed, "robot": "husky-class"}
    assert read_spec(out, where="spec.toml").grid == {"seed": [1]}
    if "[fixed]  # kept" in text:
        assert out.startswith('# mine\n[fixed]  # kept\nrobot = "husky-class"  # --robot\n')
