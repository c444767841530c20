"""`rover-sim reproduce` in its smoke mode: the whole pipeline, its files and their schema."""

from __future__ import annotations

import csv
import json
import math
import re
from dataclasses import replace
from pathlib import Path

import pytest

from conftest import assert_same_tables
from conftest import rover_sim as _cli
from experiments.paper import FIG7_SPEEDS, TABLE1_STRAIGHT_SPEEDS, TABLE1_WINDING_SPEEDS, plan


@pytest.fixture(scope="module")
def smoke(smoke_reproduction) -> Path:
    out, stderr = smoke_reproduction  # reproduce --smoke --seed 3 (tests/conftest.py)
    assert "[" in stderr and "done in" in stderr  # progress lines
    return out


def test_full_plan_matches_the_paper():
    runs = plan(1)
    t1 = [r for r in runs if r.experiment == "table1"]
    assert [r.run_config.speed_mm_s for r in t1 if r.run_config.path == "straight"] == list(
        TABLE1_STRAIGHT_SPEEDS)
    assert [r.run_config.speed_mm_s for r in t1 if r.run_config.path == "winding"] == list(
        TABLE1_WINDING_SPEEDS)
    assert all(r.run_config.controller == "pid" for r in t1)
    t2 = [r for r in runs if r.experiment == "table2"]
    for controller in ("pid", "ccc"):
        mine = [r for r in t2 if r.run_config.controller == controller]
        assert len(mine) == 8  # "we performed eight runs with each control method"
        assert sorted({r.run_config.speed_mm_s for r in mine}) == list(FIG7_SPEEDS)
    seeds = [r.run_config.seed for r in runs if r.experiment != "calibration"]
    assert len(set(seeds)) == len(seeds)  # every run its own sand and noise
    assert {r.run_config.robot_seed for r in runs} == {1}  # one robot
    assert {r.id for r in runs if r.role == "calibration"} == {
        r.id for r in runs if r.experiment == "calibration"} == {
        "calibration_pid", "calibration_straight_pid", "calibration_ccc",
        "calibration_straight_ccc"}
    assert all(r.needs == () for r in runs)  # calibrated when all are done


def test_results_json_schema(smoke):
    data = json.loads((smoke / "results.json").read_text())
    assert data["seed"] == 3 and data["wall_time_s"] > 0
    assert data["table1"]
    for row in data["table1"]:
        assert row["path"] in ("straight", "winding")
        for rule in ("baseline", "er1", "er2", "gyro-heading"):
            assert math.isfinite(row[rule]["x_mm"]) and math.isfinite(row[rule]["y_mm"])
    for controller in ("pid", "ccc"):
        assert data["table2"][controller]["rms_mm"]["baseline"] > 0
        assert data["table2"][controller]["rms_mm"]["er2"] > 0
        assert data["table2"][controller]["runs"] == 1
    assert {(f["speed_mm_s"], f["controller"]) for f in data["fig7"]} >= {(600.0, "pid"),
                                                                          (600.0, "ccc")}
    for f in data["fig7"]:
        assert 0 <= f["s_left"] < 2 and 0 <= f["s_right"] < 2
    assert [c["id"] for c in data["claims"]] == [1, 2, 3, 4, 5, 6]
    assert all(isinstance(c["holds"], bool) for c in data["claims"])
    assert data["calibration_level"] == "track+distance"
    assert set(data["calibration"]["pid"]) == {"nominal", "track", "track+distance"}
    for row in data["table1"] + data["table2_runs"]:
        mech = row["mechanism"]
        assert len(mech["progress_m"]) == len(mech["heading_error_deg"]["er1"]) == 26
        assert mech["over_count_mm"]["baseline"][0] == 0.0  # nothing counted at the start
        assert 0 <= row["one_slips_other_tracks"] <= 1
        assert -1 <= row["front_back_slip_correlation"] <= 1


def test_report_and_figures(smoke):
    report = (smoke / "report.md").read_text()
    for heading in ("Table I", "Table II", "Figure 7", "claims"):
        assert heading in report
    for png in ("fig7_effectiveness.png", "fig8_baseline_winding.png", "fig9_table1_errors.png",
                "fig10_expert_rule_2.png", "mechanism_heading_error.png",
                "mechanism_over_count.png", "mechanism_slip_turn_rate.png",
                "mechanism_slip_pattern.png"):
        assert (smoke / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # Table I sets each run beside the paper's run at the same path and speed (the smoke's
    # 1500 mm/s straight run beside the paper's first 1500 mm/s run, not its 50 mm/s one).
    for path, speed, paper_x, paper_y in (("straight", 1500, "(-19)", "(+95)"),
                                          ("winding", 500, "(-10)", "(+734)")):
        lines = [line for line in report.splitlines()
                 if re.match(rf"\| {path}( \(\w+\))? \| {speed} \|", line)]
        assert len(lines) == 1, (path, speed)
        cells = [c.strip() for c in lines[0].strip("|").split("|")]
        assert cells[2].endswith(paper_x) and cells[3].endswith(paper_y), lines[0]
    runs = sorted(p.name for p in (smoke / "runs").iterdir())
    for controller in ("pid", "ccc"):
        assert {f"calibration_{controller}", f"calibration_straight_{controller}"} <= set(runs)
    assert (smoke / "runs" / runs[0] / "log.csv").is_file()


def test_errors_are_against_the_true_end_pose(smoke):
    """The report's Baseline error equals re-applying the rule to the saved log."""
    data = json.loads((smoke / "results.json").read_text())
    row = data["table1"][0]
    run = smoke / "runs" / row["name"]
    info = json.loads((run / "run.json").read_text())
    cal = data["calibration"]["pid"][data["calibration_level"]]
    width = cal["track_widths"]["baseline"]
    mpc = info["metres_per_count"] * cal["distance_scale"]["baseline"]
    out = _cli("odometry", str(run / "log.csv"), "--rule", "baseline", "--metres-per-count",
               repr(mpc), "--track-width", repr(width))
    assert out.returncode == 0, out.stderr
    pose = json.loads(out.stdout)
    truth_end = info["final_pose"]
    # Paper frame: Y along the track = x, X lateral (to the right) = -y.
    assert (pose["x"] - truth_end["x"]) * 1000 == pytest.approx(row["baseline"]["y_mm"], abs=0.5)
    assert -(pose["y"] - truth_end["y"]) * 1000 == pytest.approx(row["baseline"]["x_mm"], abs=0.5)


#: Each results.json rule key, its function in the odometry package, and whose calibration it
#: uses (experiments/evaluation.py: Baseline its own; the others Expert Rule #1's).
RULE_FUNCTIONS = {"baseline": ("baseline", "baseline"), "fewest": ("fewest_pulses", "er1"),
                  "er1": ("expert_rule_1", "er1"), "er2": ("expert_rule_2", "er1"),
                  "gyro-heading": ("gyro_heading", "er1")}


def _refit(smoke, controller: str) -> dict:
    """Every level's calibration refitted from the calibration runs' saved files: level -> rule
    -> (distance-per-count factor, track width m)."""
    import odometry

    track, straight = (smoke / "runs" / f"calibration{k}_{controller}"
                       for k in ("", "_straight"))
    mpc = json.loads((track / "run.json").read_text())["metres_per_count"]
    firmware = json.loads((track / "run.json").read_text())["firmware_track_width_m"]
    with open(straight / "truth.csv") as f:
        rows = list(csv.DictReader(f))
    measured = math.hypot(float(rows[-1]["x"]) - float(rows[0]["x"]),
                          float(rows[-1]["y"]) - float(rows[0]["y"]))
    out = {"nominal": {}, "track": {}, "track+distance": {}}
    for rule in ("baseline", "er1"):
        k = odometry.calibrate_distance_scale(odometry.read_log(straight / "log.csv"), mpc,
                                              measured, rule=rule)
        log = odometry.read_log(track / "log.csv")
        out["nominal"][rule] = (1.0, firmware)
        out["track"][rule] = (1.0, odometry.calibrate_track_width(log, mpc, rule=rule))
        out["track+distance"][rule] = (k, odometry.calibrate_track_width(log, k * mpc,
                                                                         rule=rule))
    return out


def test_every_rules_errors_are_against_the_true_end_pose(smoke):
    """Every rule's X and Y error of every run, at every calibration level, equals re-applying
    the rule to the saved log with the calibration refitted from the calibration runs' files."""
    import odometry

    data = json.loads((smoke / "results.json").read_text())
    refit = {c: _refit(smoke, c) for c in ("pid", "ccc")}
    for c in refit:
        for level, rules in refit[c].items():
            cal = data["calibration"][c][level]
            for rule, (k, b) in rules.items():  # truth.csv's digits bound the measured length
                assert cal["track_widths"][rule] == pytest.approx(b, rel=1e-7)
                assert cal["distance_scale"][rule] == pytest.approx(k, rel=1e-7)
    rows = data["table1"] + data["table2_runs"]
    assert {r["controller"] for r in rows} == {"pid", "ccc"} and len(rows) == 4
    for row in rows:
        run = smoke / "runs" / row["name"]
        info = json.loads((run / "run.json").read_text())
        log = odometry.read_log(run / "log.csv")
        truth_end = info["final_pose"]
        for level in refit[row["controller"]]:
            cal = data["calibration"][row["controller"]][level]
            for key, (function, fit) in RULE_FUNCTIONS.items():
                k, b = cal["distance_scale"][fit], cal["track_widths"][fit]
                x, y, _ = odometry.final_pose(getattr(odometry, function)(
                    log, k * info["metres_per_count"], b))
                # Paper frame, mm: X lateral, positive to the right of travel (-y); Y along (x).
                where = f"{row['name']} {level} {key}"
                got = row["levels"][level][key]
                assert got["x_mm"] == pytest.approx(-1000 * (y - truth_end["y"]), abs=1e-3), where
                assert got["y_mm"] == pytest.approx(1000 * (x - truth_end["x"]), abs=1e-3), where
        for key in RULE_FUNCTIONS:  # the rule keys hold the level the tables use
            assert row[key] == row["levels"][data["calibration_level"]][key]
    # The rules differ (Fewest Pulses equals Expert Rule #1 with two encoders a side, c = 0.5).
    for row in rows:
        values = {k: (row[k]["x_mm"], row[k]["y_mm"]) for k in ("baseline", "er1", "er2",
                                                                 "gyro-heading")}
        assert len(set(values.values())) == 4, values


@pytest.mark.parametrize("args,needle", [
    (["--jobs", "0"], "--jobs"),
    (["--set", "seed=4"], "--set seed: the experiments set it themselves"),
    (["--set", "robot=rocker-bogie"], "--set robot: use --robot"),
    (["--seed", "-1"], "--seed"),
    (["--set", "bekker_n=0"], "bekker_n"),
    (["--set", "nonsense=1"], "nonsense"),
])
def test_bad_input_is_one_line(tmp_path, args, needle):
    out = _cli("reproduce", "--smoke", "--out", str(tmp_path / "r"), *args)
    assert out.returncode != 0
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0] and "Traceback" not in out.stderr
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("name, content, extra, words", [
    ("p.json", '{"seed": 4}', [],
     "seed: the experiments set it themselves (use --seed for another robot, sand and noise)"),
    ("p.toml", 'robot = "rocker-bogie"\n[soil]\nsand_depth_m = 0.03\n', [], "robot: use --robot"),
    # valid alone, refused with --set's: the file's key is the one the message is about
    ("p.json", '{"track.length_m": 12}', ["--set", "track.start_margin_m=3"],
     "length_m must leave room for the 10 m path after start_margin_m"),
])
def test_a_set_file_key_reproduce_refuses_is_named_with_the_file(tmp_path, name, content, extra,
                                                                  words):
    path = tmp_path / name
    path.write_text(content)
    out = _cli("reproduce", "--smoke", "--out", str(tmp_path / "r"), "--set-file", str(path),
               *extra)
    assert out.returncode == 2
    assert out.stderr.splitlines() == [f"rover-sim reproduce: error: --set-file {path}: {words}"]
    assert not (tmp_path / "r").exists() and not (tmp_path / "r.partial").exists()
    # a --set key beside the file's is still named as --set
    (tmp_path / "q.json").write_text('{"sand_depth_m": 0.03}')
    out = _cli("reproduce", "--smoke", "--out", str(tmp_path / "r"), "--set-file",
               str(tmp_path / "q.json"), "--set", "seed=4")
    assert out.returncode == 2 and out.stderr.splitlines() == [
        "rover-sim reproduce: error: --set seed: the experiments set it themselves (use --seed "
        "for another robot, sand and noise)"]


def test_existing_output_is_refused(smoke):
    before = (smoke / "results.json").read_bytes()
    out = _cli("reproduce", "--smoke", "--out", str(smoke))
    assert out.returncode == 2 and "--force" in out.stderr
    assert (smoke / "results.json").read_bytes() == before


def test_findings_follow_the_numbers_of_the_reproduction():
    """The narrative under the claims is written from the run's numbers, never against them."""
    from experiments.report import findings_markdown

    def row(path, one, corr, over, s, heading):
        return {"path": path, "one_slips_other_tracks": one,
                "front_back_slip_correlation": corr, "over_count": over, "s_left": s,
                "s_right": s, "mechanism": {"heading_error_end_deg": {
                    "baseline": heading, "er1": -heading / 2, "er2": 0.5, "gyro-heading": 0.01}}}

    data = {"table1": [row("winding", 0.02, 0.9, 0.05, 0.03, 2.0),
                       row("straight", 0.0, 0.5, 0.004, 0.02, 1.0)],
            "table2_runs": [row("winding", 0.04, 0.7, 0.07, 0.05, -4.0)],
            "claims": [{"id": 1, "y_rms_mm": {"baseline": 612.0, "er1": 480.0}}]}
    text = findings_markdown(data)
    assert "over-count by 6.0 % of their ground travel on the winding runs and\n  0.4 %" in text
    assert "in 3.0 % of" in text and "correlate at +0.80" in text
    assert "S/2 = 0.020" in text and "(S = 0.040)" in text
    assert "Baseline 612 mm, ER1 480 mm" in text
    assert "3.0 deg for the Baseline, 1.5 deg for ER1" in text


def test_several_seeds_give_each_its_reproduction_and_a_summary(tmp_path):
    out = tmp_path / "seeds"
    result = _cli("reproduce", "--smoke", "--quiet", "--seed", "4,6", "--out", str(out))
    assert result.returncode == 0, result.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["seeds"] == [4, 6] and set(summary["claims"]) == {"seed_4", "seed_6"}
    for seed in (4, 6):
        data = json.loads((out / f"seed_{seed}" / "results.json").read_text())
        assert data["seed"] == seed and data["seeds_together"] == 2
        assert summary["claims"][f"seed_{seed}"] == {str(c["id"]): c["holds"]
                                                     for c in data["claims"]}
        assert (out / f"seed_{seed}" / "runs" / "calibration_straight_pid" / "log.csv").is_file()
    text = (out / "summary.md").read_text()
    assert "| 4 (held out) |" in text and "| 6 (held out) |" in text
    assert "held out: holds on" in text


@pytest.mark.parametrize("text", ["-1", "3-1", "a", "1,1", "1-200", ""])
def test_bad_seed_lists_are_refused(tmp_path, text):
    out = _cli("reproduce", "--smoke", "--seed", text, "--out", str(tmp_path / "r"))
    assert out.returncode != 0
    assert out.stderr.count("\n") == 1 and "--seed" in out.stderr


def test_a_huge_seed_range_is_refused_by_its_size_before_any_seed_is_listed():
    """``1-30000000`` once built a 2.9 GB list before refusing it: the size comes first."""
    import tracemalloc

    from cli.reproduce import seed_list

    for text in ("1-30000000", "1-999999999999999999", "5,1-100"):
        tracemalloc.start()
        with pytest.raises(ValueError, match=r"more than 100 seeds \(at most 100 at once\)"):
            seed_list(text)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert peak < 100_000, (text, peak)  # bytes: no list of the range's seeds


@pytest.mark.parametrize("text,message", [
    ("1,1", "--seed '1,1': seed 1 is given twice"),
    ("1-3,2", "--seed '1-3,2': seed 2 is given twice"),
    ("0x10", "--seed must be a seed, a list (1,2,3) or a range (4-10) of integers >= 0, "
             "got '0x10'"),
])
def test_a_seed_list_names_what_is_wrong(text, message):
    from cli.reproduce import seed_list

    with pytest.raises(ValueError) as err:
        seed_list(text)
    assert str(err.value) == message


def test_seed_lists_and_ranges_are_read_in_order():
    from cli.reproduce import seed_list

    assert seed_list(" 2 , 4-6,0") == [2, 4, 5, 6, 0]
    assert seed_list("1-100") == list(range(1, 101))


def test_the_python_api_writes_the_reproduction_in_one_call_resuming_finished_runs(smoke,
                                                                                   tmp_path):
    """``experiments.reproduce.reproduce`` gives a notebook results.json, report.md and the
    figures; here it resumes the CLI's finished runs but one (copied into its work directory,
    as a killed reproduction leaves them), its numbers are the CLI's, and its timeline says
    where the time went: the one run it made, its parts, the phases in order."""
    import shutil

    from experiments.engine import Timeline
    from experiments.reproduce import reproduce

    out = tmp_path / "api"
    work = tmp_path / "api.partial"
    work.mkdir()
    shutil.copy(smoke / "settings.json", work / "settings.json")
    shutil.copytree(smoke / "runs", work / "runs")
    shutil.rmtree(work / "runs" / "t1_straight_1500_1")
    timeline = Timeline()
    done = reproduce(out, seeds=[3], smoke=True, jobs=1, timeline=timeline)
    assert not work.exists() and (out / "report.md").is_file()
    for png in ("fig7_effectiveness.png", "mechanism_slip_pattern.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    written = json.loads((out / "results.json").read_text())
    cli_made = json.loads((smoke / "results.json").read_text())
    assert done[""]["resumed_runs"] == written["resumed_runs"] == 7
    (timing,) = timeline.tasks.values()
    info = json.loads((out / "runs" / "t1_straight_1500_1" / "run.json").read_text())
    assert list(timeline.tasks) == ["runs/t1_straight_1500_1"]
    assert timing["physics_steps"] == info["physics_steps"] and timing["path"] == "straight"
    assert timing["run_s"] == info["wall_time_s"]
    parts = [timing[k] for k in ("setup_s", "run_s", "save_s", "read_s")]
    assert min(parts) > 0 and sum(parts) <= timing["end"] - timing["start"]
    assert timing["start"] < timing["end"] <= timing["received"]
    phases = [timeline.phases[name] for name in ("runs", "evaluation", "report", "finish")]
    assert all(a[1] <= b[0] for a, b in zip(phases, phases[1:], strict=False))
    assert phases[0][0] <= timing["start"] and timing["received"] <= phases[0][1]
    skip = ("wall_time_s", "resumed_runs", "jobs", "claims")
    assert {k: v for k, v in written.items() if k not in skip} == {
        k: v for k, v in cli_made.items() if k not in skip}
    # every claim but the last, the reproduction's wall time, which is this call's
    assert written["claims"][:-1] == cli_made["claims"][:-1]


def test_the_python_api_speaks_its_own_words():
    from experiments.reproduce import WorkError, base_config

    with pytest.raises(ValueError, match="overrides: seed is not for the overrides"):
        base_config({"seed": 3})
    with pytest.raises(ValueError, match=r"overrides: robot is not for the overrides \(give it "
                                         r"as reproduce's robots argument\)"):
        base_config({"robot": "rocker-bogie"})
    error = WorkError(Path("repro"), Path("repro.partial"), "holds an unfinished reproduction "
                      "of other settings", "give them again to finish it, or {force} to "
                      "discard it")
    assert str(error) == ("repro: repro.partial holds an unfinished reproduction of other "
                          "settings; give them again to finish it, or force=True to discard it")
    assert error.describe("--out repro", "--force").endswith("or --force to discard it")


def test_a_second_reproduction_into_the_same_directory_is_refused_in_one_line(tmp_path):
    from experiments.engine import locked
    from experiments.reproduce import open_work

    out = tmp_path / "r"
    settings = {"seeds": [1], "robots": ["pioneer-at"], "steering": None, "smoke": True,
                "overrides": {}}
    work, _ = open_work(out, settings)
    with locked(work, "reproduction"):  # as the first one holds it while it runs
        result = _cli("reproduce", "--smoke", "--out", str(out))
    assert result.returncode == 2
    assert result.stderr == (f"rover-sim reproduce: error: --out {out}: another rover-sim "
                             f"reproduce is writing into {work} now; wait for it to end, or "
                             "give another --out\n")
    assert sorted(p.name for p in work.iterdir()) == ["settings.json"]


def test_a_reproduction_run_on_ray_is_the_local_ones(smoke, tmp_path):
    """The same executors as the sweep's: a planned run of the reproduction on Ray gives the
    files and numbers the local workers gave (the smoke's own run, read back)."""
    import numpy as np

    ray = pytest.importorskip("ray")
    from experiments.executors import RayExecutor
    from experiments.reproduce import run_all
    from experiments.store import RunDirectories

    (run,) = [r for r in plan(3, smoke=True) if r.id == "t1_straight_1500_1"]
    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        executor = RayExecutor(1)
        got = run_all([run], tmp_path, executor)[run.id]
        executor.close()
    finally:
        ray.shutdown()
    local = RunDirectories(smoke / "runs", "reproduction").saved(run.id)
    assert local is not None and local["info"]["config"] == run.config

    def timeless(info: dict) -> dict:
        return {k: v for k, v in info.items() if not k.endswith("wall_time_s")}

    assert timeless(got["info"]) == timeless(local["info"])
    for part in ("log", "truth"):
        assert got[part].keys() == local[part].keys()
        for column in got[part]:
            np.testing.assert_array_equal(got[part][column], local[part][column])
    assert ((tmp_path / run.id / "log.csv").read_bytes()
            == (smoke / "runs" / run.id / "log.csv").read_bytes())


def test_a_failed_final_rename_keeps_a_typed_output_error_typed(tmp_path, monkeypatch):
    """An output error that carries its path and reason (rover_sim's typed errors) stays that
    error, its reason saying where the finished reproduction stays, so cli can word it."""
    from experiments.reproduce import finish
    from rover_sim import atomic

    class Typed(ValueError):
        def __init__(self, path, reason):
            super().__init__(path, reason)
            self.path, self.reason = path, reason

        def describe(self, name, force="force=True"):
            return f"{name} {self.reason}"

    def refuse(src, dst):
        raise Typed(dst, "cannot be put in place (busy)")

    work = tmp_path / "r.partial"
    work.mkdir()
    monkeypatch.setattr(atomic, "replace_dir", refuse)
    with pytest.raises(Typed) as err:
        finish(work, tmp_path / "r")
    assert err.value.describe("--out r") == (f"--out r cannot be put in place (busy); the "
                                             f"finished reproduction stays in {work}")
    assert (work / "manifest.json").is_file()


def test_the_run_store_reuses_a_run_of_its_config_redoes_another_and_keeps_a_users_file(
        smoke, tmp_path):
    """A reproduction's store (``store.RunDirectories``): a saved run of the planned config is
    reused as its files hold it; one of another config is removed (to run again); one with a
    file rover-sim did not write is refused and left as it is."""
    import shutil

    from experiments.store import RunDirectories

    (run,) = [r for r in plan(3, smoke=True) if r.id == "t1_straight_1500_1"]
    for name in ("same", "other", "users"):
        shutil.copytree(smoke / "runs" / run.id, tmp_path / name)
    (tmp_path / "users" / "notes.md").write_text("mine")
    store = RunDirectories(tmp_path, "reproduction")
    same = store.saved("same", config=run.config)
    assert same["info"]["config"] == run.config and same["name"] == "same"
    other = {**run.config, "speed_mm_s": 1000}
    assert store.saved("other", config=other) is None and not (tmp_path / "other").exists()
    with pytest.raises(ValueError, match="notes.md, which rover-sim did not write"):
        store.finished([replace(run, id="users")])
    assert (tmp_path / "users" / "notes.md").read_text() == "mine"
    assert list(store.finished([replace(run, id="same"), replace(run, id="gone")])) == ["same"]
    assert store.count_saved([replace(run, id="same"), replace(run, id="gone")]) == 1


def test_the_run_store_reads_back_what_the_evaluation_needs_as_the_run_files_hold_it(smoke):
    """What a saved run gives the evaluation is read_run's log, truth and info, value for value
    and dtype for dtype (series.csv, most of the bytes and no input of the evaluation, unread)."""
    from experiments.store import RunDirectories
    from rover_sim.run_files import read_run

    (run,) = [r for r in plan(3, smoke=True) if r.id == "t2_ccc_600_1"]
    saved = RunDirectories(smoke / "runs", "reproduction").saved(run.id, config=run.config)
    files = read_run(smoke / "runs" / run.id)
    assert "series" in files and "series" not in read_run(smoke / "runs" / run.id, series=False)
    assert saved["info"] == files["info"]
    assert_same_tables(saved, files)


def test_figures_drawn_on_the_workers_are_the_ones_drawn_here(smoke, tmp_path):
    """The CLI draws the figures on its workers (``figures.draw_figures``), shared out among
    them: the same files, byte for byte, in the same report order as drawn here in turn."""
    from experiments.figures import FIGURES, draw_figures

    data = json.loads((smoke / "results.json").read_text())
    names = draw_figures({"": (data, tmp_path)})[""]  # no executor: here, one after the other
    assert len(names) == len(FIGURES) + 1  # fig8_fig10 draws two
    report = (smoke / "report.md").read_text()
    assert [line[2:].split("]")[0] for line in report.splitlines()
            if line.startswith("![")] == names
    for name in names:
        assert (tmp_path / name).read_bytes() == (smoke / name).read_bytes(), name


def test_figure_groups_share_every_figure_once_costliest_first_into_the_cheapest():
    from experiments.figures import COST_S, FIGURES, figure_groups

    (alone,) = figure_groups(1)
    assert sorted(alone[1]) == sorted(FIGURES) and alone[0] == pytest.approx(sum(COST_S.values()))
    two = figure_groups(2)
    assert sorted(n for _, group in two for n in group) == sorted(FIGURES)
    assert [names[0] for _, names in two] == ["heading_along_path", "over_count_along_path"]
    assert abs(two[0][0] - two[1][0]) <= max(COST_S.values())
    assert len(figure_groups(50)) == len(FIGURES)  # no empty group


def test_a_reproduction_of_several_robots_resumes_from_its_robots_directories(tmp_path):
    """``--robot pioneer-at,rocker-bogie`` works in DIR.partial/ROBOT/ (``cases_of``): a killed
    one resumes from there (it was refused as not rover-sim's), its last step's files are
    cleared for the rerun, and anything else in a robot's directory is still refused."""
    from experiments.reproduce import WorkError, open_work

    out = tmp_path / "r"
    settings = {"seeds": [1, 2], "robots": ["pioneer-at", "rocker-bogie"], "steering": None,
                "smoke": True, "overrides": {}}
    work, resumed = open_work(out, settings)
    assert not resumed
    (work / "pioneer-at" / "seed_1" / "runs").mkdir(parents=True)
    (work / "rocker-bogie" / "seed_2").mkdir(parents=True)
    (work / "rocker-bogie" / "seed_2" / "report.md").write_text("the last step's\n")
    (work / "rocker-bogie" / "summary.md").write_text("the last step's\n")
    work, resumed = open_work(out, settings)
    assert resumed
    assert not (work / "rocker-bogie" / "seed_2" / "report.md").exists()
    assert not (work / "rocker-bogie" / "summary.md").exists()
    assert (work / "pioneer-at" / "seed_1" / "runs").is_dir()
    (work / "pioneer-at" / "notes.txt").write_text("the user's\n")
    with pytest.raises(WorkError, match=r"pioneer-at/notes.txt, which rover-sim did not write"):
        open_work(out, settings)
    assert (work / "pioneer-at" / "notes.txt").read_text() == "the user's\n"
